"""Predicted motion of the grasp fixture over the MPC horizon: torque-free tumble (Euler) and constant drift."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from models.rigid_body import euler_rigid_body_rates


def predict_fixture(p_H_T, R_H_T, v_H_T, w_T, R_H_G, p_H_G, I_T, dt: float, N: int, substeps: int = 1):
    """Fixture poses and twists at t + k dt, k = 1..N: (p (N,3), R (N,3,3), twist (N,6) [point velocity, angular]).

    The target turns torque-free with principal inertia I_T (Euler's equations, RK2 in substeps: one step of 0.25 s
    at 0.05 rad/s errs by ~(w dt)^3 ~ 2e-6 rad, far under the capture envelope) and its centre of
    mass drifts at constant velocity (CW accelerations are ~1e-6 m/s^2 at these distances: left out). The fixture
    offset is taken from the measured poses, so the prediction needs no fixture table.
    """
    r_T = R_H_T.T @ (p_H_G - p_H_T)
    R_T_G = R_H_T.T @ R_H_G
    w = np.array(w_T, float)
    R = R_H_T.copy()
    h = dt / substeps
    P = np.empty((N, 3))
    RG = np.empty((N, 3, 3))
    V = np.empty((N, 6))
    for k in range(N):
        for _ in range(substeps):
            w_mid = w + 0.5 * h * euler_rigid_body_rates(I_T, w, np.zeros(3))
            R = R @ pin.exp3(w_mid * h)
            w = w + h * euler_rigid_body_rates(I_T, w_mid, np.zeros(3))
        pT = p_H_T + v_H_T * (k + 1) * dt
        P[k] = pT + R @ r_T
        RG[k] = R @ R_T_G
        wH = R @ w
        V[k, 0:3] = v_H_T + np.cross(wH, P[k] - pT)
        V[k, 3:6] = wH
    return P, RG, V

"""Predicted motion of the grasp fixture over the MPC horizon: torque-free tumble (Euler) and constant drift."""
from __future__ import annotations

import math

import numpy as np

from models.rigid_body import cross_rows


def _euler_rates(I: tuple, w: tuple) -> tuple:
    """Torque-free Euler equations about principal axes: dw/dt = -(w x I w) / I, on floats."""
    Ix, Iy, Iz = I
    wx, wy, wz = w
    return ((Iy - Iz) * wy * wz / Ix, (Iz - Ix) * wz * wx / Iy, (Ix - Iy) * wx * wy / Iz)


def _exp3(wx: float, wy: float, wz: float) -> tuple:
    """Rotation matrix of the rotation vector (wx, wy, wz) by Rodrigues' formula, row-major 9-tuple."""
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-16:  # second order: exact to round-off for these angles
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return (1.0 - b * (wy * wy + wz * wz), -a * wz + b * wx * wy, a * wy + b * wx * wz,
            a * wz + b * wx * wy, 1.0 - b * (wx * wx + wz * wz), -a * wx + b * wy * wz,
            -a * wy + b * wx * wz, a * wx + b * wy * wz, 1.0 - b * (wx * wx + wy * wy))


def _mul(A: tuple, B: tuple) -> tuple:
    """Product of two row-major 3x3 matrices given as 9-tuples."""
    return tuple(A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j] for i in range(3) for j in range(3))


def predict_fixture(p_H_T, R_H_T, v_H_T, w_T, R_H_G, p_H_G, I_T, dt: float, N: int, substeps: int = 1):
    """Fixture poses and twists at t + k dt, k = 1..N: (p (N,3), R (N,3,3), twist (N,6) [point velocity, angular]).

    The target turns torque-free with principal inertia I_T (Euler's equations, midpoint rule in substeps, the
    attitude advanced by the exponential of the midpoint rate: one step of 0.25 s at 0.05 rad/s errs by ~(w dt)^3
    ~ 2e-6 rad, far under the capture envelope) and its centre of mass drifts at constant velocity (CW accelerations
    are ~1e-6 m/s^2 at these distances: left out). The fixture offset is taken from the measured poses, so the
    prediction needs no fixture table. Plain floats in the loop: this runs at every control step.
    """
    R_H_T = np.asarray(R_H_T, float)
    r_T = R_H_T.T @ (np.asarray(p_H_G, float) - np.asarray(p_H_T, float))
    R_T_G = R_H_T.T @ np.asarray(R_H_G, float)
    I = tuple(float(x) for x in I_T)
    w = tuple(float(x) for x in w_T)
    R = tuple(R_H_T.reshape(-1).tolist())
    h = dt / substeps
    Rs = np.empty((N, 9))
    ws = np.empty((N, 3))
    for k in range(N):
        for _ in range(substeps):
            d = _euler_rates(I, w)
            wm = (w[0] + 0.5 * h * d[0], w[1] + 0.5 * h * d[1], w[2] + 0.5 * h * d[2])
            R = _mul(R, _exp3(wm[0] * h, wm[1] * h, wm[2] * h))
            d = _euler_rates(I, wm)
            w = (w[0] + h * d[0], w[1] + h * d[1], w[2] + h * d[2])
        Rs[k], ws[k] = R, w
    Rk = Rs.reshape(N, 3, 3)
    steps = dt * np.arange(1, N + 1)[:, None]
    pT = np.asarray(p_H_T, float) + np.asarray(v_H_T, float) * steps
    P = pT + Rk @ r_T
    wH = np.einsum("kij,kj->ki", Rk, ws)
    V = np.empty((N, 6))
    V[:, 0:3] = np.asarray(v_H_T, float) + cross_rows(wH, P - pT)
    V[:, 3:6] = wH
    return P, Rk @ R_T_G, V

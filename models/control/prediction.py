"""The MPC's prediction model in CasADi: chaser kinematics, mass matrix and momentum maps, built from the pinocchio model.

Written directly in CasADi (the PyPI pinocchio wheels have no pinocchio.casadi). The arm joints are symbolic; the wheels
are at rest relative to the base (they count as base mass). Everything is in base axes B with the base origin as
reference point, the ordering of pinocchio's free flyer: base twist [v_b (origin velocity), w_b], then the arm rates.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from models.chaser_model import ChaserModel


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _rot_z(theta):
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass(frozen=True)
class PredictionModel:
    """CasADi Functions of the arm joints q (6):

    kinematics(q) -> p_E (3, TCP in B), R_E (3x3, R_B_E), r_c (3, system COM in B), J_E (6x6, TCP [v; w] at a
        fixed base, B axes), J_rf (6x6, TCP twist at zero linear momentum and a non-rotating base: the
        rotation-floating map), M_eff (6x6, arm inertia seen by the joints with a non-rotating, freely translating
        base), A_L (3x6, angular momentum about the system COM per arm rate, base not rotating), I_c (3x3, locked
        system inertia about the COM), H_mm (6x6, arm block of the mass matrix), J_P (3x6, linear momentum per arm
        rate at a fixed base)
    mass_matrix(q) -> H (12x12): base (6) and arm (6) block of the joint-space inertia, wheels locked
    gjm(q) -> J* (6x6): the free-floating generalized Jacobian in B axes (zero system momentum)
    """

    kinematics: ca.Function
    mass_matrix: ca.Function
    gjm: ca.Function
    total_mass: float


def build_prediction_model(cm: ChaserModel) -> PredictionModel:
    """Build the CasADi functions from the chaser's pinocchio model (numbers only; the structure is re-derived)."""
    model = cm.pin_model
    q = ca.SX.sym("q", 6)
    arm = list(cm.arm_joints)
    R = {cm.base_joint: ca.SX.eye(3)}
    p = {cm.base_joint: ca.SX.zeros(3)}
    axes: list = []
    chain_of: dict[int, int] = {}  # joint id -> number of arm joints at or above it
    for j in range(2, model.njoints):
        parent = model.parents[j]
        X = model.jointPlacements[j]
        Rp, pp = R[parent], p[parent]
        Rj = Rp @ ca.DM(X.rotation)
        pj = pp + Rp @ ca.DM(X.translation)
        if j in arm:
            k = arm.index(j)
            Rj = Rj @ _rot_z(q[k])
            axes.append(Rj[:, 2])
            chain_of[j] = k + 1
        else:
            chain_of[j] = chain_of.get(parent, 0)
        R[j], p[j] = Rj, pj
    chain_of[cm.base_joint] = 0
    zero = ca.SX.zeros(3, 6)

    def ang_jac(j):
        n = chain_of[j]
        cols = [axes[k] if k < n else ca.SX.zeros(3) for k in range(6)]
        return ca.horzcat(*cols)

    M = 0.0
    mc = ca.SX.zeros(3)
    Ib = ca.SX.zeros(3, 3)
    J_P = ca.SX.zeros(3, 6)
    J_Lb = ca.SX.zeros(3, 6)
    H_mm = ca.SX.zeros(6, 6)
    bodies = []
    for j in range(1, model.njoints):
        I = model.inertias[j]
        m = float(I.mass)
        c = p[j] + R[j] @ ca.DM(I.lever)
        Ic = R[j] @ ca.DM(I.inertia) @ R[j].T
        Jv = ca.jacobian(c, q) if chain_of[j] > 0 else zero
        Jw = ang_jac(j)
        M += m
        mc += m * c
        Sc = _skew(c)
        Ib += Ic + m * (Sc.T @ Sc)
        J_P += m * Jv
        J_Lb += Ic @ Jw + m * (Sc @ Jv)
        H_mm += m * (Jv.T @ Jv) + Jw.T @ Ic @ Jw
        bodies.append((m, c, Ic, Jv, Jw))
    r_c = mc / M
    Sr = _skew(r_c)
    H_b = ca.vertcat(ca.horzcat(M * ca.SX.eye(3), -M * Sr), ca.horzcat(M * Sr, Ib))
    H_bm = ca.vertcat(J_P, J_Lb)
    H = ca.vertcat(ca.horzcat(H_b, H_bm), ca.horzcat(H_bm.T, H_mm))

    fE = model.frames[cm.frame_E]
    jl = fE.parentJoint
    R_E = R[jl] @ ca.DM(fE.placement.rotation)
    p_E = p[jl] + R[jl] @ ca.DM(fE.placement.translation)
    J_vE = ca.jacobian(p_E, q)
    J_wE = ang_jac(jl)
    J_E = ca.vertcat(J_vE, J_wE)
    # free-floating: zero momentum -> base twist = -H_b^-1 H_bm dq
    B = -ca.solve(H_b, H_bm)
    gjm = ca.vertcat(B[0:3, :] - _skew(p_E) @ B[3:6, :] + J_vE, B[3:6, :] + J_wE)
    # rotation-floating (base not rotating, linear momentum zero): v_b = -J_P dq / M
    J_rf = ca.vertcat(J_vE - J_P / M, J_wE)
    M_eff = H_mm - (J_P.T @ J_P) / M
    A_L = ca.SX.zeros(3, 6)
    for m, c, Ic, Jv, Jw in bodies:
        A_L += Ic @ Jw + m * (_skew(c - r_c) @ Jv)
    I_c = Ib - M * (Sr.T @ Sr)
    kin = ca.Function("kinematics", [q], [p_E, R_E, r_c, J_E, J_rf, M_eff, A_L, I_c, H_mm, J_P],
                      ["q"], ["p_E", "R_E", "r_c", "J_E", "J_rf", "M_eff", "A_L", "I_c", "H_mm", "J_P"])
    return PredictionModel(kin, ca.Function("mass_matrix", [q], [H], ["q"], ["H"]),
                           ca.Function("gjm", [q], [gjm], ["q"], ["gjm"]), M)


def pinocchio_reference(cm: ChaserModel, q_arm: np.ndarray) -> dict[str, np.ndarray]:
    """The same quantities from pinocchio (base at the identity, wheels at rest): the test's independent reference."""
    from models.chaser import create_data, generalized_jacobian
    model = cm.pin_model
    data = create_data(cm)
    qf = pin.neutral(model)
    qf[cm.q_arm] = q_arm
    Mfull = pin.crba(model, data.pin, qf)
    keep = list(range(0, 6)) + list(range(cm.v_arm.start, cm.v_arm.stop))
    pin.framesForwardKinematics(model, data.pin, qf)
    oME = data.pin.oMf[cm.frame_E]
    return {"H": Mfull[np.ix_(keep, keep)], "gjm": generalized_jacobian(cm, data, qf),
            "p_E": oME.translation.copy(), "R_E": oME.rotation.copy(),
            "r_c": pin.centerOfMass(model, data.pin, qf).copy()}


def with_payload(H_mm, J_P, total_mass, J_E, m, r_E_P, I_P):
    """M_eff of the rotation-floating arm carrying a rigid payload (mass m, COM at r_E_P from the TCP, inertia I_P
    about its COM; all B axes): the payload's J^T M J added to H_mm and its momentum to J_P, then the same reduction
    M_eff = H_mm - J_P^T J_P / M as without it."""
    Jv, Jw = J_E[0:3], J_E[3:6]
    r = np.asarray(r_E_P, float)
    S = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    Jv_P = Jv - S @ Jw
    H = H_mm + m * Jv_P.T @ Jv_P + Jw.T @ I_P @ Jw
    P = J_P + m * Jv_P
    return H - P.T @ P / (total_mass + m)

"""The chaser's RK4 step and its observations as generated C (CasADi, gcc): models.chaser's equations without the Python.

`models.chaser.step` spends most of its ~70 us per 1 ms step in Python between pinocchio calls (four ABA stages, three
chart maps, the TCP Jacobian for the contact wrench). Here the same step is written once in CasADi and generated as
C: Featherstone's articulated-body algorithm in pinocchio's conventions (local joint frames, [linear; angular]
motions and forces, free-flyer velocity in the base frame), the contact wrench at the TCP applied as an external
force on the last arm body (the same generalized force as J_E^T w), and the Munthe-Kaas RK4 of models.chaser.step
(stage configurations q (+) delta, chart derivative Jlog6(exp6(delta)) v, q_next = q (+) delta). Every number of
the model (joint placements, inertias, the TCP offset) is an input (`pack_params`): one compiled function serves
every parameter set of the same topology (free flyer, three wheels RX RY RZ, six RZ arm joints).

The observations (TCP pose and twist, base twist and TCP relative to the base, COM, centroidal momentum, generalized
Jacobian, kinetic energy) are three more small functions of (q, v) with the same numbers as inputs, what
models.chaser.observe_*_into report; tests/models/test_chaser_native.py holds them to pinocchio's within 1e-15 to
1e-13 relative.

Accuracy: the same equations as pinocchio, so the results agree to round-off (tests/models/test_chaser_native.py
checks 1e-12 relative against models.chaser.step over random states, wrenches and torques). The chart maps use
closed forms, and below a rotation angle of SERIES_BELOW rad their Taylor series (truncation < 1e-22); Jlog6 of a
small twist uses its series in ad up to ad^8, exact to < 1e-20 for |omega h| <= MAX_ROTATION_PER_STEP rad. A step
whose base rotation per step is larger, or a mode with locked joints, is left to models.chaser.step (`usable`).

The compiled library comes from models.native (compiled once per source version with gcc, about 8 s; every FMU
carries it). Without a compiler (or with HILS_NATIVE=0 / HILS_CHASER_NATIVE=0) models.chaser.step runs instead.
"""
from __future__ import annotations

import os

import casadi as ca
import numpy as np

SERIES_BELOW = 1e-2           # rad: below this angle the chart maps use their Taylor series (assumed, see above)
MAX_ROTATION_PER_STEP = 2e-2  # rad: |omega_base| * h above this goes to the pinocchio step (series bound above)
NAME = "chaser_rk4"
_TOPOLOGY = ("JointModelFreeFlyer", "JointModelRX", "JointModelRY", "JointModelRZ") + ("JointModelRZ",) * 6
_PARENTS = (0, 1, 1, 1, 1, 5, 6, 7, 8, 9)  # parent of joints 1..10
_PER_JOINT = 9 + 3 + 1 + 3 + 9             # placement R (row-major), p, mass, lever, inertia about the COM (row-major)
N_PAR = 10 * _PER_JOINT + 3                # + the TCP translation in the last arm joint's frame


def topology(cm) -> tuple:
    model = cm.pin_model
    return tuple(model.joints[i].shortname() for i in range(1, model.njoints)), tuple(model.parents[1:])


def supported(cm) -> bool:
    """The compiled step is written for this topology (and the TCP frame on the last arm joint)."""
    model = cm.pin_model
    return (topology(cm) == (_TOPOLOGY, _PARENTS) and model.nq == 16 and model.nv == 15
            and model.frames[cm.frame_E].parentJoint == cm.arm_joints[-1] == 10)


def pack_params(cm) -> np.ndarray:
    """The model's numbers in the layout the generated function reads."""
    model = cm.pin_model
    out = []
    for j in range(1, model.njoints):
        X, I = model.jointPlacements[j], model.inertias[j]
        out += list(np.asarray(X.rotation).reshape(-1)) + list(X.translation)
        out += [float(I.mass)] + list(I.lever) + list(np.asarray(I.inertia).reshape(-1))
    out += list(model.frames[cm.frame_E].placement.translation)
    a = np.array(out, dtype=float)
    assert a.size == N_PAR
    return a


# ----------------------------------------------------------------------------------------------- symbolic pieces
def _hat(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _rot_axis(k: int, th):
    c, s = ca.cos(th), ca.sin(th)
    if k == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if k == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _quat_to_rot(x, y, z, w):
    """Eigen's Quaternion::toRotationMatrix (what pinocchio uses for the free flyer)."""
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return ca.vertcat(ca.horzcat(1 - (tyy + tzz), txy - twz, txz + twy),
                      ca.horzcat(txy + twz, 1 - (txx + tzz), tyz - twx),
                      ca.horzcat(txz - twy, tyz + twx, 1 - (txx + tyy)))


def _series_or(th2, small, big):
    """`small` (a Taylor series in th^2) below SERIES_BELOW, the closed form `big` above it."""
    return ca.if_else(th2 < SERIES_BELOW ** 2, small, big)


def _exp3_coeffs(w):
    """sin(t)/t, (1 - cos t)/t^2 and (t - sin t)/t^3 for t = |w| (SO(3) exponential and the SE(3) V matrix)."""
    t2 = ca.dot(w, w)
    t = ca.sqrt(t2 + 1e-300)  # never evaluated at 0 on the branch that uses it; keeps the derivative graph finite
    a = _series_or(t2, 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42)), ca.sin(t) / t)
    s = ca.sin(0.5 * t)
    b = _series_or(t2, 0.5 - t2 / 24 * (1 - t2 / 30 * (1 - t2 / 56)), 2 * s * s / t2)
    c = _series_or(t2, 1.0 / 6 - t2 / 120 * (1 - t2 / 42 * (1 - t2 / 72)), (t - ca.sin(t)) / (t2 * t))
    return a, b, c


def _exp3(w):
    a, b, _ = _exp3_coeffs(w)
    W = _hat(w)
    return ca.SX.eye(3) + a * W + b * (W @ W)


def _quat_exp(w):
    """Unit quaternion (x, y, z, w) of the rotation vector w."""
    t2 = ca.dot(w, w)
    t = ca.sqrt(t2 + 1e-300)
    sh = _series_or(t2, 0.5 - t2 / 48 * (1 - t2 / 80 * (1 - t2 / 168)), ca.sin(0.5 * t) / t)
    ch = _series_or(t2, 1 - t2 / 8 * (1 - t2 / 48 * (1 - t2 / 120)), ca.cos(0.5 * t))
    return sh * w[0], sh * w[1], sh * w[2], ch


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + bw * ax + ay * bz - az * by,
            aw * by + bw * ay + az * bx - ax * bz,
            aw * bz + bw * az + ax * by - ay * bx,
            aw * bw - ax * bx - ay * by - az * bz)


def _jlog6_times(delta, v):
    """Jlog6(exp6(delta)) v by its series sum_k c_k ad_delta^k v (c: 1, 1/2, 1/12, 0, -1/720, 0, 1/30240, 0,
    -1/1209600), delta and v in pinocchio's [linear; angular] order."""
    dl, dw = delta[0:3], delta[3:6]

    def ad(m):  # ad_delta m = delta x m (motion cross product)
        return ca.vertcat(ca.cross(dw, m[0:3]) + ca.cross(dl, m[3:6]), ca.cross(dw, m[3:6]))

    coeffs = (1.0, 0.5, 1.0 / 12, 0.0, -1.0 / 720, 0.0, 1.0 / 30240, 0.0, -1.0 / 1209600)
    term, out = v, v
    for k in range(1, len(coeffs)):
        term = ad(term)
        if coeffs[k] != 0.0:
            out = out + coeffs[k] * term
    return out


def _spatial_inertia(m, c, Ic):
    C = _hat(c)
    return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -m * C), ca.horzcat(m * C, Ic - m * (C @ C)))


def _sym(M):
    """M with its lower triangle mirrored from the upper: one expression per pair (M is symmetric in exact arithmetic)."""
    n = M.shape[0]
    return ca.vertcat(*[ca.horzcat(*[M[min(i, j), max(i, j)] for j in range(n)]) for i in range(n)])


def _inertia_to_parent(Ia, R, p):
    """X* Ia X*^T for the force transform X* = [[R, 0], [p^ R, R]] of a placement (R, p), by 3x3 blocks: the rotated
    blocks A', B', C' of Ia = [[A, B], [B^T, C]], then the shift by p (p^ the cross-product matrix, p^T = -p^)."""
    A, B, C = Ia[0:3, 0:3], Ia[0:3, 3:6], Ia[3:6, 3:6]
    RT = R.T
    A1 = _sym(R @ A @ RT)
    B1 = R @ B @ RT
    C1 = _sym(R @ C @ RT)
    P = _hat(p)
    PA = P @ A1
    TR = B1 - A1 @ P                        # A' P^T + B'
    BR = _sym(C1 + P @ B1 - B1.T @ P - PA @ P)  # C' + P B' + B'^T P^T + P A' P^T
    return ca.vertcat(ca.horzcat(A1, TR), ca.horzcat(TR.T, BR))


def _cholesky_solve(A, b):
    """A x = b for a symmetric positive definite 6x6 A (the free-flyer articulated inertia), by Cholesky."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s / L[j][j]
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return ca.vertcat(*x)


def _bodies(par):
    """Per joint: its fixed placement (R, p) in the parent and its body's spatial inertia, from the parameters."""
    out = []
    for i in range(10):
        o = i * _PER_JOINT
        Rp = ca.reshape(par[o:o + 9], 3, 3).T  # row-major in par
        pp = par[o + 9:o + 12]
        m, c, Ic = par[o + 12], par[o + 13:o + 16], ca.reshape(par[o + 16:o + 25], 3, 3).T
        out.append((Rp, pp, _sym(_spatial_inertia(m, c, Ic))))
    return out


def _aba(par, bodies, R_base, q_joints, v, tau, wrench):
    """Joint accelerations (15) by the articulated-body algorithm, pinocchio's layout and conventions.

    R_base: base rotation in H (only the wrench's transformation needs it); q_joints: the 9 joint angles (wheels,
    arm); wrench: force and torque about the TCP point, in H, on the last arm body."""
    n = 10
    Rl, pl, Y, axis = [None] * n, [None] * n, [None] * n, [None] * n
    vel, cor, pA, oR = [None] * n, [None] * n, [None] * n, [None] * n
    for i in range(n):
        Rp, pp, Y[i] = bodies[i]
        if i == 0:  # free flyer: liMi = (R_base, p_base); velocity is the local twist, no bias acceleration
            vel[0] = v[0:6]
            cor[0] = ca.SX.zeros(6)
            oR[0] = R_base
        else:
            k = 0 if i == 1 else (1 if i == 2 else 2)  # wheels RX, RY, RZ; the arm RZ
            axis[i] = k
            Rl[i] = Rp @ _rot_axis(k, q_joints[i - 1])
            pl[i] = pp
            par_i = _PARENTS[i] - 1
            vp = vel[par_i]
            RT = Rl[i].T
            ang = RT @ vp[3:6]
            lin = RT @ (vp[0:3] - ca.cross(pl[i], vp[3:6]))
            qd = v[5 + i]
            ang_k = [ang[0], ang[1], ang[2]]
            ang_k[k] = ang_k[k] + qd
            vel[i] = ca.vertcat(lin, ca.vertcat(*ang_k))
            sqd = ca.SX.zeros(3)
            sqd[k] = qd
            cor[i] = ca.vertcat(ca.cross(vel[i][0:3], sqd), ca.cross(vel[i][3:6], sqd))  # v x (S qd)
            oR[i] = oR[par_i] @ Rl[i]
        h = Y[i] @ vel[i]
        vl, vw = vel[i][0:3], vel[i][3:6]
        pA[i] = ca.vertcat(ca.cross(vw, h[0:3]), ca.cross(vw, h[3:6]) + ca.cross(vl, h[0:3]))  # v x* (Y v)
    # the wrench as an external force on the last arm body, in its joint frame (models.chaser.external_forces)
    p_E = par[n * _PER_JOINT:n * _PER_JOINT + 3]
    f_loc = oR[n - 1].T @ wrench[0:3]
    t_loc = oR[n - 1].T @ wrench[3:6] + ca.cross(p_E, f_loc)
    pA[n - 1] = pA[n - 1] - ca.vertcat(f_loc, t_loc)
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(1, n)):
        k = axis[i]
        U[i] = Y[i][:, 3 + k]
        D[i] = U[i][3 + k]
        u[i] = tau[5 + i] - pA[i][3 + k]
        Ia = _sym(Y[i] - (U[i] @ U[i].T) / D[i])
        pa = pA[i] + Ia @ cor[i] + U[i] * (u[i] / D[i])
        R, p = Rl[i], pl[i]
        j = _PARENTS[i] - 1
        Y[j] = Y[j] + _inertia_to_parent(Ia, R, p)  # X* Ia X^-1 (X^-1 = X*^T for a rigid transform)
        Rf = R @ pa[0:3]
        pA[j] = pA[j] + ca.vertcat(Rf, R @ pa[3:6] + ca.cross(p, Rf))  # X* pa
    acc = [None] * n
    a_base = _cholesky_solve(Y[0], tau[0:6] - pA[0])
    acc[0] = a_base
    ddq = [a_base[r] for r in range(6)]
    for i in range(1, n):
        k = axis[i]
        ap = acc[_PARENTS[i] - 1]
        RT = Rl[i].T
        ang = RT @ ap[3:6]
        lin = RT @ (ap[0:3] - ca.cross(pl[i], ap[3:6]))
        a1 = ca.vertcat(lin, ang) + cor[i]
        qdd = (u[i] - ca.dot(U[i], a1)) / D[i]
        a1[3 + k] = a1[3 + k] + qdd
        acc[i] = a1
        ddq.append(qdd)
    return ca.vertcat(*ddq)


def build_function() -> ca.Function:
    """chaser_rk4(q[16], v[15], tau[15], wrench[6], h, par[N_PAR]) -> (q_next[16], v_next[15])."""
    q, v, tau = ca.SX.sym("q", 16), ca.SX.sym("v", 15), ca.SX.sym("tau", 15)
    w, h, par = ca.SX.sym("wrench", 6), ca.SX.sym("h"), ca.SX.sym("par", N_PAR)
    R0 = _quat_to_rot(q[3], q[4], q[5], q[6])
    bodies = _bodies(par)

    def f(delta, vs):
        """ABA at q (+) delta (the base rotation R0 exp3(delta_w); the joints q + delta)."""
        Rs = R0 @ _exp3(delta[3:6])
        return _aba(par, bodies, Rs, q[7:16] + delta[6:15], vs, tau, w)

    def dexp_inv(delta, vs):
        return ca.vertcat(_jlog6_times(delta[0:6], vs[0:6]), vs[6:15])

    zero = ca.SX.zeros(15)
    a1 = f(zero, v)
    k1 = v
    d2 = 0.5 * h * k1
    v2 = v + 0.5 * h * a1
    a2 = f(d2, v2)
    k2 = dexp_inv(d2, v2)
    d3 = 0.5 * h * k2
    v3 = v + 0.5 * h * a2
    a3 = f(d3, v3)
    k3 = dexp_inv(d3, v3)
    d4 = h * k3
    v4 = v + h * a3
    a4 = f(d4, v4)
    k4 = dexp_inv(d4, v4)
    dq = (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    # q (+) dq, as pinocchio's integrate: M0 exp6(dq_base), quaternion first-order normalised; joints added
    dv, dw = dq[0:3], dq[3:6]
    _, b, c = _exp3_coeffs(dw)
    W = _hat(dw)
    p_next = q[0:3] + R0 @ (dv + b * (W @ dv) + c * (W @ (W @ dv)))
    qx, qy, qz, qw = _quat_mul((q[3], q[4], q[5], q[6]), _quat_exp(dw))
    alpha = (3.0 - (qx * qx + qy * qy + qz * qz + qw * qw)) / 2.0
    q_next = ca.vertcat(p_next, alpha * qx, alpha * qy, alpha * qz, alpha * qw, q[7:16] + dq[6:15])
    return ca.Function(NAME, [q, v, tau, w, h, par], [q_next, v_next],
                       ["q", "v", "tau", "wrench", "h", "par"], ["q_next", "v_next"])


N_QPAR = 7 * 4  # quaternions of the arm joints' placements (6) and of the TCP frame's placement, scalar-last


def pack_quaternions(cm) -> np.ndarray:
    """The rotations of the placements on the base -> TCP chain as quaternions (for the TCP attitude)."""
    model = cm.pin_model
    rots = [model.jointPlacements[j].rotation for j in cm.arm_joints] + [model.frames[cm.frame_E].placement.rotation]
    return np.concatenate([pin_quaternion(R) for R in rots])


def pin_quaternion(R) -> np.ndarray:
    import pinocchio as pin

    return np.asarray(pin.Quaternion(np.asarray(R)).coeffs(), dtype=float).copy()


def build_tcp_function() -> ca.Function:
    """chaser_tcp(q[16], v[15], par[N_PAR], qpar[N_QPAR]) -> (p_H_E[3], quat_H_E[4], v_E_H[6]): the TCP pose and its
    twist in H (point velocity, angular velocity), what observe() reports for E. Positions and the twist along the
    chain of rotation matrices, the attitude as the product of the chain's quaternions (sign: w >= 0)."""
    q, v = ca.SX.sym("q", 16), ca.SX.sym("v", 15)
    par, qpar = ca.SX.sym("par", N_PAR), ca.SX.sym("qpar", N_QPAR)
    bodies = _bodies(par)
    R = _quat_to_rot(q[3], q[4], q[5], q[6])
    p = q[0:3]
    vel = v[0:6]  # base twist, base frame
    quat = (q[3], q[4], q[5], q[6])
    for n, j in enumerate(range(5, 11)):  # arm joints 5..10 (pinocchio ids), each after its parent
        Rp, pp, _Y = bodies[j - 1]
        th = q[7 + (j - 2)]
        Rl = Rp @ _rot_axis(2, th)
        RT = Rl.T
        ang = RT @ vel[3:6]
        lin = RT @ (vel[0:3] - ca.cross(pp, vel[3:6]))
        vel = ca.vertcat(lin, ang[0], ang[1], ang[2] + v[6 + (j - 2)])
        p = p + R @ pp
        R = R @ Rl
        qp = tuple(qpar[4 * n + k] for k in range(4))
        quat = _quat_mul(_quat_mul(quat, qp), (0.0, 0.0, ca.sin(0.5 * th), ca.cos(0.5 * th)))
    p_E_loc = par[10 * _PER_JOINT:10 * _PER_JOINT + 3]
    quat = _quat_mul(quat, tuple(qpar[24 + k] for k in range(4)))
    sign = ca.if_else(quat[3] < 0.0, -1.0, 1.0)
    w_loc, v_loc = vel[3:6], vel[0:3]
    out_p = p + R @ p_E_loc
    out_q = ca.vertcat(*[sign * c for c in quat])
    out_v = ca.vertcat(R @ (v_loc + ca.cross(w_loc, p_E_loc)), R @ w_loc)
    return ca.Function("chaser_tcp", [q, v, par, qpar], [out_p, out_q, out_v],
                       ["q", "v", "par", "qpar"], ["p_H_E", "quat_H_E", "v_E_H"])


def _kinematics(q, v, par, bodies):
    """World placements (R, p) and local twists of the 10 bodies, pinocchio's joint order and conventions."""
    Rw, pw, vel, Rl_all = [None] * 10, [None] * 10, [None] * 10, [None] * 10
    Rw[0], pw[0], vel[0] = _quat_to_rot(q[3], q[4], q[5], q[6]), q[0:3], v[0:6]
    for i in range(1, 10):
        Rp, pp, _Y = bodies[i]
        k = 0 if i == 1 else (1 if i == 2 else 2)
        Rl = Rp @ _rot_axis(k, q[6 + i])
        par_i = _PARENTS[i] - 1
        vp = vel[par_i]
        RT = Rl.T
        ang = RT @ vp[3:6]
        lin = RT @ (vp[0:3] - ca.cross(pp, vp[3:6]))
        ang_k = [ang[0], ang[1], ang[2]]
        ang_k[k] = ang_k[k] + v[5 + i]
        vel[i] = ca.vertcat(lin, ca.vertcat(*ang_k))
        Rw[i] = Rw[par_i] @ Rl
        pw[i] = pw[par_i] + Rw[par_i] @ pp
        Rl_all[i] = Rl
    return Rw, pw, vel


def build_momentum_function() -> ca.Function:
    """chaser_momentum(q[16], v[15], par[N_PAR]) -> (p_H_com[3], h_lin_H[3], h_ang_H[3], gjm[36], kinetic_energy[1]):
    the MOMENTUM_OUTPUTS of observe(). Centroidal momentum as the bodies' sum (COM velocity, spin about each COM),
    its map A = dh/dv (exact: h is linear in v), the TCP Jacobian J = d twist_E / dv, gjm = J_m - J_b A_b^-1 A_m
    (row-major, as observe() writes it), kinetic energy as the bodies' sum."""
    q, v, par = ca.SX.sym("q", 16), ca.SX.sym("v", 15), ca.SX.sym("par", N_PAR)
    bodies = _bodies(par)
    Rw, pw, vel = _kinematics(q, v, par, bodies)
    M, mc = 0.0, ca.SX.zeros(3)
    parts = []
    for i in range(10):
        o = i * _PER_JOINT
        m, lever = par[o + 12], par[o + 13:o + 16]
        Ic = ca.reshape(par[o + 16:o + 25], 3, 3).T
        c = pw[i] + Rw[i] @ lever
        w = vel[i][3:6]
        vc = Rw[i] @ (vel[i][0:3] + ca.cross(w, lever))
        M, mc = M + m, mc + m * c
        parts.append((m, c, vc, Rw[i] @ (Ic @ w), w, Ic))
    com = mc / M
    h_lin, h_ang, ke = ca.SX.zeros(3), ca.SX.zeros(3), 0.0
    for m, c, vc, spin, w, Ic in parts:
        h_lin = h_lin + m * vc
        h_ang = h_ang + ca.cross(c - com, m * vc) + spin
        ke = ke + 0.5 * m * ca.dot(vc, vc) + 0.5 * ca.dot(w, Ic @ w)
    p_E_loc = par[10 * _PER_JOINT:10 * _PER_JOINT + 3]
    R9, w9 = Rw[9], vel[9][3:6]
    tw_E = ca.vertcat(R9 @ (vel[9][0:3] + ca.cross(w9, p_E_loc)), R9 @ w9)
    A = ca.jacobian(ca.vertcat(h_lin, h_ang), v)
    J = ca.jacobian(tw_E, v)
    x = ca.solve(A[:, 0:6], A[:, 9:15])
    gjm = J[:, 9:15] - J[:, 0:6] @ x
    return ca.Function("chaser_momentum", [q, v, par], [com, h_lin, h_ang, ca.reshape(gjm.T, 36, 1), ke],
                       ["q", "v", "par"], ["p_H_com", "h_lin_H", "h_ang_H", "gjm", "kinetic_energy"])


def build_kinematics_function() -> ca.Function:
    """chaser_kinematics(q[16], v[15], par[N_PAR], qpar[N_QPAR]) -> (v_B_H[6], p_B_E[3], quat_B_E[4]): the base twist
    in H and the TCP relative to the base (quaternion product along the arm, w >= 0), what observe() reports beside
    the copies of q and v (p_H_B, quat_H_B, q_arm, dq_arm, w_rw)."""
    q, v = ca.SX.sym("q", 16), ca.SX.sym("v", 15)
    par, qpar = ca.SX.sym("par", N_PAR), ca.SX.sym("qpar", N_QPAR)
    bodies = _bodies(par)
    R0 = _quat_to_rot(q[3], q[4], q[5], q[6])
    R, p = ca.SX.eye(3), ca.SX.zeros(3)
    quat = (0.0, 0.0, 0.0, 1.0)
    for n, j in enumerate(range(5, 11)):
        Rp, pp, _Y = bodies[j - 1]
        th = q[7 + (j - 2)]
        p = p + R @ pp
        R = R @ (Rp @ _rot_axis(2, th))
        quat = _quat_mul(_quat_mul(quat, tuple(qpar[4 * n + k] for k in range(4))),
                         (0.0, 0.0, ca.sin(0.5 * th), ca.cos(0.5 * th)))
    quat = _quat_mul(quat, tuple(qpar[24 + k] for k in range(4)))
    sign = ca.if_else(quat[3] < 0.0, -1.0, 1.0)
    p_E_loc = par[10 * _PER_JOINT:10 * _PER_JOINT + 3]
    v_B = ca.vertcat(R0 @ v[0:3], R0 @ v[3:6])
    return ca.Function("chaser_kinematics", [q, v, par, qpar],
                       [v_B, p + R @ p_E_loc, ca.vertcat(*[sign * c for c in quat])],
                       ["q", "v", "par", "qpar"], ["v_B_H", "p_B_E", "quat_B_E"])


class CompiledKinematics:
    """`into(q, v, y)`: the KINEMATIC_OUTPUTS of observe() written into y."""

    def __init__(self, cm, fn):
        self._fn = fn
        self.q, self.v, par, qpar = fn.inputs
        par[:], qpar[:] = pack_params(cm), pack_quaternions(cm)
        self.vB, self.pBE, self.qBE = fn.outputs
        self._q_arm, self._v_arm, self._v_rw = cm.q_arm, cm.v_arm, cm.v_rw

    def into(self, q, v, y) -> None:
        self.q[:], self.v[:] = q, v
        self._fn.run()
        y["p_H_B"][:] = q[0:3]
        y["quat_H_B"][:] = q[3:7]
        y["v_B_H"][:] = self.vB
        y["q_arm"][:] = q[self._q_arm]
        y["dq_arm"][:] = v[self._v_arm]
        y["w_rw"][:] = v[self._v_rw]
        y["p_B_E"][:] = self.pBE
        y["quat_B_E"][:] = self.qBE


def compiled_kinematics(cm, compile_if_missing: bool = True) -> CompiledKinematics | None:
    """The compiled kinematics observation for this model; None where it cannot serve (as compiled_step)."""
    from models import native

    if os.environ.get("HILS_CHASER_NATIVE", "1") == "0" or not supported(cm):
        return None
    fn = native.load("chaser_kinematics", __file__, build_kinematics_function, (16, 15, N_PAR, N_QPAR), (6, 3, 4),
                     compile_if_missing)
    return CompiledKinematics(cm, fn) if fn is not None else None


class CompiledTCP:
    """`into(q, v, y)`: the TCP pose and twist of observe() written into y["p_H_E"], y["quat_H_E"], y["v_E_H"]."""

    def __init__(self, cm, fn):
        self._fn = fn
        self.q, self.v, par, qpar = fn.inputs
        par[:], qpar[:] = pack_params(cm), pack_quaternions(cm)
        self.p, self.quat, self.tw = fn.outputs

    def into(self, q, v, y) -> None:
        self.q[:], self.v[:] = q, v
        self._fn.run()
        y["p_H_E"][:], y["quat_H_E"][:], y["v_E_H"][:] = self.p, self.quat, self.tw


def compiled_tcp(cm, compile_if_missing: bool = True) -> CompiledTCP | None:
    """The compiled TCP observation for this model; None where it cannot serve (as compiled_step)."""
    from models import native

    if os.environ.get("HILS_CHASER_NATIVE", "1") == "0" or not supported(cm):
        return None
    fn = native.load("chaser_tcp", __file__, build_tcp_function, (16, 15, N_PAR, N_QPAR), (3, 4, 6),
                     compile_if_missing)
    return CompiledTCP(cm, fn) if fn is not None else None


class CompiledMomentum:
    """`into(q, v, y)`: the MOMENTUM_OUTPUTS of observe() written into y."""

    def __init__(self, cm, fn):
        self._fn = fn
        self.q, self.v, par = fn.inputs
        par[:] = pack_params(cm)
        self._out = list(zip(("p_H_com", "h_lin_H", "h_ang_H", "gjm", "kinetic_energy"), fn.outputs))

    def into(self, q, v, y) -> None:
        self.q[:], self.v[:] = q, v
        self._fn.run()
        for name, a in self._out:
            y[name][:] = a


def compiled_momentum(cm, compile_if_missing: bool = True) -> CompiledMomentum | None:
    """The compiled momentum observation for this model; None where it cannot serve (as compiled_step)."""
    from models import native

    if os.environ.get("HILS_CHASER_NATIVE", "1") == "0" or not supported(cm):
        return None
    fn = native.load("chaser_momentum", __file__, build_momentum_function, (16, 15, N_PAR), (3, 3, 3, 36, 1),
                     compile_if_missing)
    return CompiledMomentum(cm, fn) if fn is not None else None


# ----------------------------------------------------------------------------------------------- the compiled step
class CompiledStep:
    """One chaser RK4 step through the compiled function: `step(q, v, tau, wrench, h)` -> (q_next, v_next)."""

    def __init__(self, cm, fn):
        if not supported(cm):
            raise ValueError("chaser_native: the chaser model's topology is not the one the step was written for")
        self._fn = fn
        self.q, self.v, self.tau, self.wrench, self.h, self.par = fn.inputs
        self.q_next, self.v_next = fn.outputs
        self.par[:] = pack_params(cm)
        self.source = fn.source

    def step(self, q, v, tau, wrench, h: float) -> tuple[np.ndarray, np.ndarray]:
        self.q[:], self.v[:], self.tau[:] = q, v, tau
        if wrench is None:
            self.wrench[:] = 0.0
        else:
            self.wrench[:] = wrench
        self.h[0] = h
        self._fn.run()
        return self.q_next.copy(), self.v_next.copy()


def compiled_step(cm, compile_if_missing: bool = True) -> CompiledStep | None:
    """The compiled step for this model (compiled once if needed, models.native); None where it cannot serve (another
    topology, no compiler, HILS_NATIVE=0 or HILS_CHASER_NATIVE=0): the caller then runs models.chaser.step."""
    from models import native

    if os.environ.get("HILS_CHASER_NATIVE", "1") == "0" or not supported(cm):
        return None
    fn = native.load(NAME, __file__, build_function, (16, 15, 15, 6, 1, N_PAR), (16, 15), compile_if_missing)
    return CompiledStep(cm, fn) if fn is not None else None


def usable(mode_locked: tuple, v: np.ndarray, h: float) -> bool:
    """The compiled step covers this step: nothing locked, base rotation per step within the series bound."""
    if mode_locked:
        return False
    w0, w1, w2 = float(v[3]), float(v[4]), float(v[5])
    return (w0 * w0 + w1 * w1 + w2 * w2) * h * h <= MAX_ROTATION_PER_STEP ** 2

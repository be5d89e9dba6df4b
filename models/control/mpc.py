"""Two-layer MPC: an arm layer tracking the grasp fixture's predicted motion, a base layer holding attitude with the wheels.

Both are condensed linear MPCs re-linearised at every call (real-time iteration): the arm layer plans joint
accelerations over the horizon with the CasADi prediction model's TCP map (rotation-floating: base not rotating,
linear momentum zero) linearised at the current joints; the base layer plans wheel torques against the reaction of
that arm plan (A_L ddq) with the locked-system inertia about the COM. Constraints: joint range, joint speed, joint
acceleration and joint torque (through M_eff) for the arm; wheel torque and wheel speed for the base. Each QP is
dense and solved by qpOASES (default) or DAQP through CasADi, warm-started from the previous call.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.control.qp import OK, DenseQP, QPResult, max_violation


@dataclass(frozen=True)
class ArmMPCParams:
    horizon: int            # steps
    dt: float               # s, MPC step
    w_pos: float            # 1/m^2, TCP position error weight
    w_att: float            # 1/rad^2, TCP attitude error weight
    w_vel: float            # s^2/m^2, TCP twist error weight
    w_acc: float            # s^4/rad^2, joint acceleration weight
    q_min: np.ndarray       # rad
    q_max: np.ndarray       # rad
    dq_max: np.ndarray      # rad/s
    ddq_max: np.ndarray     # rad/s^2
    tau_max: np.ndarray     # N m, arm torque limits (the MPC keeps tau_margin of them)
    tau_margin: float       # 1, fraction of tau_max the plan may use
    react_max: float = 0.0  # N m, largest arm reaction torque on the base the plan may cause (the wheels' share)
    solver: str = "qpoases"
    max_iter: int = 200     # working-set changes per solve


@dataclass(frozen=True)
class BaseMPCParams:
    horizon: int
    dt: float               # s
    w_att: float            # 1/rad^2
    w_rate: float           # s^2/rad^2
    w_tau: float            # 1/(N m)^2
    rw_tau_max: float       # N m
    rw_speed_max: float     # rad/s
    rw_inertia: float       # kg m^2, wheel spin inertia
    solver: str = "qpoases"
    max_iter: int = 200


def _kron(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.kron of two matrices: every element the one product a_ij b_kl, as np.kron forms it, by broadcasting."""
    (m, n), (p, q) = a.shape, b.shape
    return (a[:, None, :, None] * b[None, :, None, :]).reshape(m * p, n * q)


def _integrator_maps(N: int, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Double integrator over N steps of dt with n channels: q_k - q_0 - k dt v_0 = Sq u, v_k - v_0 = Sv u (k=1..N)."""
    Sq = np.zeros((N * n, N * n))
    Sv = np.zeros((N * n, N * n))
    I = np.eye(n)
    for k in range(1, N + 1):
        for j in range(k):
            Sq[(k - 1) * n:k * n, j * n:(j + 1) * n] = (k - j - 0.5) * dt * dt * I
            Sv[(k - 1) * n:k * n, j * n:(j + 1) * n] = dt * I
    steps = np.repeat(np.arange(1, N + 1) * dt, n)
    return Sq, Sv, steps


@dataclass
class ArmPlan:
    ddq: np.ndarray         # (N, 6) planned joint accelerations
    q: np.ndarray           # (N, 6) planned joints at k = 1..N
    dq: np.ndarray          # (N, 6)
    result: QPResult
    violation: float        # largest constraint violation of the plan (QP bounds, rows)


class ArmMPC:
    """The arm layer. `solve` takes the measured joints, the linearisation and the desired TCP trajectory."""

    def __init__(self, p: ArmMPCParams):
        self.p = p
        N = p.horizon
        # the maps are kron(S, I6) of scalar N x N integrator matrices: every product below is done on the small
        # factors (kron(S, J) = kron(I, J) kron(S, I)), so a solve builds its QP in a few small products
        self.sq, self.sv, steps = _integrator_maps(N, p.dt, 1)
        self.steps = steps
        self.Sq, self.Sv = np.kron(self.sq, np.eye(6)), np.kron(self.sv, np.eye(6))
        self.sq2, self.sv2 = self.sq.T @ self.sq, self.sv.T @ self.sv
        self.qp = DenseQP(6 * N, 3 * 6 * N + 3 * N, p.solver, p.max_iter)
        # the constraint matrix: the integrator rows once, M_eff and A_L blocks per call; C order for A @ x (the QP's
        # bound array is column-major: A @ x on it rounds differently), copied into the QP's array per solve
        self.A = np.zeros((4 * 6 * N - 3 * N, 6 * N))
        self.A[0:6 * N], self.A[6 * N:12 * N] = self.Sq, self.Sv
        # the bounds that do not depend on the state, tiled once (the same numbers as tiling them per call)
        self._q_min, self._q_max = np.tile(p.q_min, N), np.tile(p.q_max, N)
        self._dq_max = np.tile(p.dq_max, N)
        tau_lim = p.tau_margin * np.tile(p.tau_max, N)
        react = p.react_max * np.ones(3 * N)
        self.qp.lba[12 * N:], self.qp.uba[12 * N:] = np.concatenate([-tau_lim, -react]), np.concatenate([tau_lim, react])
        self.qp.lbx[:], self.qp.ubx[:] = -np.tile(p.ddq_max, N), np.tile(p.ddq_max, N)
        self._diag = np.diag_indices(6 * N)

    def solve(self, q0, dq0, p_E0, J_pos, J_rot, J_vel, M_eff, A_L, p_des, phi_des, v_des) -> ArmPlan:
        """p_E0: TCP position (H); J_pos, J_rot, J_vel: 3x6, 3x6 and 6x6 maps of joint motion to TCP position,
        attitude and twist (H); M_eff: joint inertia; A_L: base reaction per joint acceleration (B); p_des (N,3),
        phi_des (N,3) = log(R_des,k R_E0^T) in H, v_des (N,6): the targets."""
        p, N = self.p, self.p.horizon
        sq, sv, steps = self.sq, self.sv, self.steps
        qp = self.qp
        # residuals at zero acceleration (drift) per step k, as (N, dim) arrays
        ap = steps[:, None] * (J_pos @ dq0) + p_E0 - p_des
        ar = steps[:, None] * (J_rot @ dq0) - phi_des
        av = (J_vel @ dq0) - v_des
        H = qp.H
        H[...] = (_kron(self.sq2, 2.0 * (p.w_pos * J_pos.T @ J_pos + p.w_att * J_rot.T @ J_rot))
                  + _kron(self.sv2, 2.0 * p.w_vel * J_vel.T @ J_vel))
        H[self._diag] += 2.0 * p.w_acc
        qp.g[:] = 2.0 * (sq.T @ (p.w_pos * ap @ J_pos + p.w_att * ar @ J_rot) + sv.T @ (p.w_vel * av @ J_vel)).reshape(-1)
        q_free = (q0 + steps[:, None] * dq0).reshape(-1)
        A = self.A
        for k in range(N):
            A[12 * N + 6 * k:12 * N + 6 * k + 6, 6 * k:6 * k + 6] = M_eff
            A[18 * N + 3 * k:18 * N + 3 * k + 3, 6 * k:6 * k + 6] = A_L
        qp.A[...] = A
        dq_t = np.tile(dq0, N)
        # a joint range or speed row that the drifting state (zero acceleration, x = 0) already breaks is relaxed to
        # "no worse than drifting": the QP stays feasible after a disturbance and the plan recovers instead of failing
        lba, uba = qp.lba, qp.uba
        np.minimum(self._q_min - q_free, 0.0, out=lba[0:6 * N])
        np.minimum(-self._dq_max - dq_t, 0.0, out=lba[6 * N:12 * N])
        np.maximum(self._q_max - q_free, 0.0, out=uba[0:6 * N])
        np.maximum(self._dq_max - dq_t, 0.0, out=uba[6 * N:12 * N])
        r = qp.solve_bound()
        viol = max_violation(r.x, A, lba, uba, qp.lbx, qp.ubx) if r.status == OK else float("inf")
        u = r.x.reshape(N, 6)
        return ArmPlan(u, (q_free + self.Sq @ r.x).reshape(N, 6), (dq_t + self.Sv @ r.x).reshape(N, 6), r, viol)


@dataclass
class BasePlan:
    tau: np.ndarray         # (N, 3) planned wheel torques (on the wheels, base gets minus), B axes
    w: np.ndarray           # (N, 3) planned wheel speeds
    result: QPResult
    violation: float


class BaseMPC:
    """The base layer: attitude error theta and rate w_b (B axes) of the locked system, wheel speeds w_rw.

    I_c dw_b/dt = -tau - tau_react (tau_react = A_L ddq from the arm plan), dtheta/dt = w_b, I_s dw_rw/dt = tau.
    """

    def __init__(self, p: BaseMPCParams):
        self.p = p
        N = p.horizon
        self.Sq, self.Sv, self.steps = _integrator_maps(N, p.dt, 3)
        self.qp = DenseQP(3 * N, 3 * N, p.solver, p.max_iter)
        self._eye = 2.0 * p.w_tau * np.eye(3 * N)
        self._eye_N = np.eye(N)
        self.A = self.Sv / p.rw_inertia                     # wheel speed change per wheel torque (C order for A @ x)
        self.qp.A[...] = self.A
        self.qp.lbx[:], self.qp.ubx[:] = -p.rw_tau_max * np.ones(3 * N), p.rw_tau_max * np.ones(3 * N)

    def solve(self, theta0, w_b0, w_rw0, I_c, tau_react) -> BasePlan:
        """theta0: attitude error log(R_ref^T R_H_B) in B; tau_react (N,3): arm reaction on the base from the plan."""
        p, N = self.p, self.p.horizon
        qp = self.qp
        Ic_inv = np.linalg.inv(I_c)
        K = _kron(self._eye_N, -Ic_inv)                     # base angular acceleration per wheel torque
        d = (K @ tau_react.reshape(-1))                     # ... and from the arm reaction
        th_free = np.tile(theta0, N) + np.tile(w_b0, N) * self.steps + self.Sq @ d
        w_free = np.tile(w_b0, N) + self.Sv @ d
        Bt, Bw = self.Sq @ K, self.Sv @ K
        qp.H[...] = 2.0 * (p.w_att * Bt.T @ Bt + p.w_rate * Bw.T @ Bw) + self._eye
        qp.g[:] = 2.0 * (p.w_att * Bt.T @ th_free + p.w_rate * Bw.T @ w_free)
        w_t = np.tile(w_rw0, N)
        # as in the arm layer: never infeasible at x = 0
        np.minimum(-p.rw_speed_max - w_t, 0.0, out=qp.lba)
        np.maximum(p.rw_speed_max - w_t, 0.0, out=qp.uba)
        r = qp.solve_bound()
        viol = max_violation(r.x, self.A, qp.lba, qp.uba, qp.lbx, qp.ubx) if r.status == OK else float("inf")
        return BasePlan(r.x.reshape(N, 3), (w_t + self.A @ r.x).reshape(N, 3), r, viol)


def attitude_error(R_ref: np.ndarray, R: np.ndarray) -> np.ndarray:
    """log(R_ref^T R): rotation vector from the reference to the actual attitude, in the actual frame's parent axes."""
    return pin.log3(R_ref.T @ R)

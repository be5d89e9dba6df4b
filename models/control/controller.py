"""The capture controller: phase supervisor over the two-layer MPC, on-off gripper, impedance hold and PD stow.

One call per control period: `CaptureController.step(t, measurements)` returns the command that takes effect one
period later (the master makes a slow component's outputs visible at the end of its step), so every law starts from
the state predicted one period ahead with the command already in force.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
import pinocchio as pin

from models.chaser_model import ChaserModel, build_model
from models.contact import grasp_pose_G_E, load_contact
from models.control import phases as ph
from models.control.buffered import BufferedFunction
from models.control.fixture_prediction import predict_fixture
from models.chaser import arm_torques_for, create_data
from models.control.laws import impedance_accel, pd_accel, quintic, quintic_duration
from models.control.mpc import ArmMPC, ArmMPCParams, BaseMPC, BaseMPCParams, attitude_error
from models.control.prediction import build_prediction_model, with_payload
from models.control.qp import IDLE, OK
from models.params import InvalidParameter, load_parameter_set, positive, values
from models.rigid_body import cross_rows, quaternion_to_rotation


@dataclass(frozen=True)
class ControllerParams:
    """Every figure of models/data/controller.json (units and sources there)."""

    mpc_horizon: int
    mpc_max_iter: int
    mpc_dt: float
    control_period: float
    w_pos: float
    w_att: float
    w_vel: float
    w_acc: float
    arm_q_min: np.ndarray
    arm_q_max: np.ndarray
    arm_dq_max: np.ndarray
    arm_ddq_max: np.ndarray
    arm_tau_max: np.ndarray
    tau_margin: float
    react_share: float
    base_w_att: float
    base_w_rate: float
    base_w_tau: float
    rw_tau_max: float
    rw_speed_max: float
    rw_inertia: float
    target_inertia: np.ndarray
    target_mass: float
    q_home: np.ndarray
    grasp_depth: float
    standoff: float
    insert_speed: float
    align_pos_tol: float
    align_att_tol: float
    capture_pos_tol: float
    capture_att_tol: float
    capture_vel_tol: float
    capture_rate_tol: float
    reach_min: float
    reach_max: float
    tumble_rate_max: float
    t_wait_max: float
    t_reach_max: float
    t_close_max: float
    t_hold: float
    hold_rate_tol: float
    imp_omega: float
    imp_zeta: float
    wrench_force_limit: float
    wrench_torque_limit: float
    stow_omega: float
    stow_zeta: float
    stow_speed: float
    stow_tol: float
    stow_rate_tol: float
    done_rate_tol: float
    base_att_tol: float
    brake_rate: float
    solver: str = "qpoases"


_VECTORS = {"arm_q_min": 6, "arm_q_max": 6, "arm_dq_max": 6, "arm_ddq_max": 6, "arm_tau_max": 6,
            "target_inertia": 3, "q_home": 6}
# limits a user may set to zero: the controller then aborts (LIMITS_INFEASIBLE) instead of refusing to start
_LIMITS = ("arm_dq_max", "arm_ddq_max", "arm_tau_max", "rw_tau_max", "rw_speed_max")


def load_controller_params(overrides: Mapping[str, Any] | None = None) -> ControllerParams:
    """Controller parameters from models/data/controller.json with overrides, checked (limits may be zero)."""
    v = values(load_parameter_set("controller.json"))
    v.update(overrides or {})
    kw = {}
    for f in fields(ControllerParams):
        if f.name not in v:
            continue
        x = v[f.name]
        if f.name in _VECTORS:
            a = np.array(x, dtype=float).reshape(-1)
            if a.size != _VECTORS[f.name] or not np.all(np.isfinite(a)):
                raise InvalidParameter(f.name, f"expected {_VECTORS[f.name]} finite values, got {x!r}")
            if f.name in _LIMITS and np.any(a < 0):
                raise InvalidParameter(f.name, f"limits must be >= 0, got {a.tolist()}")
            kw[f.name] = a
        elif f.name == "mpc_horizon":
            n = int(np.asarray(x).reshape(-1)[0])
            if n < 2 or n > 40:
                raise InvalidParameter(f.name, f"horizon must be 2..40 steps, got {n}")
            kw[f.name] = n
        elif f.name == "mpc_max_iter":
            n = int(np.asarray(x).reshape(-1)[0])
            if n < 1:
                raise InvalidParameter(f.name, f"must be >= 1, got {n}")
            kw[f.name] = n
        elif f.name == "solver":
            kw[f.name] = str(x)
        else:
            kw[f.name] = float(np.asarray(x, dtype=float).reshape(-1)[0])
            if f.name in _LIMITS:
                if not np.isfinite(kw[f.name]) or kw[f.name] < 0:
                    raise InvalidParameter(f.name, f"must be a finite value >= 0, got {x!r}")
            else:
                positive(f.name, kw[f.name]) if f.name not in ("w_vel",) else None
    p = ControllerParams(**kw)
    if p.solver not in ("qpoases", "daqp"):
        raise InvalidParameter("solver", f"unknown QP solver {p.solver!r}; use qpoases or daqp")
    if p.mpc_dt < p.control_period:
        raise InvalidParameter("mpc_dt", f"{p.mpc_dt} s is shorter than the control period {p.control_period} s")
    return p


@dataclass
class Measurements:
    """What the controller reads each period (H frame unless noted)."""

    p_H_B: np.ndarray
    quat_H_B: np.ndarray
    v_B_H: np.ndarray      # base [velocity, angular velocity] in H
    q_arm: np.ndarray
    dq_arm: np.ndarray
    w_rw: np.ndarray       # B
    p_H_E: np.ndarray
    quat_H_E: np.ndarray
    v_E_H: np.ndarray
    p_H_com: np.ndarray
    p_H_T: np.ndarray
    quat_H_T: np.ndarray
    v_T_H: np.ndarray
    w_T: np.ndarray        # target body rates, T
    p_H_G: np.ndarray
    quat_H_G: np.ndarray
    v_G_H: np.ndarray
    grasp_detected: bool
    wrench_E: np.ndarray   # measured contact wrench on the gripper, about E, H
    lab_fault: int = 0     # HIL: the lab's fault bits (LabMapping.lab_fault); 0 in the simulation-only capture


@dataclass
class Command:
    tau_arm: np.ndarray = field(default_factory=lambda: np.zeros(6))
    tau_rw: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gripper_close: bool = False
    phase: int = ph.APPROACH
    abort_reason: int = ph.NONE
    mpc_solve_s: float = 0.0
    mpc_status: int = IDLE
    mpc_violation: float = 0.0
    pos_err: float = 0.0
    att_err: float = 0.0
    rel_speed: float = 0.0
    rel_rate: float = 0.0


def _norm(x) -> float:
    """np.linalg.norm of a vector, the same numbers (sqrt of x.x) without its dispatch (~1 us less a call)."""
    x = np.asarray(x)
    return math.sqrt(x.dot(x))


def _unit(q):
    return quaternion_to_rotation(np.asarray(q, float) / _norm(q))


class CaptureController:
    """The supervisor and its laws; the chaser's nominal model (models.chaser_model defaults) is the controller's."""

    def __init__(self, p: ControllerParams, chaser: ChaserModel | None = None):
        self.p = p
        self.cm = chaser if chaser is not None else build_model()
        self.pm = build_prediction_model(self.cm)
        self._kin = BufferedFunction(self.pm.kinematics)  # the same numbers as np.array(pm.kinematics(q))
        self._data = create_data(self.cm)
        self._q_full = np.zeros(self.cm.pin_model.nq)
        self._v_full = np.zeros(self.cm.pin_model.nv)
        cp = self.cm.params
        self.shoulder_B = np.asarray(cp.arm_mount_p_B, float) + \
            pin.rpy.rpyToMatrix(np.asarray(cp.arm_mount_rpy_B, float)) @ np.array([0.0, 0.0, cp.arm_d[0]])
        self.arm = ArmMPC(ArmMPCParams(p.mpc_horizon, p.mpc_dt, p.w_pos, p.w_att, p.w_vel, p.w_acc, p.arm_q_min,
                                       p.arm_q_max, p.arm_dq_max, p.arm_ddq_max, p.arm_tau_max, p.tau_margin,
                                       react_max=p.react_share * p.rw_tau_max, solver=p.solver,
                                       max_iter=p.mpc_max_iter))
        self.base = BaseMPC(BaseMPCParams(p.mpc_horizon, p.mpc_dt, p.base_w_att, p.base_w_rate, p.base_w_tau,
                                          p.rw_tau_max, p.rw_speed_max, p.rw_inertia, p.solver,
                                          p.mpc_max_iter))
        cpar = load_contact({"grasp_depth": p.grasp_depth})
        self.p_G_E, self.R_G_E = grasp_pose_G_E(cpar)
        self.reset()

    def reset(self) -> None:
        self.phase, self.reason = ph.APPROACH, ph.NONE
        self.t_phase = None          # time the current phase began
        self.R_base_ref = None       # base attitude to hold (the initial one)
        self.standoff = self.p.standoff
        self.u_prev = np.zeros(6)    # joint accelerations in force during the current period
        self.tau_rw_prev = np.zeros(3)
        self.hold_ref = None         # (p_B_E, R_B_E) at the grasp
        self.stow = None             # (q_start, duration, t_start)
        self.t_capture = None
        self.closed = False
        if any(float(np.min(np.atleast_1d(getattr(self.p, n)))) <= 0.0 for n in _LIMITS):
            self.phase, self.reason = ph.ABORT, ph.LIMITS_INFEASIBLE

    # ---------------------------------------------------------------------------------------------- helpers
    def _enter(self, phase: int, t: float, reason: int = ph.NONE) -> None:
        self.phase, self.t_phase = phase, t
        if phase == ph.ABORT:
            self.reason = reason

    def _grasp_errors(self, m: Measurements, R_H_G):
        """TCP errors against the grasp pose now: position, attitude angle, relative speed and rate."""
        p_g = m.p_H_G + R_H_G @ self.p_G_E
        R_g = R_H_G @ self.R_G_E
        R_E = _unit(m.quat_H_E)
        w_G = m.v_G_H[3:6]
        v_g = m.v_G_H[0:3] + cross_rows(w_G, p_g - m.p_H_G)
        return (float(_norm(m.p_H_E - p_g)), float(_norm(pin.log3(R_g.T @ R_E))),
                float(_norm(m.v_E_H[0:3] - v_g)), float(_norm(m.v_E_H[3:6] - w_G)))

    def _base_layer(self, m, R_H_B, q1, A_L, I_c, ddq_plan) -> tuple[np.ndarray, Any]:
        """Wheel torques that hold R_base_ref against the arm's planned reaction A_L ddq."""
        p, T = self.p, self.p.control_period
        w_b = R_H_B.T @ m.v_B_H[3:6]
        theta = attitude_error(self.R_base_ref, R_H_B)
        wdot = np.linalg.solve(I_c, -self.tau_rw_prev - A_L @ self.u_prev)
        theta1 = theta + T * w_b + 0.5 * T * T * wdot
        w1 = w_b + T * wdot
        w_rw1 = m.w_rw + T * self.tau_rw_prev / p.rw_inertia
        react = ddq_plan @ A_L.T
        plan = self.base.solve(theta1, w1, w_rw1, I_c, react)
        return plan.tau[0].copy(), plan

    # ---------------------------------------------------------------------------------------------- the step
    def step(self, t: float, m: Measurements) -> Command:
        p, T = self.p, self.p.control_period
        if self.t_phase is None:
            self.t_phase = t
        R_H_B = _unit(m.quat_H_B)
        if self.R_base_ref is None:
            self.R_base_ref = R_H_B.copy()
        R_H_G, R_H_T = _unit(m.quat_H_G), _unit(m.quat_H_T)
        cmd = Command(phase=self.phase, abort_reason=self.reason)
        cmd.pos_err, cmd.att_err, cmd.rel_speed, cmd.rel_rate = self._grasp_errors(m, R_H_G)
        if self.phase == ph.ABORT:
            return self._safe(cmd, m)

        # supervisor: checks before the laws
        F, Tq = _norm(m.wrench_E[0:3]), _norm(m.wrench_E[3:6])
        if F > p.wrench_force_limit or Tq > p.wrench_torque_limit:
            self._enter(ph.ABORT, t, ph.WRENCH_LIMIT)
            return self._safe(cmd, m)
        if m.lab_fault:  # a lab device clamped or stopped: the lab no longer replays the simulation
            self._enter(ph.ABORT, t, ph.LAB_FAULT)
            return self._safe(cmd, m)
        dist = float(_norm(m.p_H_G - (m.p_H_B + R_H_B @ self.shoulder_B)))
        in_reach = p.reach_min <= dist <= p.reach_max
        elapsed = t - self.t_phase
        if self.phase in (ph.APPROACH, ph.REACH):
            if _norm(m.w_T) > p.tumble_rate_max:
                self._enter(ph.ABORT, t, ph.TUMBLE_TOO_FAST)
                return self._safe(cmd, m)
        if self.phase == ph.APPROACH:
            if in_reach:
                self._enter(ph.REACH, t)
            elif elapsed > p.t_wait_max:
                self._enter(ph.ABORT, t, ph.OUT_OF_REACH)
                return self._safe(cmd, m)
        elif self.phase == ph.REACH:
            if not in_reach:
                self._enter(ph.ABORT, t, ph.OUT_OF_REACH)
                return self._safe(cmd, m)
            if elapsed > p.t_reach_max:
                self._enter(ph.ABORT, t, ph.REACH_TIMEOUT)
                return self._safe(cmd, m)
            if (self.standoff == 0.0 and cmd.pos_err < p.capture_pos_tol and cmd.att_err < p.capture_att_tol
                    and cmd.rel_speed < p.capture_vel_tol and cmd.rel_rate < p.capture_rate_tol):
                self._enter(ph.CLOSE, t)
                self.closed = True
        elif self.phase in (ph.HOLD, ph.STOW, ph.DONE) and not m.grasp_detected:
            # the gripper no longer holds the target: stop the arm rather than stow with a payload that is not there
            self._enter(ph.ABORT, t, ph.GRASP_LOST)
            self.closed = False
            return self._safe(cmd, m)
        elif self.phase == ph.CLOSE:
            if m.grasp_detected:
                self._enter(ph.HOLD, t)
                self.t_capture = t
            elif elapsed > p.t_close_max:
                self._enter(ph.ABORT, t, ph.GRASP_TIMEOUT)
                self.closed = False
                return self._safe(cmd, m)

        # predicted state one period ahead (the command computed now takes effect then)
        q1 = m.q_arm + T * m.dq_arm + 0.5 * T * T * self.u_prev
        dq1 = m.dq_arm + T * self.u_prev
        p_E, R_E, r_c, J_E, J_rf, M_eff, A_L, I_c, H_mm, J_P = self._kin(q1)
        p_E, r_c = p_E.reshape(-1), r_c.reshape(-1)
        M_payload = None
        if self.phase in (ph.HOLD, ph.STOW, ph.DONE):  # the held target moves with the gripper: add its inertia
            R_B_T = R_H_B.T @ R_H_T
            M_payload = with_payload(H_mm, J_P, self.pm.total_mass, J_E, p.target_mass,
                                     R_H_B.T @ (m.p_H_T - m.p_H_E), R_B_T @ np.diag(p.target_inertia) @ R_B_T.T)
        N = p.mpc_horizon
        ddq_plan = np.zeros((N, 6))
        solve_s, status, viol = 0.0, IDLE, 0.0

        if self.phase in (ph.APPROACH, ph.REACH, ph.CLOSE):
            if self.phase == ph.APPROACH:
                # hold the arm still where it is
                u = pd_accel(q1, dq1, m.q_arm, np.zeros(6), np.zeros(6), p.stow_omega, p.stow_zeta)
            else:
                u, ddq_plan, r = self._reach(m, t, R_H_B, R_H_T, R_H_G, q1, dq1, p_E, R_E, r_c, J_rf, M_eff, A_L)
                solve_s, status, viol = r.result.seconds, r.result.status, r.violation
                if status != OK:
                    self._enter(ph.ABORT, t, ph.MPC_FAILED)
                    cmd.mpc_solve_s, cmd.mpc_status = solve_s, status
                    return self._safe(cmd, m)
        elif self.phase == ph.HOLD:
            if self.hold_ref is None:
                self.hold_ref = m.q_arm.copy()
            u = impedance_accel(q1, dq1, self.hold_ref, p.imp_omega, p.imp_zeta)
            w_rel = _norm(m.v_T_H[3:6] - m.v_B_H[3:6])
            if elapsed >= p.t_hold and (w_rel < p.hold_rate_tol or elapsed >= 4.0 * p.t_hold):
                self._enter(ph.STOW, t)
                self.stow = (m.q_arm.copy(), quintic_duration(m.q_arm, p.q_home, p.stow_speed), t)
        if self.phase in (ph.STOW, ph.DONE):
            q_s, dur, t_s = self.stow
            for k in range(N):
                ddq_plan[k] = quintic(q_s, p.q_home, dur, t + T + (k + 0.5) * p.mpc_dt - t_s)[2]
            q_r, dq_r, ddq_r = quintic(q_s, p.q_home, dur, t + T - t_s)
            u = pd_accel(q1, dq1, q_r, dq_r, ddq_r, p.stow_omega, p.stow_zeta)
            if self.phase == ph.STOW and t - t_s >= dur:
                att = _norm(attitude_error(self.R_base_ref, R_H_B))
                w_rel = _norm(m.v_T_H[3:6] - m.v_B_H[3:6])
                if (np.max(np.abs(m.q_arm - p.q_home)) < p.stow_tol and np.max(np.abs(m.dq_arm)) < p.stow_rate_tol
                        and att < p.base_att_tol and w_rel < p.done_rate_tol):
                    self._enter(ph.DONE, t)

        tau_rw, bplan = self._base_layer(m, R_H_B, q1, A_L, I_c, ddq_plan)
        if bplan.result.status != OK:
            self._enter(ph.ABORT, t, ph.MPC_FAILED)
            cmd.mpc_solve_s, cmd.mpc_status = solve_s + bplan.result.seconds, bplan.result.status
            return self._safe(cmd, m)
        self.tau_rw_prev = tau_rw
        # the arm torques for the accelerations u through the floating-base dynamics (Coriolis and the coupling with
        # the free base and the wheels included), plus the held target's inertia (the nominal model lacks it)
        R = R_H_B
        self._q_full[3:7] = m.quat_H_B / _norm(m.quat_H_B)
        self._q_full[self.cm.q_arm] = q1
        v = self._v_full
        v[0:3], v[3:6] = R.T @ m.v_B_H[0:3], R.T @ m.v_B_H[3:6]
        v[self.cm.v_rw], v[self.cm.v_arm] = m.w_rw, dq1
        tau = arm_torques_for(self.cm, self._data, self._q_full, v, u, tau_rw)
        if M_payload is not None:
            tau = tau + (M_payload - M_eff) @ u
        self.u_prev = u
        cmd.tau_arm = np.clip(tau, -p.arm_tau_max, p.arm_tau_max)
        cmd.tau_rw = tau_rw
        cmd.gripper_close = self.closed
        cmd.phase, cmd.abort_reason = self.phase, self.reason
        cmd.mpc_solve_s = solve_s + bplan.result.seconds
        cmd.mpc_status = max(status, bplan.result.status)
        cmd.mpc_violation = max(viol, bplan.violation)
        return cmd

    def _reach(self, m, t, R_H_B, R_H_T, R_H_G, q1, dq1, p_E, R_E, r_c, J_rf, M_eff, A_L):
        """Arm layer: track the (pre-)grasp pose of the predicted fixture; shrink the standoff once aligned."""
        p, T, N = self.p, self.p.control_period, self.p.mpc_horizon
        # fixture one period ahead, then over the horizon from there
        P1, R1, V1 = predict_fixture(m.p_H_T, R_H_T, m.v_T_H[0:3], m.w_T, R_H_G, m.p_H_G, p.target_inertia, T, 1, 1)
        pT1 = m.p_H_T + T * m.v_T_H[0:3]
        RT1 = R1[0] @ (R_H_G.T @ R_H_T)
        w_T1 = RT1.T @ V1[0, 3:6]
        P, RG, V = predict_fixture(pT1, RT1, m.v_T_H[0:3], w_T1, R1[0], P1[0], p.target_inertia, p.mpc_dt, N, 1)
        # pre-grasp offset along the fixture normal, shrinking once aligned
        off = self.p_G_E + np.array([0.0, 0.0, self.standoff])
        p_des = P + np.einsum("kij,j->ki", RG, off)
        R_des = RG @ self.R_G_E
        v_des = V.copy()
        v_des[:, 0:3] += cross_rows(V[:, 3:6], p_des - P)
        p_E_H = m.p_H_com + R_H_B @ (p_E - r_c)
        R_E_H = R_H_B @ R_E
        phi = np.array([pin.log3(R_des[k] @ R_E_H.T) for k in range(N)])
        if self.phase == ph.REACH:
            e_now = _norm(m.p_H_E - (m.p_H_G + R_H_G @ off))
            a_now = _norm(pin.log3((R_H_G @ self.R_G_E).T @ _unit(m.quat_H_E)))
            if e_now < p.align_pos_tol and a_now < p.align_att_tol:
                self.standoff = max(0.0, self.standoff - p.insert_speed * T)
            elif e_now > 2.0 * p.align_pos_tol or a_now > 2.0 * p.align_att_tol:  # misaligned: back out again
                self.standoff = min(p.standoff, self.standoff + p.insert_speed * T)
        Jp, Jr = R_H_B @ J_rf[0:3], R_H_B @ J_rf[3:6]
        Jv = np.vstack([Jp, Jr])
        plan = self.arm.solve(q1, dq1, p_E_H, Jp, Jr, Jv, M_eff, A_L, p_des, phi, v_des)
        return plan.ddq[0].copy(), plan.ddq, plan

    def _safe(self, cmd: Command, m: Measurements) -> Command:
        """After an abort: arm joints braked (computed-torque damping), wheels at zero torque, gripper kept as it is."""
        cmd.phase, cmd.abort_reason = ph.ABORT, self.reason
        M_eff = self._kin(m.q_arm)[5]  # (without the payload: a conservative brake)
        cmd.tau_arm = np.clip(-self.p.brake_rate * (M_eff @ m.dq_arm), -self.p.arm_tau_max, self.p.arm_tau_max)
        cmd.tau_rw = np.zeros(3)
        cmd.gripper_close = self.closed and m.grasp_detected
        self.u_prev = np.zeros(6)
        self.tau_rw_prev = np.zeros(3)
        return cmd

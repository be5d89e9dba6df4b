"""Chaser dynamics: free functions over (model, data, q, v) for the floating-base space robot (modes 0, 1, 2)."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
import pinocchio as pin

from models.chaser_model import MODES, ChaserModel, ChaserParams, build_model, load_params  # noqa: F401 (re-export)
from models.chaser_native import (MAX_ROTATION_PER_STEP, compiled_kinematics, compiled_momentum,  # noqa: F401
                                  compiled_step, compiled_tcp, usable)

# Layout of q (nq = 16) and v (nv = 15), pinocchio order:
#   q = [p_H_B (3), quat_H_B (4, scalar-last), wheel angles (3), arm joints (6)]
#   v = [base linear velocity in B (3), base angular velocity in B (3), wheel rates rel. base (3), arm rates (6)]
# pinocchio's free-flyer velocity is LOCAL (expressed in B); outputs in H are rotated by R_H_B.
FREE_FLOATING, ROTATION_FLOATING, FREE_FLYING = 0, 1, 2
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ChaserData:
    """Mutable workspace: pinocchio Data plus the external-force buffer and the compiled step (models.chaser_native)."""

    def __init__(self, cm: ChaserModel):
        self.pin = cm.pin_model.createData()
        self.fext = pin.StdVec_Force()
        for _ in range(cm.pin_model.njoints):
            self.fext.append(pin.Force.Zero())
        self.native = None      # CompiledStep for native_for, made on the first simulate()
        self.native_for = None  # the ChaserModel it was made for (its numbers are in the step's parameters)
        self.tcp = None         # CompiledTCP for tcp_for, made on the first observe_tcp_into()
        self.tcp_for = None
        self.momentum = None    # CompiledMomentum for momentum_for, made on the first observe_momentum_into()
        self.momentum_for = None
        self.kinematics = None  # CompiledKinematics for kinematics_for, made on the first observe_kinematics_into()
        self.kinematics_for = None


def create_data(cm: ChaserModel) -> ChaserData:
    return ChaserData(cm)


def locked_dofs(cm: ChaserModel, mode: int, lock_arm: bool = False) -> tuple:
    """Velocity indices whose acceleration is held at zero: the wheels in free-floating mode (and the arm if asked).

    A locked wheel keeps its speed relative to the base; its motor gives whatever torque that takes. That torque is
    internal (base <-> wheel), so the system momentum is conserved exactly.
    """
    idx = []
    if mode == FREE_FLOATING:
        idx += list(range(cm.v_rw.start, cm.v_rw.stop))
    if lock_arm:
        idx += list(range(cm.v_arm.start, cm.v_arm.stop))
    return tuple(idx)


def initial_state(cm: ChaserModel, p_H_B, quat_H_B, v_B_H, q_arm, dq_arm, w_rw) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) from the base pose in H, base twist in H (linear, angular), arm joints and wheel speeds; wheel angles 0."""
    q = np.zeros(cm.pin_model.nq)
    v = np.zeros(cm.pin_model.nv)
    quat = np.asarray(quat_H_B, float)
    q[0:3], q[3:7] = p_H_B, quat / np.linalg.norm(quat)
    q[cm.q_arm] = q_arm
    R = pin.Quaternion(q[3:7]).matrix()
    tw = np.asarray(v_B_H, float)
    v[0:3], v[3:6] = R.T @ tw[0:3], R.T @ tw[3:6]
    v[cm.v_arm], v[cm.v_rw] = dq_arm, w_rw
    return q, v


def initial_state_from_params(cm: ChaserModel) -> tuple[np.ndarray, np.ndarray]:
    p = cm.params
    return initial_state(cm, p.p0_H_B, p.quat0_H_B, p.v0_B_H, p.q0_arm, p.dq0_arm, p.w0_rw)


def generalized_forces(cm: ChaserModel, v: np.ndarray, mode: int, tau_arm, tau_rw=None, wrench_base_B=None) -> np.ndarray:
    """Joint-space force vector tau (nv) with the actuator limits applied.

    Arm torques are clipped to arm_tau_max; wheel torques (modes 1, 2) to rw_tau_max and cut to zero when a wheel at
    rw_speed_max would be driven faster; the base wrench (force, torque in B, at the origin of B) acts in mode 2 only.
    """
    p = cm.params
    tau = np.zeros(cm.pin_model.nv)
    lim = cm.arm_tau_max
    tau[cm.v_arm] = np.minimum(np.maximum(tau_arm, -lim), lim)
    if mode != FREE_FLOATING and tau_rw is not None:
        t = np.minimum(np.maximum(tau_rw, -p.rw_tau_max), p.rw_tau_max)
        w = v[cm.v_rw]
        t[(np.abs(w) >= p.rw_speed_max) & (t * w > 0.0)] = 0.0
        tau[cm.v_rw] = t
    if mode == FREE_FLYING and wrench_base_B is not None:
        tau[cm.v_base] = wrench_base_B
    return tau


def external_forces(cm: ChaserModel, data: ChaserData, q: np.ndarray, wrench_E_H) -> pin.StdVec_Force | None:
    """pinocchio fext (local joint frames) for a wrench at the TCP: force, torque about the TCP point, both in H."""
    if wrench_E_H is None or not np.any(wrench_E_H):
        return None
    model, d = cm.pin_model, data.pin
    j = cm.arm_joints[-1]
    pin.forwardKinematics(model, d, q)
    Rt = d.oMi[j].rotation.T
    w = np.asarray(wrench_E_H, float)
    f = Rt @ w[0:3]
    tau = Rt @ w[3:6] + np.cross(model.frames[cm.frame_E].placement.translation, f)
    data.fext[j] = pin.Force(f, tau)
    return data.fext


def forward_dynamics(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     fext: pin.StdVec_Force | None = None, locked: tuple = ()) -> np.ndarray:
    """Joint accelerations: ABA when nothing is locked, else M_ff a_f = tau_f - b_f with a_locked = 0."""
    model, d = cm.pin_model, data.pin
    if not locked:
        return pin.aba(model, d, q, v, tau) if fext is None else pin.aba(model, d, q, v, tau, fext)
    free, block = _free_dofs(model.nv, locked)
    M = pin.crba(model, d, q)  # pinocchio 4 returns the full symmetric matrix
    zero = np.zeros(model.nv)
    b = pin.rnea(model, d, q, v, zero) if fext is None else pin.rnea(model, d, q, v, zero, fext)  # C v - J^T f_ext
    from scipy.linalg.lapack import dposv  # here, not at the top: scipy's import is 0.3 s of every FMU's start

    x, info = dposv(M[block], tau[free] - b[free])[1:]  # Cholesky solve: M_ff is symmetric positive definite
    if info != 0:
        raise np.linalg.LinAlgError(f"chaser: locked-joint mass matrix not positive definite (LAPACK info {info})")
    a = np.zeros(model.nv)
    a[free] = x
    return a


@lru_cache(maxsize=16)
def _free_dofs(nv: int, locked: tuple) -> tuple[np.ndarray, tuple]:
    free = np.array([i for i in range(nv) if i not in locked], dtype=int)
    return free, np.ix_(free, free)


def _dexp_inv(delta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d(delta)/dt for q = q_n (+) delta moving with velocity v: the base block is Jexp6(delta)^-1 v_base."""
    out = v.copy()
    out[0:6] = pin.Jlog6(pin.exp6(delta[0:6])) @ v[0:6]
    return out


def step(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, h: float, tau: np.ndarray,
         wrench_E_H=None, locked: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step on the Lie group (Munthe-Kaas: RK4 in the tangent chart at q, q_{n+1} = q_n (+) delta).

    tau and wrench_E_H (in H) are held over the step; fourth order in h, also for the base rotation. The wrench enters
    as the generalized force J_E^T wrench_E_H (J_E the TCP Jacobian in H axes, LOCAL_WORLD_ALIGNED): the same as
    external_forces at the last arm joint, in one pinocchio call per stage.
    """
    model, d = cm.pin_model, data.pin
    integ = pin.integrate
    w = None
    if wrench_E_H is not None:
        w = np.asarray(wrench_E_H, float)
        if not w.any():
            w = None

    if w is None and not locked:  # plain ABA, the common case: no per-stage Python beyond the call
        aba = pin.aba

        def f(qs, vs):
            return aba(model, d, qs, vs, tau)
    else:
        jacobian, frame_E = pin.computeFrameJacobian, cm.frame_E

        def f(qs, vs):
            tau_s = tau if w is None else tau + jacobian(model, d, qs, frame_E, LWA).T @ w
            return forward_dynamics(cm, data, qs, vs, tau_s, None, locked)

    a1 = f(q, v)
    k1 = v
    d2 = 0.5 * h * k1
    v2 = v + 0.5 * h * a1
    a2 = f(integ(model, q, d2), v2)
    k2 = _dexp_inv(d2, v2)
    d3 = 0.5 * h * k2
    v3 = v + 0.5 * h * a2
    a3 = f(integ(model, q, d3), v3)
    k3 = _dexp_inv(d3, v3)
    d4 = h * k3
    v4 = v + h * a3
    a4 = f(integ(model, q, d4), v4)
    k4 = _dexp_inv(d4, v4)
    q_next = integ(model, q, (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q_next, v_next


def simulate(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, t: float, duration: float, mode: int,
             tau_arm, tau_rw=None, wrench_base_B=None, wrench_E_H=None, lock_arm: bool = False,
             dt: float | None = None, work: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Advance (q, v) over `duration` with fixed internal steps of at most dt (default dt_internal).

    Each internal step is step()'s RK4, run by its compiled form (models.chaser_native) where that covers it (no
    locked joints, base rotation per step within its series bound): the same equations, equal to round-off.

    The inputs may be arrays (held) or callables of time (sampled at the start of each internal step). If `work` is
    a one-element list, the actuators' work over the interval (wheel and arm motors, thrusters in mode 2: the
    applied generalized force times the velocity, trapezoidal per internal step) is added to work[0].
    """
    dt = cm.params.dt_internal if dt is None else dt
    n = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / n
    locked = _locked_dofs(cm, mode, lock_arm)
    native = _native(cm, data) if not locked else None
    held = not (callable(tau_arm) or callable(tau_rw) or callable(wrench_base_B) or callable(wrench_E_H))
    ta, tr, wb, we = tau_arm, tau_rw, wrench_base_B, wrench_E_H
    w2_max = (MAX_ROTATION_PER_STEP / h) ** 2  # usable(): |omega_base|^2 <= this
    for i in range(n):
        if not held:
            s = t + i * h
            ta, tr, wb, we = (u(s) if callable(u) else u for u in (tau_arm, tau_rw, wrench_base_B, wrench_E_H))
        tau = _generalized_forces_floats(cm, v, mode, ta, tr, wb)
        w0, w1, w2 = float(v[3]), float(v[4]), float(v[5])
        if native is not None and w0 * w0 + w1 * w1 + w2 * w2 <= w2_max:  # usable(): the same RK4, compiled
            q_new, v_new = native.step(q, v, tau, we, h)
        else:
            q_new, v_new = step(cm, data, q, v, h, tau, we, locked)
        if work is not None:
            work[0] += 0.5 * h * float(tau @ (v + v_new))
        q, v = q_new, v_new
    return q, v


def _native(cm: ChaserModel, data: ChaserData):
    """The compiled RK4 step for cm (made once per workspace), or None: then step() runs."""
    if data.native_for is not cm:
        data.native, data.native_for = compiled_step(cm), cm
    return data.native


def _locked_dofs(cm: ChaserModel, mode: int, lock_arm: bool) -> tuple:
    """locked_dofs, cached: it depends only on the index layout (class constants) and the two flags."""
    return _locked_by_flags(mode, bool(lock_arm))


@lru_cache(maxsize=16)
def _locked_by_flags(mode: int, lock_arm: bool) -> tuple:
    return locked_dofs(ChaserModel, mode, lock_arm)


_NEG: dict[int, tuple] = {}


def _neg(lim: np.ndarray) -> np.ndarray:
    """-lim, made once per limit array (the arm clip's lower bound)."""
    hit = _NEG.get(id(lim))
    if hit is None or hit[0] is not lim:
        hit = _NEG[id(lim)] = (lim, -lim)
    return hit[1]


def _generalized_forces_floats(cm: ChaserModel, v: np.ndarray, mode: int, tau_arm, tau_rw=None,
                               wrench_base_B=None) -> np.ndarray:
    """generalized_forces with the wheel part on plain floats: the same numbers exactly, ~2.5x faster per step."""
    p = cm.params
    tau = np.zeros(cm.pin_model.nv)
    lim = cm.arm_tau_max
    arm = tau[cm.v_arm]
    np.maximum(tau_arm, _neg(lim), out=arm)
    np.minimum(arm, lim, out=arm)
    if mode != FREE_FLOATING and tau_rw is not None:
        m, w_max = p.rw_tau_max, p.rw_speed_max
        t0, t1, t2 = np.asarray(tau_rw, float).tolist()
        w0, w1, w2 = v[cm.v_rw].tolist()
        t0 = m if t0 > m else (-m if t0 < -m else t0)  # the clip; NaN stays NaN, as with np.minimum/np.maximum
        t1 = m if t1 > m else (-m if t1 < -m else t1)
        t2 = m if t2 > m else (-m if t2 < -m else t2)
        i = cm.v_rw.start
        tau[i] = 0.0 if (abs(w0) >= w_max and t0 * w0 > 0.0) else t0
        tau[i + 1] = 0.0 if (abs(w1) >= w_max and t1 * w1 > 0.0) else t1
        tau[i + 2] = 0.0 if (abs(w2) >= w_max and t2 * w2 > 0.0) else t2
    if mode == FREE_FLYING and wrench_base_B is not None:
        tau[cm.v_base] = wrench_base_B
    return tau


def center_of_mass(cm: ChaserModel, data: ChaserData, q: np.ndarray) -> np.ndarray:
    """System centre of mass in H."""
    return pin.centerOfMass(cm.pin_model, data.pin, q).copy()


def momentum(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """System linear momentum and angular momentum about the system COM, both in H."""
    hg = pin.computeCentroidalMomentum(cm.pin_model, data.pin, q, v)
    return hg.linear.copy(), hg.angular.copy()


def generalized_jacobian(cm: ChaserModel, data: ChaserData, q: np.ndarray) -> np.ndarray:
    """Generalized Jacobian J* (6x6): arm rates -> TCP twist in H (linear, angular) at zero system momentum.

    With the centroidal momentum map A = [A_b A_w A_m] and the TCP Jacobian J = [J_b J_w J_m] (LOCAL_WORLD_ALIGNED):
    zero momentum and wheels at rest relative to the base give v_b = -A_b^-1 A_m dq, so J* = J_m - J_b A_b^-1 A_m
    (Umetani and Yoshida 1989). Spinning wheels add the drift of `generalized_jacobian_drift`.
    """
    model, d = cm.pin_model, data.pin
    A = pin.computeCentroidalMap(model, d, q)
    J = pin.computeFrameJacobian(model, d, q, cm.frame_E, LWA)
    x = _solve_base_block(A, cm)
    return J[:, cm.v_arm] - J[:, cm.v_base] @ x


def generalized_jacobian_drift(cm: ChaserModel, data: ChaserData, q: np.ndarray, w_rw: np.ndarray) -> np.ndarray:
    """TCP twist in H from wheels spinning at w_rw relative to the base, at zero system momentum: -J_b A_b^-1 A_w w."""
    model, d = cm.pin_model, data.pin
    A = pin.computeCentroidalMap(model, d, q)
    J = pin.computeFrameJacobian(model, d, q, cm.frame_E, LWA)
    return J[:, cm.v_rw] @ w_rw - J[:, cm.v_base] @ np.linalg.solve(A[:, cm.v_base], A[:, cm.v_rw] @ w_rw)


def _solve_base_block(A: np.ndarray, cm: ChaserModel) -> np.ndarray:
    """A_b^-1 A_m for the centroidal momentum map A (LAPACK gesv through numpy: scipy stays out of the FMUs' imports,
    it took 0.3 s of every run's start; same routine, the same numbers bit for bit on this machine)."""
    try:
        return np.linalg.solve(A[:, cm.v_base], A[:, cm.v_arm])
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError("chaser: base block of the centroidal momentum map is singular") from None


def _quat(R: np.ndarray) -> np.ndarray:
    """Scalar-last quaternion of a rotation matrix, sign chosen with w >= 0."""
    c = pin.Quaternion(R).coeffs().copy()
    return -c if c[3] < 0.0 else c


@dataclass(frozen=True)
class ChaserOutputs:
    """Everything the chaser reports; field names follow ARCHITECTURE.md (p_A_B, quat_A_B, frames H, B, E)."""

    p_H_B: np.ndarray
    quat_H_B: np.ndarray      # the state's quaternion (continuous sign)
    v_B_H: np.ndarray         # base origin velocity, base angular velocity, in H
    q_arm: np.ndarray
    dq_arm: np.ndarray
    w_rw: np.ndarray          # wheel speeds relative to the base
    p_H_E: np.ndarray
    quat_H_E: np.ndarray      # w >= 0
    v_E_H: np.ndarray         # TCP point velocity, gripper angular velocity, in H
    p_B_E: np.ndarray
    quat_B_E: np.ndarray      # w >= 0
    p_H_com: np.ndarray
    h_lin_H: np.ndarray
    h_ang_H: np.ndarray       # about the system COM
    gjm: np.ndarray           # 36, row-major generalized Jacobian
    kinetic_energy: np.ndarray  # 1, J: 1/2 v^T M v


def observe(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray) -> ChaserOutputs:
    """All outputs at (q, v), from one set of pinocchio passes (kinematics with velocities, centroidal map and
    momentum with the COM, joint Jacobians, kinetic energy); the same quantities as momentum() and
    generalized_jacobian() give."""
    out = {name: np.empty(size) for name, size in _OUTPUT_SIZES.items()}
    observe_into(cm, data, q, v, out)
    return ChaserOutputs(**out)


def observe_into(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, y) -> None:
    """observe() written in place: y[name] is an array of each ChaserOutputs field's size (an FMU's output ports)."""
    observe_tcp_into(cm, data, q, v, y)
    observe_kinematics_into(cm, data, q, v, y)
    observe_momentum_into(cm, data, q, v, y)


TCP_OUTPUTS = ("p_H_E", "quat_H_E", "v_E_H")
KINEMATIC_OUTPUTS = ("p_H_B", "quat_H_B", "v_B_H", "q_arm", "dq_arm", "w_rw", "p_B_E", "quat_B_E")
MOMENTUM_OUTPUTS = ("p_H_com", "h_lin_H", "h_ang_H", "gjm", "kinetic_energy")


def observe_tcp_into(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, y) -> None:
    """The TCP_OUTPUTS of observe_into: pose and twist of E in H (one kinematics pass). Compiled where it can be
    (models.chaser_native.build_tcp_function: the same kinematics, equal to round-off, 2x cheaper); the capture reads
    these at 1 kHz."""
    if data.tcp_for is not cm:
        data.tcp, data.tcp_for = compiled_tcp(cm), cm
    if data.tcp is not None:
        data.tcp.into(q, v, y)
        return
    model, d = cm.pin_model, data.pin
    pin.forwardKinematics(model, d, q, v)  # oMi, joint velocities
    oME = pin.updateFramePlacement(model, d, cm.frame_E)
    vE = pin.getFrameVelocity(model, d, cm.frame_E, LWA)
    y["p_H_E"][:] = oME.translation
    _write_quat(y["quat_H_E"], oME.rotation)
    y["v_E_H"][:] = vE.vector


def observe_kinematics_into(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, y) -> None:
    """The KINEMATIC_OUTPUTS of observe_into: pose and twist of B, E relative to B, joints and wheels. Compiled where
    it can be (models.chaser_native.build_kinematics_function, equal to round-off)."""
    if data.kinematics_for is not cm:
        data.kinematics, data.kinematics_for = compiled_kinematics(cm), cm
    if data.kinematics is not None:
        data.kinematics.into(q, v, y)
        return
    model, d = cm.pin_model, data.pin
    pin.forwardKinematics(model, d, q, v)  # oMi, joint velocities
    oME = pin.updateFramePlacement(model, d, cm.frame_E)
    oMB = d.oMi[cm.base_joint]
    BME = oMB.actInv(oME)
    y["p_H_B"][:] = q[0:3]
    y["quat_H_B"][:] = q[3:7]
    vB = pin.getVelocity(model, d, cm.base_joint, LWA)  # [R v_lin, R v_ang]: velocity of B's origin in H
    y["v_B_H"][:] = vB.vector
    y["q_arm"][:] = q[cm.q_arm]
    y["dq_arm"][:] = v[cm.v_arm]
    y["w_rw"][:] = v[cm.v_rw]
    y["p_B_E"][:] = BME.translation
    _write_quat(y["quat_B_E"], BME.rotation)


def observe_momentum_into(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, y) -> None:
    """The MOMENTUM_OUTPUTS of observe_into: system COM, momentum, generalized Jacobian and kinetic energy (the
    centroidal map and momentum with the COM, joint Jacobians, kinetic energy, from one kinematics pass). Compiled
    where it can be (models.chaser_native.build_momentum_function: the same quantities as the bodies' sums, equal to
    round-off)."""
    if data.momentum_for is not cm:
        data.momentum, data.momentum_for = compiled_momentum(cm), cm
    if data.momentum is not None:
        data.momentum.into(q, v, y)
        return
    model, d = cm.pin_model, data.pin
    pin.forwardKinematics(model, d, q, v)  # oMi, joint velocities
    pin.ccrba(model, d, q, v)              # Ag, hg, com[0]
    pin.computeJointJacobians(model, d)    # from the placements above
    pin.computeKineticEnergy(model, d)     # from the velocities above
    pin.updateFramePlacement(model, d, cm.frame_E)
    J = pin.getFrameJacobian(model, d, cm.frame_E, LWA)
    x = _solve_base_block(d.Ag, cm)
    hg = d.hg
    y["p_H_com"][:] = d.com[0]
    y["h_lin_H"][:] = hg.linear
    y["h_ang_H"][:] = hg.angular
    y["gjm"][:] = (J[:, cm.v_arm] - J[:, cm.v_base] @ x).reshape(-1)
    y["kinetic_energy"][0] = d.kinetic_energy


def _write_quat(out: np.ndarray, R: np.ndarray) -> None:
    """_quat(R) written into out, on plain floats: Eigen's matrix-to-quaternion (as pin.Quaternion(R)), w >= 0."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    t = r00 + r11 + r22
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        w = 0.5 * t
        t = 0.5 / t
        x, y, z = (r21 - r12) * t, (r02 - r20) * t, (r10 - r01) * t
    elif r00 >= r11 and r00 >= r22:  # else the largest diagonal element, the first of equal ones (as Eigen)
        t = math.sqrt(r00 - r11 - r22 + 1.0)
        x = 0.5 * t
        t = 0.5 / t
        w, y, z = (r21 - r12) * t, (r10 + r01) * t, (r20 + r02) * t
    elif r11 >= r22:
        t = math.sqrt(r11 - r22 - r00 + 1.0)
        y = 0.5 * t
        t = 0.5 / t
        w, z, x = (r02 - r20) * t, (r21 + r12) * t, (r01 + r10) * t
    else:
        t = math.sqrt(r22 - r00 - r11 + 1.0)
        z = 0.5 * t
        t = 0.5 / t
        w, x, y = (r10 - r01) * t, (r02 + r20) * t, (r12 + r21) * t
    out[:] = (x, y, z, w) if w >= 0.0 else (-x, -y, -z, -w)


_OUTPUT_SIZES = {"p_H_B": 3, "quat_H_B": 4, "v_B_H": 6, "q_arm": 6, "dq_arm": 6, "w_rw": 3, "p_H_E": 3, "quat_H_E": 4,
                 "v_E_H": 6, "p_B_E": 3, "quat_B_E": 4, "p_H_com": 3, "h_lin_H": 3, "h_ang_H": 3, "gjm": 36,
                 "kinetic_energy": 1}
assert tuple(_OUTPUT_SIZES) == tuple(f.name for f in fields(ChaserOutputs))
assert set(TCP_OUTPUTS) | set(KINEMATIC_OUTPUTS) | set(MOMENTUM_OUTPUTS) == set(_OUTPUT_SIZES)


def arm_torques_for(cm: ChaserModel, data: ChaserData, q: np.ndarray, v: np.ndarray, ddq_arm: np.ndarray,
                    tau_rw: np.ndarray) -> np.ndarray:
    """Inverse dynamics of the floating chaser: the arm torques that give the arm accelerations ddq_arm while the
    base is free (no base wrench) and the wheels get tau_rw. With M a + c = tau (pinocchio, no external force), the
    base and wheel rows give their accelerations, [M_bb M_bw; M_wb M_ww] [a_b; a_w] = [0; tau_rw] - c_bw - M_(bw)m
    ddq_arm, and the arm rows the torques."""
    model, d = cm.pin_model, data.pin
    M = pin.crba(model, d, q)
    c = pin.nle(model, d, q, v)
    n = cm.v_arm.start  # base (6) and wheels (3) come first
    rhs = -c[:n] - M[:n, cm.v_arm] @ ddq_arm
    rhs[cm.v_rw] += tau_rw
    a = np.linalg.solve(M[:n, :n], rhs)
    return M[cm.v_arm, :n] @ a + M[cm.v_arm, cm.v_arm] @ ddq_arm + c[cm.v_arm]

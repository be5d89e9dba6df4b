"""UR5e / UR10 under servoJ: latency, second-order tracking with lookahead and gain, limits, protective stop."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from models.devices.floats import all_finite, as_rot, as_vec, rot_mul, rot_to_quat, rot_vec
from models.devices.servo import (FAULT_LIMIT, FAULT_RANGE, FAULT_SPEED, StreamedServoParams, StreamedServoState,
                                  advance_streamed_servo, servo_initial_state)
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, values
from models.ur_ik import (URKinematics, flange_kinematics, inverse, pose_from_xyzrpy, rigid_point, translation_z,
                          ur_fk, ur_kinematics)

# servoJ(q, t, lookahead_time, gain) as modelled here: the controller projects both the target and the joint
# forward by the lookahead time and drives the difference with the gain,
#     ddq = gain [(q_ref + T_la dq_ref) - (q + T_la dq)],
# i.e. a second-order tracker with kp = gain (1/s^2), kd = gain T_la (1/s): omega_n = sqrt(gain),
# zeta = T_la sqrt(gain) / 2 (gain 300, T_la 0.1 s: 17.3 rad/s, 0.87). q_ref is the streamed command (sampled at
# the RTDE rate, delayed by latency_s) held to first order with its implied speed dq_ref; acceleration and speed
# are limited per joint (ddq_max, dq_max). Commands beyond the joint range are clamped, commands faster than
# dq_max are rate-limited; both raise the protective stop, which (halt_on_stop) brakes every joint at ddq_max to
# rest and holds until `unlock`. Near the range ends the joint speed is capped by the braking curve
# sqrt(2 ddq_max d); a joint that had to be slowed by it raises the stop too. fault_code bits: 1 range, 2 speed,
# 4 heading into the range end too fast.

ARMS = ("ur5e", "ur10")
LAB_ARMS_FILE = "lab_arms.json"
LAB_LAYOUT_FILE = "lab_layout.json"
DEVICES_FILE = "devices.json"
LOOKAHEAD_RANGE = (0.03, 0.2)   # s, LAB.md servoJ lookahead_time range
GAIN_RANGE = (100.0, 2000.0)    # LAB.md servoJ gain range


@dataclass(frozen=True, eq=False)
class URArmModel:
    """Constant figures of one lab arm."""

    name: str
    kin: URKinematics
    servo: StreamedServoParams
    q0: tuple[float, ...]
    gain: float
    lookahead_time: float
    latency_s: float
    T_L_base0: np.ndarray     # arm base in L (UR5e: with the rail carriage at s = 0)
    on_rail: bool
    tcp_offset: float         # m along the flange z
    T_F_T: np.ndarray | None  # UR10: the held mock-up body T in the flange frame
    T_T_G: np.ndarray | None = None  # UR10: the mock-up's grasp fixture G in its body frame
    # the same placement as floats for the per-step outputs: R_L_base, p_L_base0 (rows / 3-tuple), and per output
    # frame X (flange, tcp; UR10: mockup, fixture) its (port names p/quat/v/a_L_X, R_F_X or None for identity, p_F_X)
    R_L_base: tuple = None
    p_L_base0: tuple = None
    frames: tuple = ()


def default_arm_parameters(name: str) -> dict[str, Any]:
    """Parameter name -> default value: DH and limits from lab_arms.json, servoJ figures from devices.json,
    placement from lab_layout.json (UR5e: mount_on_carriage; UR10: base_L)."""
    if name not in ARMS:
        raise KeyError(f"no lab arm {name!r}; known: {ARMS}")
    arm = values(load_parameter_set(LAB_ARMS_FILE)[name])
    p = {k: arm[k] for k in ("d", "a", "alpha", "q_min", "q_max", "dq_max", "ddq_max", "rtde_hz")}
    p.update(values(load_parameter_set(DEVICES_FILE)[name]))
    layout = values(load_parameter_set(LAB_LAYOUT_FILE))
    if name == "ur5e":
        p["mount_on_carriage"] = layout["ur5e_mount_on_carriage"]
    else:
        p["base_L"] = layout["ur10_base_L"]
    return p


def make_arm(name: str, params: Mapping[str, Any] | None = None) -> URArmModel:
    """Check parameters (defaults for those not given) and build the arm model; InvalidParameter names the bad one."""
    p = default_arm_parameters(name)
    p.update(params or {})
    kin = ur_kinematics(name, p["d"], p["a"], p["alpha"], p["q_min"], p["q_max"], p["dq_max"], p["ddq_max"])
    gain = positive("gain", p["gain"])
    if not GAIN_RANGE[0] <= gain <= GAIN_RANGE[1]:
        raise InvalidParameter("gain", f"servoJ gain must lie in {list(GAIN_RANGE)}, got {gain}")
    la = positive("lookahead_time", p["lookahead_time"])
    if not LOOKAHEAD_RANGE[0] <= la <= LOOKAHEAD_RANGE[1]:
        raise InvalidParameter("lookahead_time", f"servoJ lookahead_time must lie in {list(LOOKAHEAD_RANGE)} s, "
                                                 f"got {la}")
    latency = float(p["latency_s"])
    if not math.isfinite(latency) or latency < 0.0:
        raise InvalidParameter("latency_s", f"must be >= 0, got {latency}")
    rate = positive("rtde_hz", p["rtde_hz"])
    dt = positive("dt_internal", p["dt_internal"])
    tol = float(p["speed_tolerance"])
    if not math.isfinite(tol) or tol < 0.0:
        raise InvalidParameter("speed_tolerance", f"must be >= 0, got {tol}")
    q0 = real_vector("q0", p["q0"], 6)
    if np.any(q0 < np.array(kin.q_min)) or np.any(q0 > np.array(kin.q_max)):
        raise InvalidParameter("q0", f"initial joints {q0.tolist()} outside the joint range")
    servo = StreamedServoParams(kp=gain, kd=gain * la, a_max=kin.ddq_max, v_max=kin.dq_max, lo=kin.q_min,
                                hi=kin.q_max, rate_hz=rate, latency=latency, dt_internal=dt, speed_tolerance=tol,
                                halt_on_fault=bool(np.asarray(p["halt_on_stop"]).reshape(-1)[0]))
    tcp = float(p["tcp_offset"])
    if not math.isfinite(tcp) or tcp < 0.0:
        raise InvalidParameter("tcp_offset", f"must be >= 0, got {tcp}")
    if name == "ur5e":
        base = pose_from_xyzrpy(real_vector("mount_on_carriage", p["mount_on_carriage"], 6))
        T_F_T = T_T_G = None
    else:
        base = pose_from_xyzrpy(real_vector("base_L", p["base_L"], 6))
        T_F_T = pose_from_xyzrpy(real_vector("grasp_F_T", p["grasp_F_T"], 6))
        T_T_G = pose_from_xyzrpy(real_vector("fixture_T_G", p["fixture_T_G"], 6))
    frames = [("flange", np.eye(4)), ("tcp", translation_z(tcp))]
    if T_F_T is not None:
        frames += [("mockup", T_F_T), ("fixture", T_F_T @ T_T_G)]
    frames = tuple((tuple(f"{k}_L_{n}" for k in ("p", "quat", "v", "a")),
                    None if np.array_equal(T[:3, :3], np.eye(3)) else as_rot(T), as_vec(T[:3, 3])) for n, T in frames)
    return URArmModel(name, kin, servo, tuple(q0.tolist()), gain, la, latency, base, name == "ur5e", tcp, T_F_T, T_T_G,
                      as_rot(base), as_vec(base[:3, 3]), frames)


def initial_state(model: URArmModel, t0: float = 0.0) -> StreamedServoState:
    return servo_initial_state(model.servo, t0, model.q0)


def advance_arm(model: URArmModel, state: StreamedServoState, t: float, h: float, q_cmd, unlock: bool = False) -> None:
    """Advance the arm from t to t + h with the command q_cmd held (sampled at the RTDE ticks inside)."""
    a = np.asarray(q_cmd, dtype=float)
    q = a.tolist()
    if a.shape != (6,) or not all_finite(q):
        raise RuntimeError(f"{model.name}: q_cmd must be 6 finite values at t = {t:.6f} s, got {q}")
    advance_streamed_servo(model.servo, state, t, h, q, unlock)


def base_pose(model: URArmModel, rail_s: float = 0.0) -> np.ndarray:
    """The arm base in L: UR5e on the carriage at rail position s (the rail point (s, 0, 0)), UR10 fixed."""
    T = model.T_L_base0.copy()
    if model.on_rail:
        T[0, 3] += rail_s
    return T


def arm_values(model: URArmModel, state: StreamedServoState, rail_s: float = 0.0, rail_ds: float = 0.0,
               rail_dds: float = 0.0) -> list[tuple[str, Any]]:
    """arm_outputs as (port name, floats or tuple of floats) pairs, computed on floats (the adapter's per-step path).

    Flange F in the base: R_B_F = [x6, z6 x x6, z6], p_B_F = o6 (DH frame 6); in L: R_L_F = R_L_base R_B_F,
    p_L_F = R_L_base p_B_F + p_L_base; each frame X fixed on the flange: R_L_X = R_L_F R_F_X, p_L_X = R_L_F p_F_X +
    p_L_F, its origin's velocity and acceleration from the flange's (rigid_point with r = R_B_F p_F_X) turned into L
    plus the carriage's motion (UR5e)."""
    q, dq, ddq = state.x, state.v, state.acc
    (o, xs, zs), v, a, w, dw = flange_kinematics(model.kin, q, dq, ddq)
    x6, z6, o6 = xs[6], zs[6], o[6]
    y6 = (z6[1] * x6[2] - z6[2] * x6[1], z6[2] * x6[0] - z6[0] * x6[2], z6[0] * x6[1] - z6[1] * x6[0])
    R_BF = ((x6[0], y6[0], z6[0]), (x6[1], y6[1], z6[1]), (x6[2], y6[2], z6[2]))
    R_LB = model.R_L_base
    pb = model.p_L_base0
    if model.on_rail:
        pb = (pb[0] + rail_s, pb[1], pb[2])
        bv, ba = rail_ds, rail_dds
    else:
        bv = ba = 0.0
    R_LF = rot_mul(R_LB, R_BF)
    p = rot_vec(R_LB, o6)
    p_LF = (p[0] + pb[0], p[1] + pb[1], p[2] + pb[2])
    w_L, dw_L = rot_vec(R_LB, w), rot_vec(R_LB, dw)
    out: list[tuple[str, Any]] = [("q", tuple(q)), ("dq", tuple(dq)), ("ddq", tuple(ddq))]
    quat_F = None
    for names, R_FX, p_FX in model.frames:
        p = rot_vec(R_LF, p_FX)
        vp, ap = rigid_point(v, a, w, dw, rot_vec(R_BF, p_FX))
        vl, al = rot_vec(R_LB, vp), rot_vec(R_LB, ap)
        if R_FX is None:  # the flange's axes (flange, tcp): one quaternion
            if quat_F is None:
                quat_F = rot_to_quat(R_LF)
            quat = quat_F
        else:
            quat = rot_to_quat(rot_mul(R_LF, R_FX))
        out += ((names[0], (p[0] + p_LF[0], p[1] + p_LF[1], p[2] + p_LF[2])), (names[1], quat),
                (names[2], (vl[0] + bv, vl[1], vl[2]) + w_L), (names[3], (al[0] + ba, al[1], al[2]) + dw_L))
    stopped = state.stopped if model.servo.halt_on_fault else bool(state.step_fault)
    out.append(("protective_stop", bool(stopped)))
    out.append(("fault_code", int(state.fault if model.servo.halt_on_fault else state.step_fault)))
    out.append(("limited", bool(state.limited)))
    return out


def arm_outputs(model: URArmModel, state: StreamedServoState, rail_s: float = 0.0, rail_ds: float = 0.0,
                rail_dds: float = 0.0) -> dict[str, Any]:
    """Measured joints, speeds, accelerations; flange and TCP (UR10: mock-up and its fixture) pose, twist and
    acceleration in L; protective stop and fault code. Twists are [linear velocity of the frame origin, angular
    velocity], in L. Vectors as numpy arrays (arm_values gives the same numbers as floats)."""
    return {k: (np.array(v) if isinstance(v, tuple) else v) for k, v in arm_values(model, state, rail_s, rail_ds,
                                                                                  rail_dds)}


def tcp_in_lab(model: URArmModel, q, rail_s: float = 0.0) -> np.ndarray:
    """TCP pose in L of joints q (and rail position s for the UR5e), 4x4."""
    return base_pose(model, rail_s) @ ur_fk(model.kin, q) @ translation_z(model.tcp_offset)


def flange_target_in_base(model: URArmModel, T_L_F: np.ndarray, rail_s: float = 0.0) -> np.ndarray:
    """A flange pose in L seen from the arm base (for the inverse kinematics)."""
    return inverse(base_pose(model, rail_s)) @ T_L_F


FAULTS = {FAULT_RANGE: "joint command beyond the range (clamped)", FAULT_SPEED: "joint command faster than dq_max "
          "(rate-limited)", FAULT_LIMIT: "joint headed into the end of its range faster than it could stop"}

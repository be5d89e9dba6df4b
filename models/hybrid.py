"""Hybrid HIL lab mapping: simulated TCP/target poses -> rail and joint targets; measurements -> simulated frames."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from models.hil_coupling import (CouplingParams, CouplingState, impact_step, lead, lead_time, make_coupling,
                                 passivity_step, rail_for_ur5e)
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import cross, quaternion_to_rotation, rotation_to_quaternion
from models.target import fixture_by_id, load_fixtures
from models.ur_ik import (URKinematics, inverse, nearest_solution, pose, pose_from_xyzrpy, rpy_to_rotation,
                          translation_z, unwrap_near, ur_fk, ur_ik, ur_ik_nearest, ur_kinematics, wrist_point_xy)

# Frames. The simulation gives the chaser TCP E and the target fixture G relative to the chaser base B
# (T_B_G = T_H_B^-1 T_H_G). The lab holds a virtual chaser base B with the fixed orientation R_L_B (rpy_L_B) whose
# position keeps a weighted point of E and G at the lab anchor: per lab axis i,
#   p_L_B,i = anchor_L,i - w_i (R_L_B p_B_E)_i - (1 - w_i) (R_L_B p_B_G)_i      (w = anchor_weight)
# so that G_L = anchor + w (R (p_B_G - p_B_E)) and E_L = anchor + (1 - w) (R (p_B_E - p_B_G)). With w_x = 0 the
# fixture stays at x = anchor_x in front of the UR10 and the rail takes the whole along-rail separation; w_y, w_z
# share the rest of the relative motion between the arms. The UR5e TCP must be at T_L_B T_B_E and the mock-up
# fixture at T_L_B T_B_G, so the lab's relative pose TCP -> G is the simulated E -> G exactly, and gravity keeps
# its direction relative to B (R_L_B is constant).
# UR10: the flange target T_L_B T_B_G T_T_G^-1 T_F_T^-1 (fixture in the body, grasp transform), analytic IK, the
# branch nearest the previous command (at start: nearest q_ur10_ref).
# UR5e + rail (7 DOF for 6): the rail position s is the redundancy. Each call evaluates the cost
#   J(s) = w_shoulder / (m_sh^2 + eps) + w_elbow / (sin^2 q3 + eps) + w_wrist / (sin^2 q5 + eps)
#          + w_limits sum (q_i / q_max_i)^8 + w_travel ((s - L/2) / (L/2))^8
# of the UR5e IK (branch nearest the previous command) at the predicted s_c = s + v h and s_c +- redundancy_step,
# takes the Newton step to the parabola's minimum (at most redundancy_reach), and moves the rail towards it with
# speed (s* - s) / redundancy_time, limited to speed_margin of the rail's speed and acceleration, braking in time
# for the travel [rail_margin, L - rail_margin]. The UR5e IK at the new s then gives the joint targets, so the
# commanded lab pose is exact. At start the rail position comes from a grid search over the travel (or rail_s0).
# A joint target that would move faster than speed_margin dq_max is not passed on: the command moves at that
# speed towards it and the arm is flagged. No IK solution: the previous command is held; the UR5e is flagged as
# 3 (rail) when the pose is reachable with the carriage beside the wrist point but not from the commanded s,
# else 1. workspace_violation: 0 none, 1 UR5e, 2 UR10, 3 rail (first of UR5e, UR10, rail in that order);
# violation_mask: 1 UR5e, 2 UR10, 4 rail.
# Lab to sim: measured UR5e joints + rail and UR10 joints through forward kinematics give the lab TCP and fixture,
# hence T_E_G (the same in lab and simulation), and through the virtual base T_B_E, T_B_G; the fixture in H is
# T_H_B T_B_E(sim) T_E_G(meas). The Hex-E's compensated wrench at the TCP (TCP axes = E axes) acts on the chaser
# TCP: rotated by R_H_E into H; the target gets the opposite, moved to G.

LAB_ARMS_FILE = "lab_arms.json"
LAB_LAYOUT_FILE = "lab_layout.json"
DEVICES_FILE = "devices.json"
TARGET_FILE = "target_3u.json"
ARM_FIELDS = ("d", "a", "alpha", "q_min", "q_max", "dq_max", "ddq_max")
NONE, UR5E, UR10, RAIL = 0, 1, 2, 3
UNIT_WEIGHTS = (1.0,) * 6  # nearest branch by the plain squared joint distance
MASK = {UR5E: 1, UR10: 2, RAIL: 4}
# lab_fault bits (interfaces/lab_mapping.py): the lab no longer replays the simulation
FAULT_UR5E_STOP, FAULT_UR10_STOP, FAULT_WORKSPACE, FAULT_OVERLOAD = 1, 2, 4, 8


def lab_fault(ur5e_stop: bool, ur10_stop: bool, workspace_violation: int, overload: bool) -> int:
    """The lab_fault bits of one mapping call: protective stops, a workspace violation, the F/T overload."""
    return ((FAULT_UR5E_STOP if ur5e_stop else 0) | (FAULT_UR10_STOP if ur10_stop else 0)
            | (FAULT_WORKSPACE if workspace_violation else 0) | (FAULT_OVERLOAD if overload else 0))


@dataclass(frozen=True, eq=False)
class LabMappingModel:
    ur5e: URKinematics
    ur10: URKinematics
    T_C_U5: np.ndarray        # UR5e base relative to the rail point (s, 0, 0)
    T_L_U10: np.ndarray
    tcp5: float
    T_F10_T: np.ndarray       # mock-up body in the UR10 flange
    T_T_G: np.ndarray         # the fixture in the body
    R_L_B: np.ndarray
    anchor_L: np.ndarray      # m, the lab point the weighted E/G point is kept at
    anchor_weight: np.ndarray  # 1, per lab axis: weight of E (G gets 1 - w)
    rail_length: float
    rail_v: float             # speed_margin * rail speed limit
    rail_a: float             # speed_margin * rail acceleration limit
    rail_margin: float
    speed_margin: float
    w: tuple[float, float, float, float, float]   # shoulder, elbow, wrist, limits, travel
    w_ref: float
    eps: float
    tau: float
    fd_step: float
    reach: float
    rail_s0: float
    grid: int
    q5_ref: tuple[float, ...]
    q10_ref: tuple[float, ...]
    force_deadband: float = 0.0   # N: measured contact forces below this are not passed to the simulation
    torque_deadband: float = 0.0  # N m: likewise for the torques
    coupling: CouplingParams = field(default=None)  # delay compensation (models/hil_coupling.py)
    # derived constants of the UR5e-on-rail inverse: flange p in the UR5e base = R_c^T (p_L - s e_x - p_c)
    Rc_T: np.ndarray = field(default=None)
    dpds: tuple[float, float, float] = field(default=None)
    # constant transforms of lab_targets, computed once: T_T_G^-1, T_F10_T^-1, Tz(-tcp5), 1 - anchor_weight
    T_G_T: np.ndarray = field(init=False, default=None)
    T_T_F10: np.ndarray = field(init=False, default=None)
    T_E_F5: np.ndarray = field(init=False, default=None)
    anchor_weight_G: np.ndarray = field(init=False, default=None)

    def __post_init__(self):
        object.__setattr__(self, "T_G_T", inverse(self.T_T_G))
        object.__setattr__(self, "T_T_F10", inverse(self.T_F10_T))
        object.__setattr__(self, "T_E_F5", translation_z(-self.tcp5))
        object.__setattr__(self, "anchor_weight_G", 1.0 - self.anchor_weight)


def default_lab_mapping_parameters() -> dict[str, Any]:
    """Parameter name -> default: arms (ur5e_*, ur10_*) from lab_arms.json, placements and rail from
    lab_layout.json, tool, grasp and rail acceleration from devices.json, the rest from its lab_mapping set."""
    arms = load_parameter_set(LAB_ARMS_FILE)
    p: dict[str, Any] = {}
    for arm in ("ur5e", "ur10"):
        for k in ARM_FIELDS:
            p[f"{arm}_{k}"] = arms[arm][k]["value"]
    layout = values(load_parameter_set(LAB_LAYOUT_FILE))
    dev = load_parameter_set(DEVICES_FILE)
    p.update({"ur5e_mount_on_carriage": layout["ur5e_mount_on_carriage"], "ur10_base_L": layout["ur10_base_L"],
              "rail_length": layout["rail_length"], "rail_speed_max": layout["rail_speed_max"],
              "rail_a_max": dev["rail"]["a_max"]["value"], "ur5e_tcp_offset": dev["ur5e"]["tcp_offset"]["value"],
              "ur10_grasp_F_T": dev["ur10"]["grasp_F_T"]["value"]})
    p.update(values(dev["lab_mapping"]))
    return p


def _non_negative(name: str, value: Any) -> float:
    v = float(np.asarray(value, float).reshape(-1)[0])
    if not math.isfinite(v) or v < 0.0:
        raise InvalidParameter(name, f"must be >= 0, got {value!r}")
    return v


def make_lab_mapping(params: Mapping[str, Any] | None = None) -> LabMappingModel:
    p = default_lab_mapping_parameters()
    p.update(params or {})
    k5 = ur_kinematics("ur5e", *(p[f"ur5e_{k}"] for k in ARM_FIELDS), prefix="ur5e_")
    k10 = ur_kinematics("ur10", *(p[f"ur10_{k}"] for k in ARM_FIELDS), prefix="ur10_")
    fx = fixture_by_id(load_fixtures(load_parameter_set(TARGET_FILE)), p["fixture"])
    margin = float(p["rail_margin"])
    L = positive("rail_length", p["rail_length"])
    if not 0.0 <= margin < L / 2:
        raise InvalidParameter("rail_margin", f"must lie in [0, L/2), got {margin}")
    sm = positive("speed_margin", p["speed_margin"])
    if sm > 1.0:
        raise InvalidParameter("speed_margin", f"must be <= 1, got {sm}")
    weights = []
    for n in ("w_shoulder", "w_elbow", "w_wrist", "w_limits", "w_travel", "w_ref"):
        v = float(p[n])
        if not math.isfinite(v) or v < 0.0:
            raise InvalidParameter(n, f"must be >= 0, got {v}")
        weights.append(v)
    s0 = float(p["rail_s0"])
    if s0 >= 0.0 and not margin <= s0 <= L - margin:
        raise InvalidParameter("rail_s0", f"must be < 0 (search) or in [{margin}, {L - margin}] m, got {s0}")
    grid = int(p["start_grid"])
    if grid < 2:
        raise InvalidParameter("start_grid", f"must be >= 2, got {grid}")
    weight = real_vector("anchor_weight", p["anchor_weight"], 3)
    if np.any(weight < 0.0) or np.any(weight > 1.0):
        raise InvalidParameter("anchor_weight", f"each weight must lie in [0, 1], got {weight.tolist()}")
    tcp = float(p["ur5e_tcp_offset"])
    if not math.isfinite(tcp) or tcp < 0.0:
        raise InvalidParameter("ur5e_tcp_offset", f"must be >= 0, got {tcp}")
    T_C_U5 = pose_from_xyzrpy(real_vector("ur5e_mount_on_carriage", p["ur5e_mount_on_carriage"], 6))
    Rc_T = T_C_U5[:3, :3].T.copy()
    q5r = real_vector("q_ur5e_ref", p["q_ur5e_ref"], 6)
    q10r = real_vector("q_ur10_ref", p["q_ur10_ref"], 6)
    return LabMappingModel(
        ur5e=k5, ur10=k10, T_C_U5=T_C_U5,
        T_L_U10=pose_from_xyzrpy(real_vector("ur10_base_L", p["ur10_base_L"], 6)), tcp5=tcp,
        T_F10_T=pose_from_xyzrpy(real_vector("ur10_grasp_F_T", p["ur10_grasp_F_T"], 6)),
        T_T_G=pose(quaternion_to_rotation(fx.quat_T_G), fx.p_T_G),
        R_L_B=rpy_to_rotation(real_vector("rpy_L_B", p["rpy_L_B"], 3)),
        anchor_L=real_vector("anchor_L", p["anchor_L"], 3), anchor_weight=weight,
        rail_length=L, rail_v=sm * positive("rail_speed_max", p["rail_speed_max"]),
        rail_a=sm * positive("rail_a_max", p["rail_a_max"]), rail_margin=margin, speed_margin=sm,
        w=tuple(weights[:5]), w_ref=weights[5], eps=positive("sing_eps", p["sing_eps"]),
        tau=positive("redundancy_time", p["redundancy_time"]), fd_step=positive("redundancy_step", p["redundancy_step"]),
        reach=positive("redundancy_reach", p["redundancy_reach"]), rail_s0=s0, grid=grid,
        q5_ref=tuple(q5r.tolist()), q10_ref=tuple(q10r.tolist()),
        force_deadband=_non_negative("force_deadband", p["force_deadband"]),
        torque_deadband=_non_negative("torque_deadband", p["torque_deadband"]), coupling=make_coupling(p), Rc_T=Rc_T,
        dpds=tuple((-Rc_T[:, 0]).tolist()))


@dataclass
class LabMappingState:
    """The last commands (rail position and speed, joints) and the current virtual base."""

    started: bool = False
    s: float = 0.0
    v: float = 0.0
    q5: list = field(default_factory=lambda: [0.0] * 6)
    q10: list = field(default_factory=lambda: [0.0] * 6)
    p_L_B: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    coupling: CouplingState = field(default_factory=CouplingState)

    def to_json(self) -> dict:
        return {"started": self.started, "s": self.s, "v": self.v, "q5": list(self.q5), "q10": list(self.q10),
                "p_L_B": list(self.p_L_B), "coupling": self.coupling.to_json()}

    @classmethod
    def from_json(cls, d: dict) -> "LabMappingState":
        return cls(bool(d["started"]), float(d["s"]), float(d["v"]), [float(x) for x in d["q5"]],
                   [float(x) for x in d["q10"]], [float(x) for x in d["p_L_B"]],
                   CouplingState.from_json(d["coupling"]))


# ------------------------------------------------------------------------------------------------- helpers

def _pose_of(p, quat, name: str) -> np.ndarray:
    """pose(quaternion_to_rotation(unit_quaternion(name, quat)), p), the same floats, without the numpy calls per
    element: the norm is np.linalg.norm's own sqrt(q . q), the rotation the same expressions on floats; a quaternion
    that unit_quaternion refuses goes through it for its error."""
    q = np.array(quat, dtype=float).reshape(-1)
    if q.shape == (4,):
        nq = math.sqrt(q.dot(q))
        if 1e-6 <= nq < math.inf:
            x, y, z, w = (q / nq).tolist()
            px, py, pz = np.asarray(p, float).reshape(-1).tolist()
            return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), px],
                             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), py],
                             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), pz],
                             [0.0, 0.0, 0.0, 1.0]])
    return pose(quaternion_to_rotation(unit_quaternion(name, quat)), np.asarray(p, float))


def virtual_base(model: LabMappingModel, p_B_E: np.ndarray, p_B_G: np.ndarray) -> np.ndarray:
    """T_L_B: the virtual chaser base in the lab for the current TCP and fixture positions in B."""
    m = model.anchor_weight * (model.R_L_B @ p_B_E) + model.anchor_weight_G * (model.R_L_B @ p_B_G)
    return pose(model.R_L_B, model.anchor_L - m)


def lab_targets(model: LabMappingModel, T_B_E: np.ndarray, T_B_G: np.ndarray) -> tuple[np.ndarray, ...]:
    """(T_L_B, T_L_E, T_L_G, T_L_T, T_L_F5, T_L_F10): virtual base, UR5e TCP, fixture, mock-up body, flanges."""
    T_L_B = virtual_base(model, T_B_E[:3, 3], T_B_G[:3, 3])
    T_L_E = T_L_B @ T_B_E
    T_L_G = T_L_B @ T_B_G
    T_L_T = T_L_G @ model.T_G_T
    return T_L_B, T_L_E, T_L_G, T_L_T, T_L_E @ model.T_E_F5, T_L_T @ model.T_T_F10


def ur5e_base(model: LabMappingModel, s: float) -> np.ndarray:
    T = model.T_C_U5.copy()
    T[0, 3] += s
    return T


def _flange_in_ur5e_base(model: LabMappingModel, R_b: list, p0: tuple, s: float) -> list:
    """T_U5_F as nested lists for a rail position s (R_b, p0 precomputed for the flange target)."""
    d = model.dpds
    return [[R_b[0][0], R_b[0][1], R_b[0][2], p0[0] + s * d[0]],
            [R_b[1][0], R_b[1][1], R_b[1][2], p0[1] + s * d[1]],
            [R_b[2][0], R_b[2][1], R_b[2][2], p0[2] + s * d[2]]]


def arm_cost(model: LabMappingModel, kin: URKinematics, q) -> float:
    """Singularity and joint-range terms of the redundancy cost."""
    ox, oy = wrist_point_xy(kin, q)  # ur_frames(kin, q)[0][5][:2], the same floats
    reach = abs(kin.a[1]) + abs(kin.a[2])
    sh = (ox ** 2 + oy ** 2 - kin.d[3] ** 2) / (reach * reach)
    s3, s5 = math.sin(q[2]), math.sin(q[4])
    w = model.w
    lim = 0.0
    for x, hi, lo in zip(q, kin.q_max, kin.q_min):
        r = x / (hi if x >= 0.0 else -lo)
        r2 = r * r
        lim += r2 * r2 * r2 * r2
    return w[0] / (sh * sh + model.eps) + w[1] / (s3 * s3 + model.eps) + w[2] / (s5 * s5 + model.eps) + w[3] * lim


def travel_cost(model: LabMappingModel, s: float) -> float:
    half = 0.5 * model.rail_length
    r = (s - half) / half
    r2 = r * r
    return model.w[4] * r2 * r2 * r2 * r2


def _ur5e_at(model: LabMappingModel, R_b, p0, s: float, q_ref) -> tuple[tuple | None, float]:
    """The UR5e IK branch nearest q_ref with the carriage at s, and its cost (inf if none)."""
    # nearest_solution(ur_ik(...), q_ref, ...) without solving the branches that cannot be the nearest (same floats)
    k = model.ur5e
    q, _ = ur_ik_nearest(k, _flange_in_ur5e_base(model, R_b, p0, s), q_ref, k.q_min, k.q_max, UNIT_WEIGHTS, q_ref[5])
    if q is None:
        return None, math.inf
    return q, arm_cost(model, model.ur5e, q) + travel_cost(model, s)


def _start_search(model: LabMappingModel, R_b, p0) -> tuple[float, tuple | None]:
    """Rail position and UR5e branch at start: over the grid (or rail_s0), every branch, least cost + w_ref
    |q - q_ref|^2."""
    lo, hi = model.rail_margin, model.rail_length - model.rail_margin
    grid = [model.rail_s0] if model.rail_s0 >= 0.0 else [lo + (hi - lo) * i / (model.grid - 1) for i in range(model.grid)]
    best = (math.inf, grid[0], None)
    for s in grid:
        for sol in ur_ik(model.ur5e, _flange_in_ur5e_base(model, R_b, p0, s), model.q5_ref[5]):
            if sol is None:
                continue
            q = unwrap_near(sol, model.q5_ref, model.ur5e.q_min, model.ur5e.q_max)
            if q is None:
                continue
            c = arm_cost(model, model.ur5e, q) + travel_cost(model, s) + model.w_ref * sum(
                (a - b) ** 2 for a, b in zip(q, model.q5_ref))
            if c < best[0]:
                best = (c, s, q)
    return best[1], best[2]


def _rate_limit(q_new, q_old, dq_max, h: float, margin: float) -> tuple[list, bool]:
    """Move q_old towards q_new by at most margin dq_max h per joint; (q, whether it was limited)."""
    out, limited = [], False
    for a, b, vm in zip(q_new, q_old, dq_max):
        step = margin * vm * h
        d = a - b
        if abs(d) > step:
            limited = True
            a = b + math.copysign(step, d)
        out.append(a)
    return out, limited


def _rail_motion(model: LabMappingModel, s: float, v: float, s_star: float, h: float) -> tuple[float, float]:
    """The next rail command towards s_star: speed (s* - s) / tau within speed, acceleration and braking limits."""
    lo, hi = model.rail_margin, model.rail_length - model.rail_margin
    v_des = (s_star - s) / model.tau
    # brake in time for the end of travel and for the goal itself
    for dist, sgn in ((hi - s, 1.0), (s - lo, -1.0)):
        vb = math.sqrt(2.0 * model.rail_a * max(dist, 0.0))
        if sgn * v_des > vb:
            v_des = sgn * vb
    v_des = max(-model.rail_v, min(model.rail_v, v_des))
    dv = model.rail_a * h
    v_new = max(v - dv, min(v + dv, v_des))
    s_new = s + v_new * h
    if s_new > hi or s_new < lo:
        s_new = min(hi, max(lo, s_new))
        v_new = (s_new - s) / h
    return s_new, v_new


# ------------------------------------------------------------------------------------------------- sim to lab

@dataclass
class SimToLab:
    rail_s_cmd: float
    q_ur5e_cmd: list
    q_ur10_cmd: list
    workspace_violation: int
    violation_mask: int
    T_L_B: np.ndarray
    T_L_E: np.ndarray
    T_L_T: np.ndarray


def sim_to_lab(model: LabMappingModel, state: LabMappingState, h: float, p_B_E, quat_B_E, p_H_B, quat_H_B,
               p_H_G, quat_H_G, rail_s_meas: float | None = None,
               command_delay: tuple[float, float] = (0.0, 0.0)) -> SimToLab:
    """Rail and joint targets reproducing the simulated E -> G relative pose; updates `state` (the commands).
    With the coupling's predictor on, the UR5e is solved for the measured carriage (rail_s_meas, predicted) and the
    joint targets go out lead_* ahead (models/hil_coupling.py)."""
    cp, cs = model.coupling, state.coupling
    s_pred = None
    if rail_s_meas is not None and math.isfinite(float(rail_s_meas)):
        s_pred = rail_for_ur5e(lead_time(cp.lead_ur5e, command_delay[0], h), cs, float(rail_s_meas), h)
    q5_prev, q10_prev, started = list(state.q5), list(state.q10), state.started
    T_B_E = _pose_of(p_B_E, quat_B_E, "quat_B_E")
    T_H_B = _pose_of(p_H_B, quat_H_B, "quat_H_B")
    T_H_G = _pose_of(p_H_G, quat_H_G, "quat_H_G")
    if not (np.all(np.isfinite(T_B_E)) and np.all(np.isfinite(T_H_B)) and np.all(np.isfinite(T_H_G))):
        raise RuntimeError("LabMapping: simulated poses are not finite")
    T_B_G = inverse(T_H_B) @ T_H_G
    T_L_B, T_L_E, _, T_L_T, T_L_F5, T_L_F10 = lab_targets(model, T_B_E, T_B_G)
    violation = 0
    # UR10
    T10 = (inverse(model.T_L_U10) @ T_L_F10).tolist()
    k10 = model.ur10
    ref10 = state.q10 if state.started else model.q10_ref
    q10, _ = ur_ik_nearest(k10, T10, ref10, k10.q_min, k10.q_max, q6_singular=ref10[5])  # = nearest_solution(ur_ik)
    if q10 is None:
        violation |= MASK[UR10]
        q10 = list(state.q10) if state.started else list(model.q10_ref)
    elif state.started:
        q10, lim = _rate_limit(q10, state.q10, k10.dq_max, h, model.speed_margin)
        violation |= MASK[UR10] if lim else 0
    # UR5e + rail
    R_b = (model.Rc_T @ T_L_F5[:3, :3]).tolist()
    p0 = tuple((model.Rc_T @ (T_L_F5[:3, 3] - model.T_C_U5[:3, 3])).tolist())
    if not state.started:
        s_new, q5 = _start_search(model, R_b, p0)
        v_new = 0.0
        if q5 is None:
            violation |= _ur5e_failure(model, R_b, p0, T_L_F5, model.q5_ref)
            q5 = list(model.q5_ref)
    else:
        lo, hi = model.rail_margin, model.rail_length - model.rail_margin
        s_c = min(hi, max(lo, state.s + state.v * h))
        dlt = model.fd_step
        qs = [_ur5e_at(model, R_b, p0, x, state.q5) for x in (s_c - dlt, s_c, s_c + dlt)]
        J = [c for _, c in qs]
        if all(math.isfinite(c) for c in J):
            g = (J[2] - J[0]) / (2.0 * dlt)
            curv = (J[2] - 2.0 * J[1] + J[0]) / (dlt * dlt)
            step = -g / curv if curv > 0.0 else -math.copysign(model.reach, g)
            s_star = s_c + max(-model.reach, min(model.reach, step))
        elif any(math.isfinite(c) for c in J):
            s_star = s_c + model.reach * (min(range(3), key=lambda i: J[i]) - 1)
        else:
            s_star = _aligned_rail_position(model, T_L_F5)
        s_new, v_new = _rail_motion(model, state.s, state.v, s_star, h)
        s_ik = s_pred if (cp.predictor and s_pred is not None) else s_new
        q5, _ = _ur5e_at(model, R_b, p0, s_ik, state.q5)
        if q5 is None:
            violation |= _ur5e_failure(model, R_b, p0, T_L_F5, state.q5)
            q5 = list(state.q5)
        else:
            q5, lim = _rate_limit(q5, state.q5, model.ur5e.dq_max, h, model.speed_margin)
            violation |= MASK[UR5E] if lim else 0
    state.started = True
    state.s, state.v, state.q5, state.q10 = float(s_new), float(v_new), list(q5), list(q10)
    state.p_L_B = T_L_B[:3, 3].tolist()
    out5, out10 = list(q5), list(q10)
    if cp.predictor and started and cs.q5_prev is not None:
        # lead each arm by its delay, within the same speed margin as the targets (the lead is no violation)
        out5, _ = _rate_limit(lead(q5, q5_prev, h, lead_time(cp.lead_ur5e, command_delay[0], h)), cs.q5_prev,
                              model.ur5e.dq_max, h, model.speed_margin)
        out10, _ = _rate_limit(lead(q10, q10_prev, h, lead_time(cp.lead_ur10, command_delay[1], h)), cs.q10_prev,
                               model.ur10.dq_max, h, model.speed_margin)
    cs.q5_prev, cs.q10_prev = out5, out10
    code = NONE
    for c in (UR5E, UR10, RAIL):
        if violation & MASK[c]:
            code = c
            break
    return SimToLab(state.s, out5, out10, code, violation, T_L_B, T_L_E, T_L_T)


def _ur5e_failure(model: LabMappingModel, R_b, p0, T_L_F5: np.ndarray, q_ref) -> int:
    """Why the UR5e cannot take its target: MASK[RAIL] when it could from the carriage beside the wrist point
    (the rail's travel or its speed is short), else MASK[UR5E] (beyond the arm's reach from anywhere on the rail)."""
    s_al = _aligned_rail_position(model, T_L_F5)
    q, _ = nearest_solution(ur_ik(model.ur5e, _flange_in_ur5e_base(model, R_b, p0, s_al), q_ref[5]), q_ref,
                            model.ur5e.q_min, model.ur5e.q_max)
    return MASK[RAIL] if q is not None else MASK[UR5E]


def _aligned_rail_position(model: LabMappingModel, T_L_F5: np.ndarray) -> float:
    """The rail position that puts the UR5e base beside the wrist point (o5) along x_L: the best for reach."""
    d6 = model.ur5e.d[5]
    o5 = T_L_F5[:3, 3] - d6 * T_L_F5[:3, 2]
    return float(o5[0] - model.T_C_U5[0, 3])


# ------------------------------------------------------------------------------------------------- lab to sim

def lab_poses(model: LabMappingModel, q5, q10, s: float) -> tuple[np.ndarray, np.ndarray]:
    """(T_L_E, T_L_G): the lab TCP and the mock-up fixture from joints and rail position."""
    T_L_E = ur5e_base(model, s) @ ur_fk(model.ur5e, q5) @ translation_z(model.tcp5)
    T_L_G = model.T_L_U10 @ ur_fk(model.ur10, q10) @ model.T_F10_T @ model.T_T_G
    return T_L_E, T_L_G


def lab_to_sim(model: LabMappingModel, state: LabMappingState, q5, q10, s: float, wrench_tcp, p_B_E, quat_B_E,
               p_H_B, quat_H_B, p_H_G, quat_H_G, h: float = 0.0, grasped: bool = False) -> dict[str, Any]:
    """Measured relative pose (E -> G, B -> E, B -> G, H -> G), the contact wrenches on the chaser TCP (about E)
    and on the target (about G), both in H, and how far the measured E -> G is from the simulated one."""
    q5, q10 = [float(x) for x in q5], [float(x) for x in q10]
    w = np.asarray(wrench_tcp, float)
    if not (np.all(np.isfinite(q5)) and np.all(np.isfinite(q10)) and math.isfinite(s) and np.all(np.isfinite(w))):
        raise RuntimeError("LabMapping: measured joints, rail or wrench not finite")
    T_L_E, T_L_G = lab_poses(model, q5, q10, s)
    T_E_G = inverse(T_L_E) @ T_L_G
    T_L_B = pose(model.R_L_B, state.p_L_B)
    T_B_L = inverse(T_L_B)
    T_B_Em = T_B_L @ T_L_E
    T_B_Gm = T_B_L @ T_L_G
    T_B_E = _pose_of(p_B_E, quat_B_E, "quat_B_E")
    T_H_B = _pose_of(p_H_B, quat_H_B, "quat_H_B")
    T_H_E = T_H_B @ T_B_E
    T_H_Gm = T_H_E @ T_E_G
    R_H_E = T_H_E[:3, :3]
    # the sensor's noise floor is not a contact: below the deadbands nothing goes to the simulation, unless the lab
    # gripper holds the mock-up (then every reading is the grasp's, and a deadband would be slack in the grasp)
    fb, tb = (0.0, 0.0) if grasped else (model.force_deadband, model.torque_deadband)
    w_port = np.concatenate((w[:3] if np.linalg.norm(w[:3]) >= fb else np.zeros(3),
                             w[3:] if np.linalg.norm(w[3:]) >= tb else np.zeros(3)))
    T_E_G_sim = inverse(T_H_E) @ _pose_of(p_H_G, quat_H_G, "quat_H_G")
    cs = state.coupling
    w_app = passivity_step(model.coupling, cs, h, T_E_G_sim, T_E_G, w_port)
    impact_step(cs, w_port, h, grasped)
    f, tau = R_H_E @ w_app[:3], R_H_E @ w_app[3:]
    r_EG = R_H_E @ T_E_G[:3, 3]
    dp, dth = relative_pose_error(T_E_G_sim, T_E_G)
    return {"p_E_G_meas": T_E_G[:3, 3].copy(), "quat_E_G_meas": rotation_to_quaternion(T_E_G[:3, :3]),
            "p_B_E_meas": T_B_Em[:3, 3].copy(), "quat_B_E_meas": rotation_to_quaternion(T_B_Em[:3, :3]),
            "p_B_G_meas": T_B_Gm[:3, 3].copy(), "quat_B_G_meas": rotation_to_quaternion(T_B_Gm[:3, :3]),
            "p_H_G_meas": T_H_Gm[:3, 3].copy(), "quat_H_G_meas": rotation_to_quaternion(T_H_Gm[:3, :3]),
            "wrench_E_meas": np.concatenate((f, tau)),
            "wrench_T_meas": np.concatenate((-f, -tau + cross(r_EG, f))),
            "rel_pos_error": dp, "rel_rot_error": dth, "energy_lab_in": cs.e_lab, "energy_sim_out": cs.w_sim,
            "energy_injected": cs.e_lab - cs.w_sim, "energy_pc": cs.e_pc, "impacts": cs.impacts, "cor": cs.cor}


def relative_pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position distance m, rotation angle rad) between two poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    s = 0.5 * math.sqrt((R[2, 1] - R[1, 2]) ** 2 + (R[0, 2] - R[2, 0]) ** 2 + (R[1, 0] - R[0, 1]) ** 2)
    return dp, float(math.atan2(s, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))  # accurate near 0 and pi too

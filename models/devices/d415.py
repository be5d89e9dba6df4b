"""RealSense D415 on the UR5e: mock-up pose estimate with view limits, d^2 depth noise, latency and dropouts."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from models.devices import floats as fl
from models.devices.noise import make_rng, rng_state, set_rng_state
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion
from models.ur_ik import pose, pose_from_xyzrpy

# Camera frame C (RealSense optical convention): z along the optical axis, x right, y down; mounted on the UR5e
# flange at mount_F_C. At every frame (fps, captured at t0 + k / fps) the mock-up body origin in C,
# p = (x, y, z), is seen when range_min <= z <= range_max, |x| <= z tan(hfov/2) and |y| <= z tan(vfov/2);
# otherwise the frame gives no estimate (out_of_view). A seen frame is dropped with probability dropout_prob.
# Otherwise the estimate is p + (k_lat z n1, k_lat z n2, k_z z^2 n3) and exp([k_rot z^2 n]) R_C_T (n ~ N(0, 1)),
# published latency_s after capture. Between frames, and for frames without an estimate, the last estimate is
# held and `valid` is false. Every frame draws 1 uniform and 6 normals, whatever its outcome.

DEVICES_FILE = "devices.json"
NO_FRAME, SEEN, OUT_OF_VIEW, DROPPED = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class D415Model:
    fps: float
    latency: float
    tan_h: float            # tan(hfov / 2)
    tan_v: float            # tan(vfov / 2)
    range_min: float
    range_max: float
    depth_noise_k: float    # 1/m
    lateral_noise_k: float  # 1
    rot_noise_k: float      # rad/m^2
    dropout_prob: float
    T_F_C: np.ndarray
    seed: int


def default_d415_parameters() -> dict[str, Any]:
    return values(load_parameter_set(DEVICES_FILE)["d415"])


def make_d415(params: Mapping[str, Any] | None = None) -> D415Model:
    p = default_d415_parameters()
    p.update(params or {})
    hf, vf = positive("hfov", p["hfov"]), positive("vfov", p["vfov"])
    for n, v in (("hfov", hf), ("vfov", vf)):
        if v >= math.pi:
            raise InvalidParameter(n, f"field of view must be < pi rad, got {v}")
    rmin, rmax = positive("range_min", p["range_min"]), positive("range_max", p["range_max"])
    if rmin >= rmax:
        raise InvalidParameter("range_max", f"must exceed range_min ({rmin} m), got {rmax}")
    drop = float(p["dropout_prob"])
    if not 0.0 <= drop <= 1.0:
        raise InvalidParameter("dropout_prob", f"must lie in [0, 1], got {drop}")
    lat = float(p["latency_s"])
    if not math.isfinite(lat) or lat < 0.0:
        raise InvalidParameter("latency_s", f"must be >= 0, got {lat}")
    ks = []
    for n in ("depth_noise_k", "lateral_noise_k", "rot_noise_k"):
        k = float(p[n])
        if not math.isfinite(k) or k < 0.0:
            raise InvalidParameter(n, f"must be >= 0, got {k}")
        ks.append(k)
    make_rng(p["seed"])
    return D415Model(positive("fps", p["fps"]), lat, math.tan(hf / 2), math.tan(vf / 2), rmin, rmax, *ks, drop,
                     pose_from_xyzrpy(real_vector("mount_F_C", p["mount_F_C"], 6)), int(p["seed"]))


def in_view(model: D415Model, p_C_T: np.ndarray) -> bool:
    """Whether a point in C lies inside the depth frustum (field of view and range)."""
    x, y, z = p_C_T
    return model.range_min <= z <= model.range_max and abs(x) <= z * model.tan_h and abs(y) <= z * model.tan_v


def rotation_exp(r: np.ndarray) -> np.ndarray:
    """Rodrigues: exp([r]x)."""
    th = float(np.linalg.norm(r))
    if th < 1e-15:
        return np.eye(3)
    k = r / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)


def capture(model: D415Model, T_L_C: np.ndarray, T_L_T: np.ndarray, u: float, n: np.ndarray):
    """One frame from the true poses and its random draws: (status, p_C_T_est, R_C_T_est)."""
    T_C_T = np.linalg.solve(T_L_C, T_L_T)
    p, R = T_C_T[:3, 3], T_C_T[:3, :3]
    if not in_view(model, p):
        return OUT_OF_VIEW, None, None
    if u < model.dropout_prob:
        return DROPPED, None, None
    z = p[2]
    sl, sz, sr = model.lateral_noise_k * z, model.depth_noise_k * z * z, model.rot_noise_k * z * z
    p_est = p + np.array([sl * n[0], sl * n[1], sz * n[2]])
    R_est = rotation_exp(sr * n[3:6]) @ R
    return SEEN, p_est, R_est


@dataclass
class D415State:
    t0: float
    k_next: int = 0
    fifo: list = None                   # [[t_pub, t_capture, status, p_C, quat_C, p_L, quat_L], ...]
    status: int = NO_FRAME              # of the last published frame
    p_C: np.ndarray = None
    quat_C: np.ndarray = None
    p_L: np.ndarray = None
    quat_L: np.ndarray = None
    t_capture: float | None = None      # of the held estimate
    rng: Any = None

    def to_json(self) -> dict:
        return {"t0": self.t0, "k_next": self.k_next, "fifo": self.fifo, "status": self.status,
                "p_C": self.p_C.tolist(), "quat_C": self.quat_C.tolist(), "p_L": self.p_L.tolist(),
                "quat_L": self.quat_L.tolist(), "t_capture": self.t_capture, "rng": rng_state(self.rng)}

    def load_json(self, d: dict) -> None:
        self.t0, self.k_next, self.status = float(d["t0"]), int(d["k_next"]), int(d["status"])
        self.fifo = [list(e) for e in d["fifo"]]
        for k in ("p_C", "quat_C", "p_L", "quat_L"):
            setattr(self, k, np.array(d[k], float))
        self.t_capture = d["t_capture"]
        set_rng_state(self.rng, d["rng"])


def initial_state(model: D415Model, t0: float = 0.0) -> D415State:
    return D415State(t0=float(t0), fifo=[], p_C=np.zeros(3), quat_C=np.array([0.0, 0.0, 0.0, 1.0]), p_L=np.zeros(3),
                     quat_L=np.array([0.0, 0.0, 0.0, 1.0]), rng=make_rng(model.seed))


def advance_d415(model: D415Model, s: D415State, t: float, h: float, p_L_flange, quat_L_flange, p_L_mockup,
                 quat_L_mockup) -> None:
    """Capture the frames due in [t, t + h) from the held input poses; publish those due by t + h.
    The poses are built only when a frame is due (at 30 fps, one step in 17); the inputs are checked at every step."""
    t_end = t + h
    fl.unit_quat("quat_L_flange", quat_L_flange)
    fl.unit_quat("quat_L_mockup", quat_L_mockup)
    if not fl.all_finite(np.asarray(p_L_flange, float).tolist(), np.asarray(p_L_mockup, float).tolist()):
        raise RuntimeError(f"D415: input poses not finite at t = {t:.6f} s")
    if s.t0 + s.k_next / model.fps < t_end - 1e-9:
        T_L_F = pose(quaternion_to_rotation(unit_quaternion("quat_L_flange", quat_L_flange)),
                     np.asarray(p_L_flange, float))
        T_L_T = pose(quaternion_to_rotation(unit_quaternion("quat_L_mockup", quat_L_mockup)),
                     np.asarray(p_L_mockup, float))
        T_L_C = T_L_F @ model.T_F_C
    while s.t0 + s.k_next / model.fps < t_end - 1e-9:
        tk = s.t0 + s.k_next / model.fps
        s.k_next += 1
        u = float(s.rng.random())
        n = s.rng.standard_normal(6)
        status, p_C, R_C = capture(model, T_L_C, T_L_T, u, n)
        if status == SEEN:
            T_L_Test = T_L_C @ pose(R_C, p_C)
            entry = [tk + model.latency, tk, status, p_C.tolist(), rotation_to_quaternion(R_C).tolist(),
                     T_L_Test[:3, 3].tolist(), rotation_to_quaternion(T_L_Test[:3, :3]).tolist()]
        else:
            entry = [tk + model.latency, tk, status, None, None, None, None]
        s.fifo.append(entry)
    while s.fifo and s.fifo[0][0] <= t_end + 1e-9:
        _, tk, status, p_C, q_C, p_L, q_L = s.fifo.pop(0)
        s.status = int(status)
        if status == SEEN:
            s.p_C, s.quat_C, s.p_L, s.quat_L = (np.array(v, float) for v in (p_C, q_C, p_L, q_L))
            s.t_capture = float(tk)


def d415_outputs(model: D415Model, s: D415State, t: float) -> dict[str, Any]:
    return {"p_C_T_est": s.p_C.copy(), "quat_C_T_est": s.quat_C.copy(), "p_L_T_est": s.p_L.copy(),
            "quat_L_T_est": s.quat_L.copy(), "valid": s.status == SEEN, "out_of_view": s.status == OUT_OF_VIEW,
            "dropped": s.status == DROPPED, "estimate_age": 0.0 if s.t_capture is None else float(t - s.t_capture)}


def d415_values(model: D415Model, s: D415State, t: float) -> list[tuple[str, Any]]:
    """d415_outputs as (port name, value) pairs (the adapter's per-step path)."""
    return [("p_C_T_est", s.p_C.tolist()), ("quat_C_T_est", s.quat_C.tolist()), ("p_L_T_est", s.p_L.tolist()),
            ("quat_L_T_est", s.quat_L.tolist()), ("valid", s.status == SEEN), ("out_of_view", s.status == OUT_OF_VIEW),
            ("dropped", s.status == DROPPED),
            ("estimate_age", 0.0 if s.t_capture is None else float(t - s.t_capture))]

"""ZED camera riding on the mock-up: IMU (noise, bias, walk, range) and visual 6-DOF tracking."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from models.devices import floats as fl
from models.devices.d415 import rotation_exp
from models.devices.noise import make_rng, rng_state, set_rng_state
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import cross, quaternion_to_rotation, rotation_to_quaternion
from models.ur_ik import pose_from_xyzrpy

# The ZED rides with the mock-up (frame Z at mount_T_Z in the body frame T). IMU samples at imu_rate_hz:
#   gyro  = clip(R_Z_L w + b_g + gyro_noise_std n,  +-gyro_range)
#   accel = clip(R_Z_L (a_Z - g_L) + b_a + accel_noise_std n, +-accel_range)   (at rest it reads +g upwards)
# with a_Z the acceleration of the IMU point from the body motion, g_L = (0, 0, -g), the biases starting at
# gyro_bias / accel_bias and walking by *_bias_walk sqrt(dt) N(0, 1) per sample. Visual tracking at image_rate_hz
# (LAB.md: up to 100 Hz, more is refused): the body pose in L with position noise pos_noise_std and orientation
# noise exp([rot_noise_std n]), published pose_latency_s after the image. Random draws per sample are fixed
# in number (12 per IMU sample, 6 per image).

DEVICES_FILE = "devices.json"


@dataclass(frozen=True, eq=False)
class ZEDModel:
    imu_rate: float
    image_rate: float
    latency: float
    gyro_noise: float
    accel_noise: float
    gyro_bias0: np.ndarray
    accel_bias0: np.ndarray
    gyro_walk: float
    accel_walk: float
    gyro_range: float
    accel_range: float
    pos_noise: float
    rot_noise: float
    T_T_Z: np.ndarray
    g: float
    seed: int
    # float forms for the per-step path: the mount's rotation (rows) and offset, the biases
    R_T_Z: tuple = field(init=False, default=None)
    p_T_Z: tuple = field(init=False, default=None)

    def __post_init__(self):
        object.__setattr__(self, "R_T_Z", fl.as_rot(self.T_T_Z))
        object.__setattr__(self, "p_T_Z", fl.as_vec(self.T_T_Z[:3, 3]))


def default_zed_parameters() -> dict[str, Any]:
    return values(load_parameter_set(DEVICES_FILE)["zed"])


def make_zed(params: Mapping[str, Any] | None = None) -> ZEDModel:
    p = default_zed_parameters()
    p.update(params or {})
    img = positive("image_rate_hz", p["image_rate_hz"])
    img_max = positive("image_rate_max_hz", p["image_rate_max_hz"])
    if img > img_max:
        raise InvalidParameter("image_rate_hz", f"the ZED gives images up to {img_max} Hz, got {img}")
    nonneg = {}
    for n in ("pose_latency_s", "gyro_noise_std", "accel_noise_std", "gyro_bias_walk", "accel_bias_walk",
              "pos_noise_std", "rot_noise_std"):
        v = float(p[n])
        if not math.isfinite(v) or v < 0.0:
            raise InvalidParameter(n, f"must be >= 0, got {v}")
        nonneg[n] = v
    make_rng(p["seed"])
    return ZEDModel(positive("imu_rate_hz", p["imu_rate_hz"]), img, nonneg["pose_latency_s"],
                    nonneg["gyro_noise_std"], nonneg["accel_noise_std"], real_vector("gyro_bias", p["gyro_bias"], 3),
                    real_vector("accel_bias", p["accel_bias"], 3), nonneg["gyro_bias_walk"],
                    nonneg["accel_bias_walk"], positive("gyro_range", p["gyro_range"]),
                    positive("accel_range", p["accel_range"]), nonneg["pos_noise_std"], nonneg["rot_noise_std"],
                    pose_from_xyzrpy(real_vector("mount_T_Z", p["mount_T_Z"], 6)), positive("gravity", p["gravity"]),
                    int(p["seed"]))


def imu_truth(model: ZEDModel, R_L_T: np.ndarray, v_L_T: np.ndarray, a_L_T: np.ndarray) -> tuple[np.ndarray,
                                                                                                np.ndarray]:
    """Noise-free (angular rate, specific force) in the IMU frame Z from the body's twist and acceleration in L."""
    w, dw = v_L_T[3:], a_L_T[3:]
    r = R_L_T @ model.T_T_Z[:3, 3]
    a_Z = a_L_T[:3] + cross(dw, r) + cross(w, cross(w, r))
    R_Z_L = (R_L_T @ model.T_T_Z[:3, :3]).T
    return R_Z_L @ w, R_Z_L @ (a_Z - np.array([0.0, 0.0, -model.g]))


@dataclass
class ZEDState:
    t0: float
    k_imu: int = 0
    k_img: int = 0
    b_g: np.ndarray = None
    b_a: np.ndarray = None
    gyro: np.ndarray = None
    accel: np.ndarray = None
    imu_saturated: bool = False
    fifo: list = None             # [[t_pub, t_capture, p, quat], ...]
    p_est: np.ndarray = None
    quat_est: np.ndarray = None
    pose_valid: bool = False
    t_capture: float | None = None
    rng: Any = None

    def to_json(self) -> dict:
        return {"t0": self.t0, "k_imu": self.k_imu, "k_img": self.k_img, "b_g": self.b_g.tolist(),
                "b_a": self.b_a.tolist(), "gyro": self.gyro.tolist(), "accel": self.accel.tolist(),
                "imu_saturated": self.imu_saturated, "fifo": self.fifo, "p_est": self.p_est.tolist(),
                "quat_est": self.quat_est.tolist(), "pose_valid": self.pose_valid, "t_capture": self.t_capture,
                "rng": rng_state(self.rng)}

    def load_json(self, d: dict) -> None:
        self.t0, self.k_imu, self.k_img = float(d["t0"]), int(d["k_imu"]), int(d["k_img"])
        for k in ("b_g", "b_a", "gyro", "accel", "p_est", "quat_est"):
            setattr(self, k, np.array(d[k], float))
        self.imu_saturated, self.pose_valid = bool(d["imu_saturated"]), bool(d["pose_valid"])
        self.fifo = [list(e) for e in d["fifo"]]
        self.t_capture = d["t_capture"]
        set_rng_state(self.rng, d["rng"])


def initial_state(model: ZEDModel, t0: float = 0.0) -> ZEDState:
    return ZEDState(t0=float(t0), b_g=model.gyro_bias0.copy(), b_a=model.accel_bias0.copy(), gyro=np.zeros(3),
                    accel=np.zeros(3), fifo=[], p_est=np.zeros(3), quat_est=np.array([0.0, 0.0, 0.0, 1.0]),
                    rng=make_rng(model.seed))


def _imu_truth_f(model: ZEDModel, R: fl.Rot, v: list, a: list) -> tuple[fl.Vec, fl.Vec]:
    """imu_truth on floats (R = R_L_T as rows)."""
    w, dw = v[3:6], a[3:6]
    r = fl.rot_vec(R, model.p_T_Z)
    c1, c2 = fl.cross(dw, r), fl.cross(w, fl.cross(w, r))
    a_Z = (a[0] + c1[0] + c2[0], a[1] + c1[1] + c2[1], a[2] + c1[2] + c2[2])
    R_LZ = fl.rot_mul(R, model.R_T_Z)
    return fl.rot_t_vec(R_LZ, w), fl.rot_t_vec(R_LZ, (a_Z[0] - 0.0, a_Z[1] - 0.0, a_Z[2] - -model.g))


def advance_zed(model: ZEDModel, s: ZEDState, t: float, h: float, p_L_T, quat_L_T, v_L_T, a_L_T) -> None:
    """IMU samples and images due in [t, t + h) from the held inputs; publish the poses due by t + h.

    On floats, element by element as the numpy form (_advance_zed_reference); the generator draws the same numbers
    in the same order (12 per IMU sample, then 6 per image), so the noise stream is unchanged."""
    t_end = t + h
    p = np.asarray(p_L_T, float).tolist()
    q = fl.unit_quat("quat_L_T", quat_L_T)
    v, a = np.asarray(v_L_T, float).tolist(), np.asarray(a_L_T, float).tolist()
    if not fl.all_finite(p, v, a):
        raise RuntimeError(f"ZED: inputs not finite at t = {t:.6f} s")
    R = None
    if s.t0 + s.k_imu / model.imu_rate < t_end - 1e-9:
        R = fl.quat_to_rot(q)
        wt, ft = _imu_truth_f(model, R, v, a)
        sq = math.sqrt(1.0 / model.imu_rate)
        wg, wa = model.gyro_walk * sq, model.accel_walk * sq
        gn, an, gr, ar = model.gyro_noise, model.accel_noise, model.gyro_range, model.accel_range
        b_g, b_a = s.b_g.tolist(), s.b_a.tolist()
        while s.t0 + s.k_imu / model.imu_rate < t_end - 1e-9:
            s.k_imu += 1
            n = s.rng.standard_normal(12).tolist()
            b_g = [b_g[i] + wg * n[6 + i] for i in range(3)]
            b_a = [b_a[i] + wa * n[9 + i] for i in range(3)]
            g = [wt[i] + b_g[i] + gn * n[i] for i in range(3)]
            f = [ft[i] + b_a[i] + an * n[3 + i] for i in range(3)]
            s.imu_saturated = any(abs(x) > gr for x in g) or any(abs(x) > ar for x in f)
            gyro = [min(max(x, -gr), gr) for x in g]
            accel = [min(max(x, -ar), ar) for x in f]
        s.b_g, s.b_a, s.gyro, s.accel = np.array(b_g), np.array(b_a), np.array(gyro), np.array(accel)
    if s.t0 + s.k_img / model.image_rate < t_end - 1e-9:
        R_np = quaternion_to_rotation(np.array(q))
        p_np = np.array(p)
        while s.t0 + s.k_img / model.image_rate < t_end - 1e-9:
            tk = s.t0 + s.k_img / model.image_rate
            s.k_img += 1
            n = s.rng.standard_normal(6)
            p_est = p_np + model.pos_noise * n[0:3]
            R_est = rotation_exp(model.rot_noise * n[3:6]) @ R_np
            s.fifo.append([tk + model.latency, tk, p_est.tolist(), rotation_to_quaternion(R_est).tolist()])
    _release_due(s, t_end)


def _release_due(s: ZEDState, t_end: float) -> None:
    """The pose estimates whose latency has passed by t_end become the output, oldest first."""
    while s.fifo and s.fifo[0][0] <= t_end + 1e-9:
        _, tk, pe, qe = s.fifo.pop(0)
        s.p_est, s.quat_est = np.array(pe, float), np.array(qe, float)
        s.pose_valid = True
        s.t_capture = float(tk)


def _advance_zed_reference(model: ZEDModel, s: ZEDState, t: float, h: float, p_L_T, quat_L_T, v_L_T,
                           a_L_T) -> None:
    """advance_zed as first written, on numpy vectors; the float form is tested against it."""
    t_end = t + h
    p = np.asarray(p_L_T, float)
    R = quaternion_to_rotation(unit_quaternion("quat_L_T", quat_L_T))
    v, a = np.asarray(v_L_T, float), np.asarray(a_L_T, float)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
        raise RuntimeError(f"ZED: inputs not finite at t = {t:.6f} s")
    truth = None
    dt_imu = 1.0 / model.imu_rate
    while s.t0 + s.k_imu / model.imu_rate < t_end - 1e-9:
        s.k_imu += 1
        if truth is None:
            truth = imu_truth(model, R, v, a)
        n = s.rng.standard_normal(12)
        s.b_g = s.b_g + model.gyro_walk * math.sqrt(dt_imu) * n[6:9]
        s.b_a = s.b_a + model.accel_walk * math.sqrt(dt_imu) * n[9:12]
        g = truth[0] + s.b_g + model.gyro_noise * n[0:3]
        f = truth[1] + s.b_a + model.accel_noise * n[3:6]
        s.imu_saturated = bool(np.any(np.abs(g) > model.gyro_range) or np.any(np.abs(f) > model.accel_range))
        s.gyro = np.clip(g, -model.gyro_range, model.gyro_range)
        s.accel = np.clip(f, -model.accel_range, model.accel_range)
    while s.t0 + s.k_img / model.image_rate < t_end - 1e-9:
        tk = s.t0 + s.k_img / model.image_rate
        s.k_img += 1
        n = s.rng.standard_normal(6)
        p_est = p + model.pos_noise * n[0:3]
        R_est = rotation_exp(model.rot_noise * n[3:6]) @ R
        s.fifo.append([tk + model.latency, tk, p_est.tolist(), rotation_to_quaternion(R_est).tolist()])
    _release_due(s, t_end)


def zed_values(model: ZEDModel, s: ZEDState, t: float) -> list[tuple[str, Any]]:
    """zed_outputs as (port name, value) pairs (the adapter's per-step path)."""
    return [("gyro_Z", s.gyro.tolist()), ("accel_Z", s.accel.tolist()), ("imu_saturated", s.imu_saturated),
            ("p_L_T_est", s.p_est.tolist()), ("quat_L_T_est", s.quat_est.tolist()), ("pose_valid", s.pose_valid),
            ("pose_age", 0.0 if s.t_capture is None else float(t - s.t_capture))]


def zed_outputs(model: ZEDModel, s: ZEDState, t: float) -> dict[str, Any]:
    return {"gyro_Z": s.gyro.copy(), "accel_Z": s.accel.copy(), "imu_saturated": s.imu_saturated,
            "p_L_T_est": s.p_est.copy(), "quat_L_T_est": s.quat_est.copy(), "pose_valid": s.pose_valid,
            "pose_age": 0.0 if s.t_capture is None else float(t - s.t_capture)}

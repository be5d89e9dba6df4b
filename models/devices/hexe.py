"""OnRobot Hex-E F/T sensor: tool load, noise, bias, drift, low-pass, 220 N / 10 Nm saturation, compensation."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from models.devices import floats as fl
from models.devices.noise import make_rng, rng_state, set_rng_state
from models.params import InvalidParameter, load_parameter_set, positive, real_vector, unit_quaternion, values
from models.rigid_body import cross, quaternion_to_rotation

# Sensing frame S: flange axes, origin `sensor_offset` out on the flange z (the sensor's tool face). The reading
# is the load the tool side puts on the sensor, in S, torque about the origin of S:
#   f_S = R_S_L (f_c + m (g_L - a_com)),    tau_S = R_S_L tau_c + r_tcp x R_S_L f_c + r_com x R_S_L m (g_L - a_com)
#          - (I dw_S + w_S x I w_S),
# with the contact wrench (f_c, tau_c about the TCP) in L, g_L = (0, 0, -g), a_com the acceleration of the tool's
# centre of mass from the flange motion, w_S, dw_S the flange rate and angular acceleration in S.
# At every sample (sample_rate_hz): raw = reading + bias + drift_rate (t - t0) + noise_std * N(0, 1);
# y <- y + alpha (raw - y), alpha = 1 - exp(-2 pi cutoff / rate) (cutoff 0: y = raw; y starts at the first raw);
# reported = y clipped to +-force_range / +-torque_range per axis; overload when a reading or the true load
# exceeds a range. Compensation: reported - the model weight and inertia of a tool of comp_mass at comp_com_S
# (from the same measured motion, through the same low-pass as the reading, so that a moving tool's inertia does not
# come out as a lagging residual) - the tare offset (the mean of that difference over the first tare_time_s).
# The compensated wrench is also given at the TCP (torque about the TCP), axes S = TCP axes.

DEVICES_FILE = "devices.json"


@dataclass(frozen=True, eq=False)
class HexEModel:
    rate_hz: float
    alpha: float              # 1, low-pass coefficient per sample (1: no filter)
    ranges: np.ndarray        # (6,) N, N m
    noise_std: np.ndarray     # (6,)
    bias: np.ndarray          # (6,)
    drift_rate: np.ndarray    # (6,)
    sensor_offset: float      # m
    tool_mass: float
    tool_com_S: np.ndarray
    tool_inertia: np.ndarray  # (3,) principal, S axes
    p_S_tcp: np.ndarray
    comp_mass: float
    comp_com_S: np.ndarray
    tare_time: float
    g: float
    seed: int
    # the vectors above as float tuples, for the per-sample path (advance_hexe)
    flt: dict = field(init=False, default=None)

    def __post_init__(self):
        object.__setattr__(self, "flt", {k: tuple(float(x) for x in getattr(self, k)) for k in (
            "ranges", "noise_std", "bias", "drift_rate", "tool_com_S", "tool_inertia", "p_S_tcp", "comp_com_S")})


def default_hexe_parameters() -> dict[str, Any]:
    return values(load_parameter_set(DEVICES_FILE)["hexe"])


def make_hexe(params: Mapping[str, Any] | None = None) -> HexEModel:
    p = default_hexe_parameters()
    p.update(params or {})
    rate = positive("sample_rate_hz", p["sample_rate_hz"])
    fc = float(p["cutoff_hz"])
    if not math.isfinite(fc) or fc < 0.0:
        raise InvalidParameter("cutoff_hz", f"must be >= 0 (0: no filter), got {fc}")
    alpha = 1.0 if fc == 0.0 else 1.0 - math.exp(-2.0 * math.pi * fc / rate)
    noise = real_vector("noise_std", p["noise_std"], 6)
    if np.any(noise < 0.0):
        raise InvalidParameter("noise_std", f"must be >= 0, got {noise.tolist()}")
    tare = float(p["tare_time_s"])
    if not math.isfinite(tare) or tare < 0.0:
        raise InvalidParameter("tare_time_s", f"must be >= 0, got {tare}")
    m = positive("tool_mass", p["tool_mass"])
    cm = float(p["comp_mass"])
    if not math.isfinite(cm) or cm < 0.0:
        raise InvalidParameter("comp_mass", f"must be >= 0, got {cm}")
    I = real_vector("tool_inertia", p["tool_inertia"], 3)
    if np.any(I < 0.0):
        raise InvalidParameter("tool_inertia", f"must be >= 0, got {I.tolist()}")
    off = float(p["sensor_offset"])
    tcp = float(p["tcp_offset"])
    make_rng(p["seed"])
    return HexEModel(rate, alpha,
                     np.array([positive("force_range", p["force_range"])] * 3 +
                              [positive("torque_range", p["torque_range"])] * 3),
                     noise, real_vector("bias", p["bias"], 6), real_vector("drift_rate", p["drift_rate"], 6), off, m,
                     real_vector("tool_com_S", p["tool_com_S"], 3), I, np.array([0.0, 0.0, tcp - off]), cm,
                     real_vector("comp_com_S", p["comp_com_S"], 3), tare, positive("gravity", p["gravity"]),
                     int(p["seed"]))


@dataclass
class HexEState:
    t0: float
    k_next: int = 0
    y: np.ndarray | None = None          # filtered reading (None before the first sample)
    g: np.ndarray | None = None          # the compensation's tool load through the same filter (None before)
    out: np.ndarray = None               # reported (saturated) reading
    comp: np.ndarray = None              # compensated
    tare_sum: np.ndarray = None
    tare_n: int = 0
    tare_offset: np.ndarray = None
    overload: bool = False
    saturated_axes: int = 0
    rng: Any = None

    def to_json(self) -> dict:
        return {"t0": self.t0, "k_next": self.k_next, "y": None if self.y is None else self.y.tolist(),
                "g": None if self.g is None else self.g.tolist(),
                "out": self.out.tolist(), "comp": self.comp.tolist(), "tare_sum": self.tare_sum.tolist(),
                "tare_n": self.tare_n, "tare_offset": self.tare_offset.tolist(), "overload": self.overload,
                "saturated_axes": self.saturated_axes, "rng": rng_state(self.rng)}

    def load_json(self, d: dict) -> None:
        self.t0, self.k_next = float(d["t0"]), int(d["k_next"])
        self.y = None if d["y"] is None else np.array(d["y"], float)
        self.g = None if d.get("g") is None else np.array(d["g"], float)
        self.out, self.comp = np.array(d["out"], float), np.array(d["comp"], float)
        self.tare_sum, self.tare_n = np.array(d["tare_sum"], float), int(d["tare_n"])
        self.tare_offset = np.array(d["tare_offset"], float)
        self.overload, self.saturated_axes = bool(d["overload"]), int(d["saturated_axes"])
        set_rng_state(self.rng, d["rng"])


def initial_state(model: HexEModel, t0: float = 0.0) -> HexEState:
    z = np.zeros(6)
    return HexEState(t0=float(t0), out=z.copy(), comp=z.copy(), tare_sum=z.copy(), tare_offset=z.copy(),
                     rng=make_rng(model.seed))


def tool_load(model: HexEModel, mass: float, com_S: np.ndarray, R_L_S: np.ndarray, v_L_flange: np.ndarray,
              a_L_flange: np.ndarray, inertia: np.ndarray | None) -> np.ndarray:
    """Weight and inertial load of a tool (mass at com_S) on the sensor, in S about its origin."""
    w_L, dw_L = v_L_flange[3:], a_L_flange[3:]
    r_L = R_L_S @ (com_S + np.array([0.0, 0.0, model.sensor_offset]))  # flange origin -> tool COM, in L
    a_com = a_L_flange[:3] + cross(dw_L, r_L) + cross(w_L, cross(w_L, r_L))
    f_S = R_L_S.T @ (mass * (np.array([0.0, 0.0, -model.g]) - a_com))
    tau = cross(com_S, f_S)
    if inertia is not None:
        w_S, dw_S = R_L_S.T @ w_L, R_L_S.T @ dw_L
        tau = tau - (inertia * dw_S + cross(w_S, inertia * w_S))
    return np.concatenate((f_S, tau))


def sensor_load(model: HexEModel, wrench_contact_L: np.ndarray, R_L_S: np.ndarray, v_L_flange: np.ndarray,
                a_L_flange: np.ndarray) -> np.ndarray:
    """The true load on the sensor: contact wrench (at the TCP, in L) plus the tool's weight and inertia, in S."""
    f_S = R_L_S.T @ wrench_contact_L[:3]
    tau_S = R_L_S.T @ wrench_contact_L[3:] + cross(model.p_S_tcp, f_S)
    return np.concatenate((f_S, tau_S)) + tool_load(model, model.tool_mass, model.tool_com_S, R_L_S, v_L_flange,
                                                    a_L_flange, model.tool_inertia)


def to_tcp(model: HexEModel, w_S: np.ndarray) -> np.ndarray:
    """A wrench in S about its origin, moved to the TCP: tau_tcp = tau_S - p_S_tcp x f."""
    return np.concatenate((w_S[:3], w_S[3:] - cross(model.p_S_tcp, w_S[:3])))


def _inertia_term_f(R: fl.Rot, vf, af, inertia) -> fl.Vec:
    """I dw_S + w_S x I w_S of tool_load on floats (the same for the tool and its compensation model)."""
    w_S, dw_S = fl.rot_t_vec(R, vf[3:6]), fl.rot_t_vec(R, af[3:6])
    Iw = (inertia[0] * w_S[0], inertia[1] * w_S[1], inertia[2] * w_S[2])
    g = fl.cross(w_S, Iw)
    return inertia[0] * dw_S[0] + g[0], inertia[1] * dw_S[1] + g[1], inertia[2] * dw_S[2] + g[2]


def _tool_load_f(model: HexEModel, mass: float, com_S, R: fl.Rot, vf, af, term) -> list[float]:
    """tool_load on floats (R = R_L_S as rows, vf / af the flange twist and acceleration as float lists, term the
    inertia's _inertia_term_f or None)."""
    w_L, dw_L = vf[3:6], af[3:6]
    r_L = fl.rot_vec(R, (com_S[0], com_S[1], com_S[2] + model.sensor_offset))
    c1, c2 = fl.cross(dw_L, r_L), fl.cross(w_L, fl.cross(w_L, r_L))
    a_com = (af[0] + c1[0] + c2[0], af[1] + c1[1] + c2[1], af[2] + c1[2] + c2[2])
    f_S = fl.rot_t_vec(R, (mass * (0.0 - a_com[0]), mass * (0.0 - a_com[1]), mass * (-model.g - a_com[2])))
    tau = fl.cross(com_S, f_S)
    if term is not None:
        tau = (tau[0] - term[0], tau[1] - term[1], tau[2] - term[2])
    return [f_S[0], f_S[1], f_S[2], tau[0], tau[1], tau[2]]


def _sensor_load_f(model: HexEModel, wc, R: fl.Rot, vf, af, term) -> list[float]:
    """sensor_load on floats (term: _inertia_term_f of the tool)."""
    f_S = fl.rot_t_vec(R, wc[0:3])
    t = fl.rot_t_vec(R, wc[3:6])
    c = fl.cross(model.flt["p_S_tcp"], f_S)
    tool = _tool_load_f(model, model.tool_mass, model.flt["tool_com_S"], R, vf, af, term)
    own = (f_S[0], f_S[1], f_S[2], t[0] + c[0], t[1] + c[1], t[2] + c[2])
    return [own[i] + tool[i] for i in range(6)]


def advance_hexe(model: HexEModel, s: HexEState, t: float, h: float, wrench_contact_L, quat_L_flange,
                 v_L_flange, a_L_flange) -> None:
    """Take the samples whose times fall in [t, t + h) with the inputs held.

    The arithmetic runs on floats, element by element as the numpy form (sensor_load, tool_load) wrote it; the
    generator draws the same 6 normals per sample, so the noise stream is unchanged."""
    wc = np.asarray(wrench_contact_L, float).tolist()
    vf, af = np.asarray(v_L_flange, float).tolist(), np.asarray(a_L_flange, float).tolist()
    if not fl.all_finite(wc, vf, af):
        raise RuntimeError(f"Hex-E: inputs not finite at t = {t:.6f} s")
    t_end = t + h
    if not s.t0 + s.k_next / model.rate_hz < t_end - 1e-9:  # no sample due: only the checks
        fl.unit_quat("quat_L_flange", quat_L_flange)
        return
    R = fl.quat_to_rot(fl.unit_quat("quat_L_flange", quat_L_flange))
    f = model.flt
    ranges, bias, drift, noise_std = f["ranges"], f["bias"], f["drift_rate"], f["noise_std"]
    alpha = model.alpha
    term = _inertia_term_f(R, vf, af, f["tool_inertia"])  # both loads carry the tool's inertia
    true = _sensor_load_f(model, wc, R, vf, af, term)
    grav = _tool_load_f(model, model.comp_mass, f["comp_com_S"], R, vf, af, term)
    y = None if s.y is None else s.y.tolist()
    g = None if s.g is None else s.g.tolist()
    out = comp = None
    tare_sum, tare_n, tare_offset = None, s.tare_n, None
    true_over = any(abs(true[i]) > ranges[i] for i in range(6))
    while s.t0 + s.k_next / model.rate_hz < t_end - 1e-9:
        tk = s.t0 + s.k_next / model.rate_hz
        s.k_next += 1
        n = s.rng.standard_normal(6).tolist()
        dtk = tk - s.t0
        raw = [true[i] + bias[i] + drift[i] * dtk + noise_std[i] * n[i] for i in range(6)]
        y = raw if y is None else [y[i] + alpha * (raw[i] - y[i]) for i in range(6)]
        g = grav if g is None else [g[i] + alpha * (grav[i] - g[i]) for i in range(6)]
        out = [min(max(y[i], -ranges[i]), ranges[i]) for i in range(6)]
        sat = 0
        for i in range(6):
            if abs(y[i]) > ranges[i]:
                sat |= 1 << i
        s.saturated_axes = sat
        s.overload = bool(sat or true_over)
        diff = [out[i] - g[i] for i in range(6)]
        if tk - s.t0 < model.tare_time - 1e-12:
            if tare_sum is None:
                tare_sum = s.tare_sum.tolist()
            tare_sum = [tare_sum[i] + diff[i] for i in range(6)]
            tare_n += 1
            tare_offset = [x / tare_n for x in tare_sum]
            comp = [0.0] * 6
        else:
            if tare_offset is None:
                tare_offset = s.tare_offset.tolist()
            comp = [diff[i] - tare_offset[i] for i in range(6)]
    s.y, s.g, s.out, s.comp = np.array(y), np.array(g), np.array(out), np.array(comp)
    if tare_sum is not None:
        s.tare_sum, s.tare_n, s.tare_offset = np.array(tare_sum), tare_n, np.array(tare_offset)


def _advance_hexe_reference(model: HexEModel, s: HexEState, t: float, h: float, wrench_contact_L, quat_L_flange,
                            v_L_flange, a_L_flange) -> None:
    """advance_hexe as first written, on numpy vectors; the float form is tested against it."""
    wc = np.asarray(wrench_contact_L, float)
    vf, af = np.asarray(v_L_flange, float), np.asarray(a_L_flange, float)
    if not (np.all(np.isfinite(wc)) and np.all(np.isfinite(vf)) and np.all(np.isfinite(af))):
        raise RuntimeError(f"Hex-E: inputs not finite at t = {t:.6f} s")
    R = quaternion_to_rotation(unit_quaternion("quat_L_flange", quat_L_flange))
    t_end = t + h
    true = None
    grav = None
    while s.t0 + s.k_next / model.rate_hz < t_end - 1e-9:
        tk = s.t0 + s.k_next / model.rate_hz
        s.k_next += 1
        if true is None:
            true = sensor_load(model, wc, R, vf, af)
            grav = tool_load(model, model.comp_mass, model.comp_com_S, R, vf, af, model.tool_inertia)
        raw = true + model.bias + model.drift_rate * (tk - s.t0) + model.noise_std * s.rng.standard_normal(6)
        s.y = raw if s.y is None else s.y + model.alpha * (raw - s.y)
        s.g = grav if s.g is None else s.g + model.alpha * (grav - s.g)
        over = np.abs(s.y) > model.ranges
        s.out = np.clip(s.y, -model.ranges, model.ranges)
        s.saturated_axes = int(sum(1 << i for i in range(6) if over[i]))
        s.overload = bool(over.any() or np.any(np.abs(true) > model.ranges))
        diff = s.out - s.g
        if tk - s.t0 < model.tare_time - 1e-12:
            s.tare_sum = s.tare_sum + diff
            s.tare_n += 1
            s.tare_offset = s.tare_sum / s.tare_n
            s.comp = np.zeros(6)
        else:
            s.comp = diff - s.tare_offset


def hexe_values(model: HexEModel, s: HexEState) -> list[tuple[str, Any]]:
    """hexe_outputs as (port name, value) pairs on floats (the adapter's per-step path)."""
    c = s.comp.tolist()
    k = fl.cross(model.flt["p_S_tcp"], c[0:3])
    return [("wrench_S", s.out.tolist()), ("wrench_S_comp", c),
            ("wrench_tcp_comp", (c[0], c[1], c[2], c[3] - k[0], c[4] - k[1], c[5] - k[2])),
            ("overload", s.overload), ("saturated_axes", s.saturated_axes),
            ("tare_done", bool(s.k_next / model.rate_hz >= model.tare_time - 1e-12))]


def hexe_outputs(model: HexEModel, s: HexEState) -> dict[str, Any]:
    return {"wrench_S": s.out.copy(), "wrench_S_comp": s.comp.copy(), "wrench_tcp_comp": to_tcp(model, s.comp),
            "overload": s.overload, "saturated_axes": s.saturated_axes,
            "tare_done": bool(s.k_next / model.rate_hz >= model.tare_time - 1e-12)}

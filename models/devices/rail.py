"""The 7th axis: rack-and-pinion rail under position servo: travel, speed, acceleration, lag, accuracy, end stops."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from models.devices.noise import make_rng
from models.devices.servo import (FAULT_LIMIT, FAULT_RANGE, FAULT_SPEED, StreamedServoParams, StreamedServoState,
                                  advance_streamed_servo, second_order_gains, servo_initial_state)
from models.params import InvalidParameter, load_parameter_set, positive, values

# The carriage's encoder position x follows the streamed command s_cmd with the same limited second-order tracker
# as the arms (models.devices.servo): omega_n = 1 / servo_lag, damping servo_damping, velocity feed-forward of the
# command's implied speed, |ds| <= v_max, |dds| <= a_max. Commands beyond [0, L] are clamped and raise end_stop;
# commands faster than v_max are rate-limited and raise overspeed. The carriage itself stands at
# s = x + e(x), e(x) = accuracy sin(2 pi x / pitch_error_period + phase) sin(pi x / L): the rack's pitch error,
# |e| <= accuracy (LAB.md +-0.1 mm), zero at the end stops; the phase is drawn from `seed`.

LAB_LAYOUT_FILE = "lab_layout.json"
DEVICES_FILE = "devices.json"


@dataclass(frozen=True, eq=False)
class RailModel:
    length: float            # m, travel [0, length]
    v_max: float             # m/s
    a_max: float             # m/s^2
    accuracy: float          # m, bound of the position error
    pitch_error_period: float  # m
    phase: float             # rad, of the pitch error (from seed)
    s0: float                # m
    servo: StreamedServoParams


def default_rail_parameters() -> dict[str, Any]:
    layout = values(load_parameter_set(LAB_LAYOUT_FILE))
    p = {"length": layout["rail_length"], "v_max": layout["rail_speed_max"], "accuracy": layout["rail_accuracy"]}
    p.update(values(load_parameter_set(DEVICES_FILE)["rail"]))
    return p


def make_rail(params: Mapping[str, Any] | None = None) -> RailModel:
    p = default_rail_parameters()
    p.update(params or {})
    L = positive("length", p["length"])
    v = positive("v_max", p["v_max"])
    a = positive("a_max", p["a_max"])
    acc = float(p["accuracy"])
    if not math.isfinite(acc) or acc < 0.0:
        raise InvalidParameter("accuracy", f"must be >= 0, got {acc}")
    lag = positive("servo_lag", p["servo_lag"])
    zeta = positive("servo_damping", p["servo_damping"])
    s0 = float(p["s0"])
    if not 0.0 <= s0 <= L:
        raise InvalidParameter("s0", f"initial position {s0} m outside the travel [0, {L}] m")
    latency = float(p["latency_s"])
    if not math.isfinite(latency) or latency < 0.0:
        raise InvalidParameter("latency_s", f"must be >= 0, got {latency}")
    tol = float(p["speed_tolerance"])
    if not math.isfinite(tol) or tol < 0.0:
        raise InvalidParameter("speed_tolerance", f"must be >= 0, got {tol}")
    kp, kd = second_order_gains(1.0 / lag, zeta)
    servo = StreamedServoParams(kp=kp, kd=kd, a_max=(a,), v_max=(v,), lo=(0.0,), hi=(L,),
                                rate_hz=positive("command_rate_hz", p["command_rate_hz"]), latency=latency,
                                dt_internal=positive("dt_internal", p["dt_internal"]), speed_tolerance=tol,
                                halt_on_fault=False)
    phase = float(make_rng(p["seed"]).uniform(0.0, 2.0 * math.pi))
    return RailModel(L, v, a, acc, positive("pitch_error_period", p["pitch_error_period"]), phase, s0, servo)


def pitch_error(model: RailModel, x: float) -> tuple[float, float]:
    """(e(x), de/dx) of the rack's position error."""
    k, m = 2.0 * math.pi / model.pitch_error_period, math.pi / model.length
    a, b = k * x + model.phase, m * x
    e = model.accuracy * math.sin(a) * math.sin(b)
    de = model.accuracy * (k * math.cos(a) * math.sin(b) + m * math.sin(a) * math.cos(b))
    return e, de


def initial_state(model: RailModel, t0: float = 0.0) -> StreamedServoState:
    return servo_initial_state(model.servo, t0, [model.s0])


def advance_rail(model: RailModel, state: StreamedServoState, t: float, h: float, s_cmd: float) -> None:
    s_cmd = float(s_cmd)
    if not math.isfinite(s_cmd):
        raise RuntimeError(f"rail: s_cmd is not finite at t = {t:.6f} s")
    advance_streamed_servo(model.servo, state, t, h, [s_cmd])


def rail_values(model: RailModel, state: StreamedServoState) -> list[tuple[str, Any]]:
    """rail_outputs as (port name, float or flag) pairs (the adapter's per-step path)."""
    x, v, a = state.x[0], state.v[0], state.acc[0]
    e, de = pitch_error(model, x)
    f = state.step_fault
    return [("s", x + e), ("ds", v * (1.0 + de)), ("dds", a * (1.0 + de)), ("s_encoder", x),
            ("end_stop", bool(f & (FAULT_RANGE | FAULT_LIMIT))), ("overspeed", bool(f & FAULT_SPEED)),
            ("limited", bool(state.limited))]


def rail_outputs(model: RailModel, state: StreamedServoState) -> dict[str, Any]:
    """Carriage position, speed, acceleration (with the rack's pitch error), encoder position and the flags."""
    return {k: (np.array([v]) if isinstance(v, float) else v) for k, v in rail_values(model, state)}

"""The OnRobot RG2 gripper: finger width moving at a finite speed, grip force building on the object, grasp detection."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from models.params import InvalidParameter, from_mapping, load_parameter_set, positive, values


@dataclass(frozen=True)
class RG2Params:
    width_max: float        # m, stroke
    width0: float           # m, opening at t0 and the width the open command returns to
    speed: float            # m/s, finger closing/opening speed (width rate)
    force: float            # N, grip force setpoint
    force_min: float        # N
    force_max: float        # N
    force_rise_time: float  # s, first-order rise of the grip force once stalled
    grasp_width_tol: float  # m


def load_rg2(overrides: Mapping[str, Any] | None = None) -> RG2Params:
    """RG2 parameters from models/data/rg2.json with overrides, checked."""
    p = from_mapping(RG2Params, values(load_parameter_set("rg2.json")))
    if overrides:
        p = from_mapping(RG2Params, {**p.__dict__, **{k: float(v) for k, v in overrides.items()}})
    for name in ("width_max", "speed", "force_rise_time", "grasp_width_tol"):
        positive(name, getattr(p, name))
    if not 0.0 <= p.width0 <= p.width_max:
        raise InvalidParameter("width0", f"{p.width0} m is outside the stroke 0..{p.width_max} m")
    if not p.force_min <= p.force <= p.force_max:
        raise InvalidParameter("force", f"{p.force} N is outside the grip force range {p.force_min}..{p.force_max} N")
    return p


@dataclass
class RG2State:
    width: float       # m
    force: float       # N, grip force on the object (0 when not touching)


def rg2_step(p: RG2Params, s: RG2State, h: float, close: bool, object_width: float) -> RG2State:
    """Advance the fingers over h: close towards object_width (0 = nothing between the fingers) or open to width0.

    The width moves at `speed`; when closing it stops at the object (width = object_width) and the grip force rises
    first-order towards the setpoint; opening releases the force at once.
    """
    if close:
        stop = max(object_width, 0.0)
        w = max(s.width - p.speed * h, stop)
        if object_width > 0.0 and w <= object_width + p.grasp_width_tol:
            f = s.force + (p.force - s.force) * min(1.0, h / p.force_rise_time)
        else:
            f = 0.0
        return RG2State(w, f)
    if s.width < p.width0:
        return RG2State(min(s.width + p.speed * h, p.width0), 0.0)
    return RG2State(max(s.width - p.speed * h, p.width0), 0.0)


def grasp_detected(p: RG2Params, s: RG2State) -> bool:
    """The RG2's grip-detected flag: stalled on an object with at least the minimum grip force."""
    return s.force >= p.force_min

"""Ports of the Rail component: the 7th axis carrying the UR5e, position servo with limits and end stops."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_DATA = Path(__file__).resolve().parent.parent / "models" / "data"
_LAYOUT = json.loads((_DATA / "lab_layout.json").read_text())
_SET = json.loads((_DATA / "devices.json").read_text())["rail"]


def _param(e: dict, name: str, description: str, type_: str = "Real") -> Port:
    """A fixed parameter port from a parameter-set entry {"value", "unit", "source"}."""
    return entry_param(e, name, 1, description, type_)


RAIL = Component(
    name="Rail",
    description="Linear rail (7th axis) carrying the UR5e: 0-6 m travel, 1 m/s, acceleration limit, servo lag, "
                "+-0.1 mm positioning accuracy, end stops",
    default_step=1.0 / _SET["command_rate_hz"]["value"],
    ports=(
        _param(_LAYOUT["rail_length"], "length", "travel [0, length] along x_L"),
        _param(_LAYOUT["rail_speed_max"], "v_max", "speed limit"),
        _param(_LAYOUT["rail_accuracy"], "accuracy", "bound of the positioning error (rack pitch error)"),
        _param(_SET["s0"], "s0", "initial position (at rest)"),
        _param(_SET["a_max"], "a_max", "acceleration limit"),
        _param(_SET["servo_lag"], "servo_lag", "servo time constant: omega_n = 1 / servo_lag"),
        _param(_SET["servo_damping"], "servo_damping", "servo damping ratio"),
        _param(_SET["command_rate_hz"], "command_rate_hz", "s_cmd is sampled at t0 + k / command_rate_hz"),
        _param(_SET["latency_s"], "latency_s", "command latency"),
        _param(_SET["dt_internal"], "dt_internal", "longest internal step"),
        _param(_SET["pitch_error_period"], "pitch_error_period", "period of the rack's position error"),
        _param(_SET["speed_tolerance"], "speed_tolerance", "relative slack of the command speed check"),
        _param(_SET["seed"], "seed", "seeds the phase of the position error", "Integer"),
        real("s_cmd", "input", 1, "m", start=_SET["s0"]["value"],
             description="carriage position target, streamed (start: s0)"),
        real("s", "output", 1, "m", "L", description="carriage position along x_L (with the rack's position error)"),
        real("ds", "output", 1, "m/s", "L", description="carriage speed"),
        real("dds", "output", 1, "m/s^2", "L", description="carriage acceleration (mean over the last internal step)"),
        real("s_encoder", "output", 1, "m", "L", description="the servo's measured position (without the rack error)"),
        Port("end_stop", "output", "Boolean", description="a command beyond the travel was clamped, or the carriage "
                                                           "had to brake for an end stop, during the last step"),
        Port("overspeed", "output", "Boolean", description="a command faster than v_max was rate-limited"),
        Port("limited", "output", "Boolean", description="the servo ran at its speed or acceleration limit"),
    ),
)

"""Ports of the RG2 component: the OnRobot RG2 gripper (finger width, grip force, grasp detection)."""
from __future__ import annotations

from interfaces.ports import Component, Port, load_set, param, real

_SET = load_set("rg2.json")

RG2 = Component(
    name="RG2",
    description="OnRobot RG2 gripper: fingers close or open at a finite speed, stop on the object between them and "
                "build up the grip force; grasp detected at the minimum grip force",
    default_step=1e-3,
    ports=tuple(param(_SET, n, d) for n, d in (
        ("width_max", "stroke"), ("width0", "finger opening at t0"), ("speed", "finger width rate"),
        ("force", "grip force setpoint"), ("force_min", "smallest grip force"), ("force_max", "largest grip force"),
        ("force_rise_time", "first-order rise time of the grip force once stalled"),
        ("grasp_width_tol", "stalled within this of the object width counts as touching"))) + (
        Port("close", "input", "Boolean", description="true: close the fingers; false: open them"),
        real("object_width", "input", 1, "m", description="width of the object between the fingers (0: nothing)"),
        real("width", "output", 1, "m", start=_SET["width0"]["value"], description="finger opening"),
        real("grip_force", "output", 1, "N", description="grip force on the object"),
        Port("grasp_detected", "output", "Boolean", description="stalled on the object with at least force_min"),
    ),
)

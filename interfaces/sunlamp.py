"""Ports of the SunLamp component: lamp placement and intensity replicating the simulated Sun on the mock-up."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, real

_DATA = Path(__file__).resolve().parent.parent / "models" / "data"
_SET = json.loads((_DATA / "devices.json").read_text())["sunlamp"]
_LAYOUT = json.loads((_DATA / "lab_layout.json").read_text())
_Q0 = [0.0, 0.0, 0.0, 1.0]


def _param(e: dict, name: str, size: int, description: str) -> Port:
    return real(name, "parameter", size, e["unit"], "L" if size > 1 else "", e["value"], description, e["source"],
                "fixed")


SUNLAMP = Component(
    name="SunLamp",
    description="LED Sun lamp: where it must stand and point so that the light on the mock-up comes from the "
                "simulated Sun direction relative to the target, within its placement limits; intensity zero in "
                "eclipse; whether the direction is achievable",
    default_step=0.01,
    ports=(
        _param(_SET["distance_nominal"], "distance_nominal", 1, "preferred lamp distance from the mock-up"),
        _param(_SET["distance_min"], "distance_min", 1, "closest lamp distance"),
        _param(_SET["distance_max"], "distance_max", 1, "farthest lamp distance"),
        _param(_SET["full_power_distance"], "full_power_distance", 1,
               "distance at which full power gives the design irradiance (intensity = (1 - shadow) (D / this)^2)"),
        _param(_SET["height_min"], "height_min", 1, "lowest lamp height"),
        _param(_SET["height_max"], "height_max", 1, "highest lamp height"),
        _param(_SET["floor_margin"], "floor_margin", 1, "distance kept from the floor's edge"),
        _param(_SET["rail_keepout"], "rail_keepout", 4, "no-stand rectangle [x_min, x_max, y_min, y_max]: rail, UR5e"),
        _param(_SET["ur10_keepout"], "ur10_keepout", 4, "no-stand rectangle [x_min, x_max, y_min, y_max]: UR10"),
        _param(_LAYOUT["floor_origin_L"], "floor_origin_L", 3, "floor corner in L"),
        _param(_LAYOUT["floor_size"], "floor_size", 2, "floor size along x_L, y_L"),
        real("s_H", "input", 3, "1", "H", start=[1.0, 0.0, 0.0], description="unit vector to the Sun (Orbit.s_H)"),
        real("shadow", "input", 1, "1", description="Earth shadow fraction, 0 sun, 1 umbra (Orbit.shadow)"),
        real("quat_H_T", "input", 4, "1", "H", start=_Q0, description="simulated target attitude (Target.quat_H_T)"),
        real("p_L_mockup", "input", 3, "m", "L", start=[3.0, 0.4863, 0.9958], description="mock-up position (UR10.p_L_mockup)"),
        real("quat_L_mockup", "input", 4, "1", "L", start=_Q0, description="mock-up orientation (UR10.quat_L_mockup)"),
        real("p_L_lamp", "output", 3, "m", "L", description="where the lamp must stand"),
        real("quat_L_lamp", "output", 4, "1", "L", start=_Q0,
             description="lamp orientation, optical axis z towards the mock-up, x horizontal"),
        real("s_L", "output", 3, "1", "L", description="the light direction the mock-up must see (towards the lamp)"),
        real("intensity", "output", 1, "1", description="fraction of full lamp power; 0 in umbra"),
        Port("achievable", "output", "Boolean", description="a lamp place within the limits gives the Sun direction"),
        real("direction_error", "output", 1, "rad", description="angle between the lamp's and the Sun's direction "
                                                                  "(0 when achievable)"),
        real("lamp_distance", "output", 1, "m", description="lamp to mock-up distance"),
    ),
)

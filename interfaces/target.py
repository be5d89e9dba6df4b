"""Ports of the Target component: a tumbling 3U CubeSat, rigid body with CW relative motion in the Hill frame."""
from __future__ import annotations

import json
import math
from pathlib import Path

from interfaces.ports import Component, Port, real

PARAMETER_FILE = Path(__file__).resolve().parent.parent / "models" / "data" / "target_3u.json"
_SET = json.loads(PARAMETER_FILE.read_text())


def _param(name: str, size: int, frame: str = "", description: str = "") -> Port:
    """A Real parameter port whose default, unit and source come from target_3u.json."""
    e = _SET[name]
    return real(name, "parameter", size, e["unit"], frame, e["value"], description, e["source"])


TARGET = Component(
    name="Target",
    description="Tumbling 3U CubeSat: rigid-body rotation (Euler + quaternion, RK4) and Clohessy-Wiltshire "
                "translation relative to the chaser in the Hill frame, driven by the contact wrench at a grasp fixture",
    default_step=1e-3,
    ports=(
        _param("mass", 1, description="target mass"),
        _param("I_T", 3, "T", "principal moments of inertia about the centre of mass"),
        _param("w0_T", 3, "T", "initial inertial angular velocity in body axes"),
        _param("quat0_H_T", 4, "H", "initial attitude relative to the Hill frame [x,y,z,w] (normalised)"),
        _param("p0_H_T", 3, "H", "initial position of the target centre of mass relative to the chaser"),
        _param("v0_H_T", 3, "H", "initial velocity relative to the chaser (rate of p_H_T in H)"),
        Port("fixture", "parameter", "Integer", start=_SET["fixture"]["value"],
             description="active grasp fixture id (target_3u.json 'fixtures': 1 bar +x, 2 bar -x, 3 face -z)",
             source=_SET["fixture"]["source"]),
        real("dt_internal", "parameter", 1, "s", "", _SET["dt_internal"]["value"], "internal RK4 step",
             _SET["dt_internal"]["source"], variability="fixed"),
        real("n_orbit", "input", 1, "rad/s", start=2.0 * math.pi * 15.5 / 86400.0,
             description="orbit mean motion (from Orbit); start: 15.50 rev/day, the default TLE"),
        real("wrench_T", "input", 6, "N, N m", "H",
             description="contact wrench on the target [force, torque about the grasp fixture point G], in H"),
        real("p_H_T", "output", 3, "m", "H", description="target centre of mass relative to the chaser"),
        real("quat_H_T", "output", 4, "1", "H", start=[0.0, 0.0, 0.0, 1.0], description="target attitude [x,y,z,w]"),
        real("v_T_H", "output", 6, "m/s, rad/s", "H",
             description="target twist relative to H, in H: [d/dt p_H_T, R_H_T w_T - (0, 0, n)]"),
        real("w_T", "output", 3, "rad/s", "T", description="inertial angular velocity in body axes"),
        real("p_H_G", "output", 3, "m", "H", description="active grasp fixture position"),
        real("quat_H_G", "output", 4, "1", "H", start=[0.0, 0.0, 0.0, 1.0],
             description="active grasp fixture orientation [x,y,z,w]"),
        real("v_G_H", "output", 6, "m/s, rad/s", "H", description="grasp fixture twist relative to H, in H"),
        real("h_ang_T_H", "output", 3, "N m s", "H",
             description="inertial angular momentum about the target centre of mass, in H axes"),
        real("kinetic_energy", "output", 1, "J", description="translational (relative to H) plus rotational energy"),
    ),
)

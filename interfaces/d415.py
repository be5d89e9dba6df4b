"""Ports of the D415 component: the mock-up pose estimated by the RealSense D415 on the UR5e end effector."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_SET = json.loads((Path(__file__).resolve().parent.parent / "models" / "data" / "devices.json").read_text())["d415"]
_Q0 = [0.0, 0.0, 0.0, 1.0]


def _param(name: str, size: int, description: str, type_: str = "Real") -> Port:
    return entry_param(_SET[name], name, size, description, type_)


D415 = Component(
    name="D415",
    description="RealSense D415 on the UR5e end effector: mock-up pose estimate with field of view and range limits "
                "(no estimate outside), depth noise growing with distance squared, frame rate, latency, dropouts",
    default_step=0.002,
    ports=(
        _param("fps", 1, "frames at t0 + k / fps"),
        _param("latency_s", 1, "from capture to the published estimate"),
        _param("hfov", 1, "horizontal depth field of view"),
        _param("vfov", 1, "vertical depth field of view"),
        _param("range_min", 1, "minimum depth"),
        _param("range_max", 1, "maximum depth"),
        _param("depth_noise_k", 1, "depth std = depth_noise_k z^2"),
        _param("lateral_noise_k", 1, "lateral std = lateral_noise_k z"),
        _param("rot_noise_k", 1, "orientation std = rot_noise_k z^2"),
        _param("dropout_prob", 1, "probability that a frame in view gives no estimate"),
        _param("mount_F_C", 6, "camera optical frame C in the UR5e flange frame [x, y, z, roll, pitch, yaw]"),
        _param("seed", 1, "noise and dropout seed", "Integer"),
        real("p_L_flange", "input", 3, "m", "L", description="UR5e flange position (UR5e.p_L_flange)"),
        real("quat_L_flange", "input", 4, "1", "L", start=_Q0, description="UR5e flange orientation"),
        real("p_L_mockup", "input", 3, "m", "L", start=[3.0, 0.4863, 0.9958],
             description="mock-up body position (UR10.p_L_mockup); start: the default lab mapping's mock-up place"),
        real("quat_L_mockup", "input", 4, "1", "L", start=_Q0, description="mock-up body orientation"),
        real("p_C_T_est", "output", 3, "m", "C", description="estimated mock-up position in the camera frame (held)"),
        real("quat_C_T_est", "output", 4, "1", "C", start=_Q0, description="estimated mock-up orientation (held)"),
        real("p_L_T_est", "output", 3, "m", "L", description="the estimate in L through the camera's known pose"),
        real("quat_L_T_est", "output", 4, "1", "L", start=_Q0, description="the estimate's orientation in L"),
        Port("valid", "output", "Boolean", description="the latest published frame gave an estimate"),
        Port("out_of_view", "output", "Boolean",
             description="the latest published frame had the mock-up outside the field of view or range: no estimate"),
        Port("dropped", "output", "Boolean", description="the latest published frame was dropped"),
        real("estimate_age", "output", 1, "s", description="time since the capture of the held estimate"),
    ),
)

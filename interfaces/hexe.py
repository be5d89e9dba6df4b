"""Ports of the HexE component: 6-axis force/torque sensor between the UR5e flange and its RG2 gripper."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_SET = json.loads((Path(__file__).resolve().parent.parent / "models" / "data" / "devices.json").read_text())["hexe"]


def _param(name: str, size: int, description: str, type_: str = "Real", frame: str = "") -> Port:
    return entry_param(_SET[name], name, size, description, type_, frame)


HEXE = Component(
    name="HexE",
    description="OnRobot Hex-E at the UR5e flange: contact wrench plus the gripper's weight and inertia (gravity "
                "along -z_L), noise, bias, drift, sample rate, low-pass, saturation at 220 N / 10 Nm with overload, "
                "tare and gravity compensation",
    default_step=1.0 / _SET["sample_rate_hz"]["value"],
    ports=(
        _param("sample_rate_hz", 1, "samples at t0 + k / sample_rate_hz"),
        _param("cutoff_hz", 1, "first-order low-pass cut-off (0: none)"),
        _param("force_range", 1, "per-axis force saturation"),
        _param("torque_range", 1, "per-axis torque saturation"),
        _param("noise_std", 6, "white noise std per raw sample", frame="S"),
        _param("bias", 6, "zero offset", frame="S"),
        _param("drift_rate", 6, "linear drift of the offset", frame="S"),
        _param("sensor_offset", 1, "sensing frame S origin along the flange z (S has flange axes)"),
        _param("tool_mass", 1, "mass the sensor carries (RG2)"),
        _param("tool_com_S", 3, "its centre of mass in S", frame="S"),
        _param("tool_inertia", 3, "its principal inertia about the COM, S axes", frame="S"),
        _param("tcp_offset", 1, "TCP along the flange z"),
        _param("comp_mass", 1, "tool mass used by the gravity compensation"),
        _param("comp_com_S", 3, "tool COM used by the gravity compensation", frame="S"),
        _param("tare_time_s", 1, "tare over the first tare_time_s (no contact); 0: no tare"),
        _param("gravity", 1, "gravity along -z_L"),
        _param("seed", 1, "noise seed", "Integer"),
        real("wrench_contact_L", "input", 6, "N, N m", "L",
             description="contact wrench on the gripper [force, torque about the TCP], in L"),
        real("quat_L_flange", "input", 4, "1", "L", start=[0.0, 0.0, 0.0, 1.0],
             description="UR5e flange orientation (UR5e.quat_L_flange)"),
        real("v_L_flange", "input", 6, "m/s, rad/s", "L", description="UR5e flange twist (UR5e.v_L_flange)"),
        real("a_L_flange", "input", 6, "m/s^2, rad/s^2", "L", description="UR5e flange acceleration (UR5e.a_L_flange)"),
        real("wrench_S", "output", 6, "N, N m", "S",
             description="reading: load of the tool side on the sensor, about S, filtered and saturated"),
        real("wrench_S_comp", "output", 6, "N, N m", "S",
             description="reading less the modelled tool weight and inertia and the tare offset: the contact load"),
        real("wrench_tcp_comp", "output", 6, "N, N m", "S",
             description="the compensated contact wrench with the torque about the TCP (TCP axes = S axes)"),
        Port("overload", "output", "Boolean", description="a reading or the true load exceeds 220 N / 10 Nm on an axis"),
        Port("saturated_axes", "output", "Integer", description="bit i set: axis i (Fx, Fy, Fz, Tx, Ty, Tz) clamped"),
        Port("tare_done", "output", "Boolean", description="the tare is complete and wrench_S_comp is live"),
    ),
)

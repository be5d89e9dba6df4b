"""Ports of the ZED component: the mock-up's 6-DOF motion from a ZED riding on it (IMU and visual tracking)."""
from __future__ import annotations

import json
from pathlib import Path

from interfaces.ports import Component, Port, entry_param, real

_SET = json.loads((Path(__file__).resolve().parent.parent / "models" / "data" / "devices.json").read_text())["zed"]
_Q0 = [0.0, 0.0, 0.0, 1.0]


def _param(name: str, size: int, description: str, type_: str = "Real", frame: str = "") -> Port:
    return entry_param(_SET[name], name, size, description, type_, frame)


ZED = Component(
    name="ZED",
    description="ZED on the mock-up: IMU at 400 Hz (gyro and accelerometer noise, bias, bias walk, range) and visual "
                "6-DOF tracking at up to 100 Hz with noise and latency",
    default_step=1.0 / _SET["imu_rate_hz"]["value"],
    ports=(
        _param("imu_rate_hz", 1, "IMU samples at t0 + k / imu_rate_hz"),
        _param("image_rate_hz", 1, "images (pose updates) at t0 + k / image_rate_hz, at most image_rate_max_hz"),
        _param("image_rate_max_hz", 1, "the camera's highest image rate"),
        _param("pose_latency_s", 1, "from image to published pose"),
        _param("gyro_noise_std", 1, "gyro white noise per sample"),
        _param("accel_noise_std", 1, "accelerometer white noise per sample"),
        _param("gyro_bias", 3, "initial gyro bias", frame="Z"),
        _param("accel_bias", 3, "initial accelerometer bias", frame="Z"),
        _param("gyro_bias_walk", 1, "gyro bias random walk per sqrt(s)"),
        _param("accel_bias_walk", 1, "accelerometer bias random walk per sqrt(s)"),
        _param("gyro_range", 1, "gyro saturation per axis"),
        _param("accel_range", 1, "accelerometer saturation per axis"),
        _param("pos_noise_std", 1, "visual tracking position noise"),
        _param("rot_noise_std", 1, "visual tracking orientation noise"),
        _param("mount_T_Z", 6, "IMU/camera frame Z in the mock-up body frame [x, y, z, roll, pitch, yaw]"),
        _param("gravity", 1, "gravity along -z_L"),
        _param("seed", 1, "noise seed", "Integer"),
        real("p_L_mockup", "input", 3, "m", "L", start=[3.0, 0.4863, 0.9958], description="mock-up position (UR10.p_L_mockup)"),
        real("quat_L_mockup", "input", 4, "1", "L", start=_Q0, description="mock-up orientation (UR10.quat_L_mockup)"),
        real("v_L_mockup", "input", 6, "m/s, rad/s", "L", description="mock-up twist (UR10.v_L_mockup)"),
        real("a_L_mockup", "input", 6, "m/s^2, rad/s^2", "L", description="mock-up acceleration (UR10.a_L_mockup)"),
        real("gyro_Z", "output", 3, "rad/s", "Z", description="angular rate reading"),
        real("accel_Z", "output", 3, "m/s^2", "Z", description="specific force reading (+g upwards at rest)"),
        Port("imu_saturated", "output", "Boolean", description="a gyro or accelerometer axis was clamped at its range"),
        real("p_L_T_est", "output", 3, "m", "L", description="visually tracked mock-up position (held between images)"),
        real("quat_L_T_est", "output", 4, "1", "L", start=_Q0, description="visually tracked mock-up orientation"),
        Port("pose_valid", "output", "Boolean", description="a tracked pose has been published"),
        real("pose_age", "output", 1, "s", description="time since the image of the held pose"),
    ),
)

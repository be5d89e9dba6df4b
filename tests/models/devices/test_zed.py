"""ZED: IMU at 400 Hz (noise, bias, bias walk, saturation), images at most 100 Hz, tracked pose noise and latency."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.zed import advance_zed, imu_truth, initial_state, make_zed, zed_outputs
from models.params import InvalidParameter
from models.rigid_body import rotation_to_quaternion
from models.ur_ik import rpy_to_rotation

Q_ID = [0.0, 0.0, 0.0, 1.0]
Z6 = np.zeros(6)
NO_WALK = {"gyro_bias_walk": 0.0, "accel_bias_walk": 0.0}


def _run(m, t_end, h=0.0025, p=(3.0, 0.82, 1.0), q=Q_ID, v=Z6, a=Z6):
    s = initial_state(m)
    outs = []
    for k in range(int(round(t_end / h))):
        advance_zed(m, s, k * h, h, p, q, v, a)
        outs.append(zed_outputs(m, s, (k + 1) * h))
    return outs, s


def test_static_imu_reads_bias_plus_gravity_with_the_stated_noise():
    """At rest, axes of L: accel mean = (0, 0, +g) + bias, gyro mean = bias (4 sigma / sqrt(N)); std = the
    per-sample noise within 3 % (N = 10000, fixed seed)."""
    m = make_zed(NO_WALK)
    outs, s = _run(m, 25.0)
    g = np.array([o["gyro_Z"] for o in outs])
    f = np.array([o["accel_Z"] for o in outs])
    n = len(g)
    assert n == 10000 and s.k_imu == 10000
    assert np.abs(g.mean(axis=0) - m.gyro_bias0).max() < 4 * 0.0035 / math.sqrt(n)
    assert np.abs(f.mean(axis=0) - (np.array([0, 0, 9.80665]) + m.accel_bias0)).max() < 4 * 0.02 / math.sqrt(n)
    assert np.all(np.abs(g.std(axis=0) / 0.0035 - 1) < 0.03)
    assert np.all(np.abs(f.std(axis=0) / 0.02 - 1) < 0.03)


def test_bias_walk_grows_with_sqrt_time():
    """Across 100 seeds (3 axes each), the gyro bias after 2 s has std gyro_bias_walk sqrt(2 s) within 15 %."""
    end = []
    for seed in range(100):
        m = make_zed({"seed": seed})
        _, s = _run(m, 2.0, h=0.1)
        end.append(s.b_g - m.gyro_bias0)
    assert np.std(end) == pytest.approx(2e-5 * math.sqrt(2.0), rel=0.15)


def test_rates_400_hz_imu_and_images_up_to_100_hz():
    m = make_zed()
    outs, s = _run(m, 1.0, h=0.001)
    assert s.k_imu == 400 and s.k_img == 100
    changes = sum(1 for a, b in zip(outs, outs[1:]) if not np.array_equal(a["gyro_Z"], b["gyro_Z"]))
    assert changes == 399
    assert make_zed({"image_rate_hz": 60.0}).image_rate == 60.0
    with pytest.raises(InvalidParameter) as e:
        make_zed({"image_rate_hz": 120.0})
    assert e.value.parameter == "image_rate_hz"


def test_gyro_and_accel_saturate_exactly_at_their_ranges():
    m = make_zed(NO_WALK)
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 40.0])  # 40 rad/s about z > 34.9 rad/s
    outs, _ = _run(m, 0.05, v=w)
    assert all(o["gyro_Z"][2] == pytest.approx(34.906585039886586, abs=0) and o["imu_saturated"] for o in outs)
    outs, _ = _run(m, 0.05, a=np.array([0.0, 0.0, -100.0, 0, 0, 0]))  # specific force -90 m/s^2 on z
    assert all(o["accel_Z"][2] == -78.4532 and o["imu_saturated"] for o in outs)
    outs, _ = _run(m, 0.05)
    assert not any(o["imu_saturated"] for o in outs)


def test_imu_sees_rotation_and_the_lever_arm():
    """Noise and bias off: spinning at w about x_L with the IMU 0.12 m below the body centre on z_T, tilted body:
    gyro = R_Z_L w, accel = R_Z_L (w x (w x r) - g_L)."""
    m = make_zed({**NO_WALK, "gyro_noise_std": 0.0, "accel_noise_std": 0.0, "gyro_bias": [0, 0, 0],
                  "accel_bias": [0, 0, 0]})
    R = rpy_to_rotation([0.3, -0.2, 0.5])
    w = np.array([1.5, 0.0, 0.0])
    outs, _ = _run(m, 0.01, q=rotation_to_quaternion(R), v=np.concatenate(([0, 0, 0], w)))
    r = R @ np.array([0.0, 0.0, -0.12])
    want_f = R.T @ (np.cross(w, np.cross(w, r)) + np.array([0, 0, 9.80665]))
    assert np.abs(outs[-1]["gyro_Z"] - R.T @ w).max() < 1e-12
    assert np.abs(outs[-1]["accel_Z"] - want_f).max() < 1e-12
    assert np.abs(imu_truth(m, R, np.concatenate(([0, 0, 0], w)), Z6)[1] - want_f).max() < 1e-12


def test_tracked_pose_noise_and_latency():
    m = make_zed()
    outs, _ = _run(m, 5.0, h=0.001)
    valid = [o for o in outs if o["pose_valid"]]
    first = next(i for i, o in enumerate(outs) if o["pose_valid"])
    assert (first + 1) * 0.001 == pytest.approx(0.03, abs=1e-12)
    assert min(o["pose_age"] for o in valid) == pytest.approx(0.03, abs=1e-9)
    p = np.unique(np.array([o["p_L_T_est"] for o in valid]), axis=0)
    assert len(p) == 498  # images k / 100 s, published by 5 s for k / 100 + 0.03 <= 5
    assert np.all(np.abs(p.std(axis=0) / 0.001 - 1) < 0.1)
    assert np.abs(p.mean(axis=0) - [3.0, 0.82, 1.0]).max() < 4 * 0.001 / math.sqrt(len(p))

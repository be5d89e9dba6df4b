"""D415: no estimate outside the view or range, depth noise std ~ d^2, frame rate, latency, dropouts, seed."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.d415 import advance_d415, d415_outputs, in_view, initial_state, make_d415
from models.params import InvalidParameter
from models.rigid_body import rotation_to_quaternion

H = 0.002
Q_ID = [0.0, 0.0, 0.0, 1.0]


def _flange_for_camera_at_origin(m):
    """Flange pose that puts the camera frame C at the origin of L with the axes of L."""
    T_L_F = np.linalg.inv(m.T_F_C)
    return T_L_F[:3, 3], rotation_to_quaternion(T_L_F[:3, :3])


def _run(m, p_C_T, t_end, quat_T=Q_ID, h=H):
    pf, qf = _flange_for_camera_at_origin(m)
    s = initial_state(m)
    outs = []
    for k in range(int(round(t_end / h))):
        t = k * h
        advance_d415(m, s, t, h, pf, qf, p_C_T(t) if callable(p_C_T) else p_C_T, quat_T)
        outs.append(d415_outputs(m, s, t + h))
    return outs, s


def test_field_of_view_and_range_bounds_are_exact():
    m = make_d415()
    th, tv = math.tan(math.radians(65.0) / 2), math.tan(math.radians(40.0) / 2)
    z = 2.0
    assert in_view(m, np.array([z * th * (1 - 1e-9), 0.0, z]))
    assert not in_view(m, np.array([z * th * (1 + 1e-9), 0.0, z]))
    assert in_view(m, np.array([0.0, -z * tv * (1 - 1e-9), z]))
    assert not in_view(m, np.array([0.0, -z * tv * (1 + 1e-9), z]))
    assert in_view(m, np.array([0.0, 0.0, 0.45])) and not in_view(m, np.array([0.0, 0.0, 0.449]))
    assert in_view(m, np.array([0.0, 0.0, 10.0])) and not in_view(m, np.array([0.0, 0.0, 10.001]))
    assert not in_view(m, np.array([0.0, 0.0, -1.0]))  # behind the camera


@pytest.mark.parametrize("p", [[2.0 * math.tan(math.radians(33.0)), 0.0, 2.0], [0.0, 0.0, 10.5], [0.0, 0.0, 0.3],
                               [0.0, 2.0 * math.tan(math.radians(21.0)), 2.0]])
def test_no_estimate_outside_the_frustum(p):
    """Seen at first (on the axis at 1.5 m), then outside: valid drops, out_of_view rises, the estimate is held."""
    m = make_d415({"dropout_prob": 0.0})
    outs, _ = _run(m, lambda t: [0.0, 0.0, 1.5] if t < 0.5 else p, 1.5)
    before = [o for o, k in zip(outs, range(len(outs))) if 0.3 < (k + 1) * H < 0.5]
    after = outs[int(0.5 / H) + 50:]
    assert all(o["valid"] for o in before)
    assert all(o["out_of_view"] and not o["valid"] for o in after)
    held = after[0]["p_C_T_est"]
    assert np.linalg.norm(held - [0.0, 0.0, 1.5]) < 0.05
    assert all(np.array_equal(o["p_C_T_est"], held) for o in after)
    assert after[-1]["estimate_age"] > 0.9


def test_depth_noise_std_scales_with_distance_squared():
    """3000 frames at 1 m and at 3 m (fixed seed): depth std = k z^2 (1.45 mm, 13 mm) within 5 %, ratio 9 within 7 %;
    lateral std = k_lat z within 5 %."""
    stds = {}
    for z in (1.0, 3.0):
        m = make_d415({"dropout_prob": 0.0, "fps": 500.0, "latency_s": 0.0})
        outs, _ = _run(m, [0.0, 0.0, z], 6.0)
        est = np.array([o["p_C_T_est"] for o in outs if o["valid"]])
        assert len(est) == 3000
        stds[z] = est.std(axis=0)
        assert stds[z][2] == pytest.approx(0.00145 * z * z, rel=0.05)
        assert stds[z][0] == pytest.approx(0.0005 * z, rel=0.05)
        assert np.abs(est.mean(axis=0) - [0.0, 0.0, z]).max() < 4 * 0.00145 * z * z / math.sqrt(3000)
    assert stds[3.0][2] / stds[1.0][2] == pytest.approx(9.0, rel=0.07)


def test_frame_rate_and_latency():
    m = make_d415({"dropout_prob": 0.0})
    outs, s = _run(m, [0.0, 0.0, 1.0], 1.0)
    assert s.k_next == 30  # frames at k / 30 s in [0, 1)
    ages = np.array([o["estimate_age"] for o in outs if o["valid"]])
    assert ages.min() >= 0.06 - 1e-12 and ages.min() < 0.06 + H
    first_valid = next(i for i, o in enumerate(outs) if o["valid"])
    assert (first_valid + 1) * H == pytest.approx(0.06, abs=1e-12)  # frame 0, published after the latency
    updates = sum(1 for a, b in zip(outs, outs[1:]) if not np.array_equal(a["p_C_T_est"], b["p_C_T_est"]))
    assert updates == 29  # frames 0..28 are published by 1 s (frame k at k / 30 + 0.06 s)


def test_dropouts_happen_at_their_rate():
    m = make_d415({"fps": 500.0, "latency_s": 0.0})
    outs, _ = _run(m, [0.0, 0.0, 1.0], 6.0)
    dropped = sum(o["dropped"] for o in outs)
    assert dropped / len(outs) == pytest.approx(0.02, abs=0.006)
    assert not any(o["valid"] and o["dropped"] for o in outs)


def test_orientation_noise_and_estimate_in_the_lab():
    m = make_d415({"dropout_prob": 0.0, "fps": 500.0, "latency_s": 0.0})
    q = rotation_to_quaternion(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    outs, _ = _run(m, [0.1, -0.05, 2.0], 2.0, quat_T=q)
    angles = []
    for o in outs:
        qe = o["quat_C_T_est"]
        angles.append(2 * math.acos(min(1.0, abs(float(np.dot(qe, q))))))
        # the camera sits at the origin of L with L's axes: the lab estimate is the camera estimate
        assert np.abs(o["p_L_T_est"] - o["p_C_T_est"]).max() < 1e-12
    # |rotation vector| of 3 normals of std k z^2 = 0.02 rad: rms sqrt(3) 0.02
    assert math.sqrt(np.mean(np.square(angles))) == pytest.approx(math.sqrt(3) * 0.005 * 4.0, rel=0.05)


def test_same_seed_same_estimates():
    m = make_d415()
    a, _ = _run(m, [0.0, 0.0, 1.0], 0.5)
    b, _ = _run(m, [0.0, 0.0, 1.0], 0.5)
    assert all(np.array_equal(x["p_C_T_est"], y["p_C_T_est"]) for x, y in zip(a, b))


@pytest.mark.parametrize("params,name", [({"hfov": 3.2}, "hfov"), ({"range_max": 0.2}, "range_max"),
                                         ({"dropout_prob": 1.5}, "dropout_prob"), ({"fps": 0.0}, "fps")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_d415(params)
    assert e.value.parameter == name

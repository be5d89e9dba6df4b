"""Hex-E: saturation exactly at 220 N / 10 Nm with overload, compensation, noise statistics, drift, rate, seed."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.hexe import advance_hexe, hexe_outputs, initial_state, make_hexe
from models.params import InvalidParameter
from models.rigid_body import rotation_to_quaternion
from models.ur_ik import rpy_to_rotation

QUIET = {"noise_std": [0.0] * 6, "bias": [0.0] * 6, "drift_rate": [0.0] * 6, "cutoff_hz": 0.0, "tare_time_s": 0.0}
UP = [0.0, 0.0, 0.0, 1.0]  # flange z up: the tool hangs upwards, its weight along -z_S
Z6 = np.zeros(6)


def _sample(model, wrench, quat=UP, n=1, h=0.002, t0=0.0, s=None, v=Z6, a=Z6):
    s = s or initial_state(model, t0)
    outs = []
    for k in range(n):
        advance_hexe(model, s, t0 + k * h, h, wrench, quat, v, a)
        outs.append(hexe_outputs(model, s))
    return outs, s


@pytest.mark.parametrize("axis,rng_", [(0, 220.0), (1, 220.0), (3, 10.0), (5, 10.0)])
def test_saturation_is_exactly_at_the_range_with_overload(axis, rng_):
    """Tool weight along z (flange up); a force at the TCP comes with the torque that cancels its moment about S,
    so only the tested axis is loaded."""
    m = make_hexe(QUIET)
    for value, clamped in ((rng_ - 1e-3, False), (rng_, False), (rng_ + 1e-3, True), (-(rng_ + 50.0), True)):
        w = np.zeros(6)
        w[axis] = value
        w[3:] -= np.cross([0.0, 0.0, 0.19], w[:3])
        out = _sample(m, w)[0][-1]
        read = out["wrench_S"][axis]
        if clamped:
            assert read == math.copysign(rng_, value)
            assert out["overload"] and out["saturated_axes"] == 1 << axis
        else:
            assert read == pytest.approx(value, abs=1e-12)
            assert not out["overload"] and out["saturated_axes"] == 0


def test_filtered_static_overload_settles_exactly_at_220_N():
    m = make_hexe({**QUIET, "cutoff_hz": 100.0})
    outs, _ = _sample(m, [0.0, 0.0, 300.0, 0.0, 0.0, 0.0], n=50)
    assert outs[-1]["wrench_S"][2] == 220.0 and outs[-1]["overload"]


def test_contact_wrench_reading_and_tcp_transfer():
    """A force at the TCP (0.19 m beyond S) reads as that force and the moment r x f about S; wrench_tcp_comp gives
    the contact wrench back at the TCP."""
    m = make_hexe({**QUIET, "tool_mass": 1e-15, "comp_mass": 1e-15})
    f = np.array([3.0, -2.0, 5.0])
    tau = np.array([0.1, 0.2, -0.3])
    R = rpy_to_rotation([0.4, -0.3, 1.2])
    out = _sample(m, np.concatenate((R @ f, R @ tau)), quat=rotation_to_quaternion(R))[0][-1]
    r = np.array([0.0, 0.0, 0.19])
    assert np.abs(out["wrench_S"][:3] - f).max() < 1e-9
    assert np.abs(out["wrench_S"][3:] - (tau + np.cross(r, f))).max() < 1e-9
    assert np.abs(out["wrench_tcp_comp"] - np.concatenate((f, tau))).max() < 1e-9


def test_gravity_compensation_removes_the_gripper_weight():
    """Default noise, bias and drift; tare at the start pose, then 20 random flange orientations held 0.1 s each:
    the raw force moves by up to twice the RG2 weight (0.78 kg x 9.81 = 7.65 N) while the compensated contact force
    stays below 0.05 N (mean of each hold) and the torque below 2 mN m."""
    m = make_hexe()
    rng = np.random.default_rng(4)
    s = initial_state(m)
    outs, s = _sample(m, Z6, n=50, s=s)  # tare: 0.1 s at 500 Hz
    assert outs[-1]["tare_done"]
    raw, comp_f, comp_t = [], [], []
    t = 0.1
    for _ in range(20):
        R = rpy_to_rotation(rng.uniform(-math.pi, math.pi, 3))
        o, s = _sample(m, Z6, quat=rotation_to_quaternion(R), n=50, t0=t, s=s)
        t += 0.1
        raw.append(np.mean([x["wrench_S"][:3] for x in o[10:]], axis=0))
        c = np.mean([x["wrench_S_comp"] for x in o[10:]], axis=0)
        comp_f.append(np.linalg.norm(c[:3]))
        comp_t.append(np.linalg.norm(c[3:]))
    weight = 0.78 * 9.80665
    spread = max(np.linalg.norm(a - b) for a in raw for b in raw)
    assert spread > 1.5 * weight
    assert max(comp_f) < 0.05
    assert max(comp_t) < 0.002


def test_compensation_removes_inertial_load_too():
    m = make_hexe(QUIET)
    v = np.array([0.1, 0.0, 0.0, 0.0, 0.5, 1.0])
    a = np.array([2.0, -1.0, 3.0, 4.0, -2.0, 1.0])
    R = rpy_to_rotation([0.3, 0.2, -0.5])
    out = _sample(m, Z6, quat=rotation_to_quaternion(R), v=v, a=a)[0][-1]
    assert np.linalg.norm(out["wrench_S"][:3]) > 5.0
    assert np.abs(out["wrench_S_comp"]).max() < 1e-12


def test_noise_statistics_and_bias_with_and_without_the_filter():
    """20000 samples at a fixed seed: mean = bias + drift t (to 4 sigma / sqrt(N)), std = noise_std (raw) or
    noise_std sqrt(alpha / (2 - alpha)) through the first-order filter, within 3 %."""
    n = 20000
    for cutoff in (0.0, 100.0):
        m = make_hexe({"cutoff_hz": cutoff, "drift_rate": [0.0] * 6, "tare_time_s": 0.0, "tool_mass": 1e-9,
                       "comp_mass": 1e-9})
        outs, _ = _sample(m, Z6, n=n)
        x = np.array([o["wrench_S"] for o in outs[100:]])
        sigma = np.array(m.noise_std)
        ratio = 1.0 if cutoff == 0.0 else math.sqrt(m.alpha / (2.0 - m.alpha))
        assert np.all(np.abs(x.std(axis=0) / (sigma * ratio) - 1.0) < 0.03)
        # the filter keeps the variance of the mean at sigma^2 / N (fewer, but correlated, effective samples)
        assert np.all(np.abs(x.mean(axis=0) - m.bias) < 4 * sigma / math.sqrt(len(x)))
    assert m.alpha == pytest.approx(1 - math.exp(-2 * math.pi * 100 / 500))


def test_drift_is_linear_in_time():
    m = make_hexe({**QUIET, "bias": [1.0, 0, 0, 0, 0, 0.01], "drift_rate": [0.002, 0, 0, 0, 0, 1e-5],
                   "tool_mass": 1e-9})
    s = initial_state(m)
    s.k_next = 500 * 100  # jump to t = 100 s
    out = _sample(m, Z6, n=1, t0=100.0, s=s)[0][-1]
    assert out["wrench_S"][0] == pytest.approx(1.0 + 0.2, abs=1e-9)
    assert out["wrench_S"][5] == pytest.approx(0.01 + 1e-3, abs=1e-12)


def test_sample_rate_holds_the_output_between_samples():
    m = make_hexe(QUIET)
    s = initial_state(m)
    h = 0.001  # master at 1 kHz, sensor at 500 Hz
    reads = []
    for k in range(10):
        f = 10.0 if k >= 3 else 0.0
        advance_hexe(m, s, k * h, h, [f, 0, 0, 0, 0, 0], UP, Z6, Z6)
        reads.append(hexe_outputs(m, s)["wrench_S"][0])
    # samples at 0, 2, 4, ... ms: the load applied at 3 ms is seen by the 4 ms sample
    assert reads[:4] == [0.0] * 4 and reads[4] == pytest.approx(10.0)


def test_same_seed_same_noise_other_seed_other_noise():
    a = [o["wrench_S"] for o in _sample(make_hexe(), Z6, n=20)[0]]
    b = [o["wrench_S"] for o in _sample(make_hexe(), Z6, n=20)[0]]
    c = [o["wrench_S"] for o in _sample(make_hexe({"seed": 12}), Z6, n=20)[0]]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize("params,name", [({"force_range": 0.0}, "force_range"), ({"cutoff_hz": -1.0}, "cutoff_hz"),
                                         ({"noise_std": [-1.0] * 6}, "noise_std"), ({"seed": 2 ** 31}, "seed")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_hexe(params)
    assert e.value.parameter == name


def test_filtered_compensation_leaves_no_residual_when_the_tool_accelerates():
    """With the 100 Hz low-pass on, the tool load changes step-wise (the flange turns and accelerates): the reading
    lags it through the filter, and so does the compensation's model load, so the compensated wrench stays zero
    (no noise, bias or drift) instead of showing the tool's inertia change for a few samples."""
    m = make_hexe({**QUIET, "cutoff_hz": 100.0})
    s = initial_state(m)
    comp = []
    for R, v, a in ((rpy_to_rotation([0.0, 0.0, 0.0]), Z6, Z6),
                    (rpy_to_rotation([0.3, -0.4, 0.2]), np.array([0.1, 0.0, 0.05, 0.0, 0.6, 1.0]),
                     np.array([3.0, -2.0, 1.0, 8.0, -4.0, 2.0]))):
        o, s = _sample(m, Z6, quat=rotation_to_quaternion(R), v=v, a=a, n=10, t0=0.002 * len(comp), s=s)
        comp += [x["wrench_S_comp"] for x in o]
        reading = o[0]["wrench_S"]
    assert np.abs(np.array(comp)).max() < 1e-12
    assert np.linalg.norm(reading[:3]) > 2.0  # the reading itself moved by the tool's weight and inertia

"""Rail: closed-form servo step, 1 m/s and the acceleration limit reached exactly, end stops, +-0.1 mm accuracy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.rail import advance_rail, initial_state, make_rail, pitch_error, rail_outputs
from models.params import InvalidParameter

H = 0.002
# ds, dds of the carriage carry the rack error's slope: |de/dx| <= accuracy (2 pi / period + pi / L)
SLOPE = 1e-4 * (2 * math.pi / 0.2 + math.pi / 6.0)


def _run(model, command, t_end, h=H):
    s = initial_state(model)
    rec = {k: [] for k in ("t", "s", "ds", "dds", "enc", "end", "over")}
    for k in range(int(round(t_end / h))):
        t = k * h
        advance_rail(model, s, t, h, command(t))
        o = rail_outputs(model, s)
        for key, name in (("s", "s"), ("ds", "ds"), ("dds", "dds"), ("enc", "s_encoder"), ("end", "end_stop"),
                          ("over", "overspeed")):
            rec[key].append(o[name][0] if isinstance(o[name], np.ndarray) else o[name])
        rec["t"].append(t + h)
    return {k: np.array(v) for k, v in rec.items()}


def test_small_step_is_the_critically_damped_closed_form():
    """Acceleration limit out of the way: a 1 mm step (0.5 m/s over one period) follows
    x = r - e, e = (e0 + (de0 + w e0) tau) exp(-w tau), w = 1 / servo_lag, in two phases."""
    m = make_rail({"a_max": 1000.0, "s0": 1.0})
    w, P, d, s0 = 1.0 / 0.05, 1.0 / 500.0, 0.001, m.s0
    rec = _run(m, lambda t: s0 + d, 0.5)

    def err(e0, de0, tau):
        return (e0 + (de0 + w * e0) * tau) * np.exp(-w * tau), (de0 - w * (de0 + w * e0) * tau) * np.exp(-w * tau)

    t, x = rec["t"], rec["enc"]
    ta = m.servo.latency
    want = np.full_like(t, s0)
    ph1 = (t > ta) & (t <= ta + P)
    want[ph1] = s0 + d / P * (t[ph1] - ta) - err(0.0, d / P, t[ph1] - ta)[0]
    e1, de1 = err(0.0, d / P, P)
    ph2 = t > ta + P
    want[ph2] = s0 + d - err(e1, de1 - d / P, t[ph2] - ta - P)[0]
    assert np.abs(x - want).max() < 1e-14
    assert not rec["over"].any() and not rec["end"].any()


def test_long_move_reaches_speed_and_acceleration_limits_exactly():
    """1 m -> 4 m in one command: rate-limited to exactly 1 m/s (overspeed raised), accelerating at exactly
    2 m/s^2, cruising at exactly 1 m/s, settling within the positioning accuracy."""
    m = make_rail({"s0": 1.0})
    rec = _run(m, lambda t: 4.0, 5.0)
    assert rec["over"].any()
    assert np.abs(rec["dds"]).max() <= 2.0 * (1 + SLOPE) + 1e-9
    acc = (rec["t"] > 0.003) & (rec["t"] < 0.4)
    assert np.abs(np.diff(rec["enc"][acc], 2) / H ** 2 - 2.0).max() < 1e-6
    v_enc = np.diff(rec["enc"]) / H
    assert v_enc.max() == pytest.approx(1.0, abs=1e-12)
    assert np.count_nonzero(np.abs(v_enc - 1.0) < 1e-12) > 1000
    assert abs(rec["enc"][-1] - 4.0) < 1e-6
    assert abs(rec["s"][-1] - 4.0) <= 1e-4 + 1e-6


@pytest.mark.parametrize("s0,cmd,end", [(5.5, 7.0, 6.0), (0.5, -1.0, 0.0)])
def test_end_stops_clamp_and_flag(s0, cmd, end):
    m = make_rail({"s0": s0})
    rec = _run(m, lambda t: cmd, 2.0)
    assert rec["end"].all()
    assert rec["enc"].max() <= 6.0 and rec["enc"].min() >= 0.0
    assert rec["s"][-1] == pytest.approx(end, abs=1e-12)  # the position error vanishes at the ends
    assert np.abs(rec["dds"]).max() <= 2.0 * (1 + SLOPE) + 1e-9


def test_positioning_error_is_bounded_by_the_accuracy_and_real():
    m = make_rail()
    xs = np.linspace(0.0, 6.0, 60001)
    e = np.array([pitch_error(m, x)[0] for x in xs])
    assert np.abs(e).max() <= 1e-4
    assert np.abs(e).max() > 0.9e-4
    assert e[0] == 0.0 and abs(e[-1]) < 1e-19
    de_num = np.gradient(e, xs)
    de = np.array([pitch_error(m, x)[1] for x in xs])
    assert np.abs(de - de_num)[1:-1].max() < 1e-6
    # another seed, another rack
    assert make_rail({"seed": 6}).phase != m.phase


@pytest.mark.parametrize("params,name", [({"s0": 6.5}, "s0"), ({"a_max": 0.0}, "a_max"), ({"servo_lag": -1}, "servo_lag"),
                                         ({"seed": -3}, "seed")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_rail(params)
    assert e.value.parameter == name

"""Orbit adapter: outputs equal models.orbit called directly, state round trip, ParameterError naming the parameter."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fmus.adapter import ParameterError
from fmus.orbit import OrbitAdapter
from interfaces.orbit import ORBIT
from models.orbit import make_orbit, orbit_environment, read_tle_file


def _ports(causality):
    return {p.name: np.array(p.starts(), dtype=float) for p in ORBIT.by_causality(causality)}


def test_outputs_equal_model_functions_exactly():
    a = OrbitAdapter({})
    m = make_orbit(*read_tle_file(), "2026-06-21T12:00:00Z")
    u, y = _ports("input"), _ports("output")
    assert set(y) == set(orbit_environment(m, 0.0))  # every output port is written, no more
    t0, h = 10.0, 1.0
    a.initialize(t0, u, y)
    for k in range(5):
        if k:
            a.step(t0 + (k - 1) * h, h, u, y)
        ref = orbit_environment(m, k * h)
        for name, value in ref.items():
            assert np.array_equal(y[name], value), name


def test_defaults_come_from_the_tle_file():
    l1, l2 = read_tle_file()
    assert ORBIT.port("tle_line1").start == l1 and ORBIT.port("tle_line2").start == l2


def test_state_round_trip():
    a = OrbitAdapter({"epoch_utc": "2026-03-01T00:00:00Z"})
    u, y = _ports("input"), _ports("output")
    a.initialize(0.0, u, y)
    a.step(0.0, 100.0, u, y)
    s = json.loads(json.dumps(a.get_state()))
    a.step(100.0, 1.0, u, y)
    y1 = {k: v.copy() for k, v in y.items()}
    b = OrbitAdapter({"epoch_utc": "2026-03-01T00:00:00Z"})
    b.set_state(s)
    b.step(100.0, 1.0, u, y)
    for k in y:
        assert np.array_equal(y[k], y1[k])


@pytest.mark.parametrize("params,name", [
    ({"tle_line1": "1 25544U nonsense"}, "tle_line1"),
    ({"tle_line2": ORBIT.port("tle_line2").start[:-1] + str((int(ORBIT.port("tle_line2").start[-1]) + 1) % 10)},
     "tle_line2"),  # wrong checksum
    ({"epoch_utc": "June 21st"}, "epoch_utc"),
    ({"epoch_utc": "2026-02-30T00:00:00Z"}, "epoch_utc"),
])
def test_bad_parameters_raise_parameter_error(params, name):
    with pytest.raises(ParameterError) as e:
        OrbitAdapter(params)
    assert e.value.parameter == name and name in str(e.value)


def test_sgp4_failure_at_a_step_raises_runtime_error():
    a = OrbitAdapter({})
    u, y = _ports("input"), _ports("output")
    a.initialize(0.0, u, y)
    with pytest.raises(RuntimeError, match="SGP4 error"):
        a.step(0.0, 3000 * 86400.0, u, y)

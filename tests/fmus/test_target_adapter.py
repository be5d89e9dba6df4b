"""Target adapter: outputs equal models.target called directly, state round trip, errors."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fmus.adapter import ParameterError
from fmus.target import TargetAdapter
from interfaces.target import TARGET
from models.target import default_target_parameters, initial_state, make_target, propagate_target, target_outputs


def _ports(causality):
    return {p.name: np.array(p.starts(), dtype=float) for p in TARGET.by_causality(causality)}


def test_parameter_defaults_are_the_parameter_set():
    d = default_target_parameters()
    for p in TARGET.parameters:
        assert p.starts() == (d[p.name] if isinstance(d[p.name], list) else [d[p.name]]), p.name
        assert p.source


def test_outputs_equal_model_functions_exactly():
    params = {"w0_T": [0.1, -0.2, 0.3], "p0_H_T": [1.0, 2.0, -0.5], "fixture": 3}
    a = TargetAdapter(params)
    m = make_target(params)
    u, y = _ports("input"), _ports("output")
    assert set(y) == set(target_outputs(m, initial_state(m), 0.0))
    u["n_orbit"][:] = 0.00113
    u["wrench_T"][:] = [0.2, -0.1, 0.05, 0.001, 0.0, -0.002]
    h, t = 0.01, 5.0
    a.initialize(t, u, y)
    x = initial_state(m)
    for name, v in target_outputs(m, x, 0.00113).items():
        assert np.array_equal(y[name], v), name
    for _ in range(10):
        a.step(t, h, u, y)
        x = propagate_target(m, x, t, h, 0.00113, u["wrench_T"])
        t += h
        for name, v in target_outputs(m, x, 0.00113).items():
            assert np.array_equal(y[name], v), name


def test_state_round_trip_is_exact():
    a = TargetAdapter({})
    u, y = _ports("input"), _ports("output")
    a.initialize(0.0, u, y)
    a.step(0.0, 0.05, u, y)
    s = json.loads(json.dumps(a.get_state()))
    a.step(0.05, 0.05, u, y)
    y1 = {k: v.copy() for k, v in y.items()}
    a.set_state(s)
    a.step(0.05, 0.05, u, y)
    for k in y:
        assert np.array_equal(y[k], y1[k]), k


@pytest.mark.parametrize("params,name", [
    ({"mass": 0.0}, "mass"),
    ({"I_T": [0.01, 0.01, 0.05]}, "I_T"),
    ({"I_T": [0.0, 0.01, 0.01]}, "I_T"),
    ({"quat0_H_T": [0.0, 0.0, 0.0, 0.0]}, "quat0_H_T"),
    ({"fixture": 0}, "fixture"),
])
def test_bad_parameters_raise_parameter_error(params, name):
    with pytest.raises(ParameterError) as e:
        TargetAdapter(params)
    assert e.value.parameter == name


def test_nan_input_raises_runtime_error_naming_target_and_time():
    a = TargetAdapter({})
    u, y = _ports("input"), _ports("output")
    a.initialize(0.0, u, y)
    u["wrench_T"][0] = np.nan
    with pytest.raises(RuntimeError, match=r"Target.*t = 2\.001 s"):
        a.step(2.0, 0.01, u, y)

"""Chaser adapter: outputs equal the model functions called directly; state snapshot; parameter and NaN errors."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from fmus.adapter import ModelAdapter, ParameterError
from fmus.chaser import ChaserAdapter
from interfaces.chaser import CHASER
from models import chaser as ch
from models.chaser_model import build_model, load_params, parameter_sources


def _ports(ports):
    return {p.name: np.array(p.starts(), dtype=float) for p in ports}


def _inputs(t: float) -> dict:
    u = _ports(CHASER.inputs)
    u["tau_arm"][:] = [0.5 * np.cos(0.7 * t), 0.4 * np.cos(0.5 * t), 0.3 * np.cos(t), 0.02, -0.01, 0.002]
    u["tau_rw"][:] = [0.05, -0.1 * np.sin(t), 0.08]
    u["wrench_base_B"][:] = [1.0, 0.0, -0.5, 0.0, 0.1, 0.0]
    u["wrench_E"][:] = [0.2, 0.1, -0.3, 0.01, 0.0, 0.02]
    return u


def test_ports_match_model_and_parameter_set():
    assert issubclass(ChaserAdapter, ModelAdapter) and ChaserAdapter.component is CHASER
    fields = {f.name for f in dataclasses.fields(ch.ChaserOutputs)}
    assert {p.name for p in CHASER.outputs} == fields | {"actuator_work"}  # the adapter accumulates the work
    params, sources = load_params(), parameter_sources()
    for port in CHASER.parameters:
        assert np.allclose(port.starts(), np.ravel(getattr(params, port.name))), port.name
        assert port.source == sources[port.name] and port.source
    assert set(sources) >= {p.name for p in CHASER.parameters}


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_adapter_outputs_equal_model_functions(mode):
    h, n = 0.01, 30
    adapter = ChaserAdapter({"mode": mode, "base_mass": 140.0,  # size-1 ports come as Python scalars
                             "q0_arm": np.array([0.1, -2.4, 2.2, -1.4, -1.5, 0.2])})
    u, y = _inputs(0.0), _ports(CHASER.outputs)
    adapter.initialize(0.0, u, y)
    cm = build_model(load_params(mode=mode, base_mass=140.0, q0_arm=(0.1, -2.4, 2.2, -1.4, -1.5, 0.2)))
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    ref = ch.observe(cm, data, q, v)
    for p in CHASER.outputs[:-1]:
        assert np.array_equal(y[p.name], getattr(ref, p.name)), p.name
    work = [0.0]
    for k in range(n):
        t = k * h
        u = _inputs(t)
        adapter.step(t, h, u, y)
        q, v = ch.simulate(cm, data, q, v, t, h, mode, u["tau_arm"], u["tau_rw"], u["wrench_base_B"], u["wrench_E"],
                           work=work)
    ref = ch.observe(cm, data, q, v)
    for p in CHASER.outputs[:-1]:
        assert np.array_equal(y[p.name], getattr(ref, p.name)), p.name
    assert y["actuator_work"][0] == work[0] and (mode == 0 or work[0] != 0.0)
    assert np.abs(y["dq_arm"]).max() > 1e-3 and adapter.t == pytest.approx(n * h)


def test_state_snapshot_is_json_and_restores():
    adapter = ChaserAdapter({})
    u, y = _inputs(0.0), _ports(CHASER.outputs)
    adapter.initialize(0.0, u, y)
    adapter.step(0.0, 0.02, u, y)
    snap = json.loads(json.dumps(adapter.get_state()))
    adapter.step(0.02, 0.02, u, y)
    first = {k: v.copy() for k, v in y.items()}
    adapter.set_state(snap)
    adapter.step(0.02, 0.02, u, y)
    for k in first:
        assert np.array_equal(first[k], y[k]), k


@pytest.mark.parametrize("params,name", [({"mode": 3}, "mode"), ({"mode": np.array([-1])}, "mode"),
                                         ({"base_mass": np.array([0.0])}, "base_mass"),
                                         ({"base_inertia": np.array([1.0, 1.0, 3.0])}, "base_inertia"),
                                         ({"rw_inertia_spin": np.array([-0.01])}, "rw_inertia_spin"),
                                         ({"rw_inertia_transverse": np.array([0.001])}, "rw_inertia_spin"),
                                         ({"dt_internal": np.array([-1e-3])}, "dt_internal")])
def test_bad_parameters_raise_parameter_error(params, name):
    with pytest.raises(ParameterError) as e:
        ChaserAdapter(params)
    assert e.value.parameter == name


def test_nan_state_raises_runtime_error_with_component_and_time():
    adapter = ChaserAdapter({})
    u, y = _inputs(0.0), _ports(CHASER.outputs)
    adapter.initialize(0.0, u, y)
    u["wrench_E"][0] = np.nan
    with pytest.raises(RuntimeError, match=r"Chaser.*t = 0\.51"):
        adapter.step(0.5, 0.01, u, y)

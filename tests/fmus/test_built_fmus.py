"""The built project FMUs: zero validation problems, same outputs as their models, real state save/restore,
and they step in libcosim too."""
from __future__ import annotations

import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest

from fmus.build import FMUS, adapter_class, build
from fmus.check import check
from master.execution import Execution
from master.recorder import Recorder
from master.system import System

STEPS = {"Orbit": (5, 1.0), "Target": (50, 1e-3), "Chaser": (50, 1e-3)}


def _steps(name: str) -> tuple[int, float]:
    """Steps and step size for the checks: the table above, else 20 steps of the component's own step."""
    return STEPS.get(name) or (20, adapter_class(name).component.default_step)


@pytest.fixture(scope="module", params=sorted(FMUS))
def fmu(request):
    return request.param, build(request.param)


def test_three_way_check(fmu):
    name, path = fmu
    results = check(path, steps=10)
    assert [r[0] for r in results] == ["fmpy validation", "our master", "libcosim"]
    for label, ok, detail in results:
        assert ok, f"{name}: {label}: {detail}"
    assert results[0][2] == "0 problems"


def test_resources_and_variables(fmu):
    name, path = fmu
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        assert f"resources/hils_{name.lower()}.py" in names
        assert z.read("resources/slavemodule.txt").decode().strip() == f"hils_{name.lower()}"
        reqs = z.read("resources/requirements.txt").decode()
        assert "numpy==" in reqs and "pin==" in reqs and "sgp4==" in reqs
        assert any(n.startswith("resources/models/") for n in names)
    from fmpy import read_model_description

    md = read_model_description(str(path))
    comp = adapter_class(name).component
    by_name = {v.name: v for v in md.modelVariables}
    assert set(by_name) == set(comp.scalar_names())
    for p in comp.ports:
        for n, unit in zip(p.scalar_names(), p.element_units()):
            v = by_name[n]
            assert v.causality == p.causality
            if p.causality == "parameter":
                assert v.variability in ("tunable", "fixed")
            if p.type == "Real" and unit:
                assert v.unit == unit
    assert md.coSimulation.canGetAndSetFMUstate


def test_outputs_equal_the_model(fmu, tmp_path):
    """The FMU stepped by our master gives exactly what its adapter (the model functions) gives directly."""
    name, path = fmu
    n, h = _steps(name)
    s = System("one", start=0.0, stop=n * h, step=h)
    s.add("x", path)
    rec = tmp_path / "out.parquet"
    res = Execution(s, "jacobi", [Recorder(rec)]).run()
    assert res.error is None, res.error
    table = pq.read_table(rec)
    cls = adapter_class(name)
    comp = cls.component
    params = {p.name: (p.starts()[0] if p.size == 1 else np.array(p.starts())) for p in comp.parameters}
    a = cls(params)
    u = {p.name: np.array(p.starts(), dtype=float) for p in comp.inputs}
    y = {p.name: np.array(p.starts(), dtype=float) for p in comp.outputs}
    a.initialize(0.0, u, y)
    rows = [{k: v.copy() for k, v in y.items()}]
    for k in range(n):
        a.step(k * h, h, u, y)
        rows.append({kk: v.copy() for kk, v in y.items()})
    for p in comp.outputs:
        if p.name in comp.wall_clock_outputs:
            continue
        for i, col in enumerate(p.scalar_names()):
            got = table.column(f"x.{col}").to_numpy()
            want = np.array([r[p.name][i] for r in rows])
            np.testing.assert_array_equal(got, want, err_msg=f"{name}.{col}")


def test_fmu_state_restores_the_model(fmu):
    name, path = fmu
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    d = extract(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    n, h = _steps(name)
    skip = adapter_class(name).component.wall_clock_outputs
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real" and v.name.split("[")[0] not in skip]
    for k in range(3):
        f.doStep(k * h, h)
    state = f.getFMUstate()
    for k in range(3, 6):
        f.doStep(k * h, h)
    first = f.getReal(outs)
    f.setFMUstate(state)
    for k in range(3, 6):
        f.doStep(k * h, h)
    # equal to round-off (the Controller's QP warm start is not part of its state: a restored controller solves
    # cold once, which changes the last bits of its plan)
    np.testing.assert_allclose(f.getReal(outs), first, rtol=1e-12, atol=1e-12)
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()

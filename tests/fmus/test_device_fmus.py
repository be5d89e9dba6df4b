"""The built device FMUs and LabMapping.fmu: validation, variables, outputs, state with noise, the lab loop."""
from __future__ import annotations

import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest

from fmus.build import adapter_class, build
from fmus.check import check
from master.execution import Execution
from master.recorder import Recorder
from master.system import System

DEVICES = ("UR5e", "UR10", "Rail", "HexE", "D415", "ZED", "SunLamp", "LabMapping")
_DTYPE = {"Real": float, "Integer": np.int64, "Boolean": bool}


@pytest.fixture(scope="module")
def built():
    return {name: build(name) for name in DEVICES}


@pytest.mark.parametrize("name", DEVICES)
def test_three_way_check(built, name):
    results = check(built[name], steps=10)
    assert [r[0] for r in results] == ["fmpy validation", "our master", "libcosim"]
    for label, ok, detail in results:
        assert ok, f"{name}: {label}: {detail}"
    assert results[0][2] == "0 problems"


@pytest.mark.parametrize("name", DEVICES)
def test_variables_are_the_interface(built, name):
    from fmpy import read_model_description

    path = built[name]
    with zipfile.ZipFile(path) as z:
        assert z.read("resources/slavemodule.txt").decode().strip() == f"hils_{name.lower()}"
    md = read_model_description(str(path))
    comp = adapter_class(name).component
    by_name = {v.name: v for v in md.modelVariables}
    assert set(by_name) == set(comp.scalar_names())
    for p in comp.ports:
        for n, unit in zip(p.scalar_names(), p.element_units()):
            v = by_name[n]
            assert v.causality == p.causality and v.type == p.type, n
            if p.causality == "parameter":
                assert v.variability == "fixed" and p.source, n
            if p.type == "Real" and unit:
                assert v.unit == unit, n
    assert md.coSimulation.canGetAndSetFMUstate
    assert float(md.defaultExperiment.stepSize) == pytest.approx(comp.default_step)


def _adapter_run(name, n, h):
    cls = adapter_class(name)
    comp = cls.component
    params = {p.name: (p.starts()[0] if p.size == 1 else np.array(p.starts())) for p in comp.parameters}
    a = cls(params)
    u = {p.name: np.array(p.starts(), dtype=_DTYPE[p.type]) for p in comp.inputs}
    y = {p.name: np.array(p.starts(), dtype=_DTYPE[p.type]) for p in comp.outputs}
    a.initialize(0.0, u, y)
    rows = [{k: v.copy() for k, v in y.items()}]
    for k in range(n):
        a.step(k * h, h, u, y)
        rows.append({kk: v.copy() for kk, v in y.items()})
    return comp, rows


@pytest.mark.parametrize("name", DEVICES)
def test_outputs_equal_the_adapter(built, name, tmp_path):
    """Alone in our master with its start inputs, every output (Real, Integer, Boolean; noise included, seeded)
    equals the adapter stepped directly."""
    comp = adapter_class(name).component
    h = comp.default_step
    n = 40
    s = System("one", start=0.0, stop=n * h, step=h)
    s.add("x", built[name])
    rec = tmp_path / "out.parquet"
    res = Execution(s, "jacobi", [Recorder(rec)]).run()
    assert res.error is None, res.error
    table = pq.read_table(rec)
    comp, rows = _adapter_run(name, n, h)
    for p in comp.outputs:
        for i, col in enumerate(p.scalar_names()):
            got = table.column(f"x.{col}").to_numpy()
            want = np.array([r[p.name][i] for r in rows])
            np.testing.assert_array_equal(got, want, err_msg=f"{name}.{col}")


@pytest.mark.parametrize("name", ["HexE", "D415", "ZED", "UR5e", "Rail", "LabMapping"])
def test_fmu_state_restores_the_model_and_the_noise(built, name):
    """getFMUstate after 5 steps, 5 more steps, setFMUstate, the same 5 steps: identical outputs (the noise too)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = built[name]
    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="s")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    h = adapter_class(name).component.default_step
    outs = [v for v in md.modelVariables if v.causality == "output"]
    reals = [v.valueReference for v in outs if v.type == "Real"]
    bools = [v.valueReference for v in outs if v.type == "Boolean"]
    ints = [v.valueReference for v in outs if v.type == "Integer"]

    def read():
        return f.getReal(reals), f.getBoolean(bools) if bools else [], f.getInteger(ints) if ints else []

    for k in range(5):
        f.doStep(k * h, h)
    state = f.getFMUstate()
    for k in range(5, 10):
        f.doStep(k * h, h)
    first = read()
    f.setFMUstate(state)
    for k in range(5, 10):
        f.doStep(k * h, h)
    assert read() == first
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()


def test_bad_parameter_fails_initialization_naming_it(built):
    s = System("bad", start=0.0, stop=0.01, step=0.002)
    s.add("ur5e", built["UR5e"], {"gain": 50.0})
    res = Execution(s, "jacobi").run()
    assert res.error is not None
    assert "gain" in str(res.error)


def test_the_lab_loop_runs_in_our_master(built, tmp_path):
    """LabMapping -> UR5e (500 Hz), UR10 (125 Hz), Rail; the arms' flange and mock-up -> Hex-E, D415, ZED, SunLamp;
    measured joints, rail and Hex-E wrench -> LabMapping. The default inputs (the capture scenario's initial
    state), the devices starting at the mapping's start: 1 s with no protective stop, end stop or workspace
    violation, the measured relative pose within 0.5 mm of the simulated one (50 um at the end), no contact force
    read back."""
    h = 0.002
    s = System("lab", start=0.0, stop=1.0, step=h)
    s.add("lab", built["LabMapping"])
    s.add("ur5e", built["UR5e"])
    s.add("ur10", built["UR10"], step_multiple=4)
    s.add("rail", built["Rail"])
    s.add("hexe", built["HexE"])
    s.add("d415", built["D415"])
    s.add("zed", built["ZED"])
    s.add("sun", built["SunLamp"], step_multiple=5)
    for a, b in (("lab.q_ur5e_cmd", "ur5e.q_cmd"), ("lab.q_ur10_cmd", "ur10.q_cmd"), ("lab.rail_s_cmd", "rail.s_cmd"),
                 ("rail.s", "ur5e.rail_s"), ("rail.ds", "ur5e.rail_ds"), ("rail.dds", "ur5e.rail_dds"),
                 ("ur5e.q", "lab.q_ur5e_meas"), ("ur10.q", "lab.q_ur10_meas"), ("rail.s_encoder", "lab.rail_s_meas"),
                 ("ur5e.quat_L_flange", "hexe.quat_L_flange"), ("ur5e.v_L_flange", "hexe.v_L_flange"),
                 ("ur5e.a_L_flange", "hexe.a_L_flange"), ("hexe.wrench_tcp_comp", "lab.wrench_tcp_comp"),
                 ("ur5e.p_L_flange", "d415.p_L_flange"), ("ur5e.quat_L_flange", "d415.quat_L_flange"),
                 ("ur10.p_L_mockup", "d415.p_L_mockup"), ("ur10.quat_L_mockup", "d415.quat_L_mockup"),
                 ("ur10.p_L_mockup", "zed.p_L_mockup"), ("ur10.quat_L_mockup", "zed.quat_L_mockup"),
                 ("ur10.v_L_mockup", "zed.v_L_mockup"), ("ur10.a_L_mockup", "zed.a_L_mockup"),
                 ("ur10.p_L_mockup", "sun.p_L_mockup"), ("ur10.quat_L_mockup", "sun.quat_L_mockup")):
        s.connect(a, b)
    rec = tmp_path / "lab.parquet"
    res = Execution(s, "jacobi", [Recorder(rec)]).run()
    assert res.error is None, res.error
    t = pq.read_table(rec)
    col = lambda name: t.column(name).to_numpy()  # noqa: E731
    assert not col("ur5e.protective_stop").any() and not col("ur10.protective_stop").any()
    assert not col("rail.end_stop").any() and not col("rail.overspeed").any()
    assert not col("lab.workspace_violation").any()
    # the lab's tracking error (servo lag, latency, q0 rounded to 0.1 mrad) while the rail creeps (16 mm in 1 s)
    # to the continuous cost minimum (the start search has a 5 cm grid); e[0] is before any value exchange
    e = col("lab.rel_pos_error")
    assert e[1:].max() < 5e-4 and e[-1] < 5e-5 and col("lab.rel_rot_error")[-1] < 1e-4
    f = np.stack([col(f"lab.wrench_E_meas[{i}]") for i in (1, 2, 3)], axis=1)
    assert np.abs(f[-100:]).max() < 0.5  # tared: noise and drift only
    assert col("hexe.tare_done")[-1]
    assert col("zed.pose_valid")[-1] and not col("zed.imu_saturated").any()
    # the D415 sees the mock-up about 0.6 m above the camera: its estimate in L within 3 mm of the true place
    assert col("d415.valid")[-1] and not col("d415.out_of_view").all()
    est = np.array([col(f"d415.p_L_T_est[{i}]")[-1] for i in (1, 2, 3)])
    true = np.array([col(f"ur10.p_L_mockup[{i}]")[-1] for i in (1, 2, 3)])
    assert np.linalg.norm(est - true) < 3e-3
    assert col("sun.achievable")[-1]
    # the lab's mock-up stands where the mapping put it
    p_cmd = np.array([col(f"lab.p_L_mockup_cmd[{i}]")[-1] for i in (1, 2, 3)])
    p_lab = np.array([col(f"ur10.p_L_mockup[{i}]")[-1] for i in (1, 2, 3)])
    assert np.abs(p_cmd - p_lab).max() < 1e-6

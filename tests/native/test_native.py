"""Check the gcc-built native stand-in FMUs numerically with fmpy (FMI 2 and 3) and libcosim (FMI 2 only)."""
from __future__ import annotations

import ctypes
import json
import math
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
    fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import tests.native.build as native_build
from tests.native.build import FMI_HEADERS, KINDS, VALUE_REFERENCES, VERSIONS, build_all, build_native

ALL = [(kind, version) for kind in KINDS for version in VERSIONS[kind]]
CS_KINDS = [kind for kind in KINDS if kind != "me_integrator"]
H = 1e-3  # DefaultExperiment step size


@pytest.fixture(scope="session")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("native")


@pytest.fixture(scope="session")
def fmus(out_dir):
    return build_all(out_dir)


def _slave(fmus, kind, version, tmp_path, guid=None):
    """An fmpy slave of a native FMU; guid overrides the GUID / instantiationToken passed to instantiate."""
    path = fmus[kind, version]
    md = read_model_description(path)
    cls = FMU2Slave if version == 2 else FMU3Slave
    return cls(guid=guid or md.guid, modelIdentifier=md.coSimulation.modelIdentifier,
               unzipDirectory=extract(path, tmp_path), instanceName=kind)


def _initialize(fmu, version, start=0.0):
    if version == 2:
        fmu.instantiate()
        fmu.setupExperiment(startTime=start)
        fmu.enterInitializationMode()
    else:
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=start)
    fmu.exitInitializationMode()


# ---- build ----------------------------------------------------------------------------------------

def test_build_is_cached(fmus, out_dir, monkeypatch):
    path = fmus["gain", 2]
    mtime = path.stat().st_mtime_ns
    monkeypatch.setattr(native_build.subprocess, "run", lambda *a, **k: pytest.fail("gcc ran for a cached FMU"))
    assert build_native("gain", 2, out_dir) == path
    assert path.stat().st_mtime_ns == mtime


@pytest.mark.parametrize("kind,version", ALL)
def test_validates(fmus, kind, version):
    assert validate_fmu(str(fmus[kind, version])) == []


@pytest.mark.parametrize("kind,version", ALL)
def test_exports_every_header_function(fmus, kind, version, tmp_path):
    header = (FMI_HEADERS / f"fmi{version}Functions.h").read_text()
    names = re.findall(rf"FMI{version}_Export\s+\w+TYPE\s+(fmi{version}\w+)\s*;", header)
    assert len(names) == (44 if version == 2 else 75)
    platform = "linux64" if version == 2 else "x86_64-linux"
    unzipped = Path(extract(fmus[kind, version], tmp_path))
    lib = ctypes.CDLL(str(unzipped / "binaries" / platform / f"native_{kind}_fmi{version}.so"))
    assert [n for n in names if not hasattr(lib, n)] == []


def test_model_identifier_makes_distinct_copies(out_dir):
    a, b = build_native("gain", 2, out_dir, "gain_a"), build_native("gain", 2, out_dir, "gain_b")
    mds = read_model_description(a), read_model_description(b)
    assert [md.coSimulation.modelIdentifier for md in mds] == ["gain_a", "gain_b"]
    assert mds[0].guid != mds[1].guid
    with pytest.raises(ValueError):
        build_native("me_integrator", 3, out_dir)


# ---- fmpy: numbers --------------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_source_is_sine(fmus, version):
    res = simulate_fmu(fmus["source", version], start_values={"amplitude": 2.0, "frequency": 3.0, "offset": 0.5})
    t = res["time"]
    assert len(t) == 1001 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(res["y"], 2.0 * np.sin(2 * np.pi * 3.0 * t) + 0.5, rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_integrator_is_exact_for_constant_input(fmus, version):
    u = np.array([(0.0, 2.5), (1.0, 2.5)], dtype=[("time", np.float64), ("u", np.float64)])
    res = simulate_fmu(fmus["integrator", version], start_values={"x0": 0.5}, input=u)
    np.testing.assert_allclose(res["x"], 0.5 + 2.5 * res["time"], rtol=0, atol=1e-12)
    assert res["x"][-1] == pytest.approx(3.0, abs=1e-12)


@pytest.mark.parametrize("kind", ["gain", "discard", "nan"])
@pytest.mark.parametrize("version", [2, 3])
def test_gain(fmus, kind, version):
    u = np.array([(0.0, 3.0), (1.0, 3.0)], dtype=[("time", np.float64), ("u", np.float64)])
    res = simulate_fmu(fmus[kind, version], start_values={"k": -2.0, "c": 0.25}, input=u, stop_time=0.4)
    np.testing.assert_array_equal(res["y"], np.full(len(res), -2.0 * 3.0 + 0.25))


@pytest.mark.parametrize("version", [2, 3])
def test_gain_output_follows_input_without_step(fmus, version, tmp_path):
    fmu = _slave(fmus, "gain", version, tmp_path)
    vr = VALUE_REFERENCES["gain"]
    fmu.instantiate()
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        set_, get = fmu.setReal, fmu.getReal
    else:
        fmu.enterInitializationMode(startTime=0.0)
        set_, get = fmu.setFloat64, fmu.getFloat64
    set_([vr["k"], vr["c"]], [4.0, 1.0])
    set_([vr["u"]], [2.0])
    assert get([vr["y"]]) == [9.0]  # in initialization mode
    fmu.exitInitializationMode()
    set_([vr["u"]], [-1.0])
    assert get([vr["y"]]) == [-3.0]  # in step mode, before any doStep
    with pytest.raises(FMICallException):
        set_([vr["k"]], [5.0])  # fixed parameter after initialization
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_discard_raises_at_t_discard(fmus, version):
    reached = []
    with pytest.raises(FMICallException) as info:
        simulate_fmu(fmus["discard", version], start_values={"t_discard": 0.3},
                     step_finished=lambda t, recorder: reached.append(t) or True)
    assert info.value.status == 2  # discard
    assert reached[-1] == pytest.approx(0.3, abs=1e-9)  # the step starting at 0.3 is the first discarded


@pytest.mark.parametrize("version", [2, 3])
def test_nan_from_t_nan(fmus, version):
    u = np.array([(0.0, 1.0), (1.0, 1.0)], dtype=[("time", np.float64), ("u", np.float64)])
    res = simulate_fmu(fmus["nan", version], start_values={"t_nan": 0.25, "k": 2.0}, input=u)
    t, y = res["time"], res["y"]
    late = t >= 0.25 - 1e-9
    assert late.sum() == 751 and np.isnan(y[late]).all()
    np.testing.assert_array_equal(y[~late], 2.0)


def test_me_integrator_cvode(fmus):
    res = simulate_fmu(fmus["me_integrator", 2], solver="CVode", start_values={"a": 2.0, "x0": 1.5},
                       relative_tolerance=1e-10, output_interval=0.01, stop_time=2.0)
    exact = 1.5 * np.exp(-2.0 * res["time"])
    np.testing.assert_allclose(res["x"], exact, rtol=1e-6, atol=0)
    assert res["time"][-1] == pytest.approx(2.0)


# ---- fmpy: FMU state and instantiation ------------------------------------------------------------

@pytest.mark.parametrize("kind", ["integrator", "gain", "source"])
@pytest.mark.parametrize("version", [2, 3])
def test_fmu_state_roundtrip(fmus, kind, version, tmp_path):
    fmu = _slave(fmus, kind, version, tmp_path)
    _initialize(fmu, version)
    vr = VALUE_REFERENCES[kind]
    out = vr["x"] if "x" in vr else vr["y"]
    set_, get = (fmu.setReal, fmu.getReal) if version == 2 else (fmu.setFloat64, fmu.getFloat64)
    if "u" in vr:
        set_([vr["u"]], [1.5])
    t = 0.0
    for _ in range(10):
        fmu.doStep(t, 0.01)
        t += 0.01
    state = fmu.getFMUState()
    fmu.doStep(t, 0.01)
    first = get([out])[0]
    fmu.doStep(t + 0.01, 0.01)  # move on, then go back
    fmu.setFMUState(state)
    fmu.doStep(t, 0.01)
    assert get([out])[0] == first
    blob = fmu.serializeFMUState(state)
    restored = fmu.deserializeFMUState(blob) if version == 3 else fmu.deSerializeFMUstate(blob)
    fmu.setFMUState(restored)
    fmu.doStep(t, 0.01)
    assert get([out])[0] == first
    if kind == "integrator":
        assert first == pytest.approx(1.5 * 0.11, abs=1e-14)
    fmu.freeFMUState(state)
    fmu.freeFMUState(restored)
    fmu.terminate()
    fmu.freeInstance()


def _fmi2_logged_instantiate(fmu, logging_on):
    from fmpy.fmi2 import calloc, free
    from fmpy.logging import addLoggerProxy

    messages = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: messages.append((status, msg.decode())))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    try:
        fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        return True, messages
    except Exception:
        return False, messages


@pytest.mark.parametrize("version", [2, 3])
def test_wrong_token_returns_null_and_logs(fmus, version, tmp_path):
    fmu = _slave(fmus, "gain", version, tmp_path, guid="{not-the-guid}")
    if version == 2:
        ok, messages = _fmi2_logged_instantiate(fmu, logging_on=False)
    else:
        messages = []
        try:
            fmu.instantiate(logMessage=lambda env, status, cat, msg: messages.append((status, msg.decode())))
            ok = True
        except Exception:
            ok = False
    assert not ok
    assert len(messages) == 1 and messages[0][0] == 3 and "{not-the-guid}" in messages[0][1]


def test_fmi2_logger_honours_logging_on(fmus, tmp_path):
    for logging_on, expected in [(False, []), (True, [(0, "instantiated")])]:
        fmu = _slave(fmus, "source", 2, tmp_path / str(logging_on))
        ok, messages = _fmi2_logged_instantiate(fmu, logging_on)
        assert ok and messages == expected
        fmu.freeInstance()


# ---- libcosim (FMI 2 only: it crashes on FMI 3), each run in a subprocess ------------------------

_LIBCOSIM = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
log_output_level(CosimLogLevel.ERROR)
spec = json.loads(sys.stdin.read())
ex = CosimExecution.from_step_size(step_size=spec["step_ns"])
slaves = [CosimLocalSlave(fmu_path=path, instance_name=name) for name, path in spec["slaves"]]
index = [ex.add_local_slave(s) for s in slaves]
for s, vr, value in spec["initial"]:
    assert ex.real_initial_value(index[s], vr, value)
for a, vra, b, vrb in spec["connections"]:
    assert ex.connect_real_variables(index[a], vra, index[b], vrb) == 0
observer = CosimObserver.create_last_value()
ex.add_observer(observer)
ok = ex.simulate_until(target_time=spec["until_ns"])
print(json.dumps({"ok": ok, "time_ns": ex.status().current_time,
                  "values": [observer.last_real_values(index[s], [vr])[0] for s, vr in spec["observe"]]}))
"""


def _libcosim(slaves, until, initial=(), connections=(), observe=(), step=H):
    spec = {"step_ns": round(step * 1e9), "until_ns": round(until * 1e9), "slaves": [[n, str(p)] for n, p in slaves],
            "initial": list(initial), "connections": list(connections), "observe": list(observe)}
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM], input=json.dumps(spec), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("kind", CS_KINDS)
def test_libcosim_loads_and_steps(fmus, kind):
    vr = VALUE_REFERENCES[kind]
    out = vr["x"] if "x" in vr else vr["y"]
    initial = [[0, vr["u"], 2.0]] if "u" in vr else []
    r = _libcosim([(kind, fmus[kind, 2])], until=0.4, initial=initial, observe=[[0, out]])
    assert r["ok"] and r["time_ns"] == 400_000_000
    expected = {"source": math.sin(2 * math.pi * 0.4), "integrator": 0.8}.get(kind, 2.0)
    assert r["values"][0] == pytest.approx(expected, abs=1e-12)


def test_libcosim_source_value(fmus):
    vr = VALUE_REFERENCES["source"]
    r = _libcosim([("src", fmus["source", 2])], until=0.737, observe=[[0, vr["y"]]],
                  initial=[[0, vr["amplitude"], 3.0], [0, vr["frequency"], 2.0], [0, vr["offset"], -1.0]])
    assert r["ok"]
    assert r["values"][0] == pytest.approx(3.0 * math.sin(2 * math.pi * 2.0 * 0.737) - 1.0, abs=1e-12)


def test_libcosim_discard_and_nan(fmus):
    d = VALUE_REFERENCES["discard"]
    r = _libcosim([("d", fmus["discard", 2])], until=1.0, observe=[[0, d["y"]]])
    assert not r["ok"] and r["time_ns"] == 500_000_000  # the step starting at t_discard is refused
    n = VALUE_REFERENCES["nan"]
    r = _libcosim([("n", fmus["nan", 2])], until=1.0, initial=[[0, n["u"], 1.0]], observe=[[0, n["y"]]])
    assert r["ok"] and math.isnan(r["values"][0])


def test_libcosim_connection_is_jacobi_one_step_delay(fmus):
    """libcosim hands an input the upstream output of the PREVIOUS communication point:
    at t_n, gain.u == source.y(t_{n-1}) and gain.y == k*source.y(t_{n-1}) + c."""
    s, g = VALUE_REFERENCES["source"], VALUE_REFERENCES["gain"]
    t_end = 0.25 + 0.05  # avoid the sine's extremum so a delay shows clearly
    r = _libcosim([("src", fmus["source", 2]), ("gain", fmus["gain", 2])], until=t_end,
                  initial=[[1, g["k"], 2.0], [1, g["c"], 0.5]], connections=[[0, s["y"], 1, g["u"]]],
                  observe=[[0, s["y"]], [1, g["u"]], [1, g["y"]]])
    y_src, u_gain, y_gain = r["values"]
    assert y_src == pytest.approx(math.sin(2 * math.pi * t_end), abs=1e-12)
    assert u_gain == pytest.approx(math.sin(2 * math.pi * (t_end - H)), abs=1e-12)
    assert y_gain == pytest.approx(2.0 * math.sin(2 * math.pi * (t_end - H)) + 0.5, abs=1e-12)
    assert abs(u_gain - y_src) > 1e-3  # i.e. NOT the same-step value


def test_libcosim_chain_of_50_distinct_gains(fmus, out_dir):
    """50 gain copies with distinct model identifiers load in one process; each link adds one step of delay."""
    n = 50
    with ThreadPoolExecutor() as pool:
        gains = list(pool.map(lambda i: build_native("gain", 2, out_dir, f"gain{i}"), range(1, n + 1)))
    s, g = VALUE_REFERENCES["source"], VALUE_REFERENCES["gain"]
    slaves = [("src", fmus["source", 2])] + [(f"gain{i}", p) for i, p in enumerate(gains, 1)]
    connections = [[0, s["y"], 1, g["u"]]] + [[i, g["y"], i + 1, g["u"]] for i in range(1, n)]
    r = _libcosim(slaves, until=0.3, initial=[[i, g["c"], 0.01] for i in range(1, n + 1)],
                  connections=connections, observe=[[n, g["y"]]])
    assert r["ok"]
    assert r["values"][0] == pytest.approx(math.sin(2 * math.pi * (0.3 - n * H)) + n * 0.01, abs=1e-12)

"""The same SSP run in our master (Jacobi) and in libcosim (the reference fixed-step master): equal trajectories.

libcosim runs in a subprocess (it can crash the interpreter) and reads the .ssp archive itself; it writes its
trajectories, observed with a last-value observer after every base step, to a .npy file."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from fmpy import read_model_description

from master.execution import Execution
from master.recorder import Recorder
from master.ssp import read_ssp, write_ssp
from master.system import System
from tests.native.build import VALUE_REFERENCES

pytest.importorskip("libcosimpy")

H = 1e-3
STOP = 1.0
N = 5

_LIBCOSIM = r"""
import json, sys
import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
log_output_level(CosimLogLevel.ERROR)
spec = json.loads(sys.argv[1])
ex = CosimExecution.from_ssp_file(spec["ssp"])
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
idx = {n: ex.slave_index_from_instance_name(n) for n, _vr in spec["observe"]}
times, rows = [], []
for k in range(spec["steps"]):
    assert ex.step(1), f"libcosim step {k} failed"
    times.append(ex.status().current_time)
    rows.append([obs.last_real_values(idx[n], [vr])[0] for n, vr in spec["observe"]])
np.save(spec["out"], np.column_stack([np.array(times, dtype=np.int64) * 1e-9, np.array(rows)]))
"""


def connectors(fmu):
    md = read_model_description(str(fmu))
    return [(v.name, v.causality, "Real", v.unit or "") for v in md.modelVariables
            if v.causality in ("input", "output", "parameter")]


def libcosim(ssp, steps, observe, out):
    """Run `ssp` in libcosim for `steps` base steps; rows (t_k, observed values...) for k = 1..steps."""
    spec = {"ssp": str(ssp), "steps": steps, "observe": observe, "out": str(out)}
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM, json.dumps(spec)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out)


def ours(ssp, out):
    system, tmp = read_ssp(ssp)
    try:
        res = Execution(system, "jacobi", [Recorder(out)]).run()
    finally:
        if tmp is not None:
            tmp.cleanup()
    assert res.error is None, res.error
    return system, pq.read_table(out)


@pytest.fixture(scope="module")
def chain_ssp(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("libcosim_chain")
    s = System("chain", start=0.0, stop=STOP, step=H)
    s.add("src", fmus["source", 2], {"amplitude": 1.5, "frequency": 2.0, "offset": 0.25})
    prev = "src.y"
    for i in range(1, N + 1):
        s.add(f"g{i}", fmus["gain", 2], {"k": 1.0 + 0.1 * i, "c": 0.01 * i})
        s.connect(prev, f"g{i}.u")
        prev = f"g{i}.y"
    conns = {name: connectors(spec.source) for name, spec in s.components.items()}
    return write_ssp(s, d / "chain.ssp", conns), d


def test_chain_matches_libcosim(chain_ssp):
    ssp, d = chain_ssp
    y_src, y_gain = VALUE_REFERENCES["source"]["y"], VALUE_REFERENCES["gain"]["y"]
    names = ["src"] + [f"g{i}" for i in range(1, N + 1)]
    ref = libcosim(ssp, round(STOP / H), [["src", y_src]] + [[f"g{i}", y_gain] for i in range(1, N + 1)],
                   d / "libcosim.npy")
    system, tb = ours(ssp, d / "ours.parquet")
    assert system.step == H and system.stop == STOP
    t = tb["time"].to_numpy()
    assert len(t) == ref.shape[0] + 1
    assert np.max(np.abs(t[1:] - ref[:, 0])) < 1e-15  # libcosim's clock counts integer nanoseconds
    deviation = {}
    for j, n in enumerate(names, 1):
        y = tb[f"{n}.y"].to_numpy()[1:]
        deviation[n] = float(np.max(np.abs(y - ref[:, j])))
    print("max |ours - libcosim|:", deviation)
    assert max(deviation.values()) <= 1e-12, deviation
    # and the parameters from the .ssv files were applied on both sides (not the FMU defaults)
    expected_src = 1.5 * np.sin(2 * np.pi * 2.0 * t[1:]) + 0.25
    assert np.max(np.abs(ref[:, 1] - expected_src)) < 1e-12
    g5 = ref[:, N + 1]
    assert np.ptp(g5) > 1.0  # a live signal, propagated through all five gains


def test_multirate_matches_libcosim(fmus, tmp_path):
    """A slow integrator (step multiple 4, from osp:StepSizeHint) between fast components: same trajectories.
    libcosim transfers a connection when stepCounter % lcm(m_src, m_dst) == 0, so a fast consumer of the slow
    output sees the value of its last completed step, never the end value of the step still in progress."""
    s = System("mr", start=0.0, stop=0.2, step=H)
    s.add("src", fmus["source", 2], {"offset": 0.5})
    s.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=4)
    s.add("g", fmus["gain", 2], {"k": 2.0})
    s.connect("src.y", "int.u")
    s.connect("int.x", "g.u")
    conns = {name: connectors(spec.source) for name, spec in s.components.items()}
    ssp = write_ssp(s, tmp_path / "mr.ssp", conns)
    observe = [["src", VALUE_REFERENCES["source"]["y"]], ["int", VALUE_REFERENCES["integrator"]["x"]],
               ["g", VALUE_REFERENCES["gain"]["y"]]]
    ref = libcosim(ssp, 200, observe, tmp_path / "libcosim.npy")
    system, tb = ours(ssp, tmp_path / "ours.parquet")
    assert system.components["int"].step_multiple == 4
    deviation = {n: float(np.max(np.abs(tb[f"{n}.{v}"].to_numpy()[1:] - ref[:, j])))
                 for j, (n, v) in enumerate([("src", "y"), ("int", "x"), ("g", "y")], 1)}
    print("max |ours - libcosim| (multi-rate):", deviation)
    assert deviation["src"] <= 1e-12
    assert deviation["int"] <= 1e-12, deviation
    assert deviation["g"] <= 1e-12, deviation

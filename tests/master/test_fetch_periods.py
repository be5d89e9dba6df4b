"""The master fetches each output only where something reads it: recorded data, held inputs and stop conditions stay
what they are when everything is fetched after every step (master.wiring periods, Jacobi's unchanged-input skip)."""
from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from master.execution import Execution
from master.observer import CallbackObserver, Observer, StopWhen
from master.recorder import Recorder
from master.system import System

H = 1e-3


def _system(fmus, stop=0.2):
    """src (1 kHz) -> integrator (every 4 steps) -> gain (1 kHz); a second gain fed by the source, recorded only."""
    s = System("mr", stop=stop, step=H)
    s.add("src", fmus["source", 2], {"offset": 0.5})
    s.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=4)
    s.add("g", fmus["gain", 2], {"k": 2.0})
    s.add("h", fmus["gain", 3], {"k": -1.0})
    s.connect("src.y", "int.u")
    s.connect("int.x", "g.u")
    s.connect("src.y", "h.u")
    return s


class _Grab(Observer):
    """Keeps the run's wiring; reads nothing (period None)."""

    period = None

    def start(self, run):
        self.wiring = run.wiring


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("decimation", [3, 5, 8])
def test_decimated_recording_equals_every_step_recording(fmus, algorithm, decimation, tmp_path):
    full = tmp_path / "full.parquet"
    dec = tmp_path / "dec.parquet"
    assert Execution(_system(fmus), algorithm, [Recorder(full)]).run().error is None
    grab = _Grab()
    assert Execution(_system(fmus), algorithm, [Recorder(dec, decimation=decimation), grab]).run().error is None
    a, b = pq.read_table(full), pq.read_table(dec)
    assert a.column_names == b.column_names and b.num_rows == (a.num_rows - 1) // decimation + 1
    for name in a.column_names:
        assert np.array_equal(a[name].to_numpy()[::decimation], b[name].to_numpy()), name
    period = {f"{grab.wiring.names[i]}.{n}": p for (i, n), p in grab.wiring.period.items()}
    assert period["src.y"] == 1  # h reads it at every step
    assert period["h.y"] == decimation and period["g.y"] == decimation
    assert period["int.x"] == 1  # g (1 kHz) reads it; a 4-step slave is read at the end of each of its steps anyway


def test_jacobi_reads_an_output_for_its_slow_consumer_only(fmus, tmp_path):
    s = System("slow", stop=0.1, step=H)
    s.add("src", fmus["source", 2], {"offset": 0.5})
    s.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=4)
    s.connect("src.y", "int.u")
    grab = _Grab()
    assert Execution(s, "jacobi", [Recorder(tmp_path / "o.parquet", decimation=10), grab]).run().error is None
    assert grab.wiring.period[(0, "y")] == 2  # gcd(consumer every 4 steps, recorder every 10)
    ref = System("slow", stop=0.1, step=H)
    ref.add("src", fmus["source", 2], {"offset": 0.5})
    ref.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=4)
    ref.connect("src.y", "int.u")
    assert Execution(ref, "jacobi", [Recorder(tmp_path / "r.parquet")]).run().error is None
    a, b = pq.read_table(tmp_path / "r.parquet"), pq.read_table(tmp_path / "o.parquet")
    assert np.array_equal(a["int.x"].to_numpy()[::10], b["int.x"].to_numpy())


def test_observers_that_read_every_step_get_fresh_values(fmus):
    """A default observer (period 1) and a watch list see the values of every step; StopWhen watches its variable."""
    seen = []
    cb = CallbackObserver(lambda k, t, w: seen.append(float(w.buf["f8"][w.slot[(0, "y")][1]])), every=1)
    res = Execution(_system(fmus, stop=0.05), "jacobi", [cb]).run()
    assert res.error is None
    t = np.arange(len(seen)) * H
    assert np.allclose(seen, np.sin(2 * np.pi * t) + 0.5, atol=1e-12)
    stop = StopWhen("src.y", (0.5,), 0.0)
    assert stop.watch == ("src.y",) and stop.period is None

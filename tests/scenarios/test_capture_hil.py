"""The lab in the loop (master/scripts/capture_hil.py) through our master: the first 3 s of the reach, where the
lab must follow the simulation - no workspace violation, no protective stop, sub-millimetre arm tracking and the
lab's relative pose within a few millimetres of the simulated one."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[2]


def test_lab_follows_the_simulation_through_the_reach(tmp_path):
    script = tmp_path / "hil_reach.py"
    script.write_text("from master.scripts import capture_hil as _c\nfrom master.scripts.capture_hil import *  # noqa\n\n"
                      "_c.STOP_S = 3.0\n\n\ndef system():\n    return _c.system()\n")
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "master.cli", "run", str(script), "--out", str(out), "--quiet"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] and s["sim_time_s"] == 3.0 and s["phase_final"] == "reach"
    assert s["workspace_violations"] == 0 and s["protective_stops"] == 0 and not s["hexe_overload"]
    assert s["ur5e_track_mm_rms"] < 1.0 and s["ur10_track_mm_rms"] < 1.5
    assert s["latency_ms"] == {"ur5e": 2.0, "ur10": 8.0}  # devices.json defaults, as configured for the run
    t = pq.read_table(out / "signals.parquet")
    e = t.column("lab.rel_pos_error").to_numpy()[1:]
    assert e.max() < 5e-3  # m: servo lag and latency of both arms while the TCP moves at up to ~0.3 m/s
    assert np.degrees(t.column("lab.rel_rot_error").to_numpy()[1:].max()) < 1.5
    # the controller tracked the fixture pose the lab measured, and nothing touched yet
    assert t.column("contact.peak_force").to_numpy()[-1] == 0.0

"""The lab in the loop (master/scripts/capture_hil.py) through our master: the first 3 s of the reach, where the
lab must follow the simulation - no workspace violation, no protective stop, sub-millimetre arm tracking and the
lab's relative pose within a few millimetres of the simulated one; then whole captures at zero latency and at 8 ms
on each arm, with the delay compensation on and off."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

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
    # and no sensor noise reached the free-floating target: it still tumbles at its initial 3 deg/s
    for i in range(1, 7):
        assert np.all(t.column(f"lab.wrench_E_meas[{i}]").to_numpy() == 0.0)
    w = np.stack([t.column(f"target.w_T[{i}]").to_numpy() for i in (1, 2, 3)], axis=1)
    assert np.abs(np.linalg.norm(w, axis=1) - 0.05236).max() < 1e-6


# latency per arm (s); the predictor's leads follow through the arms' command_delay outputs
def _latency_sets(latency: float) -> list[str]:
    return [f"ur5e.latency_s={latency}", f"ur10.latency_s={latency}"]


CASES = {
    "zero": _latency_sets(0.0),
    "8ms_compensated": _latency_sets(0.008),
    "8ms_raw": _latency_sets(0.008) + ["lab.predictor=false", "lab.passivity=false"],
}


@pytest.fixture(scope="module")
def hil_runs(tmp_path_factory):
    """The three whole HIL captures, two at a time (each ~20-50 s of wall time)."""
    base = tmp_path_factory.mktemp("hil")

    def run(name):
        out = base / name
        cmd = [sys.executable, "-m", "master.cli", "run", str(ROOT / "master" / "scripts" / "capture_hil.py"),
               "--out", str(out), "--quiet"] + [a for x in CASES[name] for a in ("--set", x)]
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert r.returncode == 0, r.stdout + r.stderr
        return name, json.loads((out / "summary.json").read_text())

    with ThreadPoolExecutor(2) as pool:
        return dict(pool.map(run, ["8ms_compensated", "zero", "8ms_raw"]))


def test_zero_latency_capture_reproduces_the_relative_pose(hil_runs):
    s = hil_runs["zero"]
    assert s["latency_ms"] == {"ur5e": 0.0, "ur10": 0.0}
    assert s["captured"] and s["phase_final"] == "done", s["abort_reason"]
    assert s["rel_pose_err_mm_rms"] < 1.0 and s["rel_pose_err_deg_rms"] < 0.1   # in contact range (issue 5)
    assert s["workspace_violations"] == 0 and s["protective_stops"] == 0 and not s["hexe_overload"]
    assert s["peak_force_N"] < 220.0 and s["peak_torque_Nm"] < 10.0
    assert abs(s["energy_injected_J"]) < 1e-3
    assert s["cor"] == []


def test_8ms_latency_captures_with_the_compensation_and_injects_less_than_without(hil_runs):
    on, off = hil_runs["8ms_compensated"], hil_runs["8ms_raw"]
    assert on["latency_ms"] == off["latency_ms"] == {"ur5e": 8.0, "ur10": 8.0}
    assert on["captured"] and on["phase_final"] == "done", on["abort_reason"]
    assert on["rel_pose_err_mm_rms"] < 1.0 and on["rel_pose_err_deg_rms"] < 0.1
    assert on["workspace_violations"] == 0 and on["protective_stops"] == 0 and not on["hexe_overload"]
    # the raw loop: the delay injects energy into the grasp until the mock-up leaves the fingers
    assert off["energy_injected_J"] > 0.05 and off["phase_final"] == "abort"
    assert abs(on["energy_injected_J"]) < 1e-3 and on["energy_injected_J"] < 0.02 * off["energy_injected_J"]
    assert on["energy_pc_J"] > 0.0 and off["energy_pc_J"] == 0.0
    assert on["cor"] == []  # the fingers close on the bar: no bounce before the grasp


@pytest.mark.parametrize("fault,flag", [("hexe.force_range=1.0", "hexe_overload"),          # the untared bias > 1 N
                                        ("ur10.dq_max[1]=0.005", "protective_stops")])    # slower than the mapping
def test_a_lab_device_fault_aborts_the_capture_safely(tmp_path, fault, flag):
    """A device clamps and raises its fault (Hex-E overload, UR10 protective stop on a command too fast for it): the
    master records it, LabMapping.lab_fault carries it to the Controller, the capture ends in abort with the reason,
    and the run's results are kept."""
    script = tmp_path / "hil_short.py"
    script.write_text("from master.scripts import capture_hil as _c\nfrom master.scripts.capture_hil import *  # noqa"
                      "\n\n_c.STOP_S = 3.0\n\n\ndef system():\n    return _c.system()\n")
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "master.cli", "run", str(script), "--out", str(out), "--quiet", "--set",
                        fault], cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["phase_final"] == "abort" and "lab reported a fault" in s["abort_reason"] and s[flag]
    assert s["stopped_early"] and s["sim_time_s"] < 1.5       # the first controller step after the fault, + 1 s
    t = pq.read_table(out / "signals.parquet")
    fault_bits = t.column("lab.lab_fault").to_numpy()
    assert fault_bits.max() in (2, 8, 10) and np.all(t.column("controller.tau_rw[1]").to_numpy()[-50:] == 0.0)

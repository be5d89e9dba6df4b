"""The capture scenario through our master with every FMU: a grid of cases, aborts, momentum and energy bookkeeping.

Each case is a real `hils run` of master/scripts/capture.py (two at a time: the runs are independent processes).
"""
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
SCRIPT = ROOT / "master" / "scripts" / "capture.py"
HILS = [sys.executable, "-m", "master.cli"]
W3 = float(np.radians(3.0))  # rad/s: the largest tumble rate
# target start offsets across the stowed arm's workspace (fixture 0.5-0.7 m from the shoulder) x 3 tumble axes
OFFSETS = [(0.45, 0.0, 1.3), (0.3, 0.2, 1.25), (0.55, -0.2, 1.2), (0.35, -0.15, 1.4)]
AXES = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
GRID = [(p, a) for p in OFFSETS for a in AXES]
LIMITS = json.loads((ROOT / "models" / "data" / "controller.json").read_text())
CHASER = json.loads((ROOT / "models" / "data" / "chaser.json").read_text())


def _run(out: Path, sets: list[str], script: Path = SCRIPT) -> tuple[int, dict, str]:
    cmd = HILS + ["run", str(script), "--out", str(out), "--quiet"] + [x for s in sets for x in ("--set", s)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    return r.returncode, summary, r.stdout + r.stderr


def _target_sets(p, axis, rate=W3):
    w = np.asarray(axis) * rate
    return [f"target.p0_H_T[{i + 1}]={p[i]}" for i in range(3)] + [f"target.w0_T[{i + 1}]={w[i]}" for i in range(3)]


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    base = tmp_path_factory.mktemp("capture_grid")
    cases = [(base / f"case{i:02d}", _target_sets(p, a)) for i, (p, a) in enumerate(GRID)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: _run(*c), cases))
    return [(c[0], r) for c, r in zip(cases, results)]


def _signals(run: Path):
    t = pq.read_table(run / "signals.parquet")
    return {n: t.column(n).to_numpy() for n in t.column_names}


def _vec(s, name, n):
    return np.stack([s[f"{name}[{i}]"] for i in range(1, n + 1)], axis=1)


@pytest.mark.parametrize("i", range(len(GRID)))
def test_capture_grid_case(grid, i):
    """Captured, contact under the Hex-E limits, residual rate under 0.1 deg/s, every MPC call feasible."""
    run, (rc, s, log) = grid[i]
    assert rc == 0, log[-2000:]
    assert s["captured"], f"case {GRID[i]}: {s.get('phase_final')} {s.get('abort_reason')}"
    assert s["phase_final"] == "done"
    assert s["peak_force_N"] < 220.0 and s["peak_torque_Nm"] < 10.0
    assert s["residual_rate_deg_s"] < 0.1
    assert s["mpc_failures"] == 0 and s["mpc_max_violation"] < 1e-6
    assert s["grasp_pos_err_mm"] < LIMITS["capture_pos_tol"]["value"] * 1e3
    assert s["grasp_att_err_deg"] < np.degrees(LIMITS["capture_att_tol"]["value"])
    # the commands and the plant's motion stay inside the limits at every recorded step
    sig = _signals(run)
    tau_max = np.array(LIMITS["arm_tau_max"]["value"])
    assert np.all(np.abs(_vec(sig, "controller.tau_arm", 6)) <= tau_max + 1e-9)
    assert np.all(np.abs(_vec(sig, "controller.tau_rw", 3)) <= LIMITS["rw_tau_max"]["value"] + 1e-9)
    assert np.all(np.abs(_vec(sig, "chaser.w_rw", 3)) <= CHASER["rw_speed_max"]["value"])
    dq = np.abs(_vec(sig, "chaser.dq_arm", 6))
    assert np.all(dq <= 1.1 * np.array(LIMITS["arm_dq_max"]["value"]))  # plan <= limit; the plant within 10 %


@pytest.mark.parametrize("name, sets, reason", [
    ("out_of_reach", ["target.p0_H_T[3]=3.0"], "outside the arm's workspace"),
    ("too_fast", ["target.w0_T[1]=0.3"], "tumble rate above"),
    ("zero_torque", [f"controller.arm_tau_max[{i}]=0" for i in range(1, 7)], "limits cannot be met"),
    ("mpc_fails", ["controller.mpc_max_iter=1"], "MPC solver failed"),
    ("tight_envelope", ["controller.capture_pos_tol=1e-7", "controller.t_reach_max=3"], "capture envelope not reached"),
])
def test_uncapturable_cases_abort_with_reason(tmp_path, name, sets, reason):
    rc, s, log = _run(tmp_path / name, sets)
    assert rc == 0, log[-2000:]
    assert s["completed"] and s["stopped_early"]
    assert s["phase_final"] == "abort" and not s["captured"]
    assert reason in s["abort_reason"]


def test_momentum_and_energy_from_first_contact(tmp_path):
    """n_orbit = 0: the contact wrenches are internal, so chaser + target momentum stays constant from first contact,
    and the kinetic energy changes by the actuators' work minus what the contact stores and dissipates."""
    script = tmp_path / "capture_inertial.py"
    script.write_text("from master.scripts.capture import *  # noqa\nfrom master.scripts import capture as _c\n\n\n"
                      "def system():\n    return _c.system(orbit=False)\n")
    rc, s, log = _run(tmp_path / "run", [], script)
    assert rc == 0 and s["captured"], log[-2000:]
    sig = _signals(tmp_path / "run")
    first = int(np.argmax(sig["contact.peak_force"] > 0.0))  # a running maximum: no contact slips between samples
    assert first > 1
    first -= 1  # the last recorded sample before any contact force: the ledgers start there
    m_T = 1.5
    v_T = _vec(sig, "target.v_T_H", 6)[:, 0:3]
    p_T = _vec(sig, "target.p_H_T", 3)
    P = _vec(sig, "chaser.h_lin_H", 3) + m_T * v_T
    L = (_vec(sig, "chaser.h_ang_H", 3) + np.cross(_vec(sig, "chaser.p_H_com", 3), _vec(sig, "chaser.h_lin_H", 3))
         + _vec(sig, "target.h_ang_T_H", 3) + np.cross(p_T, m_T * v_T))
    dP = np.abs(P[first:] - P[first]).max()
    dL = np.abs(L[first:] - L[first]).max()
    print(f"momentum drift from first contact: linear {dP:.3e} N s, angular {dL:.3e} N m s")
    assert dP < 1e-9  # forces: equal, opposite and applied over the same steps, so linear momentum is exact
    # torques: each body applies the wrench at its own point one step after the contact sampled the poses, so the
    # couple is off by (relative motion over that step) x force: bounded here at 0.6 % of the target's own angular
    # momentum (8.2e-4 N m s at 3 deg/s); measured about 1e-6 N m s
    L_T = np.linalg.norm(_vec(sig, "target.h_ang_T_H", 3)[0])
    assert dL < 6e-3 * L_T
    E = sig["chaser.kinetic_energy"] + sig["target.kinetic_energy"]
    D = sig["contact.energy_port_dissipated"]
    balance = E - sig["chaser.actuator_work"] + sig["contact.energy_stored"] + D
    resid = abs(balance[-1] - balance[first])
    scale = D[-1] - D[first]
    injected = sig["contact.energy_injected"][-1]
    print(f"energy: dissipated {scale:.3e} J (own ledger {sig['contact.energy_dissipated'][-1]:.3e} J), balance "
          f"residual at the end {resid:.3e} J (largest in between {np.abs(balance[first:] - balance[first]).max():.3e}"
          f" J: wrenches in flight between the FMUs), injected by the loop's delay {injected:.3e} J")
    own = sig["contact.energy_dissipated"][-1] - sig["contact.energy_dissipated"][first]
    assert own > 1e-4 and abs(scale + injected - own) < 1e-9 + 1e-6 * own  # the two ledgers differ by `injected`
    assert resid < 0.01 * own

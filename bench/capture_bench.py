"""Capture benchmarks: MPC solve time per QP solver (qpOASES vs DAQP, side by side) and the scenario's real-time factor.

Both runs are the full capture scenario through our master (every FMU), one after the other in this script, so
the two solvers see the same machine load. Goals (issue 4): solve median < 3 ms, 99th percentile < 10 ms; rtf >= 5.
`--rtf N` instead runs the default capture N times (as `hils run master/scripts/capture.py`) and prints every rtf,
the best and the median: on a shared 2-core machine one run's rtf says little.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from master.script import run_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "master" / "scripts" / "capture.py"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--solvers", default="qpoases,daqp")
    ap.add_argument("--out", default=str(ROOT / "bench" / "out"))
    ap.add_argument("--rtf", type=int, default=0, metavar="N", help="run the default capture N times: rtf best/median")
    a = ap.parse_args(argv)
    if a.rtf:
        return rtf_runs(a.rtf, Path(a.out))
    rows = {}
    for solver in a.solvers.split(","):
        result, out = run_script(SCRIPT, Path(a.out) / f"capture-{solver}", [f"controller.solver={solver}"], quiet=True)
        s = json.loads((out / "summary.json").read_text())
        rows[solver] = s
    print(f"{'solver':10s} {'captured':>8s} {'MPC p50 ms':>11s} {'MPC p99 ms':>11s} {'sim s':>7s} {'wall s':>7s} {'rtf':>6s}")
    for solver, s in rows.items():
        print(f"{solver:10s} {str(s['captured']):>8s} {s['mpc_solve_ms_p50']:11.3f} {s['mpc_solve_ms_p99']:11.3f} "
              f"{s['sim_time_s']:7.1f} {s['wall_time_s']:7.1f} {s['rtf']:6.2f}")
    if len(rows) == 2:
        (n1, s1), (n2, s2) = rows.items()
        print(f"ratio {n2}/{n1}: p50 {s2['mpc_solve_ms_p50'] / s1['mpc_solve_ms_p50']:.2f}, "
              f"p99 {s2['mpc_solve_ms_p99'] / s1['mpc_solve_ms_p99']:.2f}, rtf {s2['rtf'] / s1['rtf']:.2f}")
    print("goals: MPC p50 < 3 ms, p99 < 10 ms; rtf >= 5")
    return rows


def rtf_runs(n: int, out: Path) -> dict:
    """The default capture n times in a row: rtf (simulated s per wall s, load and initialization included)."""
    import statistics

    rtfs = []
    for i in range(n):
        result, run = run_script(SCRIPT, out / f"capture-rtf-{i}", [], quiet=True)
        s = json.loads((run / "summary.json").read_text())
        rtfs.append(s["rtf"])
        print(f"run {i + 1}: {s['sim_time_s']:.2f} s simulated in {s['wall_time_s']:.2f} s, rtf {s['rtf']:.2f}, "
              f"captured {s['captured']}")
    print(f"rtf best {max(rtfs):.2f}, median {statistics.median(rtfs):.2f}, worst {min(rtfs):.2f} ({n} runs); goal 5")
    return {"rtf": rtfs}


if __name__ == "__main__":
    main()

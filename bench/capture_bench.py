"""Capture benchmarks: MPC solve time per QP solver (qpOASES vs DAQP, side by side) and the scenario's real-time factor.

Both runs are the full capture scenario through our master (every FMU), one after the other in this script, so
the two solvers see the same machine load. Goals (issue 4): solve median < 3 ms, 99th percentile < 10 ms; rtf >= 5.
`--rtf N` instead runs the default capture N times (as `hils run master/scripts/capture.py`) and prints every rtf,
the best and the median: on a shared 2-core machine one run's rtf says little. `--breakdown` runs it once with every
FMU's Python timed from inside (the shell's FMI methods and the adapter's step, per 1 ms step): what each component
costs where it runs, the rest of the loop being the master and pythonfmu's C++ calls.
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
    ap.add_argument("--breakdown", action="store_true", help="time each FMU's Python inside one capture run")
    a = ap.parse_args(argv)
    if a.rtf:
        return rtf_runs(a.rtf, Path(a.out))
    if a.breakdown:
        return breakdown(Path(a.out))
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


def breakdown(out: Path) -> dict:
    """One capture run with each Python FMU's calls timed from inside: us per 1 ms step and calls per step."""
    import collections
    import gc
    import time

    from pythonfmu import Fmi2Slave

    from master import execution
    from master.observer import Observer

    acc, cnt = collections.defaultdict(float), collections.defaultdict(int)
    marks = {}
    clock = time.perf_counter

    def timed(obj, name, key):
        f = getattr(obj, name)

        def w(*args):
            t0 = clock()
            try:
                return f(*args)
            finally:
                acc[key] += clock() - t0
                cnt[key] += 1
        setattr(obj, name, w)  # an instance attribute: pythonfmu's C++ looks the method up on the instance

    class Timer(Observer):
        period = None  # reads nothing: the master's fetch plan stays that of the plain run

        def start(self, run):
            for o in gc.get_objects():  # the FMUs' Python slaves live in this process (pythonfmu)
                if isinstance(o, Fmi2Slave) and getattr(o, "adapter", None) is not None:
                    name = type(o).__name__.removesuffix("Shell")
                    for m in ("do_step", "get_real", "set_real", "get_integer", "set_integer", "get_boolean",
                              "set_boolean"):
                        timed(o, m, (name, m))
                    timed(o.adapter, "step", (name, "adapter.step"))
            marks["start"] = clock()

        def stop(self, t, error):
            marks["stop"] = clock()

    plain = execution.Execution.__init__

    def with_timer(self, system, algorithm="jacobi", observers=(), **kw):
        plain(self, system, algorithm, list(observers) + [Timer()], **kw)

    execution.Execution.__init__ = with_timer
    import master.script as script
    try:
        result, run = script.run_script(SCRIPT, out / "capture-breakdown", [], quiet=True)
    finally:
        execution.Execution.__init__ = plain
    n = result.steps_done
    loop = marks["stop"] - marks["start"]
    per = {}
    print(f"capture: rtf {result.rtf:.2f}, loop {loop / n * 1e6:.0f} us per 1 ms step ({n} steps)")
    comps = sorted({c for c, _m in acc})
    total = 0.0
    for c in comps:
        fmi = sum(v for (cc, m), v in acc.items() if cc == c and m != "adapter.step")
        step = acc.get((c, "adapter.step"), 0.0)
        calls = sum(v for (cc, m), v in cnt.items() if cc == c and m != "adapter.step") / n
        per[c] = fmi / n * 1e6
        total += fmi
        print(f"  {c:11s} {fmi / n * 1e6:6.1f} us (adapter.step {step / n * 1e6:5.1f}, {calls:.2f} FMI calls)")
    print(f"  {'rest':11s} {(loop - total) / n * 1e6:6.1f} us (master, pythonfmu's C++ side, observers)")
    per["rest"] = (loop - total) / n * 1e6
    return per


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

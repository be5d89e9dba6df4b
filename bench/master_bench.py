"""Master benchmark: microseconds per macro step of a source feeding a chain of N gain FMUs (FMI 2.0 native), run
side by side in one process by our master (Jacobi, every output recorded to Parquet), fmpy's simulate_ssp, libcosim
(libcosimpy, last-value observer) and the floor: bare preallocated ctypes calls, nothing recorded.

Only the stepping loop is timed for each: set-up (unpacking, loading, instantiation, initialization) and tear-down
(Parquet merge, freeing) are not. The runs are interleaved per N, and across repeats the order rotates, so machine
noise hits all alike; with repeat > 1 the fastest repeat of each counts.

    .venv/bin/python -m bench.master_bench [--quick] [--n 1 10 50] [--stop 10] [--repeat 3]
"""
from __future__ import annotations

import argparse
import gc
import math
import statistics
import shutil
import sys
import time
from pathlib import Path

from bench.native_chain import OUT, FloorChain, build_fmus, write_chain_ssp

PEERS = ("ours", "fmpy", "libcosim", "floor", "bare")


# ---------------------------------------------------------------------------------------------------- ours
def run_ours(ssp: Path, n: int, stop: float, step: float) -> tuple[float, int, float]:
    """(loop seconds, steps, final gN.y). Timing hooks sit in the recorder's start/stop: nothing added per step."""
    import pyarrow.parquet as pq

    from master.execution import Execution
    from master.recorder import Recorder
    from master.ssp import read_ssp

    class TimedRecorder(Recorder):
        def start(self, run):
            super().start(run)
            self.t0 = time.perf_counter()  # sample(0) and then the step loop follow at once

        def stop(self, t, error):
            self.t1 = time.perf_counter()  # the loop has just ended
            super().stop(t, error)

    system, tmp = read_ssp(ssp)
    out = OUT / f"ours_{n}.parquet"
    try:
        rec = TimedRecorder(out)
        res = Execution(system, "jacobi", [rec], stop=stop, step=step).run()
        if res.error is not None:
            raise RuntimeError(f"our master failed: {res.error}")
        col = pq.read_table(out, columns=[f"g{n}.y"]).column(0)
        last = col[len(col) - 1].as_py()
        return rec.t1 - rec.t0, res.steps_done, last
    finally:
        if tmp is not None:
            tmp.cleanup()


# ---------------------------------------------------------------------------------------------------- fmpy
def run_fmpy(ssp: Path, n: int, stop: float, step: float) -> tuple[float, int, float]:
    """fmpy.ssp.simulate_ssp; the loop runs between the last instantiate_fmu and the first free_fmu, so those two
    module functions are wrapped to time it (nothing is added per step). fmpy leaves SSP parameter bindings unapplied
    (parameter_set=None), so its gains run with k=1, c=0: the same calls, other numbers."""
    import fmpy.ssp.simulation as sim

    marks: dict[str, float] = {}
    inst, free = sim.instantiate_fmu, sim.free_fmu

    def timed_inst(*a, **kw):
        r = inst(*a, **kw)
        marks["t0"] = time.perf_counter()
        return r

    def timed_free(*a, **kw):
        marks.setdefault("t1", time.perf_counter())
        return free(*a, **kw)

    sim.instantiate_fmu, sim.free_fmu = timed_inst, timed_free
    try:
        rows = sim.simulate_ssp(str(ssp), start_time=0.0, stop_time=stop, step_size=step)
    finally:
        sim.instantiate_fmu, sim.free_fmu = inst, free
    return marks["t1"] - marks["t0"], len(rows), float(rows[f"g{n}.y"][-1])


# ---------------------------------------------------------------------------------------------------- libcosim
def run_libcosim(ssp: Path, n: int, stop: float, step: float) -> tuple[float, int, float]:
    """CosimExecution.from_ssp_file with a last-value observer; one step first (libcosim initializes the FMUs on its
    first step), then only simulate_until(stop) is timed."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    h_ns = int(round(step * 1e9))
    exe = CosimExecution.from_ssp_file(str(ssp), step_size=h_ns)
    obs = CosimObserver.create_last_value()
    exe.add_observer(obs)
    if not exe.step(1):
        raise RuntimeError("libcosim failed to initialize")
    steps = int(round(stop / step)) - 1
    t0 = time.perf_counter()
    ok = exe.simulate_until(int(round(stop * 1e9)))
    t1 = time.perf_counter()
    if not ok:
        raise RuntimeError("libcosim simulate_until failed")
    idx = exe.slave_index_from_instance_name(f"g{n}")
    last = obs.last_real_values(idx, [2])[0]  # vr 2 = y
    _ = CosimVariableType
    del exe, obs
    return t1 - t0, steps, float(last)


# ---------------------------------------------------------------------------------------------------- floor
def run_floor(ssp: Path, n: int, stop: float, step: float) -> tuple[float, int, float]:
    fc = FloorChain(n)
    try:
        fc.initialize(0.0, stop)
        steps = int(round(stop / step))
        wall = fc.run(0.0, step, steps)
        return wall, steps, fc.last()
    finally:
        fc.close()


def run_bare(ssp: Path, n: int, stop: float, step: float) -> tuple[float, int, float]:
    """The floor's calls through function objects without argtypes, every argument a ctypes instance."""
    fc = FloorChain(n)
    try:
        fc.initialize(0.0, stop)
        steps = int(round(stop / step))
        wall = fc.run(0.0, step, steps, bare=True)
        return wall, steps, fc.last()
    finally:
        fc.close()


RUNNERS = {"ours": run_ours, "fmpy": run_fmpy, "libcosim": run_libcosim, "floor": run_floor, "bare": run_bare}


# ---------------------------------------------------------------------------------------------------- main
def _fmt(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.1f}"


def print_table(rows: list[dict], file=sys.stdout) -> None:
    head = (f"{'N':>4} {'ours':>9} {'fmpy':>9} {'libcosim':>9} {'floor':>9}   {'ours/floor':>10} "
            f"{'fmpy/ours':>9} {'libcosim/ours':>13}   {'bare':>7}")
    print("us per macro step (h = 1 ms), loop only", file=file)
    print(head, file=file)
    for r in rows:
        print(f"{r['n']:>4} {_fmt(r['ours_us']):>9} {_fmt(r['fmpy_us']):>9} {_fmt(r['libcosim_us']):>9} "
              f"{_fmt(r['floor_us']):>9}   {r['ours/floor']:>10.2f} {r['fmpy/ours']:>9.2f} "
              f"{r['libcosim/ours']:>13.2f}   {_fmt(r['bare_us']):>7}", file=file)
    print("floor: bare ctypes calls with argtypes, arguments pre-converted, nothing recorded; bare: the same calls "
          "without argtypes", file=file)


def main(ns=(1, 10, 50), stop: float = 10.0, step: float = 1e-3, repeat: int = 1, peers=PEERS,
         verbose: bool = True) -> list[dict]:
    """Build, run and compare; returns one dict per N (us per step for each peer, ratios, the correctness check)."""
    ns = [int(n) for n in ns]
    OUT.mkdir(parents=True, exist_ok=True)
    build_fmus(max(ns))
    ssps = {n: write_chain_ssp(n, stop, step) for n in ns}
    best: dict[tuple[int, str], float] = {}
    samples: dict[tuple[int, str], list[float]] = {}
    finals: dict[tuple[int, str], float] = {}
    peers = [p for p in PEERS if p in peers]
    for rep in range(max(1, int(repeat))):
        for n in ns:
            order = peers[rep % len(peers):] + peers[:rep % len(peers)]
            for p in order:
                gc.collect()
                try:
                    wall, steps, last = RUNNERS[p](ssps[n], n, stop, step)
                except Exception as e:  # one misbehaving peer must not hide the others
                    print(f"N={n} {p}: failed: {type(e).__name__}: {e}", file=sys.stderr)
                    best.setdefault((n, p), math.nan)
                    continue
                us = wall / steps * 1e6
                samples.setdefault((n, p), []).append(us)
                prev = best.get((n, p), math.nan)
                best[(n, p)] = us if not us >= prev else prev  # NaN-safe min
                finals[(n, p)] = last
                if verbose:
                    print(f"  rep {rep} N={n:<3} {p:<9} {us:8.2f} us/step  ({steps} steps, g{n}.y = {last:.15g})",
                          file=sys.stderr)
    rows = []
    for n in ns:
        g = {p: best.get((n, p), math.nan) for p in PEERS}
        ours, floor = finals.get((n, "ours")), finals.get((n, "floor"))
        err = abs(ours - floor) if ours is not None and floor is not None else math.nan
        if not err <= 1e-12:
            print(f"N={n}: ours and the floor disagree: g{n}.y = {ours!r} vs {floor!r}", file=sys.stderr)
        rows.append({"n": n, "ours_us": g["ours"], "fmpy_us": g["fmpy"], "libcosim_us": g["libcosim"],
                     "floor_us": g["floor"], "bare_us": g["bare"], "ours/floor": g["ours"] / g["floor"], "fmpy/ours": g["fmpy"] / g["ours"],
                     "libcosim/ours": g["libcosim"] / g["ours"], "final_ours": ours, "final_floor": floor,
                     "final_libcosim": finals.get((n, "libcosim")), "match_abs_err": err, "match": err <= 1e-12,
                     "stop": stop, "step": step, "repeat": repeat,
                     "median_us": {p: statistics.median(samples[(n, p)]) for p in PEERS if samples.get((n, p))}})
    if verbose:
        print_table(rows)
    for d in OUT.glob("floor_*"):
        shutil.rmtree(d, ignore_errors=True)
    return rows


def cli(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(prog="bench.master_bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 s of simulated time instead of 10 s")
    ap.add_argument("--n", type=int, nargs="+", default=[1, 10, 50], help="chain lengths")
    ap.add_argument("--stop", type=float, default=None, help="simulated seconds (default 10, --quick 1)")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--peers", nargs="+", default=list(PEERS), choices=PEERS)
    a = ap.parse_args(argv)
    stop = a.stop if a.stop is not None else (1.0 if a.quick else 10.0)
    return main(ns=a.n, stop=stop, step=a.step, repeat=a.repeat, peers=a.peers)


if __name__ == "__main__":
    cli()

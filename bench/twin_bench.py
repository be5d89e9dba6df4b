"""Digital-twin benchmark: collision preview of 60 s at 500 Hz (samples/s, distance queries/s), replay and report times.

Run with `.venv/bin/python -m bench.twin_bench` (add `--quick` for 10 s trajectories). Prints one line per figure.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

PREVIEW_RATE_HZ = 500.0    # issue 6: a 60 s trajectory at 500 Hz previews in under 10 s
PREVIEW_SECONDS = 60.0
REPLAY_RATE_HZ = 1000.0    # issue 6: a 60 s run at 1 kHz converts in seconds
TARGET_S = 10.0


def _weave(t: np.ndarray) -> np.ndarray:
    """A busier trajectory than the grasp: the carriage rides 1 -> 5 -> 1 m while every joint weaves."""
    from twin.analysis import HOME_CONFIG

    c = np.tile(HOME_CONFIG, (len(t), 1))
    c[:, 0] = 1.0 + 2.0 * (1 - np.cos(2 * np.pi * t / t[-1]))
    for j in range(6):
        c[:, 1 + j] += 0.35 * np.sin(2 * np.pi * t / (11.0 + 3 * j))
        c[:, 7 + j] += 0.25 * np.sin(2 * np.pi * t / (9.0 + 2 * j))
    return c


def _dive(t: np.ndarray) -> np.ndarray:
    """As the weave, with larger UR5e swings that drive the gripper into the rail beam for a few seconds."""
    from twin.analysis import HOME_CONFIG

    c = np.tile(HOME_CONFIG, (len(t), 1))
    c[:, 0] = 1.0 + 2.0 * (1 - np.cos(2 * np.pi * t / t[-1]))
    for j in range(6):
        c[:, 1 + j] += 0.4 * np.sin(2 * np.pi * t / (20.0 + 3 * j))
        c[:, 7 + j] += 0.3 * np.sin(2 * np.pi * t / (17.0 + 2 * j))
    return c


def bench_preview(seconds: float, out: Path) -> None:
    from twin.collision import build_collision_model
    from twin.kinematics import build_kinematics
    from twin.preview import preview
    from twin.synthetic import synthetic_commands
    from twin.trajectory import read_csv, write_csv

    t0 = time.perf_counter()
    kin = build_kinematics()
    cm = build_collision_model(kin)
    print(f"model: {len(cm.geoms)} shapes, {len(cm.pair_a)} checked body pairs, built in "
          f"{time.perf_counter() - t0:.2f} s")
    t, grasp = synthetic_commands(kin, duration=seconds, rate=PREVIEW_RATE_HZ)
    for name, cfg in (("grasp (synthetic approach and grasp)", grasp),
                      ("weave (rail ride, all joints moving)", _weave(t)),
                      ("dive (as weave, the gripper hits the rail beam)", _dive(t))):
        csv = write_csv(out / f"{name.split()[0]}.csv", t, cfg)
        t1 = time.perf_counter()
        traj = read_csv(csv, kin.scene.layout.rail_length)
        t_read = time.perf_counter() - t1
        r = preview(cm, traj, 0.02)
        total = t_read + r.wall_s
        ok = "meets" if total < TARGET_S else "MISSES"
        print(f"preview {name}: {r.samples} samples, {r.checked} configurations, {r.pair_count} shape pairs within "
              f"reach, {r.queries} exact distance queries, {'clear' if r.clear else 'NOT clear'}"
              + (f" (first contact t = {r.first_contact.time:.3f} s, {r.first_contact.body_a} / {r.first_contact.body_b})"
                 if r.first_contact is not None else ""))
        print(f"  CSV read {t_read:.2f} s + preview {r.wall_s:.2f} s = {total:.2f} s ({ok} the {TARGET_S:g} s target); "
              f"{r.samples / total:,.0f} samples/s; {r.queries / r.wall_s:,.0f} exact distance queries/s "
              f"(end to end); {r.checked * len(cm.pair_a) / r.wall_s:,.0f} shape-pair checks/s (every pair of every "
              f"configuration: by reach, by a bound, or exactly)")
    # the raw query rate of coal through pinocchio, one pair at a time
    gm, gd = cm.geometry_model, cm.geometry_model.createData()
    data = kin.model.createData()
    pin.updateGeometryPlacements(kin.model, data, gm, gd, kin.q(grasp[len(grasp) // 2]))
    n = 200_000
    t1 = time.perf_counter()
    for i in range(n):
        pin.computeDistance(gm, gd, i % len(cm.pair_a))
    dt = time.perf_counter() - t1
    print(f"raw pinocchio.computeDistance (coal), all pair kinds in turn: {n / dt:,.0f} queries/s "
          f"({dt / n * 1e6:.2f} us each)")
    t1 = time.perf_counter()
    for _ in range(200):
        pin.computeDistances(gm, gd)
    dt = (time.perf_counter() - t1) / 200
    print(f"all {len(cm.pair_a)} pairs by pinocchio.computeDistances: {dt * 1e6:.0f} us per configuration "
          f"({len(cm.pair_a) / dt:,.0f} queries/s; {seconds * PREVIEW_RATE_HZ * dt:.1f} s for the whole trajectory)")


def bench_replay(seconds: float, out: Path) -> None:
    from twin.replay import replay
    from twin.report import report
    from twin.synthetic import write_synthetic_run

    d = write_synthetic_run(out / "run", duration=seconds, rate=REPLAY_RATE_HZ)
    path, a, wall = replay(d)
    print(f"replay: {len(a.time)} samples ({seconds:g} s at {REPLAY_RATE_HZ:g} Hz) -> {path.name} "
          f"{path.stat().st_size / 1e6:.1f} MB in {wall:.2f} s (analysis, preview and lighting included)")
    page, a, wall = report(d)
    print(f"report: {page.name} with {len(list(d.glob('*.png')))} PNGs in {wall:.2f} s")


def main(quick: bool = False) -> None:
    seconds = 10.0 if quick else PREVIEW_SECONDS
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        bench_preview(seconds, out)
        bench_replay(seconds, out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="10 s trajectories instead of 60 s")
    main(ap.parse_args().quick)

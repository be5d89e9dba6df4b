"""Lab mapping benchmark: microseconds per call of the UR5e + rail + UR10 mapping (goal < 1 ms).

Run: .venv/bin/python -m bench.lab_mapping_bench [--calls N]. The scene is the streamed one of
tests/models/test_hybrid.py: the capture geometry (target 0.45 m ahead and 1.3 m above the chaser base, bottom
fixture 3) tumbling at 0.12 rad/s, the TCP closing in from 0.3 m, the chaser base turning, at the UR5e's 500 Hz,
so every call also runs the rail redundancy (4 UR5e IK, 1 UR10 IK).
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

H = 0.002  # s, the UR5e RTDE period: the mapping must keep up with it


def _rotation_exp(r: np.ndarray) -> np.ndarray:
    from models.devices.d415 import rotation_exp

    return rotation_exp(r)


def scenes(n: int) -> list[tuple]:
    """n consecutive simulated inputs (p_B_E, quat_B_E, p_H_B, quat_H_B, p_H_G, quat_H_G) at 500 Hz."""
    from models.params import load_parameter_set
    from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion
    from models.target import load_fixtures
    from models.ur_ik import pose

    fx = load_fixtures(load_parameter_set("target_3u.json"))[3]
    T_T_G = pose(quaternion_to_rotation(fx.quat_T_G), fx.p_T_G)
    T_B_T0 = pose(np.eye(3), [0.45, 0.0, 1.3])
    w = np.array([0.1, -0.03, 0.06])
    out = []
    for k in range(n):
        t = k * H
        T_H_B = pose(_rotation_exp(np.array([0.0, 0.0, 0.02 * t])), [0.01 * t, 0.0, 0.0])
        T_B_G = T_B_T0 @ pose(_rotation_exp(w * t), np.zeros(3)) @ T_T_G
        R = T_B_G[:3, :3]
        back = 0.3 - 0.1 * t
        T_B_E = pose(np.column_stack((R[:, 0], -R[:, 1], -R[:, 2])), T_B_G[:3, 3] + back * R[:, 2])
        T_H_G = T_H_B @ T_B_G
        q = rotation_to_quaternion
        out.append((T_B_E[:3, 3], q(T_B_E[:3, :3]), T_H_B[:3, 3], q(T_H_B[:3, :3]), T_H_G[:3, 3], q(T_H_G[:3, :3])))
    return out


def _stats(samples_s: list[float]) -> dict[str, float]:
    us = sorted(x * 1e6 for x in samples_s)
    return {"median": statistics.median(us), "p99": us[int(0.99 * (len(us) - 1))], "max": us[-1],
            "mean": statistics.fmean(us)}


def bench_model(n: int) -> dict[str, dict[str, float]]:
    """sim_to_lab, lab_to_sim and both, per call (the first call, the start search, separately)."""
    from models.hybrid import LabMappingState, lab_to_sim, make_lab_mapping, sim_to_lab

    m = make_lab_mapping()
    sc = scenes(n + 1)
    st = LabMappingState()
    t0 = time.perf_counter()
    r = sim_to_lab(m, st, H, *sc[0])
    start = time.perf_counter() - t0
    s2l, l2s, both = [], [], []
    zero = np.zeros(6)
    for inputs in sc[1:]:
        t0 = time.perf_counter()
        r = sim_to_lab(m, st, H, *inputs)
        t1 = time.perf_counter()
        lab_to_sim(m, st, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd, zero, *inputs)
        t2 = time.perf_counter()
        if r.workspace_violation:
            raise SystemExit(f"unexpected workspace violation {r.violation_mask} in the benchmark scene")
        s2l.append(t1 - t0)
        l2s.append(t2 - t1)
        both.append(t2 - t0)
    return {"start search (first call)": {"median": start * 1e6, "p99": start * 1e6, "max": start * 1e6,
                                          "mean": start * 1e6},
            "sim_to_lab (IK: UR5e + rail, UR10)": _stats(s2l), "lab_to_sim (FK, wrench)": _stats(l2s),
            "both, one mapping call": _stats(both)}


def bench_adapter(n: int) -> dict[str, float]:
    """LabMappingAdapter.step (ports in and out) per call."""
    from fmus.devices import LabMappingAdapter
    from interfaces.lab_mapping import LAB_MAPPING

    a = LabMappingAdapter({})
    u = {p.name: np.array(p.starts(), dtype=float) for p in LAB_MAPPING.inputs}
    y = {p.name: np.array(p.starts(), dtype=float) for p in LAB_MAPPING.outputs}
    sc = scenes(n + 1)
    names = ("p_B_E", "quat_B_E", "p_H_B", "quat_H_B", "p_H_G", "quat_H_G")
    for k, v in zip(names, sc[0]):
        u[k][:] = v
    a.initialize(0.0, u, y)
    times = []
    for k, inputs in enumerate(sc[1:]):
        for name, v in zip(names, inputs):
            u[name][:] = v
        t0 = time.perf_counter()
        a.step(k * H, H, u, y)
        times.append(time.perf_counter() - t0)
    return _stats(times)


def bench_fmu(n: int) -> float:
    """LabMapping.fmu alone in our master at 2 ms (static default scene): us per step, pythonfmu and the master
    included; load and setup cancel out as the difference of a 2n-step and an n-step run."""
    from fmus.build import build
    from master.execution import Execution
    from master.system import System

    path = build("LabMapping")
    walls = []
    for steps in (n, 2 * n):
        s = System("lab", start=0.0, stop=steps * H, step=H)
        s.add("lab", path)
        res = Execution(s, "jacobi", []).run()
        if res.error is not None:
            raise SystemExit(res.error.message)
        walls.append(res.wall_s)
    return (walls[1] - walls[0]) / n * 1e6


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000, help="mapping calls per measurement (default 2000)")
    args = ap.parse_args(argv)
    n = args.calls
    print(f"Lab mapping, {n} calls at 500 Hz (goal: < 1000 us per call, the UR5e's 2 ms RTDE period):")
    for label, st in bench_model(n).items():
        print(f"  {label:38s} median {st['median']:7.1f} us  p99 {st['p99']:7.1f} us  max {st['max']:7.1f} us")
    st = bench_adapter(n)
    print(f"  {'adapter step (ports in and out)':38s} median {st['median']:7.1f} us  p99 {st['p99']:7.1f} us  "
          f"max {st['max']:7.1f} us")
    print(f"  {'LabMapping.fmu in our master, per step':38s} mean   {bench_fmu(n):7.1f} us")


if __name__ == "__main__":
    main()

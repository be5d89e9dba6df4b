"""HIL lab-side benchmark: microseconds per call of each lab device adapter in the capture_hil loop, side by side.

Run: .venv/bin/python -m bench.hil_bench [--seconds S] [--dump FILE.npz | --check FILE.npz].
The lab loop of master/scripts/capture_hil.py without the space segment and without FMI: LabMapping (2 ms) on the
streamed scene of bench.lab_mapping_bench (target tumbling at 0.12 rad/s, TCP closing in) -> UR5e (2 ms) on the
Rail (2 ms), UR10 (8 ms) -> Hex-E, D415, ZED (2 ms), SunLamp (10 ms); a synthetic contact wrench on the Hex-E. Every
adapter sees the same machine load (one process, one loop), so the costs compare as ratios. Each cost is also given
as milliseconds per simulated second (calls per second x cost): the lab side's share of the HIL run's wall time.
`--dump` stores every device's inputs and outputs at every step; `--check` replays those inputs into each device
alone and reports the largest difference of each output (the same numbers beyond round-off after a speed-up).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

H = 0.002              # s, the lab's base step (LabMapping, UR5e, rail, Hex-E, cameras at 500 Hz)
MULTIPLE = {"lab": 1, "ur5e": 1, "rail": 1, "ur10": 4, "hexe": 1, "d415": 1, "zed": 1, "sunlamp": 5}
# the capture_hil script's servoJ tuning and mapping (its ARM and LAB)
ARM = {"gain": 1000.0, "lookahead_time": 0.05}
LAB = {"fixture": 3, "predictor": True, "passivity": True}
SUN_H = [0.796, 0.017, 0.605]  # the Sun direction in H during the HIL capture (its Orbit FMU): the lamp can follow it
DEVICES = ("ur5e", "rail", "ur10", "hexe", "d415", "zed", "sunlamp")


def _ports(component, causality: str) -> dict[str, np.ndarray]:
    """Port arrays as the FMU shell hands them to an adapter (start values; Boolean as bool, Integer as int64)."""
    dt = {"Real": np.float64, "Integer": np.int64, "Boolean": np.bool_}
    return {p.name: np.array(p.starts(), dtype=dt[p.type]) for p in component.ports
            if p.causality == causality and p.type != "String"}


def _adapter(name: str, extra: dict | None = None) -> tuple:
    from fmus import devices as dev

    cls, params = {"lab": (dev.LabMappingAdapter, LAB), "ur5e": (dev.UR5eAdapter, ARM), "rail": (dev.RailAdapter, {}),
                   "ur10": (dev.UR10Adapter, ARM), "hexe": (dev.HexEAdapter, {}), "d415": (dev.D415Adapter, {}),
                   "zed": (dev.ZEDAdapter, {}), "sunlamp": (dev.SunLampAdapter, {})}[name]
    a = cls({**params, **(extra or {})})
    return a, _ports(a.component, "input"), _ports(a.component, "output")


def _start_params(y_lab: dict) -> dict[str, dict]:
    """The devices start at the mapping's first command (as in the HIL capture: ur5e.q0, ur10.q0, rail.s0)."""
    return {"ur5e": {"q0": y_lab["q_ur5e_cmd"].copy()}, "ur10": {"q0": y_lab["q_ur10_cmd"].copy()},
            "rail": {"s0": float(y_lab["rail_s_cmd"][0])}}


# (destination device, input) <- (source device, output), as capture_hil.py wires them
WIRES = [("ur5e", "q_cmd", "lab", "q_ur5e_cmd"), ("ur10", "q_cmd", "lab", "q_ur10_cmd"),
         ("rail", "s_cmd", "lab", "rail_s_cmd"), ("ur5e", "rail_s", "rail", "s"), ("ur5e", "rail_ds", "rail", "ds"),
         ("ur5e", "rail_dds", "rail", "dds"), ("lab", "q_ur5e_meas", "ur5e", "q"), ("lab", "q_ur10_meas", "ur10", "q"),
         ("lab", "rail_s_meas", "rail", "s_encoder"), ("lab", "wrench_tcp_comp", "hexe", "wrench_tcp_comp"),
         ("hexe", "quat_L_flange", "ur5e", "quat_L_flange"), ("hexe", "v_L_flange", "ur5e", "v_L_flange"),
         ("hexe", "a_L_flange", "ur5e", "a_L_flange"), ("d415", "p_L_flange", "ur5e", "p_L_flange"),
         ("d415", "quat_L_flange", "ur5e", "quat_L_flange"), ("d415", "p_L_mockup", "ur10", "p_L_mockup"),
         ("d415", "quat_L_mockup", "ur10", "quat_L_mockup"), ("sunlamp", "p_L_mockup", "ur10", "p_L_mockup"),
         ("sunlamp", "quat_L_mockup", "ur10", "quat_L_mockup"), ("zed", "p_L_mockup", "ur10", "p_L_mockup"),
         ("zed", "quat_L_mockup", "ur10", "quat_L_mockup"), ("zed", "v_L_mockup", "ur10", "v_L_mockup"),
         ("zed", "a_L_mockup", "ur10", "a_L_mockup")]


def _wrench(k: int) -> np.ndarray:
    """A synthetic contact wrench at the TCP in L: a slow swing of a few newtons with a small torque."""
    t = k * H
    return np.array([2.0 * np.sin(3.0 * t), 1.0 * np.cos(2.0 * t), -1.5 + 0.5 * np.sin(5.0 * t),
                     0.05 * np.sin(4.0 * t), -0.03, 0.02 * np.cos(t)])


def run_loop(n_steps: int, record: bool = False) -> tuple[dict[str, float], dict[str, int], dict]:
    """The lab loop (Jacobi: every due adapter steps from the outputs of the previous step); seconds spent and
    calls per adapter, and (record) every device's inputs and outputs per call."""
    from bench.lab_mapping_bench import scenes

    sc = scenes(n_steps + 1)
    sim_names = ("p_B_E", "quat_B_E", "p_H_B", "quat_H_B", "p_H_G", "quat_H_G")
    ad = {"lab": _adapter("lab")}
    lab_u = ad["lab"][1]
    for n, v in zip(sim_names, sc[0]):
        lab_u[n][:] = v
    ad["lab"][0].initialize(0.0, lab_u, ad["lab"][2])
    start = _start_params(ad["lab"][2])
    for name in DEVICES:
        ad[name] = _adapter(name, start.get(name))
    sl_u = ad["sunlamp"][1]
    sl_u["s_H"][:] = SUN_H
    sl_u["quat_H_T"][:] = [0.0, 0.0, 0.0, 1.0]
    ad["hexe"][1]["wrench_contact_L"][:] = _wrench(0)

    def propagate() -> None:
        for dst, inp, src, out in WIRES:
            ad[dst][1][inp][:] = ad[src][2][out]

    for name in ("lab", "rail", "ur5e", "ur10", "hexe", "d415", "zed", "sunlamp"):  # initialization, in order
        a, u, y = ad[name]
        propagate()
        a.initialize(0.0, u, y)
    spent = dict.fromkeys(ad, 0.0)
    calls = dict.fromkeys(ad, 0)
    rec = {name: {"u": [], "y": [], "t": [], "h": []} for name in DEVICES} if record else {}
    if record:
        rec["start"] = start
    clock = time.perf_counter
    for k in range(n_steps):
        propagate()
        for n, v in zip(sim_names, sc[k + 1]):
            lab_u[n][:] = v
        ad["hexe"][1]["wrench_contact_L"][:] = _wrench(k)
        for name, (a, u, y) in ad.items():
            m = MULTIPLE[name]
            if k % m:
                continue
            if record and name in rec:
                rec[name]["u"].append({p: v.copy() for p, v in u.items()})
            t0 = clock()
            a.step(k * H, m * H, u, y)
            spent[name] += clock() - t0
            calls[name] += 1
            if record and name in rec:
                rec[name]["y"].append({p: v.copy() for p, v in y.items()})
                rec[name]["t"].append(k * H)
                rec[name]["h"].append(m * H)
    return spent, calls, rec


def dump(path: str, rec: dict) -> None:
    arrays = {}
    for name, params in rec["start"].items():
        for k, v in params.items():
            arrays[f"{name}/start/{k}"] = np.asarray(v)
    for name, r in rec.items():
        if name == "start":
            continue
        arrays[f"{name}/t"] = np.array(r["t"])
        arrays[f"{name}/h"] = np.array(r["h"])
        for key in ("u", "y"):
            for port in r[key][0]:
                arrays[f"{name}/{key}/{port}"] = np.array([d[port] for d in r[key]])
    np.savez_compressed(path, **arrays)


def check(path: str) -> dict[str, dict[str, float]]:
    """Replay the stored inputs into fresh adapters; the largest difference of every output from the stored one."""
    data = np.load(path)
    out = {}
    for name in DEVICES:
        start = {k.rsplit("/", 1)[1]: data[k] for k in data.files if k.startswith(f"{name}/start/")}
        a, u, y = _adapter(name, {k: (float(v) if v.ndim == 0 else v) for k, v in start.items()})
        ts, hs = data[f"{name}/t"], data[f"{name}/h"]
        ins = {p: data[f"{name}/u/{p}"] for p in u}
        ref = {p: data[f"{name}/y/{p}"] for p in y}
        for p in u:
            u[p][:] = ins[p][0]
        a.initialize(0.0, u, y)
        diff = dict.fromkeys(y, 0.0)
        for i, (t, h) in enumerate(zip(ts, hs)):
            for p in u:
                u[p][:] = ins[p][i]
            a.step(float(t), float(h), u, y)
            for p in y:
                d = float(np.max(np.abs(y[p].astype(float) - ref[p][i].astype(float))))
                if d > diff[p]:
                    diff[p] = d
        out[name] = diff
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated seconds (default 4)")
    ap.add_argument("--dump", help="store every device's inputs and outputs (npz)")
    ap.add_argument("--check", help="replay a --dump file's inputs and compare the outputs")
    args = ap.parse_args(argv)
    if args.check:
        worst = 0.0
        for name, diff in check(args.check).items():
            m = max(diff.values())
            worst = max(worst, m)
            top = max(diff, key=diff.get)
            print(f"  {name:8s} largest output difference {m:.3g} ({top})")
        print(f"largest difference of any output: {worst:.3g}")
        return
    n = int(round(args.seconds / H))
    spent, calls, rec = run_loop(n, record=bool(args.dump))
    if args.dump:
        dump(args.dump, rec)
        print(f"stored {args.dump}")
    sim_s = n * H
    print(f"Lab loop of the HIL capture, {sim_s:g} s simulated ({n} steps of {H * 1e3:g} ms), adapter.step only:")
    total = 0.0
    for name in spent:
        us = spent[name] / max(calls[name], 1) * 1e6
        ms_per_s = spent[name] / sim_s * 1e3
        total += ms_per_s
        print(f"  {name:8s} {us:8.1f} us per call  {calls[name] / sim_s:6.0f} calls/s  {ms_per_s:7.1f} ms per "
              f"simulated s")
    print(f"  {'total':8s} {total:7.1f} ms per simulated s (devices without LabMapping "
          f"{total - spent['lab'] / sim_s * 1e3:.1f})")


if __name__ == "__main__":
    main()

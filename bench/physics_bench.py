"""Physics benchmarks: microseconds per internal step of the models, directly and through their FMU adapters."""
from __future__ import annotations

import time

import numpy as np


def bench_chaser(n_steps: int = 2000) -> dict[str, float]:
    """Chaser: us per 1 ms RK4 step (mode 0 and 1 model step; adapter at 1 ms and 10 ms macro steps)."""
    from fmus.chaser import ChaserAdapter
    from interfaces.chaser import CHASER
    from models import chaser as ch

    cm = ch.build_model()
    data = ch.create_data(cm)
    tau_arm = np.array([0.5, 0.4, 0.3, 0.02, 0.02, 0.002])
    tau_rw = np.array([0.05, -0.05, 0.02])
    results = {}
    for mode in (ch.FREE_FLOATING, ch.ROTATION_FLOATING):
        q, v = ch.initial_state_from_params(cm)
        locked = ch.locked_dofs(cm, mode)
        t0 = time.perf_counter()
        for _ in range(n_steps):
            tau = ch.generalized_forces(cm, v, mode, tau_arm, tau_rw)
            q, v = ch.step(cm, data, q, v, 1e-3, tau, None, locked)
        results[f"model step, mode {mode}"] = (time.perf_counter() - t0) / n_steps * 1e6
    for mode in (ch.FREE_FLOATING, ch.ROTATION_FLOATING):
        for h in (1e-3, 1e-2):
            a = ChaserAdapter({"mode": np.array([mode])})
            u = {p.name: np.zeros(p.size) for p in CHASER.inputs}
            y = {p.name: np.zeros(p.size) for p in CHASER.outputs}
            u["tau_arm"][:], u["tau_rw"][:] = tau_arm, tau_rw
            a.initialize(0.0, u, y)
            n_macro = max(1, int(round(n_steps * 1e-3 / h)))
            t0 = time.perf_counter()
            for k in range(n_macro):
                a.step(k * h, h, u, y)
            results[f"adapter, mode {mode}, macro step {h * 1e3:g} ms"] = \
                (time.perf_counter() - t0) / (n_macro * round(h / 1e-3)) * 1e6
    print(f"Chaser ({n_steps} internal steps of 1 ms, us per 1 ms step; goal < 100 us):")
    for k, us in results.items():
        print(f"  {k:40s} {us:8.1f} us")
    return results


def bench_fmus(n_steps: int = 2000) -> dict[str, float]:
    """Each project FMU alone in our master at its own step: us per step, FMI calls and pythonfmu included."""
    from fmus.build import build
    from master.execution import Execution
    from master.system import System

    out = {}
    for name, h in (("Chaser", 1e-3), ("Target", 1e-3), ("Orbit", 1.0)):
        s = System(name, start=0.0, stop=n_steps * h, step=h)
        s.add("x", build(name))
        res = Execution(s, "jacobi", []).run()
        if res.error is not None:
            raise SystemExit(res.error.message)
        t0 = time.perf_counter()
        res = Execution(s, "jacobi", []).run()
        wall = time.perf_counter() - t0
        out[f"{name}.fmu in our master, step {h:g} s"] = wall / n_steps * 1e6
    print(f"FMUs alone in our master ({n_steps} steps, load and initialization included, us per step):")
    for k, us in out.items():
        print(f"  {k:40s} {us:8.1f} us")
    return out


def main() -> None:
    bench_chaser()
    bench_fmus()


if __name__ == "__main__":
    main()

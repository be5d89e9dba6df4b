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
        ch.step(cm, data, q, v, 1e-3, ch.generalized_forces(cm, v, mode, tau_arm, tau_rw), None, locked)  # warm-up:
        # mode 0's first step imports scipy (LAPACK's Cholesky solve), a once-per-process 0.3 s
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


def _ports(component, causality: str) -> dict[str, np.ndarray]:
    """Port arrays as the FMU shell hands them to an adapter (start values; Boolean ports as bool arrays)."""
    return {p.name: np.array(p.starts(), dtype=bool if p.type == "Boolean" else float)
            for p in component.ports if p.causality == causality}


def _contact_inputs(u: dict[str, np.ndarray], r_E_G, grasped: bool, k: int) -> None:
    """Contact inputs: the fixture G at r_E_G (E axes) from the TCP, bar across the fingers, small relative motion."""
    from models.rigid_body import quaternion_multiply, quaternion_to_rotation

    s = 1e-5 * np.sin(0.01 * k)
    q_H_E = np.array([0.1, -0.2, 0.15, 0.96])
    q_H_E /= np.linalg.norm(q_H_E)
    R_H_E = quaternion_to_rotation(q_H_E)
    u["p_H_E"][:] = [0.3, -0.1, 1.1]
    u["quat_H_E"][:] = q_H_E
    u["v_E_H"][:] = [0.01, 0.02, -0.01, 0.05, -0.02, 0.1]
    u["p_H_G"][:] = u["p_H_E"] + R_H_E @ (np.asarray(r_E_G, float) + s)
    u["quat_H_G"][:] = quaternion_multiply(q_H_E, np.array([1.0, 0.0, 0.0, 0.0]))  # z_G = -z_E: approach posture
    u["v_G_H"][:] = [0.01, 0.02 + s, -0.01, 0.05, -0.02, 0.1 + s]
    u["width"][0], u["grip_force"][0], u["grasped"][0] = (0.012, 40.0, True) if grasped else (0.08, 0.0, False)


def bench_adapters(n_steps: int = 2000) -> dict[str, float]:
    """The 1 kHz plant adapters of the capture (Chaser mode 1, Target, Contact, RG2): us per 1 ms step, side by side.

    One process, one loop: each iteration steps every adapter once (1 ms macro step, as the capture's master does),
    so all of them see the same machine load and caches. Chaser and Contact run with and without a contact wrench
    (Contact: bar far away, and held in the grasp coupling). Chaser, Target and Contact run with their compiled steps
    (models.native, models.contact_native) and, beside them, with the Python forms (pinocchio RK4, float RK4, the
    contact's float form): the ratio is the compiled step's gain. "as in the capture FMU" is the Chaser the way the
    FMU shell drives it: step, then its TCP outputs (read at 1 kHz), the other output groups every 10th step (read at
    the recorder's 100 Hz). No FMI calls: add the master and pythonfmu per FMU.
    """
    import os

    from fmus.chaser import ChaserAdapter
    from fmus.contact import ContactAdapter
    from fmus.rg2 import RG2Adapter
    from fmus.target import TargetAdapter

    runs = {}
    for label, wrench, native, lazy in (("Chaser (mode 1, no contact wrench)", False, True, False),
                                        ("Chaser (mode 1, contact wrench)", True, True, False),
                                        ("Chaser (mode 1, contact wrench, pinocchio RK4 step)", True, False, False),
                                        ("Chaser (contact wrench, as in the capture FMU)", True, True, True)):
        a = ChaserAdapter({"mode": 1})
        if not native:
            a.data.native, a.data.native_for = None, a.model  # models.chaser.step in every internal step
        a.defer_lazy = lazy
        u, y = _ports(a.component, "input"), _ports(a.component, "output")
        u["tau_arm"][:] = [0.5, 0.4, 0.3, 0.02, 0.02, 0.002]
        u["tau_rw"][:] = [0.05, -0.05, 0.02]
        if wrench:
            u["wrench_E"][:] = [0.2, 0.1, -0.3, 0.01, 0.0, 0.02]
        after = None
        if lazy:
            def after(a, y, k):
                a.update_lazy("tcp", y)
                if k % 10 == 0:
                    a.update_lazy("kinematics", y)
                    a.update_lazy("momentum", y)
        runs[label] = (a, u, y, None, after)
    for label, native in (("Target", True), ("Target (float RK4)", False)):
        old = os.environ.get("HILS_NATIVE")
        if not native:
            os.environ["HILS_NATIVE"] = "0"  # read when the model's compiled step is first looked up (below)
        a = TargetAdapter({"fixture": 3, "p0_H_T": [0.45, 0.0, 1.3], "w0_T": [0.05236, 0.0, 0.0]})
        u, y = _ports(a.component, "input"), _ports(a.component, "output")
        u["n_orbit"][0], u["wrench_T"][:] = 0.00113, [0.2, -0.1, 0.05, 0.001, 0.0, -0.002]
        a.step(0.0, 1e-3, u, y)
        if old is None:
            os.environ.pop("HILS_NATIVE", None)
        else:
            os.environ["HILS_NATIVE"] = old
        runs[label] = (a, u, y, None, None)
    for label, r, grasped, native in (("Contact (bar far)", (0.0, 0.0, -0.3), False, True),
                                      ("Contact (grasp coupling)", (0.0, 0.0, -0.02), True, True),
                                      ("Contact (bar far, float form)", (0.0, 0.0, -0.3), False, False),
                                      ("Contact (grasp coupling, float form)", (0.0, 0.0, -0.02), True, False)):
        a = ContactAdapter({})
        if not native:
            a.native = None  # the Python float form (models.contact) instead of models.contact_native
        u, y = _ports(a.component, "input"), _ports(a.component, "output")
        runs[label] = (a, u, y, (lambda u, k, r=r, g=grasped: _contact_inputs(u, r, g, k)), None)
    a = RG2Adapter({})
    u, y = _ports(a.component, "input"), _ports(a.component, "output")
    u["close"][0], u["object_width"][0] = True, 0.01
    runs["RG2 (closing on the bar)"] = (a, u, y, None, None)
    for a, u, y, feed, _after in runs.values():
        if feed is not None:
            feed(u, 0)
        a.initialize(0.0, u, y)
    total = dict.fromkeys(runs, 0.0)
    clock = time.perf_counter
    h = 1e-3
    for k in range(n_steps):
        for label, (a, u, y, feed, after) in runs.items():
            if feed is not None:
                feed(u, k)
            t0 = clock()
            a.step(k * h, h, u, y)
            if after is not None:
                after(a, y, k)
            total[label] += clock() - t0
    results = {label: s / n_steps * 1e6 for label, s in total.items()}
    results["plant after the grasp (Chaser as in the FMU, Target, Contact, RG2)"] = sum(
        results[k] for k in ("Chaser (contact wrench, as in the capture FMU)", "Target", "Contact (grasp coupling)",
                             "RG2 (closing on the bar)"))
    print(f"Plant adapters side by side ({n_steps} steps of 1 ms, us per step, adapter.step only):")
    for k, us in results.items():
        print(f"  {k:66s} {us:8.1f} us")
    print(f"  compiled / Python step: Chaser {results['Chaser (mode 1, contact wrench)'] / results['Chaser (mode 1, contact wrench, pinocchio RK4 step)']:.2f}, "
          f"Target {results['Target'] / results['Target (float RK4)']:.2f}, "
          f"Contact {results['Contact (grasp coupling)'] / results['Contact (grasp coupling, float form)']:.2f}")
    return results


def bench_fmus(n_steps: int = 2000) -> dict[str, float]:
    """Each project FMU alone in our master at its own step: us per step, FMI calls and pythonfmu included."""
    from fmus.build import build
    from master.execution import Execution
    from master.system import System

    out = {}
    for name, h in (("Chaser", 1e-3), ("Target", 1e-3), ("Contact", 1e-3), ("RG2", 1e-3), ("Orbit", 1.0)):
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
    bench_adapters()
    bench_chaser()
    bench_fmus()


if __name__ == "__main__":
    main()

"""Jacobi master algorithm: every due slave steps from the same communication point, values exchanged after the step."""
from __future__ import annotations

from master.algorithm import Algorithm


class Jacobi(Algorithm):
    """Inputs are set from the outputs at t_k, all due slaves step to t_k + h_i, then all outputs are read.

    Multi-rate: a slave with step multiple m steps when k % m == 0 with step m*h; its inputs are held between its
    steps. This equals libcosim's fixed-step algorithm whenever one rate of each connection divides the other."""

    name = "jacobi"
    reads_for_consumers = True

    def setup(self, wiring, order, loops):
        super().setup(wiring, order, loops)
        # flat call lists per residue of k modulo the rate period: no per-step object churn
        self._plan = []
        for r in range(self.period):
            due = [io for io in self.ios if r % io.multiple == 0 and io.index not in self.in_loop]
            gathers = [g for io in due for g in io.gather]
            sends = [s for io in due for s in io.send]
            steps = [(io, io.multiple) for io in due]
            # a slave's outputs are read when its own step ends (libcosim: transfer when stepCounter % m == 0)
            pulls = [p for io in self.ios if io.index not in self.in_loop for p in self.reads(io, r)]
            loops = [lb for lb in self.loops if all(r % io.multiple == 0 for io in lb.members)]
            self._plan.append((gathers, sends, steps, pulls, loops))
        self._slaves = wiring.slaves

    def after_initialization(self):
        super().after_initialization()
        # io.step exists from here on: bind the steppers, drop the no-op gathers, and where no loop sits between
        # gathers and sends run them as one list
        from master.wiring import _noop

        self._fast = []
        for gathers, sends, steps, pulls, loops in self._plan:
            gathers = [g for g in gathers if g is not _noop]
            if not loops:
                gathers, sends = gathers + sends, []
            self._fast.append((gathers, loops, sends, [(io.step, m) for io, m in steps], pulls))
        # single rate, no loop, every call a plain ctypes call: one generated function per macro step
        pre, loops, _sends, steps, pulls = self._fast[0]
        if (self.period == 1 and not loops and all(hasattr(c, "raw") for c in pre + pulls)
                and all(hasattr(f, "raw") for f, _m in steps)):
            self.step = _generate(pre, steps, pulls)
            return
        # multi-rate: an input batch whose values did not change since it was last sent is not sent again (an FMU
        # keeps the inputs set until they are set again); inputs fed by slower components change only at their steps
        once: dict[int, object] = {}
        self._fast = [([_if_changed(c, once) for c in pre], loops, [_if_changed(c, once) for c in sends], steps, pulls)
                      for pre, loops, sends, steps, pulls in self._fast]

    def step(self, k: int, t: float, h: float) -> None:
        pre, loops, sends, steps, pulls = self._fast[k % self.period]
        for g in pre:
            g()
        for lb in loops:
            lb.step(t, h, self._slaves)
        for s in sends:
            s()
        for f, m in steps:
            f(t, h * m)
        for p in pulls:
            p()


def _if_changed(call, made: dict):
    """A send that skips the FMU call when its input array holds the bytes it sent last; other calls unchanged.
    One wrapper per send (shared by every residue of the plan), so 'last sent' is the last send at any step."""
    arr = getattr(call, "array", None)
    if arr is None or not getattr(call, "is_send", False):
        return call
    if id(call) in made:
        return made[id(call)]
    last = [None]

    def send():
        now = arr.tobytes()
        if now != last[0]:
            call()
            last[0] = now
    made[id(call)] = send
    return send


def _generate(pre, steps, pulls):
    """step(k, t, h) as straight-line code: every FMU call inline with its bound ctypes arguments, its status checked
    right after it (the same order and the same errors as the closures), one Python frame per macro step."""
    from ctypes import c_double

    env: dict = {"c_double": c_double}
    lines = ["def step(k, t, h):\n"]
    i = 0

    def batched(c):
        nonlocal i
        fn, args = c.raw
        env[f"f{i}"], env[f"e{i}"] = fn, c.fail
        names = []
        for j, a in enumerate(args):
            env[f"a{i}_{j}"] = a
            names.append(f"a{i}_{j}")
        lines.append(f"    st = f{i}({', '.join(names)})\n    if st > 1:\n        e{i}(st)\n")
        i += 1

    for c in pre:
        batched(c)
    lines.append("    ct = c_double(t)\n    ch = c_double(h)\n")
    for f, m in steps:
        fn, comp, yes = f.raw
        env[f"f{i}"], env[f"e{i}"], env[f"a{i}"], env[f"y{i}"] = fn, f.fail, comp, yes
        hh = "ch" if m == 1 else f"c_double(h * {m})"
        lines.append(f"    st = f{i}(a{i}, ct, {hh}, y{i})\n    if st > 1:\n        e{i}(st, t)\n")
        i += 1
    for c in pulls:
        batched(c)
    exec(compile("".join(lines), "<jacobi step>", "exec"), env)
    return env["step"]



"""Jacobi master algorithm: every due slave steps from the same communication point, values exchanged after the step."""
from __future__ import annotations

from master.algorithm import Algorithm


class Jacobi(Algorithm):
    """Inputs are set from the outputs at t_k, all due slaves step to t_k + h_i, then all outputs are read.

    Multi-rate: a slave with step multiple m steps when k % m == 0 with step m*h; its inputs are held between its
    steps. This equals libcosim's fixed-step algorithm whenever one rate of each connection divides the other."""

    name = "jacobi"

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
            pulls = [p for io in self.ios if (r + 1) % io.multiple == 0 and io.index not in self.in_loop
                     for p in io.pull]
            loops = [lb for lb in self.loops if all(r % io.multiple == 0 for io in lb.members)]
            self._plan.append((gathers, sends, steps, pulls, loops))
        self._slaves = wiring.slaves

    def step(self, k: int, t: float, h: float) -> None:
        gathers, sends, steps, pulls, loops = self._plan[k % self.period]
        for g in gathers:
            g()
        for lb in loops:
            lb.step(t, h, self._slaves)
        for s in sends:
            s()
        for io, m in steps:
            io.step(t, h * m)
        for p in pulls:
            p()



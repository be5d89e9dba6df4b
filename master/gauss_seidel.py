"""Gauss-Seidel master algorithm: slaves step one after another in dependency order, each seeing the newest values."""
from __future__ import annotations

from master.algorithm import Algorithm, LoopBlock


class GaussSeidel(Algorithm):
    """Slaves step in the order taken from the connection graph and declared output dependencies (master.graph);
    a slave downstream of another sees its outputs at t_k + h already. Algebraic loops step as iterated blocks."""

    name = "gauss-seidel"

    def setup(self, wiring, order, loops):
        super().setup(wiring, order, loops)
        self._plan = []
        for r in range(self.period):
            seq = []
            for b in self.blocks:
                if isinstance(b, LoopBlock):
                    if all(r % io.multiple == 0 for io in b.members):
                        seq.append((None, b, True, ()))
                elif r % b.multiple == 0 or (r + 1) % b.multiple == 0:
                    # steps when r % m == 0; its outputs are read when its own step ends, (r + 1) % m == 0
                    seq.append((b, None, r % b.multiple == 0, self.reads(b, r)))
            self._plan.append(seq)
        self._slaves = wiring.slaves

    def step(self, k: int, t: float, h: float) -> None:
        for io, lb, stepping, reading in self._plan[k % self.period]:
            if lb is not None:
                lb.step(t, h, self._slaves)
                continue
            if stepping:
                for g in io.gather:
                    g()
                for s in io.send:
                    s()
                io.step(t, h * io.multiple)
            for p in reading:
                p()

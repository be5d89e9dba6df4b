"""The master-algorithm interface, and the blocks it steps: single slaves or algebraic loops iterated to a fixed point."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from master.errors import HilsError
from master.wiring import SlaveIO, Wiring


@dataclass
class LoopBlock:
    """Slaves on one algebraic loop: stepped together and iterated until their inputs stop changing."""

    members: list[SlaveIO]
    description: str
    tolerance: float = 1e-10  # relative+absolute change of the loop's inputs; assumed: near double precision
    max_iterations: int = 100  # assumed: contraction loops converge in far fewer

    def gather(self):
        for io in self.members:
            for g in io.gather:
                g()

    def _snapshot(self) -> list[np.ndarray]:
        return [a.copy() for io in self.members for a in io.inputs]

    def _changed(self, before: list[np.ndarray]) -> float:
        worst = 0.0
        now = [a for io in self.members for a in io.inputs]
        for b, a in zip(before, now):
            if len(a):
                d = np.max(np.abs(a.astype(float) - b.astype(float)) / (1.0 + np.abs(b.astype(float))))
                worst = max(worst, float(d))
        return worst

    def _iterate(self, t: float | None, h: float) -> float:
        """Send the gathered inputs, step (unless t is None: initialization), read, gather; the relative change."""
        before = self._snapshot()
        for io in self.members:
            for s in io.send:
                s()
        if t is not None:
            for io in self.members:
                io.step(t, h * io.multiple)
        for io in self.members:
            for p in io.pull:
                p()
        self.gather()
        return self._changed(before)

    def exchange(self, time: float) -> None:
        """Initialization mode: set inputs and read outputs until they agree (no step, no state to restore)."""
        self.gather()
        for _ in range(self.max_iterations):
            if self._iterate(None, 0.0) <= self.tolerance:
                return
        raise HilsError(f"algebraic loop {self.description} did not converge in {self.max_iterations} "
                        f"iterations during initialization", time=time)

    def step(self, t: float, h: float, slaves) -> None:
        """One macro step with fixed-point iteration: restore the states and step again until consistent."""
        states = [(slaves[io.index], slaves[io.index].get_state()) for io in self.members]
        try:
            self.gather()
            for _ in range(self.max_iterations):
                if self._iterate(t, h) <= self.tolerance:
                    return
                for slave, st in states:
                    slave.set_state(st)
            raise HilsError(f"algebraic loop {self.description} did not converge in {self.max_iterations} "
                            f"iterations", time=t)
        finally:
            for slave, st in states:
                slave.free_state(st)


class Algorithm:
    """A master algorithm: how slaves exchange values and step. One new file per algorithm implements this."""

    name = "abstract"
    # True where a slave's inputs are gathered only at its own steps from the values read after the step before
    # (Jacobi): an output then needs reading only before its consumers' steps (master.wiring periods)
    reads_for_consumers = False

    def setup(self, wiring: Wiring, order: list[int], loops: list[LoopBlock]) -> None:
        self.wiring = wiring
        self.ios = wiring.io
        self.order = order
        self.loops = loops
        in_loop = {io.index for lb in loops for io in lb.members}
        self.blocks: list = []
        placed: set[int] = set()
        for i in order:
            if i in placed:
                continue
            lb = next((lb for lb in loops if any(io.index == i for io in lb.members)), None)
            if lb is not None:
                self.blocks.append(lb)
                placed |= {io.index for io in lb.members}
            else:
                self.blocks.append(self.ios[i])
                placed.add(i)
        self.in_loop = in_loop
        periods = [io.multiple for io in self.ios]
        periods += [p for io in self.ios if io.multiple == 1 for p, _c in io.pull_groups if p > 1]
        self.period = math.lcm(*periods) if periods else 1

    @staticmethod
    def reads(io: SlaveIO, r: int) -> list:
        """The output reads of `io` after the base step of residue r (its own step ends there: (r + 1) % m == 0):
        all of them for a slave with step multiple m > 1, else the groups whose period divides r + 1."""
        if (r + 1) % io.multiple:
            return []
        if io.multiple > 1:
            return list(io.pull)
        return [c for p, c in io.pull_groups if p and (r + 1) % p == 0]

    def initialize(self, time: float) -> None:
        """Exchange values in initialization mode until every connected input has its upstream value."""
        for _ in range(len(self.blocks) + 1):
            for b in self.blocks:
                if isinstance(b, LoopBlock):
                    b.exchange(time)
                else:
                    for g in b.gather:
                        g()
                    for s in b.send:
                        s()
                    for p in b.pull:
                        p()

    def after_initialization(self) -> None:
        """Outputs may change when initialization mode ends: read them all, and hand the inputs their values."""
        for io in self.ios:
            for p in io.pull:
                p()
        for io in self.ios:
            for g in io.gather:
                g()

    def step(self, k: int, t: float, h: float) -> None:
        """Advance every due slave from t = start + k*h by its own step (multiple * h)."""
        raise NotImplementedError

    def due(self, k: int) -> list[SlaveIO]:
        r = k % self.period
        return [io for io in self.ios if r % io.multiple == 0]

"""The observer interface: anything that watches a run (recorder, progress bar, replay log) implements these three calls."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable


@dataclass
class RunInfo:
    """What an observer may know about the run it watches."""

    system: str
    start: float
    stop: float
    step: float
    n_steps: int
    wiring: object  # master.wiring.Wiring: buffers and recorded columns
    out_dir: Path | None = None


class Observer:
    """Called at start, after every base step (k steps done, t = start + k*h; also k = 0 after initialization),
    and at stop, also after an error (then `error` is set). The execution loop never changes for a new observer.
    A `sample` that returns True asks the run to end there (a completed run, shorter than its stop time).

    What it reads from the wiring's buffers decides what the master fetches from the FMUs: `period` = the base steps
    (k % period == 0) at which it reads recorded variables (1: every step, the default; None: it reads none), `watch`
    = the recorded variables (COMPONENT.VARIABLE) it reads at every step. A recorded output that no connection, no
    watch and no period needs at a step is not fetched at that step (the buffer keeps its last value)."""

    period: int | None = 1
    watch: tuple[str, ...] = ()

    def start(self, run: RunInfo) -> None:
        pass

    def sample(self, k: int, t: float) -> None:
        pass

    def stop(self, t: float, error: BaseException | None) -> None:
        pass


class CallbackObserver(Observer):
    """A hook: calls `fn(k, t, wiring)` every `every` base steps (later issues use it for the replay log)."""

    def __init__(self, fn: Callable[[int, float, object], None], every: int = 1):
        self.fn = fn
        self.every = max(1, int(every))
        self.period = self.every

    def start(self, run: RunInfo) -> None:
        self.wiring = run.wiring

    def sample(self, k: int, t: float) -> None:
        if k % self.every == 0:
            self.fn(k, t, self.wiring)


class StopWhen(Observer):
    """Ends the run once a recorded variable has had one of `values` for `hold_s` seconds (e.g. a phase 'done').

    `variable` is COMPONENT.VARIABLE and must be recorded (the default records every output)."""

    period = None  # reads one variable, at every step: its watch

    def __init__(self, variable: str, values, hold_s: float = 0.0):
        self.variable, self.values, self.hold_s = variable, {float(v) for v in values}, float(hold_s)
        self.watch = (variable,)
        self.since: float | None = None
        self.fired_at: float | None = None

    def start(self, run: RunInfo) -> None:
        from master.errors import HilsError
        slots = {name: (kind, pos) for name, kind, pos in run.wiring.columns()}
        if self.variable not in slots:
            raise HilsError(f"stop condition: {self.variable} is not a recorded variable",
                            variable=self.variable)
        kind, pos = slots[self.variable]
        self.buf, self.pos = run.wiring.buf[kind], pos

    def sample(self, k: int, t: float) -> bool:
        if float(self.buf[self.pos]) in self.values:
            if self.since is None:
                self.since = t
            if t - self.since >= self.hold_s - 1e-12:
                self.fired_at = t
                return True
        else:
            self.since = None
        return False

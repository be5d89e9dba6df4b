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
    and at stop, also after an error (then `error` is set). The execution loop never changes for a new observer."""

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

    def start(self, run: RunInfo) -> None:
        self.wiring = run.wiring

    def sample(self, k: int, t: float) -> None:
        if k % self.every == 0:
            self.fn(k, t, self.wiring)

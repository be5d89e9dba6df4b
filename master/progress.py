"""A progress bar for runs longer than a couple of seconds; silent when not on a terminal or when asked to be quiet."""
from __future__ import annotations

import sys

from master.observer import Observer, RunInfo


class Progress(Observer):
    """tqdm bar over simulated time, shown only after `delay_s` of wall time and only on a terminal."""

    delay_s = 2.0  # assumed: shorter runs finish before a bar would help
    period = None  # reads no variable

    def __init__(self, quiet: bool = False, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = not quiet and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = None

    def start(self, run: RunInfo) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        self.every = max(1, run.n_steps // 500)
        self.bar = tqdm(total=run.n_steps, delay=self.delay_s, file=self.stream, unit="step", unit_scale=True,
                        desc=run.system, leave=False, dynamic_ncols=True)
        self.last = 0

    def sample(self, k: int, t: float) -> None:
        if self.bar is not None and k % self.every == 0:
            self.bar.update(k - self.last)
            self.last = k

    def stop(self, t: float, error: BaseException | None) -> None:
        if self.bar is not None:
            self.bar.close()

"""simulate(): one FMU or one SSP system from start to stop, with optional CSV inputs, recorded to CSV or Parquet."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from master.errors import HilsError, closest
from master.execution import Execution, Result
from master.observer import Observer, RunInfo
from master.progress import Progress
from master.recorder import Recorder
from master.slave import read_fmu
from master.system import System


def system_for(path: str | Path):
    """A System for an .fmu (one component named after the model) or an .ssp/.ssd; plus what must be kept alive."""
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from master.ssp import read_ssp

        return read_ssp(path)
    md = read_fmu(path)
    name = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in (md.modelName or path.stem)) or "fmu"
    s = System(name=name)
    s.add(name, path)
    de = md.defaultExperiment
    if de is not None:
        s.start = float(de.startTime) if de.startTime is not None else 0.0
        s.stop = float(de.stopTime) if de.stopTime is not None else None
        s.step = float(de.stepSize) if de.stepSize is not None else None
    return s, None


class InputTable(Observer):
    """Feeds unconnected inputs from a CSV file (a `time` column, then one column per input), zero-order hold."""

    period = None  # sets inputs, reads no output

    def __init__(self, path: str | Path, component: str | None = None):
        self.path = Path(path)
        self.component = component
        if not self.path.exists():
            raise HilsError("no such input file", file=str(self.path))
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or not rows[0]:
            raise HilsError("the input file is empty", file=str(self.path))
        header = [h.strip() for h in rows[0]]
        if header[0] != "time":
            raise HilsError(f"the first column must be 'time', not {header[0]!r}", file=str(self.path))
        self.columns = header[1:]
        data = []
        for i, r in enumerate(rows[1:], start=2):
            if len(r) != len(header):
                raise HilsError(f"row {i} has {len(r)} values, the header has {len(header)}", file=str(self.path))
            try:
                vals = [float(x) for x in r]
            except ValueError:
                raise HilsError(f"row {i} holds a value that is not a number", file=str(self.path)) from None
            for c, v in zip(header, vals):
                if math.isnan(v):
                    raise HilsError(f"row {i}, column {c}: NaN", file=str(self.path), variable=c)
            data.append(vals)
        if not data:
            raise HilsError("the input file has no rows", file=str(self.path))
        self.table = np.array(data)
        t = self.table[:, 0]
        bad = np.nonzero(np.diff(t) < 0)[0]
        if len(bad):
            raise HilsError(f"time is not monotonic at row {bad[0] + 3}", file=str(self.path), variable="time")

    def start(self, run: RunInfo) -> None:
        w = run.wiring
        self.targets = []
        for col in self.columns:
            comp, dot, var = col.partition(".")
            if self.component is not None and (not dot or comp not in w.names):
                comp, var = self.component, col
            if comp not in w.names:
                raise HilsError("input column names an unknown component", file=str(self.path), component=comp,
                                hint=closest(comp, w.names))
            slave = w.slaves[w.names.index(comp)]
            v = slave.variable(var)
            if v.causality != "input":
                raise HilsError(f"input column is a variable of causality {v.causality}, not input",
                                file=str(self.path), component=comp, variable=var)
            self.targets.append((slave, var))
        self.times = self.table[:, 0]

    def sample(self, k: int, t: float) -> None:
        row = int(np.searchsorted(self.times, t + 1e-12 * max(1.0, abs(t)), side="right")) - 1
        if row < 0:
            row = 0
        for j, (slave, var) in enumerate(self.targets):
            slave.set_value(var, self.table[row, j + 1], time=t)


def simulate(path: str | Path, output: str | Path | None = None, start: float | None = None,
             stop: float | None = None, step: float | None = None, input: str | Path | None = None,
             algorithm: str = "jacobi", record: list[str] | None = None, quiet: bool = True) -> tuple[Result, Path]:
    """Simulate an FMU or SSP; returns the result and the output file (kept, also when the run failed)."""
    system, keep = system_for(path)
    try:
        if record:
            system.record = list(record)
        single = len(system.components) == 1 and Path(path).suffix.lower() == ".fmu"
        if output is None:
            output = Path(path).with_suffix("").name + "_out.csv"
        observers: list[Observer] = []
        if input is not None:
            observers.append(InputTable(input, next(iter(system.components)) if single else None))
        rec = Recorder(output, strip_component=single)
        observers += [rec, Progress(quiet=quiet)]
        if step is None and system.step is None:
            raise HilsError("no step size: give --step (the file has no default step size)", file=str(path))
        ex = Execution(system, algorithm, observers, start=start, stop=stop, step=step)
        return ex.run(), Path(output)
    finally:
        if keep is not None:
            keep.cleanup()

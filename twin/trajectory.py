"""Lab trajectories for the preview: read a CSV or a run directory's recorded commands, and refuse bad input."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from master.errors import HilsError
from twin.run import open_run

CSV_COLUMNS = ("time", "rail_s") + tuple(f"ur5e_q{i}" for i in range(1, 7)) + tuple(f"ur10_q{i}" for i in range(1, 7))

# Unit checks. No UR joint can be commanded beyond +-2 pi (LAB.md: +-360 deg); a value beyond twice that range cannot
# be a joint angle in rad and is taken for degrees. Values between 2 pi and 4 pi are joint-limit violations instead.
Q_UNIT_LIMIT_RAD = 4.0 * math.pi  # rad; derived from the +-360 deg joint range of LAB.md
# A rail position beyond RAIL_UNIT_FACTOR rail lengths (or below minus one rail length) is taken for mm or cm.
RAIL_UNIT_FACTOR = 2.0  # 1; assumed: a commanded s past twice the 6 m rail is a unit error, not a limit violation


@dataclass(frozen=True)
class Trajectory:
    """Lab configurations over time: config[:, 0] rail s (m), [:, 1:7] UR5e q1..q6 (rad), [:, 7:13] UR10 q1..q6."""

    source: str
    time: np.ndarray
    config: np.ndarray
    columns: tuple      # the input column of each config entry (for messages)
    row_base: int       # row number of the first sample (1 for data rows)

    def row(self, k: int) -> int:
        return self.row_base + int(k)


def read_csv(path: Path | str, rail_length: float) -> Trajectory:
    """A trajectory CSV with the columns time, rail_s, ur5e_q1..ur5e_q6, ur10_q1..ur10_q6 (s, m, rad)."""
    path = Path(path)
    f = str(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError as e:
        raise HilsError("file not found", file=f) from e
    except (UnicodeDecodeError, csv.Error) as e:
        raise HilsError(f"not a CSV text file: {e}", file=f) from e
    if not rows:
        raise HilsError("empty file: no header row", file=f)
    header = [h.strip() for h in rows[0]]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        more = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise HilsError(f"missing column {missing[0]}{more}", file=f, variable=missing[0],
                        hint="expected columns: " + ", ".join(CSV_COLUMNS))
    idx = [header.index(c) for c in CSV_COLUMNS]
    data, lines = [], []
    for line_no, r in enumerate(rows[1:], start=2):
        if not r or all(not x.strip() for x in r):
            continue
        row_no = len(data) + 1
        vals = []
        for c, i in zip(CSV_COLUMNS, idx):
            cell = r[i].strip() if i < len(r) else ""
            try:
                vals.append(float(cell))
            except ValueError as e:
                raise HilsError(f"row {row_no} (line {line_no}): {cell!r} is not a number", file=f, variable=c) from e
        data.append(vals)
        lines.append(line_no)
    if not data:
        raise HilsError("no data rows after the header", file=f)
    a = np.array(data)
    return validate(f, a[:, 0], a[:, 1:], CSV_COLUMNS[1:], rail_length, time_column="time", row_base=1, lines=lines)


def read_run(path: Path | str, rail_length: float) -> Trajectory:
    """The recorded lab commands of a run directory: *.rail_s_cmd, *.q_ur5e_cmd[1..6], *.q_ur10_cmd[1..6]."""
    run = open_run(path)
    names = []
    for port, size in (("rail_s_cmd", 1), ("q_ur5e_cmd", 6), ("q_ur10_cmd", 6)):
        inst = run.find(port, None, size)
        if inst is None:
            want = f"*.{port}" if size == 1 else f"*.{port}[1]"
            raise HilsError(f"missing column {want}: the run has no recorded lab command {port!r}", file=run.signals_file,
                            variable=want, hint="the preview needs the rail and both arms' commands "
                                                "(*.rail_s_cmd, *.q_ur5e_cmd[1..6], *.q_ur10_cmd[1..6])")
        names += [run.column_name(port, size, i, inst) for i in range(1, size + 1)]
    config = np.column_stack([run.column(n) for n in names])
    return validate(run.signals_file, run.time, config, tuple(names), rail_length, time_column="time", row_base=1)


def validate(f: str, t: np.ndarray, config: np.ndarray, columns: tuple, rail_length: float, time_column: str,
             row_base: int, lines: list | None = None) -> Trajectory:
    """Refuse NaNs, non-increasing time and values in the wrong unit range, naming the column and the row (and the
    file line, for a CSV)."""

    def row(k):
        return f"row {row_base + k}" + (f" (line {lines[k]})" if lines is not None else "")

    t = np.asarray(t, float)
    config = np.asarray(config, float)
    bad_t = np.where(~np.isfinite(t))[0]
    if bad_t.size:
        k = bad_t[0]
        raise HilsError(f"{row(k)}: time is {t[k]} (not a finite number)", file=f, variable=time_column)
    bad = np.argwhere(~np.isfinite(config))
    if bad.size:
        k, c = bad[np.lexsort((bad[:, 1], bad[:, 0]))[0]]
        raise HilsError(f"{row(k)}: value is {config[k, c]} (not a finite number)", file=f,
                        variable=columns[c], time=float(t[k]))
    dt = np.diff(t)
    nm = np.where(dt <= 0.0)[0]
    if nm.size:
        k = nm[0] + 1
        raise HilsError(f"{row(k)}: time {t[k]:.9g} s does not increase (previous row {t[k - 1]:.9g} s); "
                        f"time must be strictly increasing", file=f, variable=time_column, time=float(t[k]))
    s = config[:, 0]
    out = np.where((s > RAIL_UNIT_FACTOR * rail_length) | (s < -rail_length))[0]
    if out.size:
        k = out[0]
        raise HilsError(f"{row(k)}: rail position {s[k]:g} is far outside the {rail_length:g} m rail: "
                        f"millimetres or centimetres where metres are expected?", file=f, variable=columns[0],
                        time=float(t[k]))
    q = config[:, 1:]
    out = np.argwhere(np.abs(q) > Q_UNIT_LIMIT_RAD)
    if out.size:
        k, c = out[np.lexsort((out[:, 1], out[:, 0]))[0]]
        raise HilsError(f"{row(k)}: joint angle {q[k, c]:g} is outside +-{Q_UNIT_LIMIT_RAD:.4g} rad: degrees "
                        f"where radians are expected?", file=f, variable=columns[c + 1], time=float(t[k]))
    return Trajectory(f, t, config, tuple(columns), row_base)


def read_trajectory(path: Path | str, rail_length: float) -> Trajectory:
    """A run directory or a CSV file."""
    p = Path(path)
    if p.is_dir():
        return read_run(p, rail_length)
    if not p.exists():
        raise HilsError("no such file or run directory", file=str(p))
    return read_csv(p, rail_length)


def write_csv(path: Path | str, t: np.ndarray, config: np.ndarray) -> Path:
    """Write a trajectory CSV in the preview's format (for tests, benchmarks and hand-made plans)."""
    path = Path(path)
    a = np.column_stack([t, config])
    np.savetxt(path, a, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.17g")
    return path

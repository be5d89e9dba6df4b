"""Records selected variables to Parquet or CSV, written incrementally so a crash loses at most the last flush."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from master.observer import Observer, RunInfo


class Recorder(Observer):
    """Every `decimation`-th base step, copies the recorded columns out of the wiring buffers into a chunk; each full
    chunk is flushed: CSV rows appended, or a closed Parquet part file (merged into one file when the run ends)."""

    def __init__(self, path: str | Path, decimation: int = 1, flush_rows: int = 5000, strip_component: bool = False):
        self.path = Path(path)
        self.decimation = max(1, int(decimation))
        self.period = self.decimation  # it reads the recorded variables at these steps only
        self.flush_rows = max(1, int(flush_rows))
        self.strip = strip_component
        self.csv = self.path.suffix.lower() == ".csv"
        self.rows_written = 0

    def start(self, run: RunInfo) -> None:
        w = run.wiring
        cols = w.columns()
        self.names = ["time"] + [c[0].split(".", 1)[1] if self.strip else c[0] for c in cols]
        self.groups = []  # (kind, buffer, slot indices, chunk array, column positions)
        kinds: dict[str, list[tuple[int, int]]] = {}
        for j, (_n, kind, slot) in enumerate(cols):
            kinds.setdefault(kind, []).append((j, slot))
        for kind, lst in kinds.items():
            idx = np.array([s for _j, s in lst], dtype=np.intp)
            pos = [j for j, _s in lst]
            buf = w.buf[kind]
            chunk = [[""] * len(idx) for _ in range(self.flush_rows)] if kind == "str" else np.zeros(
                (self.flush_rows, len(idx)), dtype=buf.dtype)
            self.groups.append((kind, buf, idx, chunk, pos))
        self.times = np.zeros(self.flush_rows)
        self.row = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.csv:
            self._fh = open(self.path, "w", newline="")
            self._fh.write(",".join(_csv_name(n) for n in self.names) + "\n")
            self._fh.flush()
        else:
            self._parts = self.path.with_name(self.path.name + ".parts")
            shutil.rmtree(self._parts, ignore_errors=True)
            self._parts.mkdir(parents=True)
            self._nparts = 0
        # the sample loop: one np.take per value kind
        # a contiguous run of slots (the default: every output, in buffer order) is a plain row copy from a view,
        # ~0.13 us against ~1.4 us for np.take(..., out=)
        copies, takes = [], []
        for kind, buf, idx, chunk, _p in self.groups:
            if kind == "str":
                continue
            if len(idx) and np.all(np.diff(idx) == 1):
                copies.append((buf[idx[0]:idx[-1] + 1], chunk))
            else:
                takes.append((buf, idx, chunk))
        strs = [(buf, idx, chunk) for kind, buf, idx, chunk, _p in self.groups if kind == "str"]
        self._copies, self._takes, self._strs = copies, takes, strs

    def sample(self, k: int, t: float) -> None:
        if k % self.decimation:
            return
        r = self.row
        self.times[r] = t
        for src, chunk in self._copies:
            chunk[r] = src
        for buf, idx, chunk in self._takes:
            np.take(buf, idx, out=chunk[r])
        for buf, idx, chunk in self._strs:
            chunk[r] = [buf[i] for i in idx]
        self.row = r + 1
        if self.row == self.flush_rows:
            self.flush()

    def _table(self) -> pa.Table:
        n = self.row
        arrays: list = [None] * (len(self.names) - 1)
        for kind, _buf, _idx, chunk, pos in self.groups:
            for c, j in enumerate(pos):
                if kind == "str":
                    arrays[j] = pa.array([chunk[r][c] for r in range(n)], pa.string())
                else:
                    arrays[j] = pa.array(np.ascontiguousarray(chunk[:n, c]))
        return pa.Table.from_arrays([pa.array(self.times[:n].copy())] + arrays, names=self.names)

    def flush(self) -> None:
        if self.row == 0:
            return
        table = self._table()
        if self.csv:
            buf = pa.BufferOutputStream()
            pacsv.write_csv(table, buf, pacsv.WriteOptions(include_header=False))
            self._fh.write(buf.getvalue().to_pybytes().decode("utf-8"))
            self._fh.flush()
        else:
            pq.write_table(table, self._parts / f"part-{self._nparts:06d}.parquet")
            self._nparts += 1
        self.rows_written += self.row
        self.row = 0

    def stop(self, t: float, error: BaseException | None) -> None:
        self.flush()
        if self.csv:
            self._fh.close()
            return
        parts = sorted(self._parts.glob("part-*.parquet"))
        tmp = self.path.with_name(self.path.name + ".tmp")
        if parts:
            schema = pq.read_schema(parts[0])
            with pq.ParquetWriter(tmp, schema) as w:
                for p in parts:
                    w.write_table(pq.read_table(p))
        else:
            pq.write_table(self._table(), tmp)
        tmp.replace(self.path)
        shutil.rmtree(self._parts, ignore_errors=True)


def _csv_name(name: str) -> str:
    return f'"{name}"' if ("," in name or '"' in name) else name

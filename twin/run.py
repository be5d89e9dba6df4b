"""A recorded run directory: signals.parquet columns found by port name (instance prefixes may vary), summary.json."""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from master.errors import HilsError

SIGNALS = "signals.parquet"
SUMMARY = "summary.json"
_COLUMN = re.compile(r"^(?P<instance>.+)\.(?P<port>[^.\[\]]+)(\[(?P<index>\d+)\])?$")


@dataclass
class Run:
    """Columns of a run's signals.parquet by '<instance>.<port>' or '<instance>.<port>[i]' (i from 1)."""

    path: Path
    columns: list
    _table: object = field(repr=False, default=None)
    _cache: dict = field(repr=False, default_factory=dict)

    @property
    def signals_file(self) -> str:
        return str(self.path / SIGNALS)

    @property
    def name(self) -> str:
        return self.path.resolve().name

    def column(self, name: str) -> np.ndarray:
        if name not in self._cache:
            self._cache[name] = np.asarray(self._table.column(name).to_numpy(zero_copy_only=False), dtype=float)
        return self._cache[name]

    @property
    def time(self) -> np.ndarray:
        return self.column("time")

    def find(self, port: str, instance: str | None = None, size: int | None = None) -> str | None:
        """The instance whose `port` is recorded (None if none). `instance`, if given, must be part of the instance
        name (e.g. 'ur5e' matches 'ur5e' and 'lab_ur5e'). Two candidate instances: HilsError naming both."""
        found = {}
        for c in self.columns:
            m = _COLUMN.match(c)
            if m is None or m["port"] != port:
                continue
            inst = m["instance"]
            if instance is not None and instance.lower() not in inst.lower():
                continue
            found.setdefault(inst, set()).add(int(m["index"]) if m["index"] else 0)
        if not found:
            return None
        if len(found) > 1:
            exact = [i for i in found if instance is not None and i.lower() == instance.lower()]
            if len(exact) == 1:
                return exact[0]
            names = sorted(found)
            raise HilsError(f"port {port!r} is recorded for several instances ({', '.join(names)}); cannot tell which "
                            f"one is meant", file=self.signals_file, variable=f"{names[0]}.{port}")
        inst, idx = next(iter(found.items()))
        if size is not None and size > 1:
            missing = [i for i in range(1, size + 1) if i not in idx]
            if missing:
                raise HilsError(f"column {inst}.{port}[{missing[0]}] is missing (port {port} has {size} elements)",
                                file=self.signals_file, variable=f"{inst}.{port}[{missing[0]}]")
        return inst

    def vector(self, port: str, size: int, instance: str | None = None) -> np.ndarray | None:
        """(N, size) array of a vector port (size 1: (N,)), or None when it is not recorded."""
        inst = self.find(port, instance, size)
        if inst is None:
            return None
        if size == 1:
            name = f"{inst}.{port}" if f"{inst}.{port}" in self.columns else f"{inst}.{port}[1]"
            return self.column(name)
        return np.column_stack([self.column(f"{inst}.{port}[{i}]") for i in range(1, size + 1)])

    def column_name(self, port: str, size: int, i: int, instance: str | None = None) -> str:
        inst = self.find(port, instance, size)
        return f"{inst}.{port}" if size == 1 and f"{inst}.{port}" in self.columns else f"{inst}.{port}[{i}]"

    def summary(self) -> dict:
        p = self.path / SUMMARY
        if not p.exists():
            return {}
        try:
            return json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise HilsError(f"not valid JSON: {e.msg} at line {e.lineno}", file=str(p)) from e

    def update_summary(self, key: str, value: dict) -> None:
        """Add (or replace) one section of summary.json, keeping everything the master wrote."""
        s = self.summary()
        s[key] = value
        (self.path / SUMMARY).write_text(json.dumps(s, indent=2, default=_json_default) + "\n")


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def open_run(path: Path | str) -> Run:
    """A run directory (must hold signals.parquet with a 'time' column)."""
    path = Path(path)
    f = path / SIGNALS
    if not path.is_dir():
        raise HilsError("not a run directory", file=str(path))
    if not f.exists():
        raise HilsError("run directory has no signals.parquet", file=str(path))
    try:
        table = pq.read_table(f)
    except Exception as e:  # pyarrow raises several types for a damaged file
        raise HilsError(f"cannot read parquet: {e}", file=str(f)) from e
    if "time" not in table.column_names:
        raise HilsError("no 'time' column", file=str(f), variable="time")
    if table.num_rows == 0:
        raise HilsError("no rows", file=str(f))
    return Run(path, list(table.column_names), table)

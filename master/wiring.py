"""The data flow of a loaded system: connections resolved to value references, checked, and laid out in preallocated buffers."""
from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from master.errors import HilsError, closest
from master.slave import NP_DTYPE, Slave, logical_type
from master.system import System


@dataclass(frozen=True)
class Scalar:
    """One scalar variable of one slave."""

    slave: int
    name: str
    vr: int
    kind: str  # numpy dtype code of its FMI type ('f8', 'i4', 'b1', 'str', ...)


@dataclass
class SlaveIO:
    """The batched calls of one slave: pull its outputs into the buffers, gather+send its inputs, step it."""

    index: int
    name: str
    pull: list[Callable[[], None]] = field(default_factory=list)  # every output in the buffers
    # the same calls, each with the period of its outputs: fetched after base step k when (k + 1) % period == 0
    # (0: only where the algorithm reads everything: initialization, loops); a slave with step multiple m > 1 is
    # read in full at the end of each of its steps
    pull_groups: list[tuple[int, Callable[[], None]]] = field(default_factory=list)
    gather: list[Callable[[], None]] = field(default_factory=list)
    send: list[Callable[[], None]] = field(default_factory=list)
    inputs: list[np.ndarray] = field(default_factory=list)  # gathered input arrays (for loop residuals)
    step: Callable[[float, float], None] | None = None
    multiple: int = 1


def unit_of(var) -> str:
    """The variable's unit, from the variable or its declared type."""
    u = getattr(var, "unit", None)
    if not u and getattr(var, "declaredType", None) is not None:
        u = getattr(var.declaredType, "unit", None)
    return u or ""


def expand(slave: Slave, name: str) -> list[str]:
    """A scalar variable name, or a port name standing for name[1], name[2], ...; unknown names fail with hints."""
    if name in slave.vars:
        return [name]
    out = []
    i = 1
    while f"{name}[{i}]" in slave.vars:
        out.append(f"{name}[{i}]")
        i += 1
    if out:
        return out
    raise HilsError("unknown variable", file=str(slave.path), component=slave.name, variable=name,
                    hint=closest(name, slave.vars))


def resolve_connections(system: System, slaves: dict[str, Slave]) -> list[tuple[Scalar, Scalar]]:
    """Scalar (output, input) pairs, checked: causality, type, unit, one source per input."""
    order = list(slaves)
    pairs: list[tuple[Scalar, Scalar]] = []
    fed: dict[tuple[str, str], str] = {}
    for c in system.connections:
        ss, ds = slaves[c.src], slaves[c.dst]
        srcs, dsts = expand(ss, c.src_var), expand(ds, c.dst_var)
        if len(srcs) != len(dsts):
            raise HilsError(f"connection {c}: {len(srcs)} source element(s) but {len(dsts)} destination element(s)",
                            component=c.dst, variable=c.dst_var)
        for sn, dn in zip(srcs, dsts):
            sv, dv = ss.vars[sn], ds.vars[dn]
            if sv.causality != "output":
                raise HilsError(f"connection {c}: the source has causality {sv.causality}, not output",
                                file=str(ss.path), component=c.src, variable=sn)
            if dv.causality != "input":
                raise HilsError(f"connection {c}: the destination has causality {dv.causality}, not input",
                                file=str(ds.path), component=c.dst, variable=dn)
            if logical_type(sv) != logical_type(dv):
                raise HilsError(f"connection {c}: type mismatch, {sv.type} output to {dv.type} input",
                                file=str(ds.path), component=c.dst, variable=dn)
            su, du = unit_of(sv), unit_of(dv)
            if su and du and su != du:
                raise HilsError(f"connection {c}: unit mismatch, {c.src}.{sn} is in {su!r} but {c.dst}.{dn} "
                                f"expects {du!r}", file=str(ds.path), component=c.dst, variable=dn)
            key = (c.dst, dn)
            if key in fed:
                raise HilsError(f"input is connected twice (from {fed[key]} and {c.src}.{sn})", component=c.dst,
                                variable=dn)
            fed[key] = f"{c.src}.{sn}"
            pairs.append((Scalar(order.index(c.src), sn, sv.valueReference, ss.kind(sv)),
                          Scalar(order.index(c.dst), dn, dv.valueReference, ds.kind(dv))))
    return pairs


class Wiring:
    """Global output buffers (one per value kind), each slave's outputs a contiguous slice; inputs gathered from them.

    Each output has a period, the base steps after which it is needed: the gcd of its consumers' step multiples
    (`by_consumer`, for an algorithm that reads inputs at the consumer's own steps) or 1, combined with
    `record_period` where it is recorded (the observers' reading period; 0: no observer reads recorded values) and 1
    where an observer watches it. A slave's outputs of one kind and one period are contiguous and fetched in one
    call. Without `multiples` every period is 1 (everything read after every step)."""

    def __init__(self, slaves: dict[str, Slave], pairs: list[tuple[Scalar, Scalar]], record: list[str],
                 multiples: list[int] | None = None, watch=(), record_period: int = 1, by_consumer: bool = False):
        self.slaves = list(slaves.values())
        self.names = list(slaves)
        self.pairs = pairs
        # outputs held in buffers: connected ones first (per slave), then recorded-only ones
        connected: list[list[Scalar]] = [[] for _ in self.slaves]
        seen = set()
        for src, _dst in pairs:
            if (src.slave, src.name) not in seen:
                seen.add((src.slave, src.name))
                connected[src.slave].append(src)
        recorded = self._select(record)
        self.period: dict[tuple[int, str], int] = {}
        if multiples is None:
            self.period = {(sc.slave, sc.name): 1 for sc in [s for s, _d in pairs] + recorded}
        else:
            watch = set(watch)
            for src, dst in pairs:
                need = int(multiples[dst.slave]) if by_consumer else 1
                key = (src.slave, src.name)
                self.period[key] = math.gcd(self.period.get(key, 0), need)
            for r in recorded:
                key = (r.slave, r.name)
                need = 1 if f"{self.names[r.slave]}.{r.name}" in watch else int(record_period)
                self.period[key] = math.gcd(self.period.get(key, 0), need)
            for key in self.period:  # a slave with step multiple m > 1 is read in full at its steps' ends: one group
                if int(multiples[key[0]]) > 1:
                    self.period[key] = 1
        per_slave: list[list[Scalar]] = []
        for i, s in enumerate(self.slaves):
            extra = [r for r in recorded if r.slave == i and (i, r.name) not in seen]
            outs = connected[i] + extra
            # grouped by period (stable: connected first within a period), so that each group is one contiguous run
            order = sorted({self.period[(i, sc.name)] for sc in outs}, key=lambda p: (p == 0, p))
            per_slave.append([sc for p in order for sc in outs if self.period[(i, sc.name)] == p])
        self.recorded = recorded
        # layout per kind
        self.slot: dict[tuple[int, str], tuple[str, int]] = {}
        sizes: dict[str, int] = {}
        for i, outs in enumerate(per_slave):
            for sc in outs:
                k = sc.kind
                self.slot[(i, sc.name)] = (k, sizes.get(k, 0))
                sizes[k] = sizes.get(k, 0) + 1
        self.buf: dict[str, np.ndarray | list] = {
            k: ([""] * n if k == "str" else np.zeros(n, dtype=NP_DTYPE[k])) for k, n in sizes.items()}
        self.io = [self._slave_io(i, per_slave[i]) for i in range(len(self.slaves))]

    # ----------------------------------------------------------- selection
    def _select(self, patterns: list[str]) -> list[Scalar]:
        """Recorded variables: every output by default, else those matching COMPONENT.VARIABLE globs."""
        out = []
        for i, s in enumerate(self.slaves):
            for v in s.md.modelVariables:
                q = f"{self.names[i]}.{v.name}"
                if patterns:
                    hit = any(fnmatch.fnmatchcase(q, p) for p in patterns)
                else:
                    hit = v.causality == "output"
                if hit and s.kind(v) in NP_DTYPE | {"str": None}:
                    out.append(Scalar(i, v.name, v.valueReference, s.kind(v)))
        if patterns and not out:
            raise HilsError(f"no variable matches the record pattern(s) {', '.join(patterns)}")
        return out

    # ----------------------------------------------------------- fast path
    def _slave_io(self, i: int, outs: list[Scalar]) -> SlaveIO:
        s = self.slaves[i]
        io = SlaveIO(i, self.names[i])
        by_kind: dict[tuple[str, int], list[Scalar]] = {}
        for sc in outs:
            by_kind.setdefault((sc.kind, self.period[(i, sc.name)]), []).append(sc)
        for (k, period), scs in by_kind.items():
            first = self.slot[(i, scs[0].name)][1]
            if k == "str":
                call = self._string_pull(s, scs, first)
            else:
                view = self.buf[k][first:first + len(scs)]
                call = s.reader(k, [x.vr for x in scs], view, s.vars[scs[0].name])
            io.pull.append(call)
            io.pull_groups.append((period, call))
        ins: dict[str, list[tuple[Scalar, Scalar]]] = {}
        for src, dst in self.pairs:
            if dst.slave == i:
                ins.setdefault(dst.kind, []).append((src, dst))
        for k, lst in ins.items():
            dvars = [d for _s, d in lst]
            if k == "str":
                io.gather.append(lambda: None)
                io.send.append(self._string_push(s, lst))
                continue
            src_kinds = {self.slot[(sc.slave, sc.name)][0] for sc, _d in lst}
            idx = np.array([self.slot[(sc.slave, sc.name)][1] for sc, _d in lst], dtype=np.intp)
            srckind = src_kinds.pop() if len(src_kinds) == 1 else None
            if srckind == k and len(idx) and np.all(np.diff(idx) == 1):
                # the inputs read a contiguous run of the buffer: send straight from it, no copy
                arr = self.buf[k][idx[0]:idx[0] + len(idx)]
                io.gather.append(_noop)
            else:
                arr = np.zeros(len(idx), dtype=NP_DTYPE[k])
                io.gather.append(self._gatherer(lst, arr, idx, srckind, k))
            io.inputs.append(arr)
            io.send.append(s.writer(k, [d.vr for d in dvars], arr, s.vars[dvars[0].name]))
        return io

    def _gatherer(self, lst, arr, idx, srckind, k):
        if srckind == k:
            src = self.buf[k]
            return lambda: np.take(src, idx, out=arr)
        parts = [(self.buf[self.slot[(sc.slave, sc.name)][0]], self.slot[(sc.slave, sc.name)][1], j)
                 for j, (sc, _d) in enumerate(lst)]

        def mixed():
            for b, pos, j in parts:
                arr[j] = b[pos]
        return mixed

    def _string_pull(self, s: Slave, scs: list[Scalar], first: int):
        buf = self.buf["str"]
        vrs = [x.vr for x in scs]
        get = s.fmu.getString

        def pull():
            for j, v in enumerate(get(vrs)):
                buf[first + j] = v.decode("utf-8") if isinstance(v, bytes) else v
        return pull

    def _string_push(self, s: Slave, lst):
        buf = self.buf["str"]
        pos = [self.slot[(sc.slave, sc.name)][1] for sc, _d in lst]
        vrs = [d.vr for _s, d in lst]
        setter = s.fmu.setString

        def push():
            setter(vrs, [buf[p].encode("utf-8") if s.version == 2 else buf[p] for p in pos])
        return push

    # ----------------------------------------------------------- reading
    def columns(self) -> list[tuple[str, str, int]]:
        """Recorded columns as (COMPONENT.VARIABLE, kind, buffer slot)."""
        return [(f"{self.names[r.slave]}.{r.name}", *self.slot[(r.slave, r.name)]) for r in self.recorded]

    def first_nan(self) -> tuple[str, str] | None:
        """The first Real output the master reads (connected or recorded) that is NaN or infinite."""
        buf = self.buf.get("f8")
        if buf is None:
            return None
        for (i, name), (k, pos) in self.slot.items():
            if k == "f8" and not np.isfinite(buf[pos]):
                return self.names[i], name
        return None

    def nan_check(self) -> Callable[[], bool]:
        """A fast test, once per step: True when some Real output the master reads is not finite."""
        if "f8" not in self.buf or len(self.buf["f8"]) == 0:
            return lambda: False
        # x . 0 is 0 for every finite x and NaN when some element is NaN or +-inf: one BLAS dot with a zero vector
        # (~0.5 us for a few hundred outputs; sum() over a memoryview took ~2-3 us and also flagged finite overflow)
        buf = self.buf["f8"]
        zeros = np.zeros(len(buf))
        return lambda: buf.dot(zeros) != 0.0


def _noop() -> None:
    return None



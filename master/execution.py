"""The execution loop: load, check, instantiate, initialize, step at t = start + k*h, observe, and always terminate and free."""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Any, Iterable

from master.algorithm import Algorithm, LoopBlock
from master.errors import HilsError
from master.gauss_seidel import GaussSeidel
from master.graph import algebraic_loops, loop_components, step_order
from master.jacobi import Jacobi
from master.observer import Observer, RunInfo
from master.slave import Slave
from master.system import System
from master.wiring import Wiring, expand, resolve_connections

ALGORITHMS: dict[str, type[Algorithm]] = {"jacobi": Jacobi, "gauss-seidel": GaussSeidel}


@dataclass
class Result:
    """What a run did: how far it got, how long it took, and the error that ended it (None if it completed)."""

    system: str
    start: float
    stop: float
    step: float
    steps_done: int = 0
    wall_s: float = 0.0
    error: HilsError | None = None
    loops: list[list[str]] = field(default_factory=list)
    stopped_early: bool = False  # an observer's stop condition ended the run before `stop`

    @property
    def sim_time_s(self) -> float:
        return self.steps_done * self.step

    @property
    def rtf(self) -> float:
        return self.sim_time_s / self.wall_s if self.wall_s > 0 else float("inf")


def make_algorithm(name: str | Algorithm) -> Algorithm:
    if isinstance(name, Algorithm):
        return name
    try:
        return ALGORITHMS[name]()
    except KeyError:
        raise HilsError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}") from None


def apply_values(slave: Slave, values: dict[str, Any]) -> None:
    """Set parameter/start values; a port name with a sequence value sets its elements name[1..n]."""
    for name, value in values.items():
        names = expand(slave, name)
        if len(names) == 1 and names[0] == name:
            v = slave.variable(name)
            if v.causality not in ("parameter", "input") and v.initial not in ("exact", "approx"):
                raise HilsError(f"cannot set a variable of causality {v.causality}", file=str(slave.path),
                                component=slave.name, variable=name)
            if v.variability == "constant":
                raise HilsError("cannot set a constant", file=str(slave.path), component=slave.name, variable=name)
            slave.set_value(name, value)
            continue
        seq = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else None
        if seq is None or len(seq) != len(names):
            raise HilsError(f"port {name} has {len(names)} elements; give a sequence of that length",
                            file=str(slave.path), component=slave.name, variable=name)
        for n, v in zip(names, seq):
            slave.set_value(n, v)


class Execution:
    """Runs a System with one algorithm and any number of observers.

    Calling sequence per FMU (FMI 2.0 / 3.0): instantiate, set start values, setupExperiment (FMI 2), enter
    initialization mode, exchange connected values, exit initialization mode, doStep at t_k = start + k*h,
    terminate, free. Terminate and free always run, also after an error; observers always get `stop`."""

    def __init__(self, system: System, algorithm: str | Algorithm = "jacobi", observers: Iterable[Observer] = (),
                 start: float | None = None, stop: float | None = None, step: float | None = None,
                 out_dir=None):
        self.system = system
        self.algorithm = make_algorithm(algorithm)
        self.observers = list(observers)
        self.start = system.start if start is None else float(start)
        self.stop = system.stop if stop is None else float(stop)
        self.step = system.step if step is None else float(step)
        self.out_dir = out_dir
        if self.stop is None or self.step is None:
            raise HilsError("no stop time or step size: give --stop/--step or a DefaultExperiment")
        if not self.step > 0:
            raise HilsError(f"step size {self.step!r} must be positive")
        if not self.stop > self.start:
            raise HilsError(f"stop time {self.stop!r} must be after start time {self.start!r}")
        n = (self.stop - self.start) / self.step
        self.n_steps = int(round(n))
        if abs(n - self.n_steps) > 1e-6 * max(1.0, n):
            raise HilsError(f"stop - start = {self.stop - self.start!r} s is not a whole number of steps of "
                            f"{self.step!r} s")

    def run(self) -> Result:
        res = Result(self.system.name, self.start, self.stop, self.step)
        slaves: dict[str, Slave] = {}
        started: list[Observer] = []
        t = self.start
        wall0 = _time.perf_counter()
        try:
            for spec in self.system.components.values():
                slaves[spec.name] = Slave(spec.source, spec.name, interface=spec.interface)
            pairs = resolve_connections(self.system, slaves)
            names = list(slaves)
            sl = list(slaves.values())
            loops = algebraic_loops(sl, names, pairs)
            res.loops = loops
            for loop in loops:
                bad = [c for c in loop_components(loop) if not slaves[c].can_get_set_state]
                if bad:
                    raise HilsError(f"algebraic loop {' -> '.join(loop)} cannot be iterated: {', '.join(bad)} "
                                    f"cannot get and set its FMU state; the run does not start", component=bad[0])
            for s in sl:
                s.instantiate()
                s.start_time = self.start
            for spec in self.system.components.values():
                apply_values(slaves[spec.name], spec.parameters)
            # what the observers read, and when: the master fetches outputs only where something needs them
            periods = [int(o.period) for o in self.observers if getattr(o, "period", 1) is not None]
            watch = {v for o in self.observers for v in getattr(o, "watch", ())}
            multiples = [int(spec.step_multiple) for spec in self.system.components.values()]
            wiring = Wiring(slaves, pairs, self.system.record, multiples=multiples, watch=watch,
                            record_period=math.gcd(*periods) if periods else 0,
                            by_consumer=self.algorithm.reads_for_consumers)
            for io, m in zip(wiring.io, multiples):
                io.multiple = m
            blocks = [LoopBlock([wiring.io[names.index(c)] for c in loop_components(lp)], " -> ".join(lp))
                      for lp in _merge_loops(loops)]
            order = step_order(len(sl), pairs, sl)
            for s in sl:
                s.enter_initialization(self.start, self.stop)
            self.algorithm.setup(wiring, order, blocks)
            self.algorithm.initialize(self.start)
            for s in sl:
                s.exit_initialization(self.start)
            for io, s in zip(wiring.io, sl):
                io.step = s.stepper()
            self.algorithm.after_initialization()
            nan = wiring.nan_check()
            if nan():
                self._nan_error(wiring, t)
            info = RunInfo(self.system.name, self.start, self.stop, self.step, self.n_steps, wiring, self.out_dir)
            for o in self.observers:
                o.start(info)
                started.append(o)
            samples = [o.sample for o in self.observers]
            for smp in samples:
                smp(0, t)
            step = self.algorithm.step
            t0, h = self.start, self.step
            for k in range(self.n_steps):
                t = t0 + k * h
                step(k, t, h)
                t = t0 + (k + 1) * h
                res.steps_done = k + 1
                done = False
                for smp in samples:  # the sample that holds a NaN is recorded too, for the post-mortem
                    done = smp(k + 1, t) or done
                if nan():
                    self._nan_error(wiring, t)
                if done:
                    res.stopped_early = True
                    break
        except HilsError as e:
            res.error = e.located(time=t)
        except KeyboardInterrupt:
            res.error = HilsError("interrupted", time=t)
        except Exception as e:  # an FMU or library failure we did not foresee: still a clean, located error
            res.error = HilsError(f"{type(e).__name__}: {e}", time=t)
            res.error.__cause__ = e
        finally:
            for o in started:
                try:
                    o.stop(t, res.error)
                except Exception as e:  # keep freeing FMUs even if an observer fails
                    if res.error is None:
                        res.error = HilsError(f"observer {type(o).__name__} failed at stop: {e}", time=t)
            for s in slaves.values():
                s.close()
            res.wall_s = _time.perf_counter() - wall0
        return res

    @staticmethod
    def _nan_error(wiring: Wiring, t: float):
        where = wiring.first_nan()
        comp, var = where if where else (None, None)
        raise HilsError("an output is NaN or infinite", component=comp, variable=var, time=t,
                        file=str(wiring.slaves[wiring.names.index(comp)].path) if comp else None)


def _merge_loops(loops: list[list[str]]) -> list[list[str]]:
    """Loops sharing a component step as one block."""
    merged: list[list[str]] = []
    for lp in loops:
        comps = set(loop_components(lp))
        for m in merged:
            if comps & set(loop_components(m)):
                m.extend(x for x in lp if x not in m)
                break
        else:
            merged.append(list(lp))
    return merged

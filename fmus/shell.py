"""The generic pythonfmu shell: registers a component's ports as FMI 2 variables and forwards the FMI calls to its adapter."""
from __future__ import annotations

from typing import Any

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from fmus.adapter import ModelAdapter, ParameterError
from interfaces.ports import Port

_VAR = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_DTYPE = {"Real": np.float64, "Integer": np.int64, "Boolean": np.bool_}
_CAUS = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARI = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
         "tunable": Fmi2Variability.tunable, "fixed": Fmi2Variability.fixed}


def make_slave_class(adapter_cls: type[ModelAdapter]) -> type[Fmi2Slave]:
    """An Fmi2Slave subclass for `adapter_cls.component`; subclass it under the component's name to build the FMU."""
    comp = adapter_cls.component

    class Shell(Fmi2Slave):
        description = comp.description

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            # One flat array per FMI type holds every scalar; each port's array is a view into it, so the adapter
            # works on named arrays while get/set of many scalars is one numpy gather or scatter.
            numeric = [p for p in comp.ports if p.type != "String"]
            n_vars = sum(p.size for p in comp.ports)
            self._flat = {t: np.zeros(sum(p.size for p in numeric if p.type == t) + 1, dtype=d)
                          for t, d in _DTYPE.items()}
            # value reference -> flat index; a reference of another type points at the spare last slot
            self._index = {t: np.full(n_vars, self._flat[t].size - 1, dtype=np.intp) for t in _DTYPE}
            self._flat["Real"][-1] = np.nan
            self.values: dict[str, Any] = {}
            offset = dict.fromkeys(_DTYPE, 0)
            for p in comp.ports:
                if p.type == "String":
                    self.values[p.name] = [str(p.starts()[0])]
                else:
                    o = offset[p.type]
                    view = self._flat[p.type][o:o + p.size]
                    view[:] = p.starts()
                    self.values[p.name] = view
                    offset[p.type] = o + p.size
                for i, name in enumerate(p.scalar_names()):
                    vr = self._register(p, i, name)
                    if p.type != "String":
                        self._index[p.type][vr] = offset[p.type] - p.size + i
            self._inputs = self._io("input")
            self._outputs = self._io("output")
            # outputs on demand (ModelAdapter.lazy): flat slot -> group number (-1: written by every step)
            self._lazy_names = tuple(adapter_cls.lazy)
            lazy_port = {n: g for g, name in enumerate(self._lazy_names) for n in adapter_cls.lazy[name]}
            self._group_of = {t: np.full(self._flat[t].size, -1, dtype=np.intp) for t in _DTYPE}
            self._lazy_real: list[list[Port]] = [[] for _ in self._lazy_names]
            for p in comp.outputs:
                if p.name in lazy_port and p.type != "String":
                    i0 = int(self._index[p.type][self._vr0[p.name]])
                    self._group_of[p.type][i0:i0 + p.size] = lazy_port[p.name]
                    if p.type == "Real":
                        self._lazy_real[lazy_port[p.name]].append(p)
            # each lazy group's Real slots, for the quick finiteness check (0 * x is 0 for every finite x)
            self._lazy_slots = [np.flatnonzero(self._group_of["Real"] == g) for g in range(len(self._lazy_names))]
            self._dirty: set[int] = set()  # lazy groups not yet computed for the current state
            self._out_real = np.concatenate([np.arange(p.size) + int(self._index["Real"][self._vr0[p.name]])
                                             for p in comp.outputs if p.type == "Real" and p.name not in lazy_port]
                                            or [np.zeros(0, np.intp)])
            # the Real outputs as one view when they are contiguous in the flat array (they are: ports in order),
            # and zeros to dot them with: 0 * x is 0 for every finite x and NaN for NaN and inf (the quick check)
            o = self._out_real
            contiguous = o.size > 0 and np.array_equal(o, np.arange(o[0], o[0] + o.size))
            self._out_view = self._flat["Real"][o[0]:o[0] + o.size] if contiguous else None
            self._out_zeros = np.zeros(o.size)
            # value-reference list -> flat indices (a slice where they are contiguous): the master asks for the same
            # lists every step, and turning a Python list into an index array is most of a get or set
            self._vr_cache: dict[str, dict[tuple, Any]] = {t: {} for t in _DTYPE}
            self._real_cache, self._real = self._vr_cache["Real"], self._flat["Real"]
            self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=None, step_size=comp.default_step)
            self.adapter: ModelAdapter | None = None
            self.t0 = 0.0
            # flat slots of the parameters and of the inputs: what an initialization depends on
            self._slots = {c: {t: np.array([int(self._index[t][self._vr0[p.name]]) + i for p in comp.ports
                                            if p.causality == c and p.type == t for i in range(p.size)], dtype=np.intp)
                               for t in _DTYPE} for c in ("parameter", "input")}
            self._in_init = False
            self._keys = (None, None)

        def _register(self, p: Port, i: int, name: str) -> int:
            arr = self.values[p.name]
            conv = {"Real": float, "Integer": int, "Boolean": bool, "String": str}[p.type]

            def get():
                return conv(arr[i])

            def set_(v):
                arr[i] = conv(v)

            kw = dict(causality=_CAUS[p.causality], variability=_VARI[p.fmi_variability],
                      description=p.description or None, getter=get, setter=set_)
            if p.causality in ("parameter", "input"):
                kw["start"] = conv(p.starts()[i])
            var = _VAR[p.type](name, **kw)
            self.register_variable(var)
            if i == 0:
                self.__dict__.setdefault("_vr0", {})[p.name] = var.value_reference
            return var.value_reference

        # ------------------------------------------------------------------ vectorised get/set (one numpy op per call)
        def _lookup(self, kind: str, vrs):
            """(flat indices, lazy groups) of the value references vrs: a cached index array, or a slice for a
            contiguous run, and the numbers of the lazy output groups among them."""
            key = tuple(vrs)
            cache = self._vr_cache[kind]
            hit = cache.get(key)
            if hit is None:
                idx = self._index[kind][list(key)]
                if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
                    where = slice(int(idx[0]), int(idx[0]) + idx.size)
                else:
                    where = idx
                groups = tuple(int(g) for g in np.unique(self._group_of[kind][idx]) if g >= 0)
                if len(cache) >= 64:
                    cache.clear()
                hit = cache[key] = (where, groups)
            return hit

        def _refresh(self, groups) -> None:
            """Compute the lazy output groups asked for that are not yet computed for the current state."""
            for g in groups:
                if g not in self._dirty or self.adapter is None:
                    continue
                self._dirty.discard(g)
                try:
                    self.adapter.update_lazy(self._lazy_names[g], self._outputs)
                except Exception as e:  # a get cannot fail in pythonfmu 0.7: the values stay, the log says why
                    self.log(f"{comp.name}: computing outputs {self._lazy_names[g]} failed: {e}", Fmi2Status.error)
                    continue
                slots = self._lazy_slots[g]
                if self._flat["Real"][slots].dot(np.zeros(slots.size)) == 0.0:
                    continue
                for p in self._lazy_real[g]:
                    arr = self.values[p.name]
                    if not np.all(np.isfinite(arr)):  # the master's NaN check stops the run on the value read
                        bad = p.scalar_names()[int(np.argmin(np.isfinite(arr)))]
                        self.log(f"{comp.name}: output {bad} is not finite", Fmi2Status.error)

        def _get(self, kind: str, vrs):
            if self._in_init:
                self._initialize(quiet=True)
            where, groups = self._lookup(kind, vrs)
            if groups and self._dirty:
                self._refresh(groups)
            return self._flat[kind][where].tolist()

        # Real gets and sets, the ones a master makes at every step, without the kind dispatch (same steps as _get)
        def get_real(self, vrs):
            if self._in_init:
                self._initialize(quiet=True)
            hit = self._real_cache.get(tuple(vrs))
            where, groups = hit if hit is not None else self._lookup("Real", vrs)
            if groups and self._dirty:
                self._refresh(groups)
            return self._real[where].tolist()

        def get_integer(self, vrs):
            return self._get("Integer", vrs)

        def get_boolean(self, vrs):
            return self._get("Boolean", vrs)

        def set_real(self, vrs, values):
            hit = self._real_cache.get(tuple(vrs))
            self._real[(hit if hit is not None else self._lookup("Real", vrs))[0]] = values

        def set_integer(self, vrs, values):
            self._flat["Integer"][self._lookup("Integer", vrs)[0]] = values

        def set_boolean(self, vrs, values):
            self._flat["Boolean"][self._lookup("Boolean", vrs)[0]] = values

        # ------------------------------------------------------------------ FMI calls
        def setup_experiment(self, start_time: float, stop_time, tolerance):
            self.t0 = float(start_time)

        def _params(self) -> dict[str, Any]:
            out = {}
            for p in comp.parameters:
                v = self.values[p.name]
                if p.type == "String":
                    out[p.name] = v[0]
                elif p.size == 1:
                    out[p.name] = v[0].item()
                else:
                    out[p.name] = v.copy()
            return out

        def _io(self, causality: str) -> dict[str, np.ndarray]:
            return {p.name: (self.values[p.name][0] if p.type == "String" else self.values[p.name])
                    for p in comp.ports if p.causality == causality}

        def _key(self, causality: str) -> tuple:
            k = tuple(self._flat[t][i].tobytes() for t, i in self._slots[causality].items())
            return k + tuple(self.values[p.name][0] for p in comp.ports
                             if p.causality == causality and p.type == "String")

        def enter_initialization_mode(self):
            self._in_init = True
            self._keys = (None, None)

        def _initialize(self, quiet: bool) -> bool:
            """Build the adapter (when a parameter changed) and compute the initial outputs (when an input changed).

            In initialization mode a master reads outputs while it is still handing out inputs, and Python FMUs
            compute their outputs from the model: so every read in that mode initializes on demand with the values
            set so far, and the outputs a master propagates are real ones, not start values. `quiet` (a read in
            initialization mode) keeps errors to itself: they are reported once, when initialization mode ends.
            """
            pk, ik = self._key("parameter"), self._key("input")
            if self._keys == (pk, ik) and self.adapter is not None:
                return True
            try:
                if self._keys[0] != pk or self.adapter is None:
                    self.adapter = adapter_cls(self._params())
                    self.adapter.defer_lazy = bool(self._lazy_names)
                self.adapter.initialize(self.t0, self._inputs, self._outputs)
                self._dirty = set(range(len(self._lazy_names)))
            except ParameterError as e:
                self._keys = (None, None)
                self.adapter = None
                if not quiet:
                    self._fail(f"{comp.name}: {e}")
                return False
            except Exception as e:
                self._keys = (None, None)
                self.adapter = None
                if not quiet:
                    self._fail(f"{comp.name}: initialization failed: {e}")
                return False
            self._keys = (pk, ik)
            return True

        def exit_initialization_mode(self):
            # pythonfmu 0.7 crashes the host when a callback raises (it releases the GIL twice), and it ignores the
            # return value here: log the error instead; the master treats an error logged in initialization as a
            # failed initialization, and every later doStep returns an error.
            self._in_init = False
            if not self._initialize(quiet=False):
                return
            if not self._finite(self.t0):
                self.adapter = None

        def _fail(self, message: str) -> None:
            self.adapter = None
            self.failed = message
            self.log(message, Fmi2Status.error)

        def _finite(self, t: float) -> bool:
            out = self._out_view if self._out_view is not None else self._flat["Real"][self._out_real]
            if out.dot(self._out_zeros) == 0.0:  # every output finite; else find the culprit below
                return True
            for p in comp.outputs:
                if p.type == "Real":
                    arr = self.values[p.name]
                    if not np.all(np.isfinite(arr)):
                        bad = p.scalar_names()[int(np.argmin(np.isfinite(arr)))]
                        self.log(f"{comp.name}: output {bad} is not finite at t={t:.9g} s", Fmi2Status.error)
                        return False
            return True

        def do_step(self, current_time: float, step_size: float) -> bool:
            if self.adapter is None:
                self.log(getattr(self, "failed", f"{comp.name}: not initialized"), Fmi2Status.error)
                return False
            try:
                self.adapter.step(current_time, step_size, self._inputs, self._outputs)
            except Exception as e:
                self.log(f"{comp.name}: step at t={current_time:.9g} s failed: {e}", Fmi2Status.error)
                return False
            if self._lazy_names:
                self._dirty = set(range(len(self._lazy_names)))
            return self._finite(current_time + step_size)

        # ------------------------------------------------------------------ state
        def _get_fmu_state(self) -> dict[str, Any]:
            ports = {k: (v[0] if isinstance(v, list) else v.tolist()) for k, v in self.values.items()}
            model = self.adapter.get_state() if self.adapter is not None else None
            return {"ports": ports, "model": model, "t0": self.t0}

        def _set_fmu_state(self, state: dict[str, Any]):
            for k, v in state["ports"].items():
                arr = self.values[k]
                if isinstance(arr, list):
                    arr[0] = v
                else:
                    arr[:] = v
            self.t0 = state["t0"]
            if self.adapter is not None and state["model"] is not None:
                self.adapter.set_state(state["model"])
                self._dirty = set(range(len(self._lazy_names)))

    Shell.__name__ = f"{comp.name}Shell"
    return Shell

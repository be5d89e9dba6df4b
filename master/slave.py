"""The FMU adapter ("slave"): loads any FMI 2.0/3.0 FMU with fmpy and drives it through the standard's calling sequence."""
from __future__ import annotations

import atexit
import ctypes
import itertools
import shutil
import tempfile
import weakref
import zipfile
from ctypes import POINTER, byref, c_bool, c_double, c_int32, c_size_t, c_uint32, c_void_p
from pathlib import Path
from typing import Any, Callable

import numpy as np

from master.errors import HilsError, closest

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

# logical type -> (numpy dtype kind per FMI version), used to group variables for batched access
# FMI 2 Booleans are int32 like Integers but get their own kind "b4": a batch is one fmi2Get/Set call of one type
_KIND2 = {"Real": "f8", "Integer": "i4", "Enumeration": "i4", "Boolean": "b4", "String": "str"}
_KIND3 = {"Float64": "f8", "Float32": "f4", "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2",
          "Int32": "i4", "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Enumeration": "i8",
          "Boolean": "b1", "String": "str", "Binary": "bin", "Clock": "clock"}
_LOGICAL = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Enumeration": "Integer",
            "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer",
            "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
            "Binary": "Binary", "Clock": "Clock"}
# FMI function suffix per kind
_FN2 = {"f8": "Real", "i4": "Integer", "b4": "Boolean", "str": "String"}
_FN3 = {"f8": "Float64", "f4": "Float32", "i1": "Int8", "u1": "UInt8", "i2": "Int16", "u2": "UInt16",
        "i4": "Int32", "u4": "UInt32", "i8": "Int64", "u8": "UInt64", "b1": "Boolean", "str": "String"}
_CTYPE = {"f8": ctypes.c_double, "f4": ctypes.c_float, "i1": ctypes.c_int8, "u1": ctypes.c_uint8,
          "i2": ctypes.c_int16, "u2": ctypes.c_uint16, "i4": ctypes.c_int32, "u4": ctypes.c_uint32,
          "i8": ctypes.c_int64, "u8": ctypes.c_uint64, "b1": ctypes.c_bool, "b4": ctypes.c_int32}
NP_DTYPE = {"f8": np.float64, "f4": np.float32, "i1": np.int8, "u1": np.uint8, "i2": np.int16, "u2": np.uint16,
            "i4": np.int32, "u4": np.uint32, "i8": np.int64, "u8": np.uint64, "b1": np.bool_,
            "b4": np.int32}


_BY_ENV: dict[int, "weakref.ref[Slave]"] = {}
_ENV_IDS = itertools.count(1)
_LOGGER2 = []


def _fmi2_logger():
    """One FMI 2 logger for the process, dispatching on componentEnvironment to the slave that owns the instance.

    fmpy's varargs proxy stores the Python logger in one global: a logger per slave would dangle once that slave
    is gone, and messages of one FMU would reach another's list."""
    if not _LOGGER2:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        def dispatch(env, instance, status, category, message):
            ref = _BY_ENV.get(env or 0)
            slave = ref() if ref is not None else None
            if slave is not None:
                slave._log(status, message.decode("utf-8", "replace") if message else "")

        _LOGGER2.append(fmi2CallbackLoggerTYPE(dispatch))
    return _LOGGER2[0]


def logical_type(var) -> str:
    """Real, Integer, Boolean or String, whatever the FMI version calls it."""
    return _LOGICAL.get(var.type, var.type)


def read_fmu(path: str | Path, component: str | None = None, check_entries: bool = True):
    """Read and validate an FMU's model description; every failure is a HilsError naming the file.

    check_entries: verify every archive entry's CRC (decompresses the whole archive); a caller that extracts the
    archive next passes False, the extraction checks the same CRCs (Slave)."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.exists():
        raise HilsError("no such FMU file", file=str(path), component=component)
    if path.is_file() and not zipfile.is_zipfile(path):
        raise HilsError("not a zip archive, the FMU is corrupt", file=str(path), component=component)
    try:
        if path.is_file():
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip() if check_entries else None
                if bad is not None:
                    raise HilsError(f"corrupt zip entry {bad}", file=str(path), component=component)
                if "modelDescription.xml" not in zf.namelist():
                    raise HilsError("no modelDescription.xml in the archive", file=str(path), component=component)
        md = read_model_description(str(path), validate=True)
    except HilsError:
        raise
    except zipfile.BadZipFile as e:
        raise HilsError(f"corrupt zip archive: {e}", file=str(path), component=component) from e
    except Exception as e:  # fmpy raises ValidationError or plain exceptions for invalid XML
        problems = getattr(e, "problems", None)
        detail = "; ".join(problems[:3]) if problems else str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise HilsError(f"invalid model description: {detail}", file=str(path), component=component) from e
    return md


def binary_path(md, unzipdir: Path, interface) -> tuple[Path, str]:
    """The shared library this platform needs, and the platform folder name."""
    import fmpy

    if md.fmiVersion.startswith("3"):
        plat = fmpy.platform_tuple
    else:
        plat = fmpy.platform
    return unzipdir / "binaries" / plat / f"{interface.modelIdentifier}{fmpy.sharedLibraryExtension}", plat


class Slave:
    """One FMU instance. Slow, explicit calls for set-up; `reader`/`writer`/`stepper` give the batched fast path."""

    def __init__(self, path: str | Path, name: str, *, interface: str | None = None):
        self.path = Path(path)
        self.name = name
        self.md = read_fmu(self.path, name, check_entries=False)  # the extraction below checks every entry's CRC
        self.version = int(self.md.fmiVersion.split(".")[0])
        if self.version not in (2, 3):
            raise HilsError(f"FMI {self.md.fmiVersion} is not supported (FMI 2.0 and 3.0 are)", file=str(path),
                            component=name)
        if interface is None:
            interface = "cs" if self.md.coSimulation is not None else "me"
        if interface == "cs" and self.md.coSimulation is None:
            raise HilsError("the FMU has no co-simulation interface", file=str(path), component=name)
        if interface == "me" and self.md.modelExchange is None:
            raise HilsError("the FMU has neither a co-simulation nor a model-exchange interface", file=str(path),
                            component=name)
        self.interface = interface
        self.iface = self.md.coSimulation if interface == "cs" else self.md.modelExchange
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[str, str]] = []  # the last 50 (status, message) logged by the FMU
        self.message_count = 0
        self.phase = "loaded"
        self._tmp = Path(tempfile.mkdtemp(prefix=f"hils_{name}_"))
        try:
            if self.path.is_dir():
                self.unzipdir = self.path
            else:
                from fmpy import extract

                names = zipfile.ZipFile(self.path).namelist()
                outside = [n for n in names if n.startswith("/") or ".." in Path(n).parts]
                if outside:
                    raise HilsError(f"archive entry {outside[0]} points outside the FMU", file=str(path),
                                    component=name)
                try:
                    self.unzipdir = Path(extract(str(self.path), unzipdir=self._tmp))
                except zipfile.BadZipFile as e:  # e.g. a bad CRC: the entry is named in the message
                    raise HilsError(f"corrupt zip archive: {e}", file=str(path), component=name) from e
            lib, plat = binary_path(self.md, self.unzipdir, self.iface)
            if not lib.exists():
                have = sorted(p.name for p in (self.unzipdir / "binaries").glob("*")) if (
                    self.unzipdir / "binaries").exists() else []
                raise HilsError(f"no binary for platform {plat} (the FMU has: {', '.join(have) or 'none'})",
                                file=str(path), component=name)
            self.fmu = self._make_fmu()
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    # ------------------------------------------------------------------ set-up
    def _make_fmu(self):
        kw = dict(guid=self.md.guid, unzipDirectory=str(self.unzipdir), modelIdentifier=self.iface.modelIdentifier,
                  instanceName=self.name)
        try:
            if self.version == 2:
                from fmpy.fmi2 import FMU2Model, FMU2Slave

                return (FMU2Slave if self.interface == "cs" else FMU2Model)(**kw)
            from fmpy.fmi3 import FMU3Model, FMU3Slave

            return (FMU3Slave if self.interface == "cs" else FMU3Model)(**kw)
        except OSError as e:
            raise HilsError(f"cannot load the FMU's binary: {e}", file=str(self.path), component=self.name) from e

    def variable(self, name: str):
        try:
            return self.vars[name]
        except KeyError:
            raise HilsError("unknown variable", file=str(self.path), component=self.name, variable=name,
                            hint=closest(name, self.vars)) from None

    def kind(self, var) -> str:
        """The numpy dtype code used to batch this variable's values ('f8', 'i4', 'b1', 'str', ...)."""
        table = _KIND2 if self.version == 2 else _KIND3
        return table.get(var.type, "str")

    def _log(self, status: int, message: str) -> None:
        self.messages.append((STATUS[status] if 0 <= status < len(STATUS) else str(status), message))
        self.message_count += 1
        del self.messages[:-50]

    def last_error_message(self) -> str:
        for status, msg in reversed(self.messages):
            if status in ("error", "fatal", "discard", "warning"):
                return msg.strip()
        return ""

    def instantiate(self) -> None:
        try:
            if self.version == 2:
                from fmpy import calloc, free
                from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions

                cb = fmi2CallbackFunctions()
                cb.logger = _fmi2_logger()
                cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                self._env = next(_ENV_IDS)
                _BY_ENV[self._env] = weakref.ref(self)
                cb.componentEnvironment = self._env
                try:
                    from fmpy.logging import addLoggerProxy

                    addLoggerProxy(byref(cb))  # formats the varargs; it keeps one logger for the whole process
                except Exception:  # without the proxy messages stay readable, only unformatted
                    pass
                self._callbacks = cb
                self.fmu.instantiate(callbacks=cb, loggingOn=True)
            else:
                def log3(env, status, category, message):
                    self._log(status, message.decode("utf-8", "replace") if message else "")

                self.fmu.instantiate(logMessage=log3)
        except Exception as e:
            raise self.failure("instantiation failed", e) from e
        self.phase = "instantiated"

    def failure(self, what: str, exc: BaseException | None = None, time: float | None = None,
                variable: str | None = None) -> HilsError:
        """A HilsError for a failed FMU call, carrying the FMU's own last log message."""
        detail = self.last_error_message()
        if exc is not None and not detail:
            detail = str(exc)
        text = what + (f": {detail}" if detail else "")
        return HilsError(text, file=str(self.path), component=self.name, variable=variable, time=time)

    def _accessor(self, direction: str, var) -> Callable:
        """fmpy's slow-path getX/setX for the variable's type ('get' or 'set')."""
        if self.version == 2:
            suffix = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
                      "String": "String"}[var.type]
        else:
            suffix = _FN3[self.kind(var)]
        return getattr(self.fmu, direction + suffix)

    def coerce(self, var, value: Any) -> Any:
        """A value of the Python type the variable's FMI type needs, or a HilsError naming it."""
        lt = logical_type(var)
        try:
            if lt == "Real":
                return float(value)
            if lt == "Integer":
                if isinstance(value, str):
                    value = float(value)
                if float(value) != int(float(value)):
                    raise ValueError("not a whole number")
                return int(float(value))
            if lt == "Boolean":
                if isinstance(value, str):
                    low = value.strip().lower()
                    if low in ("true", "1"):
                        return True
                    if low in ("false", "0"):
                        return False
                    raise ValueError("not a Boolean")
                return bool(value)
            if lt == "String":
                return str(value)
        except (TypeError, ValueError) as e:
            raise HilsError(f"value {value!r} does not fit type {var.type}: {e}", file=str(self.path),
                            component=self.name, variable=var.name) from None
        raise HilsError(f"type {var.type} cannot be set", file=str(self.path), component=self.name,
                        variable=var.name)

    def set_value(self, name: str, value: Any, time: float | None = None) -> None:
        var = self.variable(name)
        v = self.coerce(var, value)
        try:
            self._accessor("set", var)([var.valueReference], [v])
        except Exception as e:
            raise self.failure(f"setting the value {value!r} was refused", e, time=time, variable=name) from e

    def get_value(self, name: str) -> Any:
        var = self.variable(name)
        try:
            return self._accessor("get", var)([var.valueReference])[0]
        except Exception as e:
            raise self.failure("reading the value failed", e, variable=name) from e

    def enter_initialization(self, start: float, stop: float | None, tolerance: float | None = None) -> None:
        try:
            if self.version == 2:
                self.fmu.setupExperiment(tolerance=tolerance, startTime=start, stopTime=stop)
                self.fmu.enterInitializationMode()
            else:
                self.fmu.enterInitializationMode(tolerance=tolerance, startTime=start, stopTime=stop)
        except Exception as e:
            raise self.failure("initialization refused", e, time=start) from e
        self.phase = "initialization"

    def exit_initialization(self, start: float) -> None:
        seen = self.message_count
        try:
            self.fmu.exitInitializationMode()
        except Exception as e:
            raise self.failure("leaving initialization mode failed", e, time=start) from e
        self.phase = "stepping"
        # an FMU that logs an error while initializing has failed, whatever status it returned
        new = self.messages[len(self.messages) - min(self.message_count - seen, len(self.messages)):]
        errors = [m for st, m in new if st in ("error", "fatal")]
        if errors:
            raise HilsError(f"initialization refused: {errors[-1].strip()}", file=str(self.path), component=self.name,
                            time=start)

    def do_step(self, t: float, h: float) -> None:
        """Slow-path step (the fast path uses `stepper`)."""
        self.stepper()(t, h)

    def close(self) -> None:
        """Terminate (if initialized) and free: always safe, also after an error; removes the unpacked copy."""
        try:
            if self.phase in ("initialization", "stepping"):
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
                self.phase = "terminated"
            if self.phase in ("instantiated", "terminated"):
                try:
                    self.fmu.freeInstance()
                except Exception:
                    pass
            elif self.phase == "loaded":
                try:
                    self.fmu.freeLibrary()
                except Exception:
                    pass
            self.phase = "freed"
        finally:
            _BY_ENV.pop(getattr(self, "_env", None), None)
            if (self._tmp / "resources" / "slavemodule.txt").exists():
                # a Python FMU's modules stay imported from its resources/ for the life of the process, and a
                # later FMU may import them from there: remove the unpacked copy only when the process ends
                atexit.register(shutil.rmtree, self._tmp, ignore_errors=True)
            else:
                shutil.rmtree(self._tmp, ignore_errors=True)

    # ------------------------------------------------------------------ state
    @property
    def can_get_set_state(self) -> bool:
        return bool(getattr(self.iface, "canGetAndSetFMUstate", False))

    def get_state(self):
        try:
            return self.fmu.getFMUState() if self.version == 3 else self.fmu.getFMUstate()
        except Exception as e:
            raise self.failure("getting the FMU state failed", e) from e

    def set_state(self, state) -> None:
        try:
            self.fmu.setFMUState(state) if self.version == 3 else self.fmu.setFMUstate(state)
        except Exception as e:
            raise self.failure("restoring the FMU state failed", e) from e

    def free_state(self, state) -> None:
        try:
            self.fmu.freeFMUState(state) if self.version == 3 else self.fmu.freeFMUstate(state)
        except Exception:
            pass

    # ------------------------------------------------------------------ fast path

    def _bare(self, fname: str):
        """A private function object for the fast path, without argtypes: ctypes converts nothing, so every argument
        given to it must be a ctypes instance of the exact C type (c_void_p, c_size_t, c_double, c_int32, ...)."""
        fn = self.fmu.dll[fname]  # CDLL.__getitem__ makes a new object; fmpy's own (with argtypes) is untouched
        fn.restype = c_int32
        return fn

    def _fn_name(self, direction: str, kind: str, var=None) -> str:
        if self.version == 2:
            return f"fmi2{direction}{_FN2[kind]}"
        return f"fmi3{direction}{_FN3[kind]}"

    def _batch(self, direction: str, kind: str, vrs: list[int], array: np.ndarray, sample_var=None):
        """One batched get/set call over `vrs` into/from `array` (a numpy array of the kind's dtype)."""
        # every argument a ctypes instance of its C type, passed to a function object without argtypes: ctypes
        # converts nothing per call (~0.3 us less per call than argtypes + Python int/pointer conversion)
        n = c_size_t(len(vrs))
        vr = (c_uint32 * len(vrs))(*vrs)
        ptr = array.ctypes.data_as(POINTER(_CTYPE[kind]))
        fn = self._bare(self._fn_name(direction, kind, sample_var))
        comp = c_void_p(self.fmu.component)
        fail = self._fail_batch
        if self.version == 2:
            def call():
                st = fn(comp, vr, n, ptr)
                if st > 1:
                    fail(direction, st, vrs)
        else:
            def call():
                st = fn(comp, vr, n, ptr, n)
                if st > 1:
                    fail(direction, st, vrs)
        call.array = array  # keep the buffer alive
        call.is_send = direction == "Set"
        call.raw = (fn, (comp, vr, n, ptr) if self.version == 2 else (comp, vr, n, ptr, n))  # for generated loops
        call.fail = lambda st: fail(direction, st, vrs)
        return call

    def _fail_batch(self, direction: str, status: int, vrs: list[int]):
        names = {v.valueReference: v.name for v in self.md.modelVariables}
        var = names.get(vrs[0]) if len(vrs) == 1 else None
        raise self.failure(f"{direction} of {len(vrs)} value(s) returned {STATUS[status]}", variable=var)

    def reader(self, kind: str, vrs: list[int], array: np.ndarray, sample_var=None) -> Callable[[], None]:
        """A callable that fills `array` from the FMU in one batched call."""
        return self._batch("Get", kind, vrs, array, sample_var)

    def writer(self, kind: str, vrs: list[int], array: np.ndarray, sample_var=None) -> Callable[[], None]:
        """A callable that sends `array` to the FMU in one batched call."""
        return self._batch("Set", kind, vrs, array, sample_var)

    def stepper(self) -> Callable[[float, float], None]:
        """A callable doing one doStep(t, h); raises a HilsError on discard, error or fatal."""
        if self.interface == "me":
            from master.me_wrapper import ModelExchangeStepper

            if not hasattr(self, "_me"):
                self._me = ModelExchangeStepper(self)
            return self._me.step
        comp = c_void_p(self.fmu.component)
        failure = self.failure
        if self.version == 2:
            fn = self._bare("fmi2DoStep")
            yes = c_int32(1)

            def step(t, h):
                st = fn(comp, c_double(t), c_double(h), yes)
                if st > 1:
                    raise failure(f"doStep returned {STATUS[st]}", time=t)

            def fail(st, t):
                raise failure(f"doStep returned {STATUS[st]}", time=t)
            step.raw, step.fail = (fn, comp, yes), fail  # for generated loops
        else:
            fn = self._bare("fmi3DoStep")
            ev, term, early, last = c_bool(), c_bool(), c_bool(), c_double()
            args = (byref(ev), byref(term), byref(early), byref(last))
            yes = c_bool(True)

            def step(t, h):
                st = fn(comp, c_double(t), c_double(h), yes, *args)
                if st > 1:
                    raise failure(f"doStep returned {STATUS[st]}", time=t)
                if term.value:
                    raise failure("the FMU asked to terminate the simulation", time=t)
        return step

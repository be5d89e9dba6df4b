"""The benchmark system: one native source FMU feeding a chain of N native gain FMUs (FMI 2.0, co-simulation), as an
SSP, plus `FloorChain`, the same Jacobi exchange driven by bare, preallocated ctypes calls (the floor any Python master
can reach: nothing recorded, no checks, no Python objects built per step)."""
from __future__ import annotations

import ctypes
import shutil
import tempfile
import zipfile
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_size_t, c_uint32, c_void_p
from pathlib import Path

OUT = Path(__file__).resolve().parent / "out"  # git-ignored

SOURCE = {"amplitude": 1.0, "frequency": 2.0, "offset": 0.25}
VR = {"source": {"y": 1, "amplitude": 2, "frequency": 3, "offset": 4}, "gain": {"u": 1, "y": 2, "k": 3, "c": 4}}


def gain_params(i: int) -> dict[str, float]:
    """Gain i (1-based): close to 1 so the signal neither dies nor explodes over 50 stages, all different."""
    return {"k": 1.0 - 0.003 * i if i % 2 else 1.0 + 0.002 * i, "c": 0.001 * i}


def build_fmus(n_max: int, out_dir: Path = OUT) -> tuple[Path, list[Path]]:
    """The source FMU and n_max gain FMUs, each gain with its own model identifier (so all load in one process)."""
    from tests.native.build import build_native

    fmu_dir = Path(out_dir) / "fmus"
    src = build_native("source", 2, fmu_dir, "bench_source")
    gains = [build_native("gain", 2, fmu_dir, f"bench_gain_{i}") for i in range(1, n_max + 1)]
    return src, gains


def write_chain_ssp(n: int, stop: float, step: float, out_dir: Path = OUT) -> Path:
    """out_dir/chain_<n>.ssp: src.y -> g1.u, g1.y -> g2.u, ..., g<n-1>.y -> g<n>.u."""
    from master.ssp import write_ssp
    from master.system import System

    src, gains = build_fmus(n, out_dir)
    # no stopTime in the DefaultExperiment: master/ssp.py _read_ssd indexes it as de["stopTime"] (TypeError on an
    # ElementTree element); every runner here passes stop explicitly anyway
    system = System(name=f"chain{n}", start=0.0, stop=None, step=step)
    system.add("src", src, dict(SOURCE))
    prev = "src"
    connectors = {"src": [("y", "output", "Real", "")]}
    for i in range(1, n + 1):
        name = f"g{i}"
        system.add(name, gains[i - 1], gain_params(i))
        system.connect(f"{prev}.y", f"{name}.u")
        connectors[name] = [("u", "input", "Real", ""), ("y", "output", "Real", "")]
        prev = name
    return write_ssp(system, Path(out_dir) / f"chain_{n}.ssp", connectors)


# ---------------------------------------------------------------------------------------------------- the floor
class FloorChain:
    """Source + N gains through raw ctypes: per step exactly the calls the master makes (one fmi2SetReal per gain,
    one fmi2DoStep per FMU, one fmi2GetReal per FMU) with argtypes set and every argument pre-converted."""

    def __init__(self, n: int, out_dir: Path = OUT):
        import fmpy
        from fmpy import calloc, free, read_model_description
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        src, gains = build_fmus(n, out_dir)
        self.n = n
        self.fmus = [src] + gains[:n]
        # a fresh folder per instance: re-extracting over a loaded .so would rewrite its mapped pages
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        self._unpack = unpack = Path(tempfile.mkdtemp(prefix=f"floor_{n}_", dir=out_dir))
        self._logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: None)
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = self._logger
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.libs, self.comps = [], []
        for j, fmu in enumerate(self.fmus):
            md = read_model_description(str(fmu), validate=False)
            ident = md.coSimulation.modelIdentifier
            d = unpack / ident
            with zipfile.ZipFile(fmu) as zf:
                zf.extractall(d)
            lib = ctypes.CDLL(str(d / "binaries" / fmpy.platform / f"{ident}{fmpy.sharedLibraryExtension}"))
            lib.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]
            lib.fmi2Instantiate.restype = c_void_p
            for f in ("fmi2GetReal", "fmi2SetReal"):
                getattr(lib, f).argtypes = [c_void_p, POINTER(c_uint32), c_size_t, POINTER(c_double)]
                getattr(lib, f).restype = c_int
            lib.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]
            lib.fmi2DoStep.restype = c_int
            lib.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int, c_double]
            for f in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate"):
                getattr(lib, f).argtypes = [c_void_p]
                getattr(lib, f).restype = c_int
            lib.fmi2FreeInstance.argtypes = [c_void_p]
            lib.fmi2FreeInstance.restype = None
            comp = lib.fmi2Instantiate(f"f{j}".encode(), 1, md.guid.encode(), d.as_uri().encode(),
                                       ctypes.addressof(self._cb), 0, 0)
            if not comp:
                raise RuntimeError(f"fmi2Instantiate failed for {fmu}")
            self.libs.append(lib)
            self.comps.append(c_void_p(comp))
        # the one preallocated exchange buffer: y of FMU j at slot j
        self.y = (c_double * (n + 1))()
        self.vr_y = [(c_uint32 * 1)(VR["source"]["y"])] + [(c_uint32 * 1)(VR["gain"]["y"]) for _ in range(n)]
        self.vr_u = (c_uint32 * 1)(VR["gain"]["u"])
        self.one = c_size_t(1)
        dbl = POINTER(c_double)
        self.slot = [ctypes.cast(ctypes.addressof(self.y) + 8 * j, dbl) for j in range(n + 1)]
        self.started = False

    def _set_params(self, lib, comp, values: dict[str, float], vrs: dict[str, int]) -> None:
        for name, v in values.items():
            x = c_double(v)
            st = lib.fmi2SetReal(comp, (c_uint32 * 1)(vrs[name]), self.one, byref(x))
            if st > 1:
                raise RuntimeError(f"fmi2SetReal({name}) returned {st}")

    def initialize(self, start: float, stop: float) -> None:
        """Parameters, setupExperiment, init mode with one pass of the chain in order, exit, read all outputs."""
        libs, comps = self.libs, self.comps
        self._set_params(libs[0], comps[0], SOURCE, VR["source"])
        for i in range(1, self.n + 1):
            self._set_params(libs[i], comps[i], gain_params(i), VR["gain"])
        for lib, c in zip(libs, comps):
            lib.fmi2SetupExperiment(c, 0, 0.0, start, 1, stop)
            lib.fmi2EnterInitializationMode(c)
        self.started = True
        libs[0].fmi2GetReal(comps[0], self.vr_y[0], self.one, self.slot[0])
        for i in range(1, self.n + 1):
            libs[i].fmi2SetReal(comps[i], self.vr_u, self.one, self.slot[i - 1])
            libs[i].fmi2GetReal(comps[i], self.vr_y[i], self.one, self.slot[i])
        for lib, c in zip(libs, comps):
            lib.fmi2ExitInitializationMode(c)
        for j in range(self.n + 1):
            libs[j].fmi2GetReal(comps[j], self.vr_y[j], self.one, self.slot[j])

    def run(self, start: float, step: float, n_steps: int, bare: bool = False) -> float:
        """n_steps Jacobi steps at t = start + k*step; returns the wall time of the loop alone, in s.

        bare: call private function objects without argtypes (ctypes converts nothing; t is wrapped in a c_double
        once per step): ~0.3 us less per call than with argtypes, so below the argtypes "floor"."""
        import time

        def fn(lib, name):
            if not bare:
                return getattr(lib, name)
            f = lib[name]  # a new function object, argtypes unset
            f.restype = c_int
            return f

        one, vr_u = self.one, self.vr_u
        sets = [(fn(self.libs[i], "fmi2SetReal"), self.comps[i], vr_u, one, self.slot[i - 1])
                for i in range(1, self.n + 1)]
        steps = [(fn(lib, "fmi2DoStep"), c) for lib, c in zip(self.libs, self.comps)]
        gets = [(fn(self.libs[j], "fmi2GetReal"), self.comps[j], self.vr_y[j], one, self.slot[j])
                for j in range(self.n + 1)]
        h = c_double(step)
        yes = c_int(1)
        wrap = c_double if bare else float
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = wrap(start + k * step)
            for f, c, vr, nvr, p in sets:
                f(c, vr, nvr, p)
            for f, c in steps:
                f(c, t, h, yes)
            for f, c, vr, nvr, p in gets:
                f(c, vr, nvr, p)
        return time.perf_counter() - t0

    def last(self) -> float:
        return self.y[self.n]

    def close(self) -> None:
        for lib, c in zip(self.libs, self.comps):
            if self.started:
                lib.fmi2Terminate(c)
            lib.fmi2FreeInstance(c)
        import _ctypes

        for lib in self.libs:
            _ctypes.dlclose(lib._handle)
        self.libs, self.comps = [], []
        shutil.rmtree(self._unpack, ignore_errors=True)

"""Generated C for the models' hot steps: a CasADi function compiled once with gcc, cached by source version, called through ctypes.

A model module that wants a compiled step defines `build_function()` (a CasADi SX Function of dense vector inputs
and outputs) and asks `load(name, module_file, build_function)` for it: the library is looked up next to this module
in `_native/` (an FMU carries it there), then in the cache directory (HILS_NATIVE_CACHE, else
~/.cache/space-hils/native), and compiled into the cache when missing (gcc, a few seconds, once per source version).
It is named by a hash of the defining module, this file, CasADi's version and the compiler flags, so an edited
model never runs an old library. Without a compiler, or with HILS_NATIVE=0, `load` returns None and the model runs
its Python form (every compiled step here has one, and tests compare the two).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

CFLAGS = ("-O2", "-shared", "-fPIC")  # plain optimisation: no -ffast-math (it would change the arithmetic)
# name -> (defining module, its function that builds the CasADi Function of that name)
KERNELS = {"chaser_rk4": ("models.chaser_native", "build_function"),
           "chaser_tcp": ("models.chaser_native", "build_tcp_function"),
           "chaser_momentum": ("models.chaser_native", "build_momentum_function"),
           "chaser_kinematics": ("models.chaser_native", "build_kinematics_function"),
           "target_rk4": ("models.target_native", "build_function")}


def enabled() -> bool:
    return os.environ.get("HILS_NATIVE", "1") != "0"


def key(module_file: str | Path) -> str:
    """Names a compiled library: the defining module, this file, CasADi's version and the compiler flags."""
    import casadi as ca

    h = hashlib.sha256(Path(module_file).read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(ca.__version__.encode())
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    env = os.environ.get("HILS_NATIVE_CACHE")
    return Path(env) if env else Path(os.path.expanduser("~")) / ".cache" / "space-hils" / "native"


def library_path(name: str, module_file: str | Path) -> Path | None:
    """The compiled library of `name` for this source, if one exists (next to this module, else in the cache)."""
    fname = f"{name}_{key(module_file)}.so"
    for d in (Path(__file__).resolve().parent / "_native", cache_dir()):
        if (d / fname).is_file():
            return d / fname
    return None


def compile_library(name: str, module_file: str | Path, build_function: Callable, dest_dir: Path | None = None):
    """Generate the C source of build_function() and compile it into dest_dir (default: the cache); None without
    gcc. Parallel builds (tests) are safe: the library appears by an atomic rename."""
    import casadi as ca

    cc = shutil.which(os.environ.get("CC", "gcc"))
    if cc is None:
        return None
    dest_dir = Path(dest_dir) if dest_dir is not None else cache_dir()
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{name}_{key(module_file)}.so"
    if target.is_file():
        return target
    with tempfile.TemporaryDirectory(prefix="hils_native_") as td:
        f = build_function()
        if f.name() != name:
            raise ValueError(f"native: build_function() of {name} made a function named {f.name()}")
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_int": "long long int"})
        cg.add(f)
        cg.generate(str(Path(td)) + os.sep)
        lib = Path(td) / f"{name}.so"
        subprocess.run([cc, *CFLAGS, "-o", str(lib), str(Path(td) / f"{name}.c"), "-lm"], check=True,
                       capture_output=True)
        partial = dest_dir / f".{target.name}.{os.getpid()}.partial"
        shutil.copyfile(lib, partial)
        os.replace(partial, target)
    return target


class NativeFunction:
    """A compiled CasADi function on bound numpy arrays: fill `inputs`, call `run()`, read `outputs` (dense vectors in
    the function's input and output order). One ctypes call with pre-built arguments, about 1 us besides the work."""

    def __init__(self, lib: Path, name: str, in_sizes, out_sizes):
        self.inputs = [np.zeros(n) for n in in_sizes]
        self.outputs = [np.zeros(n) for n in out_sizes]
        self._lib = ctypes.CDLL(str(lib))
        fn = getattr(self._lib, name)
        fn.restype = ctypes.c_int
        work = getattr(self._lib, f"{name}_work")
        work.restype = ctypes.c_int
        sz = [ctypes.c_longlong() for _ in range(4)]
        work(*(ctypes.byref(x) for x in sz))
        n_in, n_out = getattr(self._lib, f"{name}_n_in"), getattr(self._lib, f"{name}_n_out")
        n_in.restype = n_out.restype = ctypes.c_longlong
        if n_in() != len(self.inputs) or n_out() != len(self.outputs):
            raise ValueError(f"native: {name} has {n_in()} inputs and {n_out()} outputs")
        dp = ctypes.POINTER(ctypes.c_double)
        self._arg = (dp * max(len(self.inputs), sz[0].value))(*(a.ctypes.data_as(dp) for a in self.inputs))
        self._res = (dp * max(len(self.outputs), sz[1].value))(*(a.ctypes.data_as(dp) for a in self.outputs))
        self._iw = (ctypes.c_longlong * max(1, sz[2].value))()
        self._w = (ctypes.c_double * max(1, sz[3].value))()
        self._fn, self._args = fn, (self._arg, self._res, self._iw, self._w, ctypes.c_int(0))
        self.name, self.source = name, str(lib)

    def run(self) -> None:
        if self._fn(*self._args) != 0:
            raise RuntimeError(f"native: {self.name} failed")


def load(name: str, module_file: str | Path, build_function: Callable, in_sizes, out_sizes,
         compile_if_missing: bool = True) -> NativeFunction | None:
    """The compiled `name`, compiling it once if needed; None without a compiler or with HILS_NATIVE=0."""
    if not enabled():
        return None
    lib = library_path(name, module_file)
    if lib is None and compile_if_missing:
        try:
            lib = compile_library(name, module_file, build_function)
        except (OSError, subprocess.CalledProcessError):
            lib = None
    return NativeFunction(lib, name, in_sizes, out_sizes) if lib is not None else None


def compile_all(dest_dir: Path | None = None) -> list[Path]:
    """Every compiled step of the models (for the FMU build: each FMU carries them)."""
    import importlib

    out = []
    for name, (modname, builder) in KERNELS.items():
        mod = importlib.import_module(modname)
        lib = library_path(name, mod.__file__) or compile_library(name, mod.__file__, getattr(mod, builder), dest_dir)
        if lib is not None:
            out.append(lib)
    from models import contact_native  # hand-written C, its own compile (same cache, same _native/ lookup)

    try:
        lib = contact_native.library_path() or contact_native.compile_library(dest_dir)
    except (OSError, subprocess.CalledProcessError):
        lib = None
    if lib is not None:
        out.append(lib)
    return out

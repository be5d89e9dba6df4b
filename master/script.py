"""Master scripts: a Python file whose `system()` returns the System to run; `run_script` runs it into a run directory."""
from __future__ import annotations

import importlib.util
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from master.errors import HilsError
from master.execution import Execution, Result
from master.observer import StopWhen
from master.progress import Progress
from master.recorder import Recorder
from master.system import System


def load_script(path: str | Path):
    """Import a master script as a module; it must define system() -> System."""
    path = Path(path)
    if not path.exists():
        raise HilsError("no such master script", file=str(path))
    name = f"hils_script_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except HilsError:
        raise
    except Exception as e:
        raise HilsError(f"the master script failed to load: {type(e).__name__}: {e}", file=str(path)) from e
    if not callable(getattr(module, "system", None)):
        raise HilsError("the master script defines no system() function", file=str(path))
    return module


def parse_value(text: str) -> Any:
    """A --set value: JSON where it parses (numbers, true/false, lists), else the plain string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_sets(system: System, sets: list[str]) -> None:
    for item in sets:
        key, eq, value = item.partition("=")
        if not eq:
            raise HilsError(f"--set {item!r} is not of the form COMPONENT.PARAMETER=VALUE")
        system.set(key.strip(), parse_value(value.strip()))


def script_system(path: str | Path, sets: list[str] = ()) -> tuple[Any, System]:
    module = load_script(path)
    try:
        system = module.system()
    except HilsError:
        raise
    except Exception as e:
        raise HilsError(f"system() failed: {type(e).__name__}: {e}", file=str(path)) from e
    if not isinstance(system, System):
        raise HilsError("system() must return a master.system.System", file=str(path))
    apply_sets(system, list(sets))
    return module, system


def run_script(path: str | Path, out: str | Path | None = None, sets: list[str] = (), quiet: bool = False,
               algorithm: str | None = None) -> tuple[Result, Path]:
    """Run a master script; the run directory gets signals.parquet and summary.json, kept also on failure."""
    path = Path(path)
    module, system = script_system(path, sets)
    if out is None:
        out = Path("runs") / f"{path.stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    alg = algorithm or getattr(module, "ALGORITHM", "jacobi")
    observers = [Recorder(out / "signals.parquet", decimation=getattr(module, "DECIMATION", 1)),
                 Progress(quiet=quiet)]
    observers += list(getattr(module, "observers", lambda d: [])(out))
    stop_when = getattr(module, "STOP_WHEN", None)  # (COMPONENT.VARIABLE, values, hold_s): end the run early
    if stop_when is not None:
        observers.append(StopWhen(*stop_when))
    result = Execution(system, alg, observers, out_dir=out).run()
    summary = {"script": str(path), "system": system.name, "algorithm": alg, "sets": list(sets),
               "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_s, "rtf": result.rtf,
               "steps": result.steps_done, "completed": result.error is None,
               "stopped_early": result.stopped_early,
               "error": None if result.error is None else result.error.message, "algebraic_loops": result.loops,
               "parameters": {name: dict(spec.parameters) for name, spec in system.components.items()}}
    # the master's part first: a script's summarize() may read it (the parameters the run used)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    if callable(getattr(module, "summarize", None)) and result.steps_done > 0:
        try:
            summary.update(module.summarize(out, result) or {})
        except Exception as e:  # the run's data stays; the summary says what went wrong
            summary["summarize_error"] = f"{type(e).__name__}: {e}"
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    return result, out


def _plain(value):
    """JSON form of what a summary may hold besides plain types: numpy scalars and arrays."""
    return value.tolist() if hasattr(value, "tolist") else float(value)

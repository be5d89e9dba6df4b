"""Checks an FMU three ways: fmpy's static validation, a run alone in our master, a run alone in libcosim."""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

_LIBCOSIM_RUN = r"""
import json, sys
from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
log_output_level(CosimLogLevel.ERROR)
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
path, step, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
ex = CosimExecution.from_step_size(step_size=int(round(step * 1e9)))
idx = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="check"))
ok = idx >= 0 and ex.simulate_until(target_time=int(round(n * step * 1e9)))
print(json.dumps({"ok": bool(ok), "time": ex.status().current_time / 1e9}))
"""


def check_validation(path: Path) -> tuple[bool, str]:
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(path))
    return (not problems, "0 problems" if not problems else f"{len(problems)} problem(s): {problems[0]}")


def check_master(path: Path, steps: int) -> tuple[bool, str]:
    from master.simulate import system_for
    from master.execution import Execution

    system, _ = system_for(path)
    h = system.step or 1e-3
    res = Execution(system, "jacobi", [], start=0.0, stop=steps * h, step=h).run()
    if res.error is not None:
        return False, res.error.message
    return True, f"{res.steps_done} steps of {h:g} s in {res.wall_s * 1e3:.0f} ms"


def check_libcosim(path: Path, steps: int) -> tuple[bool, str]:
    from master.slave import read_fmu

    md = read_fmu(path)
    if not md.fmiVersion.startswith("2"):
        return True, f"skipped: libcosim loads FMI 1/2 only, this is FMI {md.fmiVersion}"
    if md.coSimulation is None:
        return True, "skipped: model exchange only"
    h = float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize else 1e-3
    with tempfile.TemporaryDirectory() as td:
        script = Path(td) / "run.py"
        script.write_text(_LIBCOSIM_RUN)
        p = subprocess.run([sys.executable, str(script), str(path), repr(h), str(steps)], capture_output=True,
                           text=True, timeout=300)
    if p.returncode != 0:
        return False, f"libcosim process ended with code {p.returncode}: {(p.stderr or p.stdout).strip()[-300:]}"
    try:
        r = json.loads(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return False, f"libcosim gave no result: {p.stdout[-300:]}"
    if not r["ok"] or abs(r["time"] - steps * h) > 1e-9:
        return False, f"libcosim stopped at t={r['time']:g} s"
    return True, f"{steps} steps of {h:g} s, reached t={r['time']:g} s"


def check(path: str | Path, steps: int = 20) -> list[tuple[str, bool, str]]:
    path = Path(path)
    return [("fmpy validation", *check_validation(path)), ("our master", *check_master(path, steps)),
            ("libcosim", *check_libcosim(path, steps))]

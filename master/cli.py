"""The `hils` command: verbs that mirror the Python API (info, simulate, run, fmus, ssp, bench)."""
from __future__ import annotations

import faulthandler
import os
import sys
import traceback
from pathlib import Path

import click

from master.errors import HilsError


class _State:
    debug = False


def _fail(err: HilsError) -> None:
    click.echo(err.message, err=True)
    if _State.debug and err.__cause__ is not None:
        traceback.print_exception(err.__cause__, file=sys.stderr)
    sys.exit(err.exit_code)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show Python tracebacks on errors.")
def cli(debug: bool) -> None:
    """space-hils: FMI co-simulation of a space-robotics HIL lab."""
    _State.debug = debug


@cli.command()
@click.argument("file", type=click.Path(path_type=Path))
def info(file: Path) -> None:
    """Variables, causality, units, capabilities and platforms of FILE.fmu or FILE.ssp."""
    from master.info import info as _info

    click.echo(_info(file))


@cli.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--start", type=float, help="Start time, s (default: the file's DefaultExperiment).")
@click.option("--stop", type=float, help="Stop time, s (default: the file's DefaultExperiment).")
@click.option("--step", type=float, help="Communication step, s (default: the file's DefaultExperiment).")
@click.option("--input", "input_", type=click.Path(path_type=Path), help="CSV of input values: time, then inputs.")
@click.option("--output", type=click.Path(path_type=Path), help="OUT.csv or OUT.parquet (default FILE_out.csv).")
@click.option("--algorithm", type=click.Choice(["jacobi", "gauss-seidel"]), default="jacobi", show_default=True)
@click.option("--record", multiple=True, help="Glob over COMPONENT.VARIABLE to record (default: all outputs).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def simulate(file, start, stop, step, input_, output, algorithm, record, quiet) -> None:
    """Simulate any FMI 2.0/3.0 co-simulation (or model-exchange) FMU, or an SSP system."""
    from master.simulate import simulate as _simulate

    result, out = _simulate(file, output, start, stop, step, input_, algorithm, list(record), quiet)
    if result.error is not None:
        click.echo(f"{result.steps_done} steps recorded to {out}", err=True)
        _fail(result.error)
    click.echo(f"{result.steps_done} steps, {result.sim_time_s:g} s simulated in {result.wall_s:.2f} s "
               f"(rtf {result.rtf:.1f}); results in {out}")


@cli.command()
@click.argument("script", type=click.Path(path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), help="Run directory (default runs/<script>-<timestamp>/).")
@click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE", help="Override a parameter.")
@click.option("--algorithm", type=click.Choice(["jacobi", "gauss-seidel"]), help="Override the script's algorithm.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def run(script, out, sets, algorithm, quiet) -> None:
    """Run a master script; signals, summary.json and the script's report go to the run directory."""
    from master.script import run_script

    result, out_dir = run_script(script, out, list(sets), quiet, algorithm)
    if result.error is not None:
        click.echo(f"{result.steps_done} steps recorded in {out_dir}", err=True)
        _fail(result.error)
    click.echo(f"{result.sim_time_s:g} s simulated in {result.wall_s:.2f} s (rtf {result.rtf:.1f}); run in {out_dir}")


@cli.group()
def fmus() -> None:
    """Build and check the project's FMUs."""


@fmus.command("build")
@click.option("--force", is_flag=True, help="Rebuild even when the sources are unchanged.")
def fmus_build(force: bool) -> None:
    """Build every project FMU into fmus/dist/."""
    from fmus.build import build_all

    for name, path in build_all(force=force).items():
        click.echo(f"{name:10s} {path}")


@fmus.command("check")
@click.argument("files", nargs=-1, type=click.Path(path_type=Path))
@click.option("--steps", default=20, show_default=True, help="Steps to run in each master.")
def fmus_check(files, steps) -> None:
    """Validate FMUs (default: all project FMUs) and step each alone in our master and in libcosim."""
    from fmus.check import check

    if not files:
        from fmus.build import build_all

        files = list(build_all().values())
    failed = 0
    for f in files:
        click.echo(str(f))
        for label, ok, detail in check(f, steps):
            failed += not ok
            click.echo(f"  {'ok  ' if ok else 'FAIL'} {label:16s} {detail}")
    if failed:
        raise SystemExit(1)


@cli.group()
def ssp() -> None:
    """SSP 1.0 system structure archives."""


@ssp.command("export")
@click.argument("script", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="SYSTEM.ssp to write.")
@click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE", help="Override a parameter.")
def ssp_export(script, output, sets) -> None:
    """Write a master script's system as a self-contained SSP (SystemStructure.ssd, FMUs, .ssv)."""
    from master.script import script_system
    from master.ssp import export_ssp

    _module, system = script_system(script, list(sets))
    click.echo(str(export_ssp(system, output)))


@cli.group()
def bench() -> None:
    """Benchmarks against named peers, side by side."""


@bench.command("master")
@click.option("--quick", is_flag=True, help="1 s of simulated time instead of 10 s.")
def bench_master(quick: bool) -> None:
    """Source + chain of N feedthrough FMUs: our master vs fmpy vs libcosim vs bare ctypes."""
    from bench.master_bench import main as _main

    _main(stop=1.0 if quick else 10.0)


from twin.cli import twin as _twin  # noqa: E402  the digital twin's verbs (issue 6); heavy imports are lazy

cli.add_command(_twin)


def main() -> None:
    try:
        cli(standalone_mode=False)
    except HilsError as e:
        _fail(e)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        e.show()
        sys.exit(2)
    except SystemExit:
        raise
    except Exception as e:
        if _State.debug:
            traceback.print_exc()
        click.echo(f"error: internal error: {type(e).__name__}: {e} (run with --debug for the traceback)", err=True)
        sys.exit(2)


def entry() -> None:
    """The `hils` command: main(), then leave without tearing the interpreter down.

    By then every FMU is freed and every file written. Native libraries loaded by FMUs (pythonfmu keeps Python
    objects in C++ statics) can corrupt the heap when Python finalizes under them (seen once: glibc "corrupted
    double-linked list" after a completed run). The atexit handlers (temporary FMU folders) still run."""
    import atexit
    try:
        faulthandler.enable()  # a crash inside an FMU's native code still names the Python frames
    except (AttributeError, ValueError, OSError):
        pass
    try:
        main()
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()

"""The `hils twin` verbs: preview, replay, report, urdf, scene, demo-run (heavy imports happen inside each verb)."""
from __future__ import annotations

import sys
from pathlib import Path

import click

SCENE_HELP = "Lab scene file (default models/data/lab_scene.json; the documented default layout if it is missing)."


def _scene(path):
    from twin.scene import load_scene

    return load_scene(path) if path is not None else load_scene()


@click.group()
def twin() -> None:
    """Digital twin of the lab: collision preview, Rerun replay, run reports."""


@twin.command()
@click.argument("input_", metavar="INPUT", type=click.Path(path_type=Path))
@click.option("--margin", type=float, default=0.02, show_default=True, help="Safety margin (m).")
@click.option("--report", "report_dir", type=click.Path(path_type=Path),
              help="Directory for preview.json and clearance.png (default: the run directory, or INPUT_preview/ "
                   "beside a CSV).")
@click.option("--scene", type=click.Path(path_type=Path), help=SCENE_HELP)
def preview(input_: Path, margin: float, report_dir: Path | None, scene: Path | None) -> None:
    """Collision preview of INPUT: a run directory (its recorded rail and joint commands) or a CSV with columns
    time, rail_s, ur5e_q1..ur5e_q6, ur10_q1..ur10_q6 (s, m, rad). Exit 0 clear, 1 not clear, 2 bad input."""
    from twin.collision import build_collision_model
    from twin.kinematics import build_kinematics
    from twin.preview import preview as _preview, write_report
    from twin.trajectory import read_trajectory

    from twin.scene import use_run_fixture

    sc = use_run_fixture(_scene(scene), input_)
    traj = read_trajectory(input_, sc.layout.rail_length)
    cm = build_collision_model(build_kinematics(sc))
    result = _preview(cm, traj, margin)
    if report_dir is None:
        report_dir = input_ if input_.is_dir() else input_.with_name(input_.stem + "_preview")
    files = write_report(result, report_dir)
    click.echo(result.text())
    click.echo(f"report: {files['json']}, {files['png']}")
    sys.exit(0 if result.clear else 1)


@twin.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), help="Recording to write (default RUN/replay.rrd).")
@click.option("--scene", type=click.Path(path_type=Path), help=SCENE_HELP)
def replay(run: Path, output: Path | None, scene: Path | None) -> None:
    """Turn a run directory into a Rerun recording (open it with `rerun FILE.rrd`)."""
    from twin.replay import replay as _replay

    path, a, wall = _replay(run, output, scene)
    click.echo(f"{path} ({len(a.time)} samples, {wall:.2f} s); open it with: rerun {path}")


@twin.command()
@click.argument("run", type=click.Path(path_type=Path))
@click.option("--scene", type=click.Path(path_type=Path), help=SCENE_HELP)
def report(run: Path, scene: Path | None) -> None:
    """Write RUN/report.html (plots, clearance, lighting, the lab at the grasp) and the twin's flags in summary.json."""
    from twin.report import report as _report

    path, a, wall = _report(run, scene)
    click.echo(f"{path} ({wall:.2f} s)")


@twin.command()
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("twin_urdf"), show_default=True,
              help="Directory for ur5e_rail.urdf, ur10.urdf, lab.urdf and meshes/.")
@click.option("--scene", type=click.Path(path_type=Path), help=SCENE_HELP)
def urdf(output: Path, scene: Path | None) -> None:
    """Write the URDFs (from the DH figures) and their STL visual meshes."""
    from twin.urdf import write_urdfs

    for p in write_urdfs(output, _scene(scene)):
        click.echo(str(p))


@twin.command("scene")
@click.option("--scene", type=click.Path(path_type=Path), help=SCENE_HELP)
def scene_(scene: Path | None) -> None:
    """Check the lab scene (placements, overlaps) and list its objects."""
    sc = _scene(scene)
    click.echo(f"scene {sc.file}: {len(sc.objects)} static objects, no overlaps")
    for o in sc.objects:
        x = o.shape.origin[:3, 3]
        click.echo(f"  {o.name:16s} {o.shape.kind:8s} at ({x[0]:.3f}, {x[1]:.3f}, {x[2]:.3f}) m  [{o.source}]")


@twin.command("demo-run")
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--duration", type=float, default=20.0, show_default=True, help="Seconds.")
@click.option("--rate", type=float, default=500.0, show_default=True, help="Samples per second.")
def demo_run(directory: Path, duration: float, rate: float) -> None:
    """Write a synthetic lab run (approach and grasp of the mock-up) to try preview, replay and report on."""
    from twin.synthetic import write_synthetic_run

    click.echo(str(write_synthetic_run(directory, duration=duration, rate=rate)))

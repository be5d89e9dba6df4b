"""Shared fixtures of the twin tests: the lab model, test scenes with extra objects, synthetic runs, the CLI in-process."""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from twin.scene import SCENE_FILE

VENV_BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def kin():
    from twin.kinematics import build_kinematics

    return build_kinematics()


@pytest.fixture(scope="session")
def cm(kin):
    from twin.collision import build_collision_model

    return build_collision_model(kin)


def scene_with(tmp_path: Path, *objects, name="scene.json") -> Path:
    """The committed lab scene plus extra static objects, written to tmp_path."""
    d = json.loads(SCENE_FILE.read_text())
    d["objects"] = d["objects"] + list(objects)
    p = tmp_path / name
    p.write_text(json.dumps(d))
    return p


def box(name, size, centre, rpy=(0.0, 0.0, 0.0)):
    return {"name": name, "shape": "box", "size": list(size), "pose_L": list(centre) + list(rpy),
            "source": "test object"}


def model_for(scene_path: Path):
    from twin.collision import build_collision_model
    from twin.kinematics import build_kinematics
    from twin.scene import load_scene

    return build_collision_model(build_kinematics(load_scene(scene_path)))


def hils(*args) -> tuple[int, str, str]:
    """Run `hils ARGS` in this process (master.cli.main, as the console script does): exit code, stdout, stderr."""
    import master.cli

    out, err = io.StringIO(), io.StringIO()
    argv = sys.argv
    sys.argv = ["hils"] + [str(a) for a in args]
    code = 0
    try:
        with redirect_stdout(out), redirect_stderr(err):
            master.cli.main()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    finally:
        sys.argv = argv
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="session")
def lab_run(tmp_path_factory, kin):
    from twin.synthetic import write_synthetic_run

    return write_synthetic_run(tmp_path_factory.mktemp("lab_run"), duration=8.0, rate=50.0, kin=kin)


def write_space_run(d: Path, n: int = 200) -> Path:
    """A run with space signals only, named as the space-segment scenario records them."""
    d.mkdir(parents=True, exist_ok=True)
    t = np.arange(n) * 0.01
    ang = 0.1 * t
    cols = {"time": t}
    for i, v in enumerate((np.zeros(n), 2.0 + 0 * t, 0 * t)):
        cols[f"target.p_H_T[{i + 1}]"] = v
        cols[f"target.p_H_G[{i + 1}]"] = v + (0.07 if i == 0 else 0.0)
        cols[f"chaser.p_H_B[{i + 1}]"] = np.zeros(n)
        cols[f"chaser.p_H_E[{i + 1}]"] = np.array([0.3, 0.5, 0.8])[i] + 0 * t
        cols[f"orbit.s_H[{i + 1}]"] = np.array([1.0, 0.0, 0.0])[i] + 0 * t
    for i, v in enumerate((0 * t, 0 * t, np.sin(ang / 2), np.cos(ang / 2))):
        cols[f"target.quat_H_T[{i + 1}]"] = v
        cols[f"chaser.quat_H_B[{i + 1}]"] = np.array([0, 0, 0, 1.0])[i] + 0 * t
    for i in range(6):
        cols[f"chaser.q_arm[{i + 1}]"] = np.array([0.0, -2.5, 2.3, -1.37, -1.5708, 0.0])[i] + 0 * t
    cols["orbit.shadow"] = np.zeros(n)
    pq.write_table(pa.table(cols), d / "signals.parquet")
    (d / "summary.json").write_text(json.dumps({"script": "space_segment.py", "completed": True, "steps": n}))
    return d


@pytest.fixture(scope="session")
def space_run(tmp_path_factory):
    return write_space_run(tmp_path_factory.mktemp("space_run"))


def rrd_verify(path: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    """`rerun rrd verify` with analytics switched off in a private config directory (nothing is sent)."""
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path / "rr_cfg"), XDG_DATA_HOME=str(tmp_path / "rr_data"))
    rerun = str(VENV_BIN / "rerun")
    subprocess.run([rerun, "analytics", "disable"], env=env, capture_output=True, timeout=60)
    return subprocess.run([rerun, "rrd", "verify", str(path)], env=env, capture_output=True, text=True, timeout=120)

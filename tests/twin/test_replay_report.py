"""Replay (.rrd accepted by `rerun rrd verify`) and report.html for a lab run and for a space-only run."""
from __future__ import annotations

import json
import shutil

import pytest

from tests.twin.conftest import hils, rrd_verify


@pytest.fixture()
def lab_copy(tmp_path, lab_run):
    d = tmp_path / "lab"
    shutil.copytree(lab_run, d)
    return d


@pytest.fixture()
def space_copy(tmp_path, space_run):
    d = tmp_path / "space"
    shutil.copytree(space_run, d)
    return d


def test_replay_lab_run_verifies(tmp_path, lab_copy):
    out = tmp_path / "replay.rrd"
    code, stdout, err = hils("twin", "replay", lab_copy, "-o", out)
    assert code == 0, err
    assert out.exists() and out.stat().st_size > 10_000
    r = rrd_verify(out, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_replay_space_only_run_verifies(tmp_path, space_copy):
    code, stdout, err = hils("twin", "replay", space_copy)
    assert code == 0, err
    out = space_copy / "replay.rrd"
    assert out.exists()
    r = rrd_verify(out, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_replay_content(lab_copy):
    """The recording holds the lab meshes, animated links, the space view, the series and the blueprint."""
    from twin.analysis import analyse_run
    from twin.replay import _blueprint

    a = analyse_run(lab_copy)
    assert a.lab is not None and a.space is not None and a.preview is not None
    bp = _blueprint(a)
    assert bp is not None
    assert a.grasp_rule.startswith("first contact force")
    assert abs(a.grasp_time - 0.55 * 8.0) < 0.03  # the synthetic contact starts at 55 % of the run


def test_report_lab_run(lab_copy):
    before = json.loads((lab_copy / "summary.json").read_text())
    code, out, err = hils("twin", "report", lab_copy)
    assert code == 0, err
    page = (lab_copy / "report.html").read_text()
    for png in ("scene_grasp.png", "tcp_ur5e.png", "tcp_ur10.png", "clearance.png", "wrench.png", "phases.png",
                "lighting.png", "space.png"):
        assert f"src='{png}'" in page and (lab_copy / png).stat().st_size > 5_000
    after = json.loads((lab_copy / "summary.json").read_text())
    assert {k: after[k] for k in before} == before  # the master's keys are kept
    tw = after["twin"]
    assert tw["preview"]["clear"] is True
    assert set(tw["lighting"]) >= {"lab_glare", "lab_max_shadow_fraction", "lab_lit_faces_at_grasp",
                                   "space_sunlit_faces_at_grasp"}


def test_report_space_only_run(space_copy):
    code, out, err = hils("twin", "report", space_copy)
    assert code == 0, err
    page = (space_copy / "report.html").read_text()
    assert "src='scene_grasp.png'" in page and "src='space.png'" in page and "src='lighting.png'" in page
    assert "tcp_ur5e.png" not in page
    tw = json.loads((space_copy / "summary.json").read_text())["twin"]
    assert "skipped" in tw["preview"]
    assert tw["lighting"]["space_sunlit_faces_at_grasp"] == ["+x"]  # Sun along +x_H, target barely turned

"""The static lab scene: default layout without the file, placements from lab_layout.json, overlaps refused by name."""
from __future__ import annotations

import json

import numpy as np
import pytest

from master.errors import HilsError
from tests.twin.conftest import box, hils, scene_with
from twin.scene import LAYOUT_FILE, SCENE_FILE, load_layout, load_scene


def test_committed_scene_and_default_layout():
    committed = load_scene()
    default = load_scene(None)
    assert default.file == "<default>"
    names = {o.name for o in committed.objects}
    assert {"floor", "rail", "ur10_pedestal", "curtain_west", "curtain_east", "curtain_south", "curtain_north",
            "lamp_head", "lamp_pole"} <= names
    assert not {"zed", "zed_pole", "zed_base"} & names  # the ZED rides on the mock-up (the URDF's mockup_zed)
    assert names == {o.name for o in default.objects}
    for o in json.loads(SCENE_FILE.read_text())["objects"]:
        assert o["source"]  # every figure says where it comes from


def test_robot_parts_follow_lab_layout():
    sc = load_scene()
    lay = load_layout()
    ped = sc.object("ur10_pedestal").shape
    assert np.allclose(ped.origin[:3, 3], [lay.ur10_base_L[0, 3], lay.ur10_base_L[1, 3], lay.pedestal_size[2] / 2])
    assert np.allclose(ped.dims, lay.pedestal_size)
    rail = sc.object("rail").shape
    top = rail.origin[2, 3] + rail.dims[2] / 2
    assert top == pytest.approx(lay.carriage_height - sc.geometry["carriage"]["size"][2])
    assert rail.dims[0] == pytest.approx(lay.rail_length + 2 * sc.geometry["rail_beam"]["overhang"])
    floor = sc.object("floor").shape
    assert np.allclose(floor.dims[:2], lay.floor_size)


def test_overlapping_objects_are_refused_with_both_names(tmp_path):
    bad = scene_with(tmp_path, box("tool_cart", (0.5, 0.5, 0.8), (3.1, 1.5, 0.4)))  # into the UR10 pedestal
    with pytest.raises(HilsError) as e:
        load_scene(bad)
    msg = str(e.value)
    assert "'ur10_pedestal'" in msg and "'tool_cart'" in msg and str(bad) in msg
    code, out, err = hils("twin", "scene", "--scene", bad)
    assert code == 2
    assert "tool_cart" in err and "ur10_pedestal" in err and "inside each other" in err


def test_two_new_objects_inside_each_other(tmp_path):
    bad = scene_with(tmp_path, box("crate_a", (0.4, 0.4, 0.4), (5.0, -1.0, 0.2)),
                     box("crate_b", (0.4, 0.4, 0.4), (5.2, -1.0, 0.2)))
    with pytest.raises(HilsError, match="'crate_a' and 'crate_b'"):
        load_scene(bad)


def test_objects_resting_on_each_other_are_fine(tmp_path):
    ok = scene_with(tmp_path, box("crate_a", (0.4, 0.4, 0.4), (5.0, -1.0, 0.2)),
                    box("crate_b", (0.4, 0.4, 0.4), (5.0, -1.0, 0.6)))  # stacked: touching, distance 0
    assert "crate_b" in {o.name for o in load_scene(ok).objects}


def test_ur10_not_on_its_pedestal_is_refused(tmp_path):
    d = json.loads(LAYOUT_FILE.read_text())
    d["ur10_base_L"]["value"][2] = 1.0
    p = tmp_path / "layout.json"
    p.write_text(json.dumps(d))
    with pytest.raises(HilsError, match="ur10_base_L"):
        load_scene(layout_path=p)


def test_the_grasped_fixture_comes_from_the_run(tmp_path):
    """A run's summary.json parameters (written by hils run) name the fixture the gripper may touch."""
    import json

    from twin.scene import load_scene, use_run_fixture
    sc = load_scene()
    default = sc.geometry["mockup"]["grasped_fixture"]
    other = next(f for f in sc.geometry["mockup"]["fixtures"] if f != default)
    (tmp_path / "summary.json").write_text(json.dumps({"parameters": {"target": {"fixture": other}}}))
    assert use_run_fixture(sc, tmp_path).geometry["mockup"]["grasped_fixture"] == other
    sc2 = load_scene()
    (tmp_path / "summary.json").write_text(json.dumps({"parameters": {}}))
    assert use_run_fixture(sc2, tmp_path).geometry["mockup"]["grasped_fixture"] == default


def test_zed_rides_on_the_mock_up_where_its_device_model_measures(kin, tmp_path):
    """One source for the ZED: the twin's mockup_zed link sits at devices.json zed.mount_T_Z in the mock-up body
    frame, the pose the ZED FMU's IMU and tracking use; a scene file that still puts a ZED on a stand is refused."""
    from models.devices.zed import make_zed

    cfg = np.zeros(13)
    cfg[0] = 3.0
    T_L_T = kin.frame_pose(cfg, "mockup")
    T_L_Z = kin.frame_pose(cfg, "mockup_zed")
    assert np.abs(np.linalg.inv(T_L_T) @ T_L_Z - make_zed().T_T_Z).max() < 1e-12
    d = json.loads(SCENE_FILE.read_text())
    d["zed"] = {"position_L": {"value": [1.2, 2.5, 1.5], "unit": "m", "source": "old stand"}}
    p = tmp_path / "scene_zed.json"
    p.write_text(json.dumps(d))
    code, out, err = hils("twin", "scene", "--scene", p)
    assert code == 2 and "mount_T_Z" in err + out

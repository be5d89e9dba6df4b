"""The URDFs written from the DH figures: pinocchio flange pose == DH product, placements == lab_layout.json."""
from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from models.ur_dh import URArmParams, dh_forward_kinematics
from twin.kinematics import CONFIG_JOINTS
from twin.scene import load_layout
from twin.shapes import pose6
from twin.urdf import arm_parameters, urdf_text, ur5e_rail_robot, ur10_robot, write_urdfs

ARMS = {"ur5e": slice(1, 7), "ur10": slice(7, 13)}
_tool = Path(sys.executable).parent / "check_urdf"
CHECK_URDF = str(_tool) if _tool.exists() else shutil.which("check_urdf")  # urdfdom's parser (cmeel-urdfdom)


def _dh(arm):
    a = arm_parameters(arm)
    return URArmParams(tuple(a["d"]), tuple(a["a"]), tuple(a["alpha"]), tuple(a["mass"]), ((0, 0, 0),) * 6,
                       ((1, 1, 1),) * 6)


def random_configs(n, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-2 * np.pi, 2 * np.pi, (n, 13))
    c[:, 0] = rng.uniform(0.0, 6.0, n)
    return c


@pytest.mark.parametrize("arm", ["ur5e", "ur10"])
def test_flange_equals_dh_product(kin, arm):
    """Flange (DH frame 6) in the arm base frame, pinocchio on the generated URDF vs the plain DH product."""
    P = _dh(arm)
    worst = 0.0
    for c in random_configs(200, seed=1 if arm == "ur5e" else 2):
        T_base = kin.frame_pose(c, f"{arm}_base_link")
        T_flange = kin.frame_pose(c, f"{arm}_flange")
        worst = max(worst, np.abs(np.linalg.inv(T_base) @ T_flange - dh_forward_kinematics(P, c[ARMS[arm]])).max())
    assert worst < 1e-9


def test_bases_are_where_lab_layout_puts_them(kin):
    """UR5e base = rail point (s, 0, 0) + ur5e_mount_on_carriage; UR10 base = ur10_base_L (shared with the mapping)."""
    lay = load_layout()
    for c in random_configs(20, seed=3):
        T = kin.frame_pose(c, "ur5e_base_link")
        expect = lay.ur5e_mount.copy()
        expect[0, 3] += c[0]
        assert np.abs(T - expect).max() < 1e-12
        assert np.abs(kin.frame_pose(c, "ur10_base_link") - lay.ur10_base_L).max() < 1e-12
    assert np.allclose(lay.ur10_base_L, pose6([3.0, 1.5, 0.9, 0.0, 0.0, -np.pi / 2]))


def test_batched_kinematics_equals_pinocchio(kin):
    C = random_configs(50, seed=4)
    R, p = kin.joint_placements(C)
    data = kin.model.createData()
    for n in range(len(C)):
        pin.forwardKinematics(kin.model, data, kin.q(C[n]))
        for j in range(kin.model.njoints):
            assert np.abs(data.oMi[j].rotation - R[n, j]).max() < 1e-12
            assert np.abs(data.oMi[j].translation - p[n, j]).max() < 1e-12


def test_urdf_joint_origins_are_the_dh_offsets(kin):
    """Joint i+1 sits at Tz(d_i) Tx(a_i) Rx(alpha_i); limits are lab_arms.json's; the rail is prismatic along x."""
    root = ET.fromstring(kin.urdf)
    joints = {j.get("name"): j for j in root.findall("joint")}
    for arm in ("ur5e", "ur10"):
        a = arm_parameters(arm)
        for i in range(1, 6):
            o = joints[f"{arm}_joint{i + 1}"].find("origin")
            xyz = [float(x) for x in o.get("xyz").split()]
            rpy = [float(x) for x in o.get("rpy").split()]
            assert np.allclose(xyz, [a["a"][i - 1], 0.0, a["d"][i - 1]], atol=1e-12)
            assert np.allclose(rpy, [a["alpha"][i - 1], 0.0, 0.0], atol=1e-12)
        lim = joints[f"{arm}_joint2"].find("limit")
        assert float(lim.get("velocity")) == pytest.approx(a["dq_max"][1])
    rail = joints["rail_s"]
    assert rail.get("type") == "prismatic" and rail.find("axis").get("xyz") == "1 0 0"
    assert float(rail.find("limit").get("upper")) == pytest.approx(load_layout().rail_length)
    assert [kin.model.names[kin.model.getJointId(n)] for n in CONFIG_JOINTS] == list(CONFIG_JOINTS)
    masses = {lk.name: lk.mass for lk in kin.robot.links}
    assert masses["ur5e_upper_arm"] == pytest.approx(8.058) and masses["ur10_upper_arm"] == pytest.approx(12.7)
    assert masses["mockup"] == pytest.approx(1.5)


def test_capsules_are_fused_back(cm, kin):
    """URDF has no capsule: each is written as a cylinder and two end spheres and fused back into one coal.Capsule."""
    n_caps = sum(s.kind == "capsule" for lk in kin.robot.links for s in lk.shapes)
    n_cyl = sum(s.kind == "cylinder" for lk in kin.robot.links for s in lk.shapes)
    kinds = [g.kind for g in cm.geoms]
    assert kinds.count("capsule") == n_caps and n_caps >= 14
    assert kinds.count("sphere") == 0
    assert kinds.count("cylinder") == n_cyl + sum(o.shape.kind == "cylinder" for o in kin.scene.objects)


@pytest.mark.skipif(CHECK_URDF is None, reason="urdfdom's check_urdf is not installed")
def test_written_urdfs_pass_check_urdf(tmp_path, kin):
    tool = CHECK_URDF
    paths = write_urdfs(tmp_path, kin.scene)
    assert {p.name for p in paths} == {"ur5e_rail.urdf", "ur10.urdf", "lab.urdf"}
    assert (tmp_path / "meshes" / "ur5e_forearm.stl").exists()
    for p in paths:
        r = subprocess.run([tool, str(p)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "Successfully Parsed XML" in r.stdout
    assert "ur5e_joint1" in urdf_text(ur5e_rail_robot(kin.scene)) and "mockup" in urdf_text(ur10_robot(kin.scene))

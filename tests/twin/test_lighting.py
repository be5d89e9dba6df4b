"""Lighting: lit faces for a Sun along +x, a shadow by ray casting (exact half, and the UR5e's), lamp glare in the D415."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from twin.lighting import (FACES, Occluder, face_cosines_directional, face_cosines_point, glare, lab_lighting,
                           shadow_fractions, space_lighting)
from twin.scene import Light

ENV = (0.1, 0.1, 0.3405)


def lit_names(lit_row):
    return [FACES[f] for f in np.where(lit_row)[0]]


def test_sun_along_x_lights_only_the_x_face():
    cos, sun, lit = space_lighting(np.array([[0.0, 0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    assert lit_names(lit[0]) == ["+x"]
    assert np.allclose(cos[0], [1, -1, 0, 0, 0, 0])
    # target turned 90 deg about z (body x -> H y): the Sun along +x_H now falls on the body's -y face
    q = np.array([[0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]])
    assert lit_names(space_lighting(q, np.array([[1.0, 0.0, 0.0]]))[2][0]) == ["-y"]
    # in the Earth's shadow nothing is lit
    assert not space_lighting(np.array([[0.0, 0, 0, 1]]), np.array([[1.0, 0, 0]]), np.array([1.0]))[2].any()
    # oblique Sun: cosines are the direction's components
    s = np.array([[0.6, 0.0, 0.8]])
    assert np.allclose(face_cosines_directional(np.eye(3)[None], s)[0], [0.6, -0.6, 0, 0, 0.8, -0.8])


def test_lamp_far_along_x_lights_x_face():
    lamp = Light(np.array([50.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), np.radians(10.0))
    cos, beam = face_cosines_point(np.eye(3), np.zeros(3), ENV, lamp)
    lit = (cos[0] > 0) & beam[0]
    assert lit_names(lit) == ["+x"]
    assert cos[0, 0] == pytest.approx(1.0, abs=1e-6) and cos[0, 1] == pytest.approx(-1.0, abs=1e-6)
    # the side faces see the point lamp from slightly behind: cos = -(half width) / distance
    assert np.allclose(cos[0, 2:], [-0.05 / 50, -0.05 / 50, -0.17025 / 50, -0.17025 / 50], atol=1e-6)


def test_box_casts_exactly_half_a_shadow():
    """A box covering y > 0 between the +x face and a lamp far along +x shadows half of the face's area."""
    blocker = trimesh.creation.box(extents=(0.05, 0.2, 1.0))
    blocker.apply_translation((1.0, 0.1, 0.0))
    lamp = np.array([100.0, 0.0, 0.0])
    lit = np.array([True, False, False, False, False, False])
    occ = [Occluder.from_mesh("blocker", blocker)]
    f = shadow_fractions(np.eye(3), np.zeros(3), ENV, lamp, occ, [(np.eye(3), np.zeros(3))], lit, n=4)
    assert f[0] == pytest.approx(0.5) and np.all(f[1:] == 0.0)
    moved = [(np.eye(3), np.array([0.0, 0.5, 0.0]))]  # the blocker moved away: no shadow
    assert shadow_fractions(np.eye(3), np.zeros(3), ENV, lamp, occ, moved, lit, n=4)[0] == 0.0


def test_ur5e_shadows_the_mockup(kin, cm):
    """The synthetic grasp: with a lamp behind the UR5e on the approach line, the gripper and the wrist shadow the
    fixture face (+x of the mock-up faces the rail); with the UR5e back at home the face is fully lit. Every point the
    visual meshes shadow is also shadowed by the (enclosing) collision envelopes, checked independently with coal."""
    import coal

    from twin.analysis import HOME_CONFIG
    from twin.lighting import RAY_EPS, SHADOW_GRID, face_points
    from twin.synthetic import scenario_configs

    k = scenario_configs(kin)
    p_mock = k["T_L_T"][:3, 3]
    lamp = Light(np.array([p_mock[0], -2.0, p_mock[2]]), np.array([0.0, 1.0, 0.0]), np.radians(30.0))
    home = HOME_CONFIG.copy()
    home[7:] = k["hold"][7:]
    L = lab_lighting(kin, np.array([0.0, 1.0]), np.stack([k["grasp"], home]), [lamp, lamp])
    face = FACES.index("+x")
    assert L.lit[0, face] and L.lit[1, face]
    assert L.shadow[0, face] >= 0.1   # the gripper and the wrist stand between the lamp and the face
    assert L.shadow[1, face] == 0.0
    # independent check against the UR5e collision envelopes (capsules and boxes contain the visual meshes)
    R, p = cm.placements(k["grasp"][None])
    Rm, pm = kin.frame_placements(k["grasp"][None], ["mockup"])
    pts_T, _ = face_points(kin.scene.geometry["mockup"]["envelope"], SHADOW_GRID)
    pts = pm[0, 0] + pts_T[face] @ Rm[0, 0].T + RAY_EPS * Rm[0, 0][:, 0]
    req = coal.DistanceRequest()
    blocked = 0
    for x in pts:
        seg = capsule_segment(x, lamp.position)
        hit = any(coal.distance(g.geometry, coal.Transform3s(R[0, g.index], p[0, g.index]), seg[0], seg[1], req,
                                coal.DistanceResult()) < 0 for g in cm.geoms if g.robot == "ur5e")
        blocked += hit
    assert L.shadow[0, face] <= blocked / len(pts) + 1e-12


def capsule_segment(a, b, radius=1e-6):
    """A thin coal capsule from a to b (a ray segment) and its transform."""
    import coal

    from twin.shapes import capsule_between

    c = capsule_between(a, b, radius)
    return c.coal_geometry(), coal.Transform3s(c.origin[:3, :3], c.origin[:3, 3])


def test_glare_when_the_lamp_is_in_the_d415_field_of_view():
    lamp = Light(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), np.radians(30.0))
    cam_p = np.array([0.0, 0.0, -2.0])
    look_up = np.eye(3)                       # optical axis z along +z: straight at the lamp
    g, ang = glare(look_up, cam_p, (65.0, 40.0), lamp)
    assert g[0] and ang[0] == pytest.approx(0.0, abs=1e-9)
    look_down = np.diag([1.0, -1.0, -1.0])    # turned away
    assert not glare(look_down, cam_p, (65.0, 40.0), lamp)[0][0]

    def yaw(deg):  # camera turned about its y axis: the lamp appears `deg` off-axis horizontally
        a = np.radians(deg)
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    assert glare(yaw(30.0), cam_p, (65.0, 40.0), lamp)[0][0]       # inside the 32.5 deg half angle
    assert not glare(yaw(35.0), cam_p, (65.0, 40.0), lamp)[0][0]   # outside it
    off_beam = Light(lamp.position, np.array([1.0, 0.0, 0.0]), np.radians(30.0))  # lamp aimed elsewhere
    assert not glare(look_up, cam_p, (65.0, 40.0), off_beam)[0][0]


def test_sunlamp_fmu_pose_drives_the_lab_lighting(tmp_path, lab_run):
    """A run with the SunLamp FMU's outputs: the lamp stands where p_L_lamp says, points along quat_L_lamp's z, and is
    off while intensity is 0 (eclipse): no face lit then."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq
    from scipy.spatial.transform import Rotation

    from twin.analysis import analyse_run

    d = tmp_path / "run"
    shutil.copytree(lab_run, d)
    tab = pq.read_table(d / "signals.parquet").to_pydict()
    n = len(tab["time"])
    q = Rotation.from_matrix(np.column_stack([[1, 0, 0], [0, 0, -1], [0, 1, 0]])).as_quat()  # z_lamp = +y_L
    for i, v in enumerate((3.0, -1.8, 1.15)):
        tab[f"sunlamp.p_L_lamp[{i + 1}]"] = [v] * n
    for i in range(4):
        tab[f"sunlamp.quat_L_lamp[{i + 1}]"] = [float(q[i])] * n
    tab["sunlamp.intensity"] = [0.0 if k < n // 2 else 1.0 for k in range(n)]
    pq.write_table(pa.table(tab), d / "signals.parquet")
    a = analyse_run(d)
    L = a.lab_light
    off = L.time < tab["time"][n // 2]
    assert off.any() and (~off).any()
    assert not L.lit[off].any() and not L.glare[off].any()
    assert np.allclose(a.lamps[-1].position, [3.0, -1.8, 1.15]) and np.allclose(a.lamps[-1].direction, [0, 1, 0])
    assert L.lit[~off][:, FACES.index("+x")].all()  # fixture face of the mock-up faces the rail and the lamp

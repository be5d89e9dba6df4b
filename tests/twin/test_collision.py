"""Collision preview: a known contact with its closed-form depth, a clear configuration, subdivision through a thin plate."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.twin.conftest import box, model_for, scene_with
from twin.analysis import HOME_CONFIG
from twin.preview import preview
from twin.scene import load_layout
from twin.trajectory import validate
from twin.urdf import arm_parameters

S = 1.0  # m, carriage position of the closed-form cases
R_FOREARM = 0.045  # m, ur_geometry.json ur5e forearm_radius


def traj(t, configs, name="test"):
    c = np.atleast_2d(configs)
    return validate(name, np.asarray(t, float), c, tuple(f"c{i}" for i in range(13)), 6.0, "time", 1)


def stretched():
    """UR5e at q = 0: upper arm and forearm horizontal along -x_L, the forearm axis at carriage height + d1."""
    c = HOME_CONFIG.copy()
    c[0] = S
    c[1:7] = 0.0
    return c


def forearm_axis_z():
    return load_layout().carriage_height + arm_parameters("ur5e")["d"][0]


def plate_under_forearm(tmp_path, gap):
    """A plate under the forearm (clear of the elbow and the wrist) whose top is `gap` below the forearm's surface."""
    z_top = forearm_axis_z() - R_FOREARM - gap
    z0 = 0.40
    return scene_with(tmp_path, box("test_plate", (0.15, 0.18, z_top - z0), (S - 0.625, -0.01, (z_top + z0) / 2)))


@pytest.mark.parametrize("gap,kind", [(-0.010, "contact"), (0.010, "margin")])
def test_known_collision_closed_form(tmp_path, gap, kind):
    cm = model_for(plate_under_forearm(tmp_path, gap))
    c = stretched()
    r = preview(cm, traj([0.0, 0.1], [c, c]), margin=0.02)
    assert not r.clear
    e = r.first_violation
    assert e.kind == kind and e.time == 0.0
    assert {e.body_a, e.body_b} == {"ur5e_forearm", "test_plate"}
    assert e.distance == pytest.approx(gap, abs=1e-6)  # closed form: forearm bottom minus plate top
    if kind == "contact":
        assert r.first_contact is not None and r.first_contact.distance == pytest.approx(gap, abs=1e-6)
    else:
        assert r.first_contact is None
    bodies = {frozenset((v.body_a, v.body_b)) for v in r.pair_violations}
    assert bodies == {frozenset(("ur5e_forearm", "test_plate"))}  # nothing else is near


def test_known_clear_configuration(cm):
    c0, c1 = HOME_CONFIG.copy(), HOME_CONFIG.copy()
    c0[0], c1[0] = 2.9, 3.1
    r = preview(cm, traj([0.0, 0.5, 1.0], [c0, HOME_CONFIG, c1]), margin=0.02)
    assert r.clear and r.collision_clear and r.limits_clear
    assert r.first_violation is None and r.first_contact is None and r.pair_violations == []
    # the reported minimum clearance is the minimum over every checked pair (pinocchio computeDistances)
    gd = cm.geometry_model.createData()
    pin.computeDistances(cm.kin.model, cm.kin.model.createData(), cm.geometry_model, gd, cm.kin.q(HOME_CONFIG))
    d = np.array([x.min_distance for x in gd.distanceResults])
    assert r.min_clearance.distance == pytest.approx(d.min(), abs=1e-9)
    assert d.min() > 0.02


def test_subdivision_catches_a_fast_swing_through_a_thin_plate(tmp_path):
    """q1 swings from -0.6 to +0.6 rad in one 2 ms step: both samples are clear, the forearm passes through a 5 mm
    plate in between. Sample-only checking misses it; the subdivided check finds the contact."""
    z = forearm_axis_z()
    cm = model_for(scene_with(tmp_path, box("thin_plate", (0.15, 0.005, 0.3), (S - 0.65, 0.0, z))))
    a, b = stretched(), stretched()
    a[1], b[1] = -0.6, 0.6
    tr = traj([0.0, 0.002], [a, b])
    only = preview(cm, tr, margin=0.02, subdivide_motion=False)
    assert only.collision_clear and only.checked == 2
    full = preview(cm, tr, margin=0.02)
    assert not full.collision_clear
    assert full.checked > 100  # 1.2 rad at up to ~1.2 m from the base axis, in steps of at most 10 mm
    assert {full.first_contact.body_a, full.first_contact.body_b} == {"ur5e_forearm", "thin_plate"}
    assert 0.0 < full.first_contact.time < 0.002
    assert any(v.kind == "joint speed" and v.column == "c1" for v in full.limit_violations)


def test_lower_bounds_never_exceed_exact_distances(cm):
    rng = np.random.default_rng(7)
    C = np.tile(HOME_CONFIG, (60, 1)) + rng.normal(0, 1.0, (60, 13))
    C[:, 0] = rng.uniform(0, 6, 60)
    R, p = cm.placements(C)
    lb = cm.lower_bounds(R, p)
    for n in range(len(C)):
        exact = cm.pinocchio_distances(C[n])
        assert np.all(lb[n] <= exact + 1e-9)


def test_motion_bound_holds(cm):
    """No corner of any shape's box moves more than max_displacement says, for random small steps."""
    rng = np.random.default_rng(8)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    for _ in range(30):
        c0 = HOME_CONFIG + rng.normal(0, 1.0, 13)
        dc = rng.normal(0, 0.05, 13)
        R, p = cm.placements(np.stack([c0, c0 + dc]))
        worst = 0.0
        for g in cm.geoms:
            corners = signs * g.half
            a = p[0, g.index] + corners @ R[0, g.index].T
            b = p[1, g.index] + corners @ R[1, g.index].T
            worst = max(worst, np.linalg.norm(a - b, axis=1).max())
        assert worst <= cm.max_displacement(dc) + 1e-12


def test_preview_equals_brute_force(cm):
    """The culled preview finds exactly the (configuration, pair) violations that checking every pair finds."""
    t = np.arange(150) / 50.0
    C = np.tile(HOME_CONFIG, (len(t), 1))
    C[:, 0] = 1.0 + t
    for j in range(6):
        C[:, 1 + j] += 1.0 * np.sin(2 * np.pi * t / (2.0 + 0.5 * j) + j)
        C[:, 7 + j] += 0.8 * np.sin(2 * np.pi * t / (1.7 + 0.4 * j) + 2 * j)
    r = preview(cm, traj(t, C), margin=0.02, subdivide_motion=False)
    thr = np.where(cm.pair_contact_only, 0.0, 0.02)
    brute, first = 0, None
    for m in range(len(t)):
        v = cm.pinocchio_distances(C[m]) < thr
        brute += int(v.sum())
        if first is None and v.any():
            first = m
    assert brute > 0 and r.violation_count == brute
    assert r.first_violation.time == pytest.approx(t[first])


def test_allowed_list(cm):
    allowed = {frozenset(a[:2]) for a in cm.allowed}
    assert frozenset(("ur5e_rg2", "mockup_fixture_1")) in allowed  # the gripper with the fixture it grasps
    assert frozenset(("ur5e_forearm", "ur5e_upper_arm")) in allowed  # adjacent links
    assert frozenset(("carriage", "rail")) in allowed
    checked = {frozenset(cm.pair_bodies(k)) for k in range(len(cm.pair_a))}
    assert frozenset(("ur5e_rg2", "mockup_fixture_2")) in checked  # any other fixture is checked
    assert frozenset(("ur5e_forearm", "floor")) in checked
    assert frozenset(("curtain_west", "floor")) not in checked  # static pairs never move

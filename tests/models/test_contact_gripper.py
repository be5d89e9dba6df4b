"""Contact and RG2 models: closed-form penalty force, equal and opposite wrenches, friction cap, energy, closing time."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from models.contact import ContactInputs, ContactState, contact_step, grasp_pose_G_E, load_contact
from models.gripper import RG2State, grasp_detected, load_rg2, rg2_step
from models.params import InvalidParameter


def _inputs(p, r_E_G=(0.0, 0.0, -0.02), R_E_G=np.eye(3), width=0.06, grip=0.0, grasped=False, v_rel=np.zeros(3)):
    """E at a fixed pose in H (rotated), G placed at r_E_G relative to E."""
    R_H_E = pin.utils.rotate("z", 0.3) @ pin.utils.rotate("x", 0.2)
    p_H_E = np.array([0.3, -0.1, 1.1])
    p_H_G = p_H_E + R_H_E @ np.asarray(r_E_G, float)
    v_G = np.concatenate([R_H_E @ v_rel, np.zeros(3)])
    return ContactInputs(p_H_E, R_H_E, np.zeros(6), p_H_G, R_H_E @ R_E_G, v_G, width, grip, grasped)


def test_penalty_force_closed_form_and_opposite_wrenches():
    p = load_contact()
    delta = 0.001
    y = 0.03 - p.bar_radius + delta  # bar pressed 1 mm into the +y finger of a 60 mm opening
    x = _inputs(p, r_E_G=(0.0, y, -0.02))
    wG, wE, width = contact_step(p, ContactState(), x, 1e-3)
    assert np.linalg.norm(wG[0:3]) == pytest.approx(p.k_pen * delta, rel=1e-12)
    f_E_axes = x.R_H_E.T @ wG[0:3]
    assert f_E_axes[1] == pytest.approx(-p.k_pen * delta, rel=1e-12)  # pushed back towards the centre
    assert width == pytest.approx(2 * p.bar_radius)
    # equal and opposite about one point (the H origin)
    tot_f = wG[0:3] + wE[0:3]
    tot_t = wG[3:6] + np.cross(x.p_H_G, wG[0:3]) + wE[3:6] + np.cross(x.p_H_E, wE[0:3])
    assert np.abs(tot_f).max() < 1e-12 and np.abs(tot_t).max() < 1e-12


def test_far_bar_gives_no_force():
    p = load_contact()
    for r in ((0.0, 0.4, -0.02), (0.0, 0.0, 0.3), (0.5, 0.0, -0.02)):
        wG, wE, width = contact_step(p, ContactState(), _inputs(p, r_E_G=r), 1e-3)
        assert not np.any(wG) and width == 0.0


def test_grasp_coupling_spring_energy_and_friction_cap():
    p = load_contact()
    s = ContactState()
    x0 = _inputs(p, width=0.01, grip=40.0, grasped=True)
    contact_step(p, s, x0, 1e-3)
    assert s.engaged
    e = 0.002  # 2 mm pull along x_E: spring only, under the cap
    wG, _, _ = contact_step(p, s, _inputs(p, r_E_G=(e, 0.0, -0.02), width=0.01, grip=40.0, grasped=True), 1e-3)
    assert np.linalg.norm(wG[0:3]) == pytest.approx(p.k_lin * e, rel=1e-9)
    assert s.stored == pytest.approx(0.5 * p.k_lin * e * e, rel=1e-9)
    big = 0.05  # 5 cm: k e = 250 N > mu 2 F = 40 N: the coupling slips at the cap
    wG, _, _ = contact_step(p, s, _inputs(p, r_E_G=(big, 0.0, -0.02), width=0.01, grip=40.0, grasped=True), 1e-3)
    cap = p.mu * 2 * 40.0
    assert s.slipping and np.linalg.norm(wG[0:3]) == pytest.approx(cap, rel=1e-9)
    assert s.stored == pytest.approx(0.5 * cap * cap / p.k_lin, rel=1e-9)


def test_sliding_grasp_dissipates_cap_times_distance():
    """Pulling the bar through the closed fingers at 1 cm/s for 5 s: the contact takes in cap x distance (less the
    spring's ramp-up), stores cap^2 / 2k and dissipates the rest."""
    p = load_contact()
    s = ContactState()
    grip, v, h, n = 40.0, 0.01, 1e-3, 5000
    contact_step(p, s, _inputs(p, width=0.01, grip=grip, grasped=True), h)
    for k in range(1, n + 1):
        contact_step(p, s, _inputs(p, r_E_G=(v * k * h, 0.0, -0.02), width=0.01, grip=grip, grasped=True,
                                   v_rel=np.array([v, 0.0, 0.0])), h)
    cap = p.mu * 2 * grip
    assert s.slipping
    assert s.work_in == pytest.approx(cap * v * n * h - cap * cap / (2 * p.k_lin), rel=0.02)
    assert s.dissipated == pytest.approx(s.work_in - s.stored, rel=1e-12)
    assert s.dissipated > 0.9 * cap * v * n * h - cap * cap / p.k_lin


def test_damping_dissipation_integrates_power():
    """A steady relative velocity against the engaged coupling: the damper's power d v^2 goes in (spring aside)."""
    p = load_contact()
    s = ContactState()
    contact_step(p, s, _inputs(p, width=0.01, grip=40.0, grasped=True), 1e-3)
    v = np.array([0.01, 0.0, 0.0])
    for _ in range(10):
        contact_step(p, s, _inputs(p, width=0.01, grip=40.0, grasped=True, v_rel=v), 1e-3)
    assert s.dissipated == pytest.approx(10 * 1e-3 * p.d_lin * 1e-4, rel=1e-9)


def test_grasp_pose_puts_the_bar_between_the_pads():
    p = load_contact()
    p_G_E, R_G_E = grasp_pose_G_E(p)
    r_E_G = -R_G_E.T @ p_G_E
    assert r_E_G == pytest.approx([0.0, 0.0, -p.grasp_depth])
    assert R_G_E[:, 2] == pytest.approx([0, 0, -1])  # approach against the fixture's outward normal


def test_rg2_closing_time_force_rise_and_limits():
    g = load_rg2()
    s = RG2State(g.width0, 0.0)
    h, bar, t = 1e-3, 0.01, 0.0
    while s.width > bar + 1e-12:
        s = rg2_step(g, s, h, True, bar)
        t += h
    assert t == pytest.approx((g.width0 - bar) / g.speed, abs=1.5e-3)
    s, rising = RG2State(g.width0, 0.0), 0
    for _ in range(int(round((g.width0 - bar) / g.speed / h)) + 50):
        s = rg2_step(g, s, h, True, bar)
        rising += s.width <= bar + g.grasp_width_tol  # the force builds once the fingers touch (within the tol)
    assert s.force == pytest.approx(g.force * (1 - (1 - h / g.force_rise_time) ** rising), rel=1e-9)
    assert grasp_detected(g, s)
    s = rg2_step(g, s, h, False, bar)
    assert s.force == 0.0 and not grasp_detected(g, s)
    empty = RG2State(g.width0, 0.0)
    for _ in range(2000):
        empty = rg2_step(g, empty, h, True, 0.0)
    assert empty.width == 0.0 and empty.force == 0.0  # closed on nothing: no grasp
    with pytest.raises(InvalidParameter, match="force"):
        load_rg2({"force": 50.0})
    with pytest.raises(InvalidParameter, match="width0"):
        load_rg2({"width0": 0.2})

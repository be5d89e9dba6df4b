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


def _ports_along_a_capture(k: int) -> dict:
    """Contact input ports at step k of a made-up capture: the bar comes in off-centre (penalty on a pad and the
    palm), the gripper grasps, the bar is dragged and twisted through the fingers (force and torque slip), release."""
    from models.rigid_body import rotation_to_quaternion
    t = k * 1e-3
    R_H_E = pin.utils.rotate("z", 0.3 + 0.1 * t) @ pin.utils.rotate("x", 0.2)
    p_H_E = np.array([0.3, -0.1 + 0.01 * t, 1.1])
    if k < 400:
        r = np.array([0.001, 0.012 - 0.00002 * k, -0.1 + 0.0002 * k])
    else:
        r = np.array([0.001 + 0.00003 * (k - 400), 0.004, -0.02 + 0.00001 * np.sin(0.01 * k)])
    R_E_G = (pin.utils.rotate("x", np.pi) @ pin.utils.rotate("y", 0.02 * np.sin(0.005 * k))
             @ pin.utils.rotate("z", 0.0004 * max(0, k - 700)))
    return {"p_H_E": p_H_E, "quat_H_E": 1.3 * rotation_to_quaternion(R_H_E),  # not unit: the model normalises
            "v_E_H": np.array([0.01, 0.02, -0.01, 0.05, -0.02, 0.1]), "p_H_G": p_H_E + R_H_E @ r,
            "quat_H_G": rotation_to_quaternion(R_H_E @ R_E_G),
            "v_G_H": np.array([0.012, 0.018, -0.011 + 0.001 * np.sin(t), 0.04, -0.025, 0.12]),
            "width": np.array([max(0.06 - 0.0001 * k, 0.01)]),
            "grip_force": np.array([40.0 * min(1.0, max(0, k - 450) / 50.0) if k < 1300 else 0.0]),
            "grasped": np.array([450 < k < 1300])}


def test_float_form_matches_the_reference_step_by_step():
    """relative_motion_floats, port_work_step_floats and contact_step_floats (the FMU's 1 kHz path) against
    inputs_from_ports, port_work_step and contact_step over 1500 steps through every regime, to round-off."""
    from models.contact import (PortLedger, contact_step_floats, inputs_from_ports, port_work_step,
                                port_work_step_floats, relative_motion_floats)
    p, h = load_contact(), 1e-3
    s_ref, s_fast, lg_ref, lg_fast = ContactState(), ContactState(), PortLedger(), PortLedger()
    hist_ref, hist_fast = [None, None], [None, None]
    seen = {"penalty": 0, "engaged": 0, "force slip": 0, "torque slip": 0}
    for k in range(1500):
        u = _ports_along_a_capture(k)
        x = inputs_from_ports(u)
        xf = relative_motion_floats(u)
        port_work_step(lg_ref, x, hist_ref[0])
        port_work_step_floats(lg_fast, xf, hist_fast[0])
        stored_before = (s_ref.rest_p_E_G.copy(), s_ref.rest_R_E_G.copy())
        wG, wE, width = contact_step(p, s_ref, x, h)
        fG, fE, fwidth = contact_step_floats(p, s_fast, xf, h)
        hist_ref, hist_fast = [hist_ref[1], wG], [hist_fast[1], fG]
        scale = max(1.0, np.abs(wG).max(), np.abs(wE).max())
        assert np.abs(np.array(fG) - wG).max() < 1e-13 * scale, k
        assert np.abs(np.array(fE) - wE).max() < 1e-13 * scale, k
        assert fwidth == width and s_fast.engaged == s_ref.engaged and s_fast.slipping == s_ref.slipping, k
        for a, b in ((s_fast.stored, s_ref.stored), (s_fast.work_in, s_ref.work_in),
                     (s_fast.dissipated, s_ref.dissipated), (lg_fast.work_in, lg_ref.work_in)):
            assert abs(a - b) < 1e-13 * max(1.0, abs(b)), k
        np.testing.assert_allclose(s_fast.rest_p_E_G, s_ref.rest_p_E_G, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s_fast.rest_R_E_G, s_ref.rest_R_E_G, rtol=0, atol=1e-15)
        np.testing.assert_allclose(lg_fast.last_R, lg_ref.last_R, rtol=0, atol=1e-15)
        seen["penalty"] += bool(np.any(wG[0:3])) and not s_ref.engaged
        seen["engaged"] += s_ref.engaged
        seen["force slip"] += s_ref.engaged and not np.array_equal(stored_before[0], s_ref.rest_p_E_G) and k > 460
        seen["torque slip"] += s_ref.engaged and not np.array_equal(stored_before[1], s_ref.rest_R_E_G) and k > 460
    assert all(n > 10 for n in seen.values()), seen
    assert not s_ref.engaged  # released at the end

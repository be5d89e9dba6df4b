"""UR5e / UR10 servoJ model: closed-form tracking, latency, RTDE sampling, limits reached exactly, protective stop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices.servo import FAULT_LIMIT, FAULT_RANGE, FAULT_SPEED
from models.devices.ur_arm import advance_arm, arm_outputs, base_pose, initial_state, make_arm
from models.params import InvalidParameter
from models.ur_dh import dh_forward_kinematics
from models.ur_ik import as_arm_params, translation_z

H = 0.002  # s, the UR5e RTDE period, also the step used here


def _run(model, command, t_end, h=H, unlock=lambda t: False):
    """Step the arm; command(t) -> 6 joints held over [t, t + h). Returns times (step ends) and per-step records."""
    s = initial_state(model)
    rec = {"t": [], "q": [], "dq": [], "ddq": [], "stop": [], "code": [], "limited": []}
    n = int(round(t_end / h))
    for k in range(n):
        t = k * h
        advance_arm(model, s, t, h, command(t), unlock(t))
        out = arm_outputs(model, s)
        rec["t"].append(t + h)
        for key, name in (("q", "q"), ("dq", "dq"), ("ddq", "ddq")):
            rec[key].append(out[name].copy())
        rec["stop"].append(out["protective_stop"])
        rec["code"].append(out["fault_code"])
        rec["limited"].append(out["limited"])
    return {k: np.array(v) for k, v in rec.items()}, s


def _error_response(model, e0, de0, tau):
    """[e, de](tau) of e'' = -gain e - gain T_la e' (the servoJ law in error coordinates), the underdamped closed
    form: e = exp(sigma tau) (e0 cos(wd tau) + (de0 - sigma e0) / wd sin(wd tau)), sigma = -gain T_la / 2."""
    tau = np.atleast_1d(np.asarray(tau, float))
    sigma = -0.5 * model.gain * model.lookahead_time
    wd = math.sqrt(model.gain - sigma * sigma)
    b = (de0 - sigma * e0) / wd
    c, s, g = np.cos(wd * tau), np.sin(wd * tau), np.exp(sigma * tau)
    e = g * (e0 * c + b * s)
    return np.column_stack((e, sigma * e + g * wd * (b * c - e0 * s)))


def test_gains_are_the_documented_second_order_system():
    m = make_arm("ur5e")
    assert m.servo.kp == 300.0 and m.servo.kd == pytest.approx(30.0, rel=1e-15)
    wn = math.sqrt(m.gain)
    assert wn == pytest.approx(17.320508075688775)
    assert m.lookahead_time * wn / 2 == pytest.approx(0.8660254037844386)


def test_ramp_command_follows_the_closed_form():
    """q_cmd = q0 + v t: the reference (one period of interpolation after the latency) starts at t1 = latency + 1/rate
    with e = 0, de = v; x = r - e with [e, de] = exp(A (t - t1)) [0, v]."""
    m = make_arm("ur5e")
    q0, v = np.array(m.q0), 0.1
    rec, _ = _run(m, lambda t: q0 + np.array([v, 0, 0, 0, 0, 0]) * t, 1.0)
    t1 = m.latency_s + H
    t = rec["t"]
    mask = t >= t1
    e = _error_response(m, 0.0, v, t[mask] - t1)
    want = q0[0] + v * (t[mask] - t1) - e[:, 0]
    assert np.abs(rec["q"][mask, 0] - want).max() < 1e-12
    assert np.abs(rec["dq"][mask, 0] - (v - e[:, 1])).max() < 1e-12
    assert np.all(rec["q"][~mask, 0] == q0[0])
    assert np.all(rec["q"][:, 1:] == q0[1:])
    assert not rec["stop"].any() and not rec["limited"].any()


def test_small_step_follows_the_closed_form_in_two_phases():
    """A step of 0.5 mrad: the reference moves over one period with speed d/P, then holds; no limit is reached."""
    m = make_arm("ur10")  # 125 Hz, latency 8 ms
    P = 1.0 / 125.0
    q0, d = np.array(m.q0), 5e-4
    target = q0 + np.array([0, 0, d, 0, 0, 0])
    rec, _ = _run(m, lambda t: target, 0.6)
    t, x = rec["t"], rec["q"][:, 2]
    ta = m.latency_s
    e1 = _error_response(m, 0.0, d / P, P)[0]
    want = np.full_like(t, q0[2])
    ph1 = (t > ta) & (t <= ta + P)
    want[ph1] = q0[2] + d / P * (t[ph1] - ta) - _error_response(m, 0.0, d / P, t[ph1] - ta)[:, 0]
    ph2 = t > ta + P
    want[ph2] = q0[2] + d - _error_response(m, e1[0], e1[1] - d / P, t[ph2] - ta - P)[:, 0]
    assert np.abs(x - want).max() < 1e-14
    assert (x.max() - q0[2] - d) / d == pytest.approx((want.max() - q0[2] - d) / d, rel=1e-9)
    assert abs(x[-1] - q0[2] - d) < 1e-3 * d
    assert not rec["limited"].any()


def test_latency_shifts_the_response_exactly():
    base = make_arm("ur5e", {"latency_s": 0.002})
    late = make_arm("ur5e", {"latency_s": 0.012})
    q0 = np.array(base.q0)
    cmd = lambda t: q0 + np.array([0.05, -0.05, 0, 0, 0, 0.05]) * t  # noqa: E731
    a, _ = _run(base, cmd, 0.5)
    b, _ = _run(late, cmd, 0.5)
    shift = 5  # 10 ms more = 5 steps
    assert np.abs(b["q"][shift:] - a["q"][:-shift]).max() < 1e-12


def test_commands_are_sampled_at_the_rtde_rate_only():
    """UR10 at 125 Hz stepped every 2 ms: a command present only between two ticks is never seen; a change at
    t = 2 ms is sampled at the next tick (8 ms) and acts 8 ms later."""
    m = make_arm("ur10")
    q0 = np.array(m.q0)
    blip = lambda t: q0 + (0.003 if 0.002 <= t < 0.008 else 0.0)  # noqa: E731
    rec, _ = _run(m, blip, 0.1)
    assert np.all(rec["q"] == q0)
    step = lambda t: q0 + (0.003 if t >= 0.002 else 0.0)  # noqa: E731
    rec, _ = _run(m, step, 0.1)
    moving = rec["t"][np.any(rec["q"] != q0, axis=1)]
    assert moving[0] == pytest.approx(0.016 + 0.002)


def test_acceleration_and_speed_limits_are_reached_exactly():
    """A 2.5 rad/s ramp from rest: the law asks for gain T_la 2.5 = 75 rad/s^2, so the joint accelerates at exactly
    ddq_max = 10 rad/s^2, then runs at exactly dq_max = pi rad/s while it catches up, never faster; no stop."""
    m = make_arm("ur5e", {"q0": [-3.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]})
    q0, v = np.array(m.q0), 2.5
    rec, _ = _run(m, lambda t: q0 + np.array([v, 0, 0, 0, 0, 0]) * t, 2.0)
    t1 = m.latency_s + H
    t, dq = rec["t"], rec["dq"][:, 0]
    acc = (t > t1) & (t <= t1 + 0.3)
    assert np.abs(dq[acc] - 10.0 * (t[acc] - t1)).max() < 1e-12
    assert np.abs(rec["ddq"][acc, 0] - 10.0).max() < 1e-9
    assert dq.max() == math.pi
    assert np.count_nonzero(dq == math.pi) > 20
    assert np.abs(rec["ddq"][:, 0]).max() <= 10.0 + 1e-9
    assert rec["limited"].any() and not rec["stop"].any()
    # caught up: back on the ramp (with the speed feed-forward the law has no steady lag)
    assert abs(rec["q"][-1, 0] - (q0[0] + v * (t[-1] - t1))) < 1e-6


def test_command_beyond_the_range_is_clamped_and_stops_the_arm():
    """At rest 3 mrad below 2 pi, a command 1 mrad beyond: clamped, protective stop (range), the arm stays."""
    m = make_arm("ur5e", {"q0": [2 * math.pi - 0.003, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]})
    q0 = np.array(m.q0)
    beyond = q0 + np.array([0.004, 0, 0, 0, 0, 0])
    rec, s = _run(m, lambda t: beyond, 0.3)
    first = np.argmax(rec["stop"])
    assert rec["t"][first] == pytest.approx(m.latency_s, abs=1e-12)  # the first sample's effect
    assert rec["stop"][first:].all() and np.all(rec["code"][first:] == FAULT_RANGE)
    assert np.all(rec["q"] == q0) and np.all(rec["dq"] == 0.0)


def test_moving_into_the_range_end_brakes_in_time():
    """A 0.5 rad/s ramp that would cross 2 pi: the braking curve slows the joint (fault 4, protective stop) and it
    brakes to rest at most at 2 pi, never decelerating faster than ddq_max; the stop holds."""
    m = make_arm("ur5e", {"q0": [6.2, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]})
    q0 = np.array(m.q0)
    rec, s = _run(m, lambda t: q0 + np.array([0.5, 0, 0, 0, 0, 0]) * t, 1.0)
    assert rec["q"][:, 0].max() <= 2 * math.pi
    first = np.argmax(rec["stop"])
    assert rec["stop"][first:].all() and not rec["stop"][:first].any()
    assert rec["code"][-1] & (FAULT_RANGE | FAULT_LIMIT)
    assert np.abs(rec["ddq"][:, 0]).max() <= 10.0 + 1e-9
    rest = np.argmax(np.all(rec["dq"][first:] == 0.0, axis=1)) + first
    assert np.all(rec["q"][rest:] == rec["q"][rest])
    assert rec["t"][rest] - rec["t"][first] < 0.6 / 10.0 + 2 * H


def test_without_halting_the_clamped_command_ends_exactly_at_the_limit():
    m = make_arm("ur5e", {"q0": [6.2, -1.5708, 1.5708, -1.5708, -1.5708, 0.0], "halt_on_stop": False})
    q0 = np.array(m.q0)
    rec, s = _run(m, lambda t: q0 + np.array([0.5, 0, 0, 0, 0, 0]) * t, 1.5)
    assert rec["q"][:, 0].max() <= 2 * math.pi
    assert rec["q"][-1, 0] == pytest.approx(2 * math.pi, abs=1e-9)
    assert rec["stop"][-1] and rec["code"][-1] & FAULT_RANGE
    assert s.target[0] == 2 * math.pi
    assert np.abs(rec["ddq"][:, 0]).max() <= 10.0 + 1e-9


def test_too_fast_command_is_rate_limited_and_flagged():
    m = make_arm("ur5e", {"halt_on_stop": False})
    q0 = np.array(m.q0)
    jump = q0 + np.array([0, 0.1, 0, 0, 0, 0])
    s = initial_state(m)
    advance_arm(m, s, 0.0, H, jump)
    out = arm_outputs(m, s)
    assert out["protective_stop"] and out["fault_code"] == FAULT_SPEED
    assert s.last_cmd[1] == pytest.approx(q0[1] + math.pi / 500.0, abs=1e-15)
    for k in range(1, 40):
        advance_arm(m, s, k * H, H, jump)
    assert s.last_cmd[1] == jump[1]  # reached after ceil(0.1 / (pi/500)) = 16 samples at the speed limit
    halting = make_arm("ur5e")
    s = initial_state(halting)
    advance_arm(halting, s, 0.0, H, jump)
    assert s.stopped and s.fault == FAULT_SPEED


def test_unlock_clears_the_stop_at_rest_and_the_arm_follows_again():
    m = make_arm("ur5e")
    q0 = np.array(m.q0)
    s = initial_state(m)
    advance_arm(m, s, 0.0, H, q0 + 0.2)  # too fast: stop
    assert s.stopped
    for k in range(1, 10):
        advance_arm(m, s, k * H, H, q0)
    assert s.stopped  # not unlocked
    advance_arm(m, s, 10 * H, H, q0, unlock=True)
    assert not s.stopped and arm_outputs(m, s)["fault_code"] == 0
    for k in range(11, 400):
        advance_arm(m, s, k * H, H, q0 + 0.005)
    assert not s.stopped
    assert np.abs(np.array(s.x) - (q0 + 0.005)).max() < 1e-6


def test_joint_reaching_its_range_while_moving_is_stopped_there():
    """A range narrowed to q_max = 1 on joint 1, a command ending at 1: the tracker's overshoot is cut by the
    braking curve (fault 4), the joint ends at 1 and never passes it."""
    q_max = [1.0, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586]
    m = make_arm("ur5e", {"q_max": q_max, "q0": [0.99, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
                          "halt_on_stop": False})
    q0 = np.array(m.q0)
    rec, _ = _run(m, lambda t: q0 + np.array([min(0.01, 0.5 * t), 0, 0, 0, 0, 0]), 0.5)
    assert rec["q"][:, 0].max() <= 1.0
    assert rec["q"][-1, 0] == pytest.approx(1.0, abs=1e-9)
    assert any(c & FAULT_LIMIT for c in rec["code"])


@pytest.mark.parametrize("arm,shift", [("ur5e", 2.5), ("ur10", 0.0)])
def test_lab_poses_are_the_dh_kinematics_in_the_lab(arm, shift):
    """p_L_tcp = base pose (UR5e on the carriage at s) x models.ur_dh.dh_forward_kinematics x Tz(tcp_offset)."""
    m = make_arm(arm)
    s = initial_state(m)
    s.x = [0.3, -1.1, 1.2, -0.4, 0.8, -0.2]
    out = arm_outputs(m, s, rail_s=shift)
    T = base_pose(m, shift) @ dh_forward_kinematics(as_arm_params(m.kin), np.array(s.x)) @ translation_z(m.tcp_offset)
    assert np.abs(out["p_L_tcp"] - T[:3, 3]).max() < 1e-14
    if arm == "ur5e":
        assert np.abs(out["p_L_tcp"] - arm_outputs(m, s, rail_s=0.0)["p_L_tcp"] - [shift, 0, 0]).max() < 1e-14
    else:
        Tm = T @ np.linalg.inv(translation_z(m.tcp_offset)) @ m.T_F_T
        assert np.abs(out["p_L_mockup"] - Tm[:3, 3]).max() < 1e-14


def test_flange_twist_matches_the_motion():
    m = make_arm("ur10")
    q0 = np.array(m.q0)
    s = initial_state(m)
    h = 0.002
    prev = None
    for k in range(200):
        advance_arm(m, s, k * h, h, q0 + np.array([0.2, -0.1, 0.15, 0.3, 0.1, 0.2]) * k * h)
        out = arm_outputs(m, s)
        if k == 150:
            prev = out
        if k == 151:
            v_fd = (out["p_L_mockup"] - prev["p_L_mockup"]) / h
            assert np.abs(v_fd - 0.5 * (out["v_L_mockup"][:3] + prev["v_L_mockup"][:3])).max() < 1e-5


@pytest.mark.parametrize("params,name", [({"gain": 50.0}, "gain"), ({"lookahead_time": 0.5}, "lookahead_time"),
                                         ({"q0": [7.0, 0, 0, 0, 0, 0]}, "q0"), ({"latency_s": -1.0}, "latency_s"),
                                         ({"alpha": [0.0] * 6}, "alpha")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_arm("ur5e", params)
    assert e.value.parameter == name

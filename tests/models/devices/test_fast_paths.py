"""The device models' float paths give the numbers of their first (numpy / plain-loop) forms: servo bit for bit,
sensors to round-off with the same noise draws, arm outputs to round-off."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.devices import hexe, servo, zed
from models.devices.floats import quat_to_rot, rot_to_quat, unit_quat
from models.devices.rail import advance_rail, initial_state as rail_initial_state, make_rail
from models.devices.ur_arm import advance_arm, arm_outputs, base_pose, initial_state, make_arm
from models.params import InvalidParameter
from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion
from models.ur_ik import flange_kinematics, pose, rigid_point, translation_z, ur_fk


def _servo_run(monkeypatch, integrate, model_fn, commands, h, unlock_at=(), merge=False):
    monkeypatch.setattr(servo, "_integrate", integrate)
    monkeypatch.setattr(servo, "MERGE", merge)
    m = model_fn()
    s = initial_state(m)
    rec = []
    for k, q in enumerate(commands):
        advance_arm(m, s, k * h, h, q, unlock=k in unlock_at)
        rec.append((list(s.x), list(s.v), list(s.acc), s.step_fault, s.limited, s.stopped, s.fault))
    return rec


def _scenarios():
    """(arm model factory, commands, step, unlock steps): smooth tracking, saturating jumps, the range ends, a stop."""
    rng = np.random.default_rng(7)
    out = []
    for arm, h, gain, la in (("ur5e", 0.002, 1000.0, 0.05), ("ur10", 0.008, 300.0, 0.1)):
        def smooth(arm=arm, gain=gain, la=la):
            return make_arm(arm, {"gain": gain, "lookahead_time": la})
        q0 = np.array(smooth().q0)
        t = np.arange(400) * h
        cmds = q0 + 0.3 * np.sin(np.outer(t, [1.0, 1.3, 0.7, 2.0, 1.7, 2.3]))
        out.append((smooth, cmds, h, ()))
        # speed and acceleration limits: large random steps, without halting (rate-limited, saturated tracking)
        def free(arm=arm, gain=gain, la=la):
            return make_arm(arm, {"gain": gain, "lookahead_time": la, "halt_on_stop": False})
        cmds = q0 + np.cumsum(rng.normal(0.0, 0.02, (400, 6)), axis=0)
        out.append((free, cmds, h, ()))
        # towards the range ends (+-2 pi) fast: braking curves, clamps, range limit
        def ends(arm=arm):
            return make_arm(arm, {"halt_on_stop": False, "q0": [6.0, -6.0, 5.5, -5.5, 6.1, -6.1]})
        cmds = np.tile([7.0, -7.0, 7.0, -7.0, 7.0, -7.0], (300, 1))
        out.append((ends, cmds, h, ()))
        # a protective stop (halting), braking to rest, unlock and follow again
        cmds = np.vstack([np.tile(q0, (20, 1)), np.tile(q0 + 0.5, (240, 1)),
                          q0 + 5e-4 * np.outer(np.arange(160), np.ones(6))])
        out.append((smooth, cmds, h, (260, 261, 262)))
    return out


@pytest.mark.parametrize("case", range(8))
def test_servo_fast_integration_is_the_plain_loop_bit_for_bit(monkeypatch, case):
    model_fn, cmds, h, unlock = _scenarios()[case]
    fast = _servo_run(monkeypatch, servo._integrate, model_fn, cmds, h, unlock)
    ref = _servo_run(monkeypatch, servo._integrate_reference, model_fn, cmds, h, unlock)
    assert fast == ref
    flags = [r[3] for r in fast]
    if case in (1, 5):
        assert any(r[4] for r in fast)  # the limits were active
    if case in (2, 6):
        assert any(f & servo.FAULT_LIMIT for f in flags)
    if case in (3, 7):  # stopped, unlocked at rest, following again
        assert any(r[5] for r in fast) and not fast[-1][5] and fast[-1][0] != fast[259][0]


@pytest.mark.parametrize("case", range(8))
def test_merged_sub_steps_equal_the_plain_ones_to_round_off(monkeypatch, case):
    """Runs of sub-steps certified free of limits, taken as one step (servo.MERGE): every flag the same, positions
    and speeds to round-off, the acceleration (over the last sub-step, 0.5 ms) to round-off / 0.5 ms."""
    model_fn, cmds, h, unlock = _scenarios()[case]
    merged = _servo_run(monkeypatch, servo._integrate, model_fn, cmds, h, unlock, merge=True)
    plain = _servo_run(monkeypatch, servo._integrate_reference, model_fn, cmds, h, unlock)
    assert [r[3:] for r in merged] == [r[3:] for r in plain]
    for (x, v, a, *_), (x0, v0, a0, *_) in zip(merged, plain):
        assert np.abs(np.subtract(x, x0)).max() < 1e-13
        assert np.abs(np.subtract(v, v0)).max() < 1e-12
        assert np.abs(np.subtract(a, a0)).max() < 1e-10


def test_merging_takes_the_long_runs(monkeypatch):
    """The UR10 step (8 ms, 16 sub-steps of 0.5 ms) tracking smoothly is two integrations, not 16."""
    calls = []
    plain = servo._integrate
    monkeypatch.setattr(servo, "_integrate", lambda p, s, a, b: calls.append(b - a) or plain(p, s, a, b))
    m = make_arm("ur10")
    s = initial_state(m)
    q0 = np.array(m.q0)
    for k in range(50):
        advance_arm(m, s, k * 0.008, 0.008, q0 + 0.01 * math.sin(0.1 * k))
    assert len(calls) <= 2 * 50 + 4 and not s.limited


def test_rail_fast_integration_is_the_plain_loop_bit_for_bit(monkeypatch):
    def run(integrate):
        monkeypatch.setattr(servo, "_integrate", integrate)
        monkeypatch.setattr(servo, "MERGE", False)
        m = make_rail({"s0": 0.2})
        s = rail_initial_state(m)
        out = []
        for k in range(1500):
            cmd = 5.9 if k < 700 else (0.0 if k < 1200 else 0.1 + 1e-3 * k)
            advance_rail(m, s, k * 0.002, 0.002, cmd)
            out.append((s.x[0], s.v[0], s.acc[0], s.step_fault, s.limited))
        return out

    assert run(servo._integrate) == run(servo._integrate_reference)


def _arm_outputs_numpy(model, state, rail_s, rail_ds, rail_dds):
    """arm_outputs as first written, on numpy 4x4 poses."""
    q, dq, ddq = state.x, state.v, state.acc
    T_B = base_pose(model, rail_s)
    R_LB = T_B[:3, :3]
    (o, xs, zs), v, a, w, dw = flange_kinematics(model.kin, q, dq, ddq)
    x6, z6 = np.array(xs[6]), np.array(zs[6])
    T_BF = pose(np.column_stack((x6, np.cross(z6, x6), z6)), o[6])
    T_F = T_B @ T_BF
    out = {}
    base_v = np.array([rail_ds, 0.0, 0.0]) if model.on_rail else np.zeros(3)
    base_a = np.array([rail_dds, 0.0, 0.0]) if model.on_rail else np.zeros(3)
    w_L, dw_L = R_LB @ np.array(w), R_LB @ np.array(dw)
    frames = [("flange", np.eye(4)), ("tcp", translation_z(model.tcp_offset))]
    if model.T_F_T is not None:
        frames += [("mockup", model.T_F_T), ("fixture", model.T_F_T @ model.T_T_G)]
    for prefix, T_F_X in frames:
        T_L_X = T_F @ T_F_X
        vp, ap = rigid_point(v, a, w, dw, T_BF[:3, :3] @ T_F_X[:3, 3])
        out[f"p_L_{prefix}"] = T_L_X[:3, 3].copy()
        out[f"quat_L_{prefix}"] = rotation_to_quaternion(T_L_X[:3, :3])
        out[f"v_L_{prefix}"] = np.concatenate((R_LB @ np.array(vp) + base_v, w_L))
        out[f"a_L_{prefix}"] = np.concatenate((R_LB @ np.array(ap) + base_a, dw_L))
    return out


@pytest.mark.parametrize("arm", ["ur5e", "ur10"])
def test_arm_outputs_on_floats_equal_the_numpy_form(arm):
    m = make_arm(arm)
    s = initial_state(m)
    rng = np.random.default_rng(3)
    for _ in range(50):
        s.x = rng.uniform(-3.0, 3.0, 6).tolist()
        s.v = rng.uniform(-1.0, 1.0, 6).tolist()
        s.acc = rng.uniform(-5.0, 5.0, 6).tolist()
        rail = rng.uniform(0.0, 6.0), rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0)
        got = arm_outputs(m, s, *rail)
        want = _arm_outputs_numpy(m, s, *rail)
        for k, v in want.items():
            assert np.abs(got[k] - v).max() < 1e-14, k
        assert np.array_equal(got["q"], s.x) and np.array_equal(got["ddq"], s.acc)
    T = base_pose(m, 1.5) @ ur_fk(m.kin, s.x)
    assert np.abs(arm_outputs(m, s, 1.5)["p_L_flange"] - T[:3, 3]).max() < 1e-14


def test_float_rotation_helpers_equal_rigid_body():
    rng = np.random.default_rng(11)
    for _ in range(200):
        q = rng.normal(size=4)
        qn = np.array(unit_quat("q", q))
        assert np.abs(qn - q / np.linalg.norm(q)).max() < 1e-15
        R = np.array(quat_to_rot(qn))
        assert np.abs(R - quaternion_to_rotation(qn)).max() < 1e-15
        assert np.abs(np.array(rot_to_quat(tuple(map(tuple, R)))) - rotation_to_quaternion(R)).max() < 1e-15
    for R in (np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        assert np.array_equal(np.array(rot_to_quat(tuple(map(tuple, R)))), rotation_to_quaternion(R))
    with pytest.raises(InvalidParameter):
        unit_quat("quat_x", [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameter):
        unit_quat("quat_x", [math.nan, 0.0, 0.0, 1.0])


def _motion(k: int):
    t = 0.002 * k
    q = np.array([0.1 * math.sin(t), 0.2, -0.1 * math.cos(2 * t), 0.95])
    v = np.array([0.01 * math.sin(3 * t), 0.02, -0.01, 0.1 * math.cos(t), -0.05, 0.02])
    a = np.array([0.1, -0.05 * math.sin(t), 0.02, 0.3, 0.1 * math.cos(5 * t), -0.2])
    return q / np.linalg.norm(q), v, a


def test_hexe_float_path_equals_the_numpy_form_with_the_same_noise():
    m = hexe.make_hexe()
    fast, ref = hexe.initial_state(m), hexe.initial_state(m)
    for k in range(3000):  # 6 s: the tare (first tare_time_s) and after
        w = np.array([5.0 * math.sin(0.01 * k), 2.0, -3.0 + math.cos(0.02 * k), 0.2, -0.1, 0.05 * math.sin(0.03 * k)])
        q, v, a = _motion(k)
        h = 0.002 if k % 7 else 0.005  # some steps take several samples
        hexe.advance_hexe(m, fast, k * 0.002, h, w, q, v, a)
        hexe._advance_hexe_reference(m, ref, k * 0.002, h, w, q, v, a)
        for key in ("y", "out", "comp", "tare_sum", "tare_offset"):
            assert np.abs(getattr(fast, key) - getattr(ref, key)).max() < 1e-13, key
        assert (fast.k_next, fast.tare_n, fast.overload, fast.saturated_axes) == \
            (ref.k_next, ref.tare_n, ref.overload, ref.saturated_axes)
        got = dict(hexe.hexe_values(m, fast))
        for key, want in hexe.hexe_outputs(m, ref).items():
            assert np.abs(np.asarray(got[key], float) - np.asarray(want, float)).max() < 1e-13, key
    assert fast.rng.bit_generator.state == ref.rng.bit_generator.state
    # saturation: a load beyond the ranges
    hexe.advance_hexe(m, fast, 6.0, 0.002, [500.0, 0, 0, 0, 0, 20.0], *_motion(0))
    hexe._advance_hexe_reference(m, ref, 6.0, 0.002, [500.0, 0, 0, 0, 0, 20.0], *_motion(0))
    assert fast.overload and (fast.saturated_axes, fast.out.tolist()) == (ref.saturated_axes, ref.out.tolist())


def test_zed_float_path_equals_the_numpy_form_with_the_same_noise():
    m = zed.make_zed()
    fast, ref = zed.initial_state(m), zed.initial_state(m)
    for k in range(2000):
        q, v, a = _motion(k)
        p = np.array([3.0 + 0.01 * k * 0.002, 0.5, 1.0])
        zed.advance_zed(m, fast, k * 0.002, 0.002, p, q, v, a)
        zed._advance_zed_reference(m, ref, k * 0.002, 0.002, p, q, v, a)
        for key in ("b_g", "b_a", "gyro", "accel", "p_est", "quat_est"):
            assert np.abs(getattr(fast, key) - getattr(ref, key)).max() < 1e-13, key
        assert (fast.k_imu, fast.k_img, fast.imu_saturated, fast.pose_valid, fast.t_capture) == \
            (ref.k_imu, ref.k_img, ref.imu_saturated, ref.pose_valid, ref.t_capture)
        got = dict(zed.zed_values(m, fast, (k + 1) * 0.002))
        for key, want in zed.zed_outputs(m, ref, (k + 1) * 0.002).items():
            assert np.abs(np.asarray(got[key], float) - np.asarray(want, float)).max() < 1e-13, key
    assert fast.rng.bit_generator.state == ref.rng.bit_generator.state


@pytest.mark.parametrize("arm", ["ur5e", "ur10"])
def test_ur_ik_nearest_is_nearest_solution_of_ur_ik(arm):
    """The lab mapping's pruned IK (models.ur_ik.ur_ik_nearest) returns the very floats and branch of
    nearest_solution(ur_ik(...)): references near one branch (the streamed case), far from all, narrow joint ranges
    (branches out of range), weights, the wrist singularity and unreachable poses."""
    from models.ur_ik import lab_arm, nearest_solution, ur_ik, ur_ik_nearest

    k = lab_arm(arm)
    rng = np.random.default_rng(5)
    lo_hi = [(k.q_min, k.q_max), ((-math.pi,) * 6, (math.pi,) * 6), ((-1.0, -3.0, -2.5, -3.0, -0.5, -4.0),
                                                                     (2.5, 0.5, 0.0, 3.0, 2.0, 1.0))]
    found = 0
    for n in range(1500):
        q = rng.uniform(-math.pi, math.pi, 6)
        if n % 10 == 0:
            q[4] = 0.0  # wrist singularity: theta6 from q6_singular
        T = ur_fk(k, q)
        if n % 25 == 0:
            T[:3, 3] *= 5.0  # out of reach
        ref = q + rng.normal(0.0, 1e-3 if n % 2 else 1.5, 6)
        lo, hi = lo_hi[n % 3]
        w = (1.0,) * 6 if n % 4 else tuple(rng.uniform(0.1, 3.0, 6))
        q6s = float(ref[5])
        want = nearest_solution(ur_ik(k, T, q6s), ref, lo, hi, w)
        got = ur_ik_nearest(k, T, ref, lo, hi, w, q6s)
        assert got == want, n
        found += want[0] is not None
    assert found > 800


def _sunlamp_outputs_numpy(model, s_H, shadow, quat_H_T, p_L_mockup, quat_L_mockup):
    """sunlamp_outputs as first written, on numpy vectors."""
    from models.devices.sunlamp import _nearest_distance, feasible_distances, lamp_orientation, \
        nearest_admissible_direction
    from models.params import unit_quaternion

    s_H = np.asarray(s_H, float)
    ns = float(np.linalg.norm(s_H))
    R_H_T = quaternion_to_rotation(unit_quaternion("quat_H_T", quat_H_T))
    R_L_M = quaternion_to_rotation(unit_quaternion("quat_L_mockup", quat_L_mockup))
    p_m = np.asarray(p_L_mockup, float)
    s_L = R_L_M @ (R_H_T.T @ (s_H / ns))
    intervals = feasible_distances(model, p_m, s_L)
    if intervals:
        D = _nearest_distance(model, intervals)
        p_lamp, err = p_m + D * s_L, 0.0
    else:
        d, D, err = nearest_admissible_direction(model, p_m, s_L)
        p_lamp = p_m + D * d
    lit = min(1.0, max(0.0, 1.0 - shadow))
    return {"p_L_lamp": p_lamp, "quat_L_lamp": lamp_orientation(p_m - p_lamp), "s_L": s_L,
            "intensity": lit * min(1.0, (D / model.d_full) ** 2), "achievable": bool(intervals),
            "direction_error": err, "lamp_distance": D}


def test_sunlamp_float_path_equals_the_numpy_form():
    from models.devices.sunlamp import make_sunlamp, sunlamp_outputs

    m = make_sunlamp()
    rng = np.random.default_rng(9)
    seen = set()
    for k in range(300):
        s_H = rng.normal(size=3)
        if k % 50 == 0:
            s_H = np.array([0.0, 0.0, 1.0 if k % 100 else -1.0])  # straight up or down: the vertical-axis branch
        q_T, q_M = rng.normal(size=4), rng.normal(size=4) if k % 3 else np.array([0.0, 0.0, 0.0, 1.0])
        p_m = np.array([3.0, 0.82, 1.0]) + rng.normal(0.0, 0.1, 3)
        shadow = float(rng.uniform(-0.2, 1.2))
        got = sunlamp_outputs(m, s_H, shadow, q_T, p_m, q_M)
        want = _sunlamp_outputs_numpy(m, s_H, shadow, q_T, p_m, q_M)
        assert got["achievable"] == want["achievable"]
        seen.add(got["achievable"])
        for key, v in want.items():
            assert np.abs(np.asarray(got[key], float) - np.asarray(v, float)).max() < 1e-13, key
    assert seen == {True, False}


def test_lamp_orientation_on_floats():
    from models.devices.sunlamp import _lamp_quat_f, lamp_orientation

    rng = np.random.default_rng(4)
    axes = list(rng.normal(size=(100, 3))) + [np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, 0.5]),
                                              np.array([1e-12, 0.0, -1.0])]
    for a in axes:
        assert np.abs(np.array(_lamp_quat_f(tuple(a))) - lamp_orientation(a)).max() < 1e-15


def test_lab_mapping_pose_of_is_the_numpy_pose_bit_for_bit():
    """models.hybrid._pose_of (the lab mapping's 6 input poses per call) equals pose(quaternion_to_rotation(
    unit_quaternion(...)), p) exactly, views into a flat array included, and refuses what unit_quaternion refuses."""
    from models.hybrid import _pose_of
    from models.params import unit_quaternion

    rng = np.random.default_rng(1)
    flat = rng.normal(size=4000)
    for k in range(0, 3990, 7):
        q, p = flat[k:k + 4] * rng.uniform(0.3, 3.0), flat[k + 4:k + 7]
        assert np.array_equal(_pose_of(p, q, "q"), pose(quaternion_to_rotation(unit_quaternion("q", q)), p))
        assert np.array_equal(_pose_of(p, flat[k:k + 4], "q"),
                              pose(quaternion_to_rotation(unit_quaternion("q", flat[k:k + 4])), p))
    for bad in ([0.0, 0.0, 0.0, 0.0], [math.nan, 0.0, 0.0, 1.0], [1.0, 2.0, 3.0], [math.inf, 0.0, 0.0, 1.0]):
        with pytest.raises(InvalidParameter) as e:
            _pose_of([0.0, 0.0, 0.0], bad, "quat_x")
        assert e.value.parameter == "quat_x"


@pytest.mark.parametrize("arm", ["ur5e", "ur10"])
def test_flange_kinematics_written_out_is_the_loop_bit_for_bit(arm):
    from models.ur_ik import _flange_kinematics_reference, lab_arm

    k = lab_arm(arm)
    rng = np.random.default_rng(8)
    for q, dq, ddq in zip(rng.uniform(-7.0, 7.0, (500, 6)).tolist(), rng.normal(size=(500, 6)).tolist(),
                          rng.normal(size=(500, 6)).tolist()):
        assert flange_kinematics(k, q, dq, ddq) == _flange_kinematics_reference(k, q, dq, ddq)

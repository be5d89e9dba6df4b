"""Lab mapping: round trip to 1e-9, workspace violations by arm, speed limits, rail redundancy, wrenches."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.hybrid import (MASK, RAIL, UR5E, UR10, LabMappingState, arm_cost, lab_poses, lab_to_sim,
                           make_lab_mapping, sim_to_lab, travel_cost, ur5e_base)
from models.devices.d415 import rotation_exp
from models.params import InvalidParameter, load_parameter_set
from models.rigid_body import quaternion_to_rotation, rotation_to_quaternion
from models.target import load_fixtures
from models.ur_ik import inverse, nearest_solution, pose, translation_z, ur_ik

H = 0.002
# the capture scenario (master/scripts/capture.py): target 0.45 m ahead (x_B) and 1.3 m above (z_B) the base, axes
# of B, grasped at its bottom fixture (id 3, normal -z_T): the TCP comes from below, pointing up
FIX = load_fixtures(load_parameter_set("target_3u.json"))[3]
T_T_G = pose(quaternion_to_rotation(FIX.quat_T_G), FIX.p_T_G)
T_B_T0 = pose(np.eye(3), [0.45, 0.0, 1.3])


def _grasp_approach(T_B_G, back=0.15):
    """The TCP `back` out along the fixture normal z_G, z_E = -z_G, x_E = x_G (aligned for the grasp)."""
    R = T_B_G[:3, :3]
    return pose(np.column_stack((R[:, 0], -R[:, 1], -R[:, 2])), T_B_G[:3, 3] + back * R[:, 2])


def _inputs(T_H_B, T_B_E, T_B_G):
    T_H_G = T_H_B @ T_B_G
    q = rotation_to_quaternion
    return (T_B_E[:3, 3], q(T_B_E[:3, :3]), T_H_B[:3, 3], q(T_H_B[:3, :3]), T_H_G[:3, 3], q(T_H_G[:3, :3]))


def _scene(rng):
    """A random chaser base in H; the target within +-0.4 rad and +-0.15 m of the capture pose in B; the TCP 0.05 to
    0.45 m out from the fixture, within +-0.4 rad and +-0.15 m of the grasp approach."""
    T_H_B = pose(rotation_exp(rng.normal(0, 1.0, 3)), rng.normal(0, 5.0, 3))
    T_B_T = T_B_T0 @ pose(rotation_exp(rng.uniform(-0.4, 0.4, 3)), rng.uniform(-0.15, 0.15, 3))
    T_B_G = T_B_T @ T_T_G
    T_B_E = _grasp_approach(T_B_G, 0.05 + 0.4 * rng.random()) @ pose(rotation_exp(rng.uniform(-0.4, 0.4, 3)),
                                                                    rng.uniform(-0.15, 0.15, 3))
    return T_H_B, T_B_E, T_B_G


def _rel_error(A, B):
    return float(np.abs(A - B).max())


def test_round_trip_sim_to_lab_to_sim_is_exact():
    """200 random grasp approaches, each from a fresh start: where the lab can take the pose (at least 90 % of them;
    the rest is flagged), the lab TCP -> fixture pose from the commanded joints and rail (forward kinematics)
    equals the simulated E -> G to 1e-9, and lab_to_sim gives back p_E_G, p_H_G, p_B_E, p_B_G."""
    m = make_lab_mapping()
    rng = np.random.default_rng(3)
    worst, flagged = 0.0, 0
    for _ in range(200):
        T_H_B, T_B_E, T_B_G = _scene(rng)
        st = LabMappingState()
        r = sim_to_lab(m, st, H, *_inputs(T_H_B, T_B_E, T_B_G))
        if r.violation_mask:
            assert r.workspace_violation in (UR5E, UR10, RAIL)
            flagged += 1
            continue
        T_L_E, T_L_G = lab_poses(m, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd)
        worst = max(worst, _rel_error(inverse(T_L_E) @ T_L_G, inverse(T_B_E) @ T_B_G))
        out = lab_to_sim(m, st, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd, np.zeros(6), *_inputs(T_H_B, T_B_E, T_B_G))
        T_E_G = inverse(T_B_E) @ T_B_G
        assert np.abs(out["p_E_G_meas"] - T_E_G[:3, 3]).max() < 1e-9
        assert np.abs(quaternion_to_rotation(out["quat_E_G_meas"]) - T_E_G[:3, :3]).max() < 1e-9
        assert np.abs(out["p_H_G_meas"] - (T_H_B @ T_B_G)[:3, 3]).max() < 1e-9
        assert np.abs(out["p_B_E_meas"] - T_B_E[:3, 3]).max() < 1e-9
        assert np.abs(out["p_B_G_meas"] - T_B_G[:3, 3]).max() < 1e-9
        assert out["rel_pos_error"] < 1e-9 and out["rel_rot_error"] < 1e-9
        assert m.rail_margin <= r.rail_s_cmd <= m.rail_length - m.rail_margin
    assert worst < 1e-9
    assert flagged <= 20


def test_streamed_trajectory_is_exact_and_within_every_speed_limit():
    """2 s at 500 Hz: the target tumbles (0.12 rad/s), the TCP closes in from 0.3 m to 0.1 m while the chaser base
    turns; every command reproduces the relative pose to 1e-9, joint steps stay within 0.95 dq_max h, the rail
    within 0.95 m/s and 0.95 x 2 m/s^2."""
    m = make_lab_mapping()
    st = LabMappingState()
    w = np.array([0.1, -0.03, 0.06])
    prev = None
    v_prev = 0.0
    for k in range(1000):
        t = k * H
        T_H_B = pose(rotation_exp(np.array([0.0, 0.0, 0.02 * t])), [0.01 * t, 0.0, 0.0])
        T_B_G = T_B_T0 @ pose(rotation_exp(w * t), [0.0, 0.0, 0.0]) @ T_T_G
        T_B_E = _grasp_approach(T_B_G, 0.3 - 0.1 * t)
        r = sim_to_lab(m, st, H, *_inputs(T_H_B, T_B_E, T_B_G))
        assert r.workspace_violation == 0, (k, r.violation_mask)
        T_L_E, T_L_G = lab_poses(m, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd)
        assert _rel_error(inverse(T_L_E) @ T_L_G, inverse(T_B_E) @ T_B_G) < 1e-9
        cur = (np.array(r.q_ur5e_cmd), np.array(r.q_ur10_cmd), r.rail_s_cmd)
        if prev is not None:
            assert np.all(np.abs(cur[0] - prev[0]) <= 0.95 * np.array(m.ur5e.dq_max) * H + 1e-12)
            assert np.all(np.abs(cur[1] - prev[1]) <= 0.95 * np.array(m.ur10.dq_max) * H + 1e-12)
            v = (cur[2] - prev[2]) / H
            assert abs(v) <= 0.95 + 1e-9
            assert abs(v - v_prev) <= 0.95 * 2.0 * H + 1e-9
            v_prev = v
        prev = cur


def test_rail_redundancy_moves_the_carriage_to_a_better_configuration():
    """Started 0.4 m off for a static scene, the rail drifts (within its limits) to the cost minimum that the start
    search finds on its own; the UR5e cost falls and the commands stay exact."""
    scene = _inputs(pose(np.eye(3), np.zeros(3)), _grasp_approach(T_B_T0 @ T_T_G), T_B_T0 @ T_T_G)
    free = make_lab_mapping()
    st_free = LabMappingState()
    best = sim_to_lab(free, st_free, H, *scene).rail_s_cmd
    s0 = round(best - 0.4, 2)
    m = make_lab_mapping({"rail_s0": s0})
    st = LabMappingState()
    r0 = sim_to_lab(m, st, H, *scene)
    assert r0.rail_s_cmd == s0 and r0.workspace_violation == 0
    j0 = arm_cost(m, m.ur5e, r0.q_ur5e_cmd) + travel_cost(m, s0)
    for _ in range(5000):
        r = sim_to_lab(m, st, H, *scene)
        assert r.workspace_violation == 0
    j1 = arm_cost(m, m.ur5e, r.q_ur5e_cmd) + travel_cost(m, r.rail_s_cmd)
    assert j1 < j0
    assert abs(st.v) < 1e-3
    # the carriage rests at the minimum of the cost along the rail for the branch it follows (1 cm grid)
    T_L_F5 = r.T_L_E @ translation_z(-m.tcp5)
    grid = np.arange(r.rail_s_cmd - 0.3, r.rail_s_cmd + 0.3, 0.01)
    costs = []
    for x in grid:
        q, _ = nearest_solution(ur_ik(m.ur5e, inverse(ur5e_base(m, x)) @ T_L_F5), r.q_ur5e_cmd, m.ur5e.q_min,
                                m.ur5e.q_max)
        costs.append(arm_cost(m, m.ur5e, q) + travel_cost(m, x) if q is not None else math.inf)
    assert abs(grid[int(np.argmin(costs))] - r.rail_s_cmd) <= 0.01
    assert j1 <= min(costs) + 1e-9
    assert best is not None
    T_L_E, T_L_G = lab_poses(m, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd)
    T_B_E = pose(quaternion_to_rotation(scene[1]), scene[0])
    assert _rel_error(inverse(T_L_E) @ T_L_G, inverse(T_B_E) @ (T_B_T0 @ T_T_G)) < 1e-9


def _started(m, scene):
    st = LabMappingState()
    r = sim_to_lab(m, st, H, *scene)
    assert r.workspace_violation == 0
    return st, r


def test_target_out_of_the_ur10_reach_flags_the_ur10_and_holds_its_command():
    m = make_lab_mapping()
    T_B_G = T_B_T0 @ T_T_G
    T_B_E = _grasp_approach(T_B_G)
    st, r0 = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    # the fixture turned 90 deg about y_B, in place: the held end of the mock-up, and the UR10 flange 0.53 m beyond
    # the fixture, now point towards the rail (x_B = -y_L), 1.6 m from the UR10 base; the TCP is where it was
    turned = pose(rotation_exp(np.array([0.0, math.pi / 2, 0.0])) @ T_B_G[:3, :3], T_B_G[:3, 3])
    r = sim_to_lab(m, st, H, *_inputs(np.eye(4), T_B_E, turned))
    assert r.workspace_violation == UR10 and r.violation_mask == MASK[UR10]
    assert r.q_ur10_cmd == r0.q_ur10_cmd


def test_tcp_out_of_the_ur5e_reach_flags_the_ur5e():
    """With the fixture held at the anchor (weights 0, so that the UR10 is untouched), a TCP 1.6 m further from the
    rail axis than the fixture is beyond the UR5e's reach from anywhere on the rail."""
    m = make_lab_mapping({"anchor_weight": [0.0, 0.0, 0.0]})
    T_B_G = T_B_T0 @ T_T_G
    T_B_E = _grasp_approach(T_B_G)
    st, r0 = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    away = pose(np.eye(3), [-1.6, 0.0, 0.0]) @ T_B_E  # 1.6 m further from the rail axis (+y_L): beyond the reach
    r = sim_to_lab(m, st, H, *_inputs(np.eye(4), away, T_B_G))
    assert r.workspace_violation == UR5E and r.violation_mask == MASK[UR5E]
    assert r.q_ur5e_cmd == r0.q_ur5e_cmd
    fresh = sim_to_lab(m, LabMappingState(), H, *_inputs(np.eye(4), away, T_B_G))
    assert fresh.workspace_violation == UR5E


def test_separation_beyond_the_rail_travel_flags_the_rail():
    """The TCP 4.5 m behind the fixture along y_B (= x_L): the UR5e could take it from a carriage at x = -1.5 m,
    beyond the travel; and a TCP that jumps 2 m along the rail in one step outruns the rail (the UR5e cannot
    take it from where the carriage is)."""
    m = make_lab_mapping()
    T_B_G = T_B_T0 @ T_T_G
    T_B_E = _grasp_approach(T_B_G)
    behind = pose(np.eye(3), [0.0, -4.5, 0.0]) @ T_B_E
    fresh = sim_to_lab(m, LabMappingState(), H, *_inputs(np.eye(4), behind, T_B_G))
    assert fresh.workspace_violation == RAIL and fresh.violation_mask == MASK[RAIL]
    st, r0 = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    jump = pose(np.eye(3), [0.0, 2.0, 0.0]) @ T_B_E
    r = sim_to_lab(m, st, H, *_inputs(np.eye(4), jump, T_B_G))
    assert r.workspace_violation == RAIL
    assert abs(r.rail_s_cmd - r0.rail_s_cmd) <= 0.95 * 2.0 * H * H + 1e-12  # the rail only starts to accelerate


def test_too_fast_motion_is_rate_limited_and_flagged():
    m = make_lab_mapping()
    T_B_G = T_B_T0 @ T_T_G
    T_B_E = _grasp_approach(T_B_G)
    st, r0 = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    turned = T_B_E @ pose(rotation_exp(np.array([0.0, 0.0, 0.3])), [0.0, 0.0, 0.0])  # 0.3 rad about the tool axis
    r = sim_to_lab(m, st, H, *_inputs(np.eye(4), turned, T_B_G))
    assert r.workspace_violation == UR5E
    dq = np.abs(np.array(r.q_ur5e_cmd) - np.array(r0.q_ur5e_cmd))
    assert dq.max() == pytest.approx(0.95 * math.pi * H, rel=1e-12)
    # the target tumbling too fast for the UR10 (wrist 180 deg/s): flagged as UR10
    spun = T_B_G @ pose(rotation_exp(np.array([0.0, 0.0, 0.5])), [0.0, 0.0, 0.0])
    st, _ = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    r = sim_to_lab(m, st, H, *_inputs(np.eye(4), T_B_E, spun))
    assert r.violation_mask & MASK[UR10]


def test_measured_wrench_goes_to_the_chaser_tcp_and_opposite_to_the_target():
    """wrench_E = R_H_E [f, tau] (about E, in H); wrench_T = -f and the opposite moment moved to G: forces and
    moments about the H origin balance to 1e-12."""
    m = make_lab_mapping()
    rng = np.random.default_rng(9)
    T_H_B, T_B_E, T_B_G = _scene(rng)
    st = LabMappingState()
    r = sim_to_lab(m, st, H, *_inputs(T_H_B, T_B_E, T_B_G))
    w_tcp = np.array([3.0, -1.0, 12.0, 0.2, -0.4, 0.1])
    out = lab_to_sim(m, st, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd, w_tcp, *_inputs(T_H_B, T_B_E, T_B_G))
    T_H_E = T_H_B @ T_B_E
    R = T_H_E[:3, :3]
    wE, wT = out["wrench_E_meas"], out["wrench_T_meas"]
    assert np.abs(wE - np.concatenate((R @ w_tcp[:3], R @ w_tcp[3:]))).max() < 1e-12
    p_E, p_G = T_H_E[:3, 3], out["p_H_G_meas"]
    assert np.abs(wE[:3] + wT[:3]).max() < 1e-12
    assert np.abs(np.cross(p_E, wE[:3]) + wE[3:] + np.cross(p_G, wT[:3]) + wT[3:]).max() < 1e-9


def test_measured_joints_off_the_commands_give_the_measured_pose():
    """Lab to sim uses the measurement: a 1 mm rail offset shows up as 1 mm along x_L in the relative pose."""
    m = make_lab_mapping()
    T_B_G = T_B_T0 @ T_T_G
    T_B_E = _grasp_approach(T_B_G)
    st, r = _started(m, _inputs(np.eye(4), T_B_E, T_B_G))
    out = lab_to_sim(m, st, r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd + 0.001, np.zeros(6),
                     *_inputs(np.eye(4), T_B_E, T_B_G))
    assert out["rel_pos_error"] == pytest.approx(0.001, abs=1e-12)
    # x_L is y_B: the TCP appears 1 mm further along y_B
    assert np.abs(out["p_B_E_meas"] - T_B_E[:3, 3] - [0.0, 0.001, 0.0]).max() < 1e-12


@pytest.mark.parametrize("params,name", [({"fixture": 7}, "fixture"), ({"speed_margin": 1.5}, "speed_margin"),
                                         ({"rail_s0": 5.99}, "rail_s0"), ({"ur10_alpha": [0.0] * 6}, "ur10_alpha"),
                                         ({"start_grid": 1}, "start_grid")])
def test_bad_parameters_are_refused(params, name):
    with pytest.raises(InvalidParameter) as e:
        make_lab_mapping(params)
    assert e.value.parameter == name


def test_wrench_below_the_sensor_noise_floor_is_not_passed_on():
    """Forces under force_deadband and torques under torque_deadband give zero; above, they pass unchanged."""
    m = make_lab_mapping()
    rng = np.random.default_rng(9)
    T_H_B, T_B_E, T_B_G = _scene(rng)
    st = LabMappingState()
    r = sim_to_lab(m, st, H, *_inputs(T_H_B, T_B_E, T_B_G))
    args = (r.q_ur5e_cmd, r.q_ur10_cmd, r.rail_s_cmd)
    small = np.array([0.5 * m.force_deadband, 0.0, 0.0, 0.0, 0.0, 0.5 * m.torque_deadband])
    out = lab_to_sim(m, st, *args, small, *_inputs(T_H_B, T_B_E, T_B_G))
    assert not np.any(out["wrench_E_meas"]) and not np.any(out["wrench_T_meas"])
    big = np.array([2.0 * m.force_deadband, 0.0, 0.0, 0.0, 0.0, 0.5 * m.torque_deadband])
    out = lab_to_sim(m, st, *args, big, *_inputs(T_H_B, T_B_E, T_B_G))
    assert np.linalg.norm(out["wrench_E_meas"][:3]) == pytest.approx(2.0 * m.force_deadband, rel=1e-12)
    assert not np.any(out["wrench_E_meas"][3:])
    assert m.force_deadband >= 5 * 0.15 and m.torque_deadband >= 5 * 0.002  # 5 sigma of the Hex-E noise

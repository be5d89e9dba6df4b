"""The capture controller's pieces: CasADi prediction model vs pinocchio, MPC constraints, supervisor aborts."""
from __future__ import annotations

import numpy as np
import pytest

from models.chaser_model import build_model
from models.control import phases as ph
from models.control.controller import CaptureController, Measurements, load_controller_params
from models.control.mpc import ArmMPC, ArmMPCParams, BaseMPC, BaseMPCParams
from models.control.prediction import build_prediction_model, pinocchio_reference
from models.control.qp import OK
from models.params import InvalidParameter


@pytest.fixture(scope="module")
def cm():
    return build_model()


@pytest.fixture(scope="module")
def pm(cm):
    return build_prediction_model(cm)


def test_prediction_model_matches_pinocchio(cm, pm):
    """Mass matrix (base + arm block), generalized Jacobian, TCP pose and COM agree to 1e-9 on random joints."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        ref = pinocchio_reference(cm, q)
        assert np.abs(np.array(pm.mass_matrix(q)) - ref["H"]).max() < 1e-9
        assert np.abs(np.array(pm.gjm(q)) - ref["gjm"]).max() < 1e-9
        p_E, R_E, r_c = (np.array(x) for x in pm.kinematics(q)[:3])
        assert np.abs(p_E.ravel() - ref["p_E"]).max() < 1e-9
        assert np.abs(R_E - ref["R_E"]).max() < 1e-9
        assert np.abs(r_c.ravel() - ref["r_c"]).max() < 1e-9


def test_rotation_floating_maps_are_consistent(cm, pm):
    """J_rf = d(p_E - r_c)/dq, M_eff = H_mm - J_P^T J_P / M, A_L from the same blocks (finite differences / algebra)."""
    q = np.array([0.3, -1.9, 1.7, -0.5, -1.2, 0.4])
    p_E, R_E, r_c, J_E, J_rf, M_eff, A_L, I_c = (np.array(x) for x in pm.kinematics(q)[:8])
    eps = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        a, b = pm.kinematics(q + dq), pm.kinematics(q - dq)
        fd = ((np.array(a[0]) - np.array(a[2])) - (np.array(b[0]) - np.array(b[2]))).ravel() / (2 * eps)
        assert np.abs(fd - J_rf[0:3, i]).max() < 1e-8
    H = np.array(pm.mass_matrix(q))
    M = pm.total_mass
    assert np.abs(M_eff - (H[6:, 6:] - H[0:3, 6:].T @ H[0:3, 6:] / M)).max() < 1e-9
    assert np.all(np.linalg.eigvalsh(M_eff) > 0)


def _arm_params(**kw):
    p = load_controller_params()
    base = dict(horizon=p.mpc_horizon, dt=p.mpc_dt, w_pos=p.w_pos, w_att=p.w_att, w_vel=p.w_vel, w_acc=p.w_acc,
                q_min=p.arm_q_min, q_max=p.arm_q_max, dq_max=p.arm_dq_max, ddq_max=p.arm_ddq_max,
                tau_max=p.arm_tau_max, tau_margin=p.tau_margin, react_max=0.6)
    base.update(kw)
    return ArmMPCParams(**base)


def test_arm_mpc_plans_respect_every_constraint(pm):
    """Far targets push the plan into its bounds: joint speed, acceleration, torque and reaction rows all hold."""
    rng = np.random.default_rng(3)
    mpc = ArmMPC(_arm_params())
    N = mpc.p.horizon
    for trial in range(15):
        q0 = rng.uniform(-2.0, 2.0, 6)
        dq0 = rng.uniform(-0.3, 0.3, 6)
        p_E, R_E, r_c, J_E, J_rf, M_eff, A_L, I_c = (np.array(x) for x in pm.kinematics(q0)[:8])
        p_des = np.tile(p_E.ravel() + rng.normal(0, 0.4, 3), (N, 1))
        phi = np.tile(rng.normal(0, 0.5, 3), (N, 1))
        plan = mpc.solve(q0, dq0, p_E.ravel(), J_rf[0:3], J_rf[3:6], J_rf, M_eff, A_L, p_des, phi, np.zeros((N, 6)))
        assert plan.result.status == OK, plan.result.message
        assert plan.violation < 1e-6
        assert np.all(np.abs(plan.ddq) <= mpc.p.ddq_max + 1e-9)
        assert np.all(np.abs(plan.dq) <= mpc.p.dq_max + 1e-6)
        assert np.all(np.abs(plan.ddq @ M_eff.T) <= mpc.p.tau_margin * mpc.p.tau_max + 1e-6)
        assert np.all(np.abs(plan.ddq @ A_L.T) <= mpc.p.react_max + 1e-6)


def test_base_mpc_respects_wheel_torque_and_speed():
    """A wheel 1 rad/s under its speed limit and an arm reaction pushing it faster: the plan stops at the limit."""
    p = BaseMPCParams(horizon=10, dt=0.25, w_att=1000.0, w_rate=200.0, w_tau=1.0, rw_tau_max=1.0, rw_speed_max=628.3,
                      rw_inertia=0.01)
    mpc = BaseMPC(p)
    react = np.tile([-0.5, 0.0, 0.0], (10, 1))  # the arm pushes the base; holding attitude needs +tau on wheel 1
    plan = mpc.solve(np.zeros(3), np.zeros(3), np.array([627.3, 0.0, 0.0]), np.diag([30.0, 30.0, 30.0]), react)
    assert plan.result.status == OK
    assert plan.violation < 1e-6
    assert np.all(np.abs(plan.tau) <= 1.0 + 1e-9)
    assert np.all(np.abs(plan.w) <= 628.3 + 1e-6)
    assert plan.w[:, 0].max() > 628.0  # the limit is reached, not avoided by doing nothing


def _measure(q_arm, p_H_T=(0.45, 0.0, 1.3), w_T=(0.05, 0.0, 0.0)):
    z3 = np.zeros(3)
    p_H_T = np.asarray(p_H_T, float)
    return Measurements(z3, np.array([0, 0, 0, 1.0]), np.zeros(6), np.asarray(q_arm, float), np.zeros(6), z3,
                        np.array([0.1, -0.1, 0.6]), np.array([1.0, 0, 0, 0]), np.zeros(6), z3, p_H_T,
                        np.array([0, 0, 0, 1.0]), np.concatenate([z3, w_T]), np.asarray(w_T, float),
                        p_H_T - [0, 0, 0.19025], np.array([1.0, 0, 0, 0]), np.zeros(6), False, np.zeros(6))


def test_zero_torque_limits_abort_with_reason():
    p = load_controller_params({"arm_tau_max": [0, 0, 0, 0, 0, 0]})
    c = CaptureController(p)
    cmd = c.step(0.0, _measure(p.q_home))
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.LIMITS_INFEASIBLE
    assert np.all(cmd.tau_arm == 0.0) and np.all(cmd.tau_rw == 0.0)


def test_out_of_reach_and_fast_tumble_abort():
    p = load_controller_params()
    c = CaptureController(p)
    far = _measure(p.q_home, p_H_T=(0.5, 0.0, 3.0))
    assert c.step(0.0, far).phase == ph.APPROACH
    cmd = c.step(p.t_wait_max + 0.02, far)
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.OUT_OF_REACH
    c = CaptureController(p)
    cmd = c.step(0.0, _measure(p.q_home, w_T=(0.0, 0.0, 2.0 * p.tumble_rate_max)))
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.TUMBLE_TOO_FAST


def test_bad_controller_parameters_are_refused_by_name():
    with pytest.raises(InvalidParameter, match="arm_dq_max"):
        load_controller_params({"arm_dq_max": [0.5, 0.5]})
    with pytest.raises(InvalidParameter, match="solver"):
        load_controller_params({"solver": "nope"})
    with pytest.raises(InvalidParameter, match="mpc_horizon"):
        load_controller_params({"mpc_horizon": 1})


def test_payload_inertia_matches_pinocchio_with_the_payload_attached(cm, pm):
    """with_payload == the rotation-floating M_eff of a pinocchio model with the payload body on the last joint."""
    import pinocchio as pin
    from models.control.prediction import with_payload
    q = np.array([0.2, -1.7, 1.9, -0.8, -1.4, 0.3])
    m_P, r_E_P = 1.5, np.array([0.02, -0.01, 0.19])
    I_P = np.diag([0.0157, 0.0157, 0.0025])
    model = cm.pin_model.copy()
    fE = model.frames[cm.frame_E]
    oMj = fE.placement  # E in the last joint's frame; place the payload COM at r_E_P (E axes) from E
    model.appendBodyToJoint(fE.parentJoint, oMj.act(pin.Inertia(m_P, r_E_P, I_P)), pin.SE3.Identity())
    data = model.createData()
    qf = pin.neutral(model)
    qf[cm.q_arm] = q
    H = pin.crba(model, data, qf)
    arm = list(range(cm.v_arm.start, cm.v_arm.stop))
    lin = [0, 1, 2]
    M_ref = H[np.ix_(arm, arm)] - H[np.ix_(lin, arm)].T @ H[np.ix_(lin, arm)] / H[0, 0]
    out = [np.array(x) for x in pm.kinematics(q)]
    R_E = out[1]
    M = with_payload(out[8], out[9], pm.total_mass, out[3], m_P, R_E @ r_E_P, R_E @ I_P @ R_E.T)
    assert np.abs(M - M_ref).max() < 1e-9


def test_fixture_prediction_matches_the_target_model():
    """The controller's torque-free prediction of the fixture agrees with the Target model's RK4 over the horizon."""
    from models.control.fixture_prediction import predict_fixture
    from models.rigid_body import quaternion_to_rotation
    from models.target import initial_state, make_target, propagate_target, target_outputs
    tm = make_target({"fixture": 3, "w0_T": [0.04, -0.03, 0.02], "v0_H_T": [0.001, 0.0, -0.002]})
    x = initial_state(tm)
    y0 = target_outputs(tm, x, 0.0)
    P, RG, V = predict_fixture(y0["p_H_T"], quaternion_to_rotation(y0["quat_H_T"]), y0["v_T_H"][0:3], y0["w_T"],
                               quaternion_to_rotation(y0["quat_H_G"]), y0["p_H_G"], tm.I_T, 0.25, 10)
    for k in range(10):
        x = propagate_target(tm, x, 0.25 * k, 0.25, 0.0, np.zeros(6))
        y = target_outputs(tm, x, 0.0)
        assert np.abs(P[k] - y["p_H_G"]).max() < 1e-5                      # m
        assert np.abs(RG[k] - quaternion_to_rotation(y["quat_H_G"])).max() < 1e-5
        assert np.abs(V[k] - y["v_G_H"]).max() < 1e-5


def test_solver_that_does_not_converge_aborts_safely():
    """One working-set change allowed: qpOASES gives up, the supervisor aborts with the reason and the status, and
    the command is the safe hold (zero wheel torque, arm braked)."""
    p = load_controller_params({"mpc_max_iter": 1})
    c = CaptureController(p)
    cmd = c.step(0.0, _measure(p.q_home))
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.MPC_FAILED and cmd.mpc_status == 1
    assert np.all(cmd.tau_rw == 0.0) and np.all(cmd.tau_arm == 0.0)  # at rest the brake gives zero torque


def test_grasp_lost_while_holding_aborts_with_reason():
    """In hold (or stow) the gripper's grasp flag dropping ends the capture in abort, reason 'grasp lost'."""
    p = load_controller_params()
    c = CaptureController(p)
    c.step(0.0, _measure(p.q_home))
    c.phase, c.t_phase, c.closed = ph.HOLD, 0.0, True
    m = _measure(p.q_home)
    m.grasp_detected = True
    assert c.step(0.02, m).phase == ph.HOLD
    m.grasp_detected = False
    cmd = c.step(0.04, m)
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.GRASP_LOST and not cmd.gripper_close
    assert "grasp lost" in ph.ABORT_REASONS[ph.GRASP_LOST]


@pytest.mark.parametrize("bit", [1, 2, 4, 8])
def test_a_lab_fault_aborts_to_a_safe_hold(bit):
    """HIL: any LabMapping.lab_fault bit (protective stop of either arm, workspace violation, Hex-E overload) ends the
    capture in abort, reason 'lab reported a fault', with zero wheel torques and the gripper kept as it was."""
    p = load_controller_params()
    c = CaptureController(p)
    m = _measure(p.q_home)
    assert c.step(0.0, m).phase in (ph.APPROACH, ph.REACH)
    m.lab_fault = bit
    cmd = c.step(0.02, m)
    assert cmd.phase == ph.ABORT and cmd.abort_reason == ph.LAB_FAULT
    assert np.all(cmd.tau_rw == 0.0) and not cmd.gripper_close
    assert "lab reported a fault" in ph.ABORT_REASONS[ph.LAB_FAULT]

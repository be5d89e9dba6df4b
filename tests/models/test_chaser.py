"""Chaser dynamics: model figures, UR5 kinematics against the DH table, momentum, generalized Jacobian, wheel exchange."""
from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from models import chaser as ch
from models.chaser_model import PARAMETER_SET, build_model, load_params
from models.params import DATA_DIR, InvalidParameter
from models.ur_dh import dh_forward_kinematics

# Smooth, zero-mean torques (sums of cosines): joint speeds stay ~1 rad/s, wheel speeds ~100 rad/s over 20 s.
A_ARM = np.array([0.5, 0.5, 0.3, 0.02, 0.02, 0.002])      # N m
W_ARM = np.array([0.7, 0.5, 0.9, 1.3, 1.1, 1.7])          # rad/s


def tau_arm(t: float) -> np.ndarray:
    return A_ARM * np.cos(W_ARM * t) + 0.5 * A_ARM * np.cos(2.3 * W_ARM * t + 1.0)


def tau_rw(t: float) -> np.ndarray:
    return 0.1 * np.array([np.cos(0.3 * t), np.cos(0.4 * t + 1.0) - np.cos(1.0), np.cos(0.2 * t + 1.0)])


@pytest.fixture(scope="module")
def cm():
    return build_model()


def test_total_mass_is_sum_of_documented_masses(cm):
    s = {k: v["value"] for k, v in json.loads((DATA_DIR / PARAMETER_SET).read_text()).items()}
    documented = s["base_mass"] + 3 * s["rw_mass"] + sum(s["arm_mass"]) + s["hexe_mass"] + s["rg2_mass"]
    model_mass = sum(I.mass for I in cm.pin_model.inertias)
    assert model_mass == pytest.approx(documented, abs=1e-12)
    assert documented == pytest.approx(150 + 3 * 2.0 + 3.7 + 8.393 + 2.275 + 1.219 + 1.219 + 0.1879 + 0.35 + 0.78)
    assert pin.computeTotalMass(cm.pin_model) == pytest.approx(documented, abs=1e-12)


def test_arm_figures_are_the_lab_md_ur5_table(cm):
    p = cm.params  # LAB.md, UR5 (CB3) row
    assert p.arm_d == [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823]
    assert p.arm_a == [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0]
    assert np.allclose(p.arm_alpha, [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0], atol=1e-15)
    assert p.arm_mass == [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]


def test_ur5_forward_kinematics_equals_dh_product(cm):
    """Flange pose relative to the arm mount from pinocchio equals the plain DH product, any base pose."""
    model, data = cm.pin_model, cm.pin_model.createData()
    mount = pin.SE3(pin.rpy.rpyToMatrix(np.array(cm.params.arm_mount_rpy_B)), np.array(cm.params.arm_mount_p_B))
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[cm.q_arm] = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        pin.framesForwardKinematics(model, data, q)
        B_M_flange = data.oMi[cm.base_joint].actInv(data.oMf[cm.frame_flange])
        T_pin = (mount.inverse() * B_M_flange).homogeneous
        worst = max(worst, np.abs(T_pin - dh_forward_kinematics(cm.params.arm, q[cm.q_arm])).max())
    assert worst < 1e-12
    # and the TCP sits tcp_offset further along the flange z axis
    oMf, oME = data.oMf[cm.frame_flange], data.oMf[cm.frame_E]
    assert np.allclose(oME.translation, oMf.translation + cm.params.tcp_offset * oMf.rotation[:, 2], atol=1e-14)


def test_stowed_arm_is_above_the_bus_top_face(cm):
    data = ch.create_data(cm)
    q, _ = ch.initial_state_from_params(cm)
    pin.framesForwardKinematics(cm.pin_model, data.pin, q)
    top = 0.5 * cm.params.base_size[2]
    z = [data.pin.oMi[j].translation[2] for j in cm.arm_joints[1:]] + [data.pin.oMf[cm.frame_E].translation[2]]
    assert min(z) > top
    assert np.linalg.matrix_rank(ch.generalized_jacobian(cm, data, q), tol=1e-3) == 6  # not singular


@pytest.mark.parametrize("mode", [ch.FREE_FLOATING, ch.ROTATION_FLOATING])
def test_momentum_and_com_conserved_20s(cm, mode):
    """Zero initial momentum, 20 s of smooth joint and wheel torques: momentum < 1e-8 and COM drift < 1e-8 m."""
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    c0 = ch.center_of_mass(cm, data, q)
    worst_h, worst_c = 0.0, 0.0
    for k in range(20):
        q, v = ch.simulate(cm, data, q, v, float(k), 1.0, mode, tau_arm, tau_rw)
        h_lin, h_ang = ch.momentum(cm, data, q, v)
        worst_h = max(worst_h, np.abs(h_lin).max(), np.abs(h_ang).max())
        worst_c = max(worst_c, np.abs(ch.center_of_mass(cm, data, q) - c0).max())
    print(f"mode {mode}: max |h| {worst_h:.2e}, max COM drift {worst_c:.2e} m")
    assert worst_h < 1e-8
    assert worst_c < 1e-8
    q0, _ = ch.initial_state_from_params(cm)
    assert np.abs(q[cm.q_arm] - q0[cm.q_arm]).max() > 0.3          # the arm really moved
    assert np.abs(pin.log3(pin.Quaternion(q[3:7]).matrix())).max() > 0.01  # and turned the base
    if mode == ch.FREE_FLOATING:
        assert np.all(v[cm.v_rw] == 0.0)                         # wheels held at w0_rw = 0
    else:
        assert np.abs(v[cm.v_rw]).max() > 10.0                   # wheels driven


def test_generalized_jacobian_predicts_tcp_twist_mode0(cm):
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    worst = 0.0
    for k in range(8):
        q, v = ch.simulate(cm, data, q, v, 0.25 * k, 0.25, ch.FREE_FLOATING, tau_arm)
        out = ch.observe(cm, data, q, v)
        predicted = out.gjm.reshape(6, 6) @ out.dq_arm
        worst = max(worst, np.linalg.norm(predicted - out.v_E_H) / np.linalg.norm(out.v_E_H))
    print(f"GJM relative error {worst:.2e}")
    assert worst < 1e-8


def test_generalized_jacobian_drift_with_spinning_wheels(cm):
    """Wheels spinning and zero total momentum: TCP twist = J* dq + drift(w_rw)."""
    data = ch.create_data(cm)
    model = cm.pin_model
    q, v = ch.initial_state_from_params(cm)
    v[cm.v_rw] = [20.0, -10.0, 30.0]
    v[cm.v_arm] = [0.1, -0.2, 0.3, 0.1, 0.2, -0.1]
    A = pin.computeCentroidalMap(model, data.pin, q)
    v[cm.v_base] = -np.linalg.solve(A[:, cm.v_base], A[:, 6:] @ v[6:])  # zero momentum
    q, v = ch.simulate(cm, data, q, v, 0.0, 0.5, ch.FREE_FLOATING, tau_arm)
    out = ch.observe(cm, data, q, v)
    assert np.abs(out.h_lin_H).max() < 1e-10 and np.abs(out.h_ang_H).max() < 1e-10
    predicted = out.gjm.reshape(6, 6) @ out.dq_arm + ch.generalized_jacobian_drift(cm, data, q, out.w_rw)
    assert np.linalg.norm(predicted - out.v_E_H) / np.linalg.norm(out.v_E_H) < 1e-8


def _composite_inertia_B(cm, q) -> np.ndarray:
    """Inertia of all bodies (wheels as rigid bodies) about the system COM, B axes, by summing the links."""
    model = cm.pin_model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    oMB = data.oMi[cm.base_joint]
    total = pin.Inertia.Zero()
    for j in range(1, model.njoints):
        total += oMB.actInv(data.oMi[j]).act(model.inertias[j])
    return total.inertia.copy()  # pinocchio keeps the rotational inertia about the COM


@pytest.mark.parametrize("wheel", [0, 2])
def test_wheel_torque_turns_base_by_momentum_exchange(cm, wheel):
    """Mode 1, arm held at rest (joint brakes), constant torque tau on wheel i (spin axis a_i in B), from rest.

    Angular momentum about the system COM stays zero: I_c w_B + J_w sum_j w_j a_j = 0, with I_c the inertia of the
    whole locked system (wheels included as rigid bodies) about the system COM in B axes, w_j the wheel speeds
    relative to the base. The idle wheels get no torque, so their absolute axial rate stays 0: w_j = -a_j . w_B.
    With I' = I_c - J_w sum_{j != i} a_j a_j^T this gives I' w_B = -J_w w_i a_i: the base turns about the
    body-fixed (hence inertially fixed) axis I'^-1 a_i, by the rotation vector
        phi = -J_w theta_i I'^-1 a_i,   theta_i = integral of w_i = tau T^2 / (2 J_w (1 - J_w a_i^T I'^-1 a_i)),
    the latter from the driven wheel's axial momentum J_w (a_i . w_B + w_i) = tau t; and idle angles -a_j . phi.
    """
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    tau, T = 0.1, 5.0
    a = np.eye(3)[wheel]
    Jw = cm.params.rw_inertia_spin
    I_prime = _composite_inertia_B(cm, q) - Jw * (np.eye(3) - np.outer(a, a))
    Ic_inv_a = np.linalg.solve(I_prime, a)
    k = 1.0 - Jw * a @ Ic_inv_a
    theta_w = tau * T ** 2 / (2 * Jw * k)
    phi_expected = -Jw * theta_w * Ic_inv_a
    R0 = pin.Quaternion(q[3:7]).matrix()
    q, v = ch.simulate(cm, data, q, v, 0.0, T, ch.ROTATION_FLOATING, np.zeros(6), tau * a, lock_arm=True)
    phi = pin.log3(R0.T @ pin.Quaternion(q[3:7]).matrix())
    print(f"wheel {wheel + 1}: |phi| = {np.linalg.norm(phi):.6f} rad, "
          f"error {np.linalg.norm(phi - phi_expected) / np.linalg.norm(phi_expected):.2e} (relative)")
    assert np.linalg.norm(phi - phi_expected) <= 1e-9 * np.linalg.norm(phi_expected)
    assert v[cm.v_rw][wheel] == pytest.approx(tau * T / (Jw * k), rel=1e-10)
    assert q[cm.q_rw][wheel] == pytest.approx(theta_w, rel=1e-10)
    idle = [j for j in range(3) if j != wheel]
    assert np.allclose(q[cm.q_rw][idle], -phi_expected[idle], rtol=0, atol=1e-10 * np.linalg.norm(phi_expected))
    assert np.linalg.norm(phi_expected) > 0.005  # a real rotation (~ tau T^2 / (2 I))


def test_external_tcp_wrench_is_a_wrench_at_the_tcp_in_H(cm):
    """ABA with fext from wrench_E equals tau + J_E^T wrench, J_E the TCP Jacobian in H axes (LOCAL_WORLD_ALIGNED)."""
    model, data = cm.pin_model, ch.create_data(cm)
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = rng.normal(size=model.nv) * 0.3
    tau = rng.normal(size=model.nv)
    w = np.array([3.0, -2.0, 1.0, 0.3, 0.2, -0.5])
    a = ch.forward_dynamics(cm, data, q, v, tau, ch.external_forces(cm, data, q, w))
    J = pin.computeFrameJacobian(model, data.pin, q, cm.frame_E, pin.LOCAL_WORLD_ALIGNED)
    a_ref = pin.aba(model, model.createData(), q, v, tau + J.T @ w)
    assert np.abs(a - a_ref).max() < 1e-10
    # locked-wheel dynamics with the same wrench: a_wheels = 0 and the other rows satisfy M a + b = tau + J^T w
    a0 = ch.forward_dynamics(cm, data, q, v, tau, ch.external_forces(cm, data, q, w), ch.locked_dofs(cm, 0))
    M = pin.crba(model, model.createData(), q)
    b = pin.nonLinearEffects(model, model.createData(), q, v)
    free = [i for i in range(model.nv) if i not in range(6, 9)]
    assert np.all(a0[6:9] == 0.0)
    assert np.abs((M @ a0 + b - tau - J.T @ w)[free]).max() < 1e-10


def test_linear_momentum_rate_is_the_tcp_force(cm):
    """A constant force at the TCP (fixed in H): h_lin(T) = f T, in every mode."""
    data = ch.create_data(cm)
    f = np.array([0.5, -0.2, 0.3, 0.0, 0.0, 0.1])
    for mode in (0, 1, 2):
        q, v = ch.initial_state_from_params(cm)
        q, v = ch.simulate(cm, data, q, v, 0.0, 2.0, mode, tau_arm, tau_rw, np.zeros(6), f)
        h_lin, _ = ch.momentum(cm, data, q, v)
        assert np.abs(h_lin - 2.0 * f[0:3]).max() < 1e-9


def test_free_flying_base_wrench(cm):
    """Mode 2: the base wrench (in B, about the origin of B) is the generalized force on the free flyer."""
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    wb = np.array([1.0, 2.0, -1.0, 0.1, -0.2, 0.3])
    h = 1e-3
    q1, v1 = ch.simulate(cm, data, q, v, 0.0, h, ch.FREE_FLYING, np.zeros(6), np.zeros(3), wb)
    h_lin, _ = ch.momentum(cm, data, q1, v1)
    assert np.abs(h_lin - h * wb[0:3]).max() < 1e-6 * h  # base at rest, B = H at t0: rotation O(h^2)
    q2, v2 = ch.simulate(cm, data, q, v, 0.0, h, ch.ROTATION_FLOATING, np.zeros(6), np.zeros(3), wb)
    assert np.abs(ch.momentum(cm, data, q2, v2)[0]).max() < 1e-15  # ignored outside mode 2


def test_wheel_limits(cm):
    data = ch.create_data(cm)
    p = cm.params
    v = np.zeros(cm.pin_model.nv)
    tau = ch.generalized_forces(cm, v, 1, np.full(6, 1e3), np.array([1.0, -1.0, 0.05]))
    assert np.allclose(tau[cm.v_rw], [p.rw_tau_max, -p.rw_tau_max, 0.05])
    assert np.allclose(tau[cm.v_arm], p.arm_tau_max)
    v[cm.v_rw] = [p.rw_speed_max, p.rw_speed_max, -p.rw_speed_max]
    tau = ch.generalized_forces(cm, v, 1, np.zeros(6), np.array([0.1, -0.1, -0.1]))
    assert np.allclose(tau[cm.v_rw], [0.0, -0.1, 0.0])  # cut only when it would speed a wheel up
    assert np.all(ch.generalized_forces(cm, v, 0, np.zeros(6), np.ones(3))[cm.v_rw] == 0.0)  # mode 0: held


def test_rk4_is_fourth_order(cm):
    """Halving the step divides the momentum error by ~16 (Munthe-Kaas RK4 on the free-flyer group)."""
    data = ch.create_data(cm)
    errs = []
    for dt in (4e-3, 2e-3):
        q, v = ch.initial_state_from_params(cm)
        q, v = ch.simulate(cm, data, q, v, 0.0, 2.0, 1, lambda t: 20 * tau_arm(t), tau_rw, dt=dt)
        errs.append(max(np.abs(np.concatenate(ch.momentum(cm, data, q, v)))))
    assert 10.0 < errs[0] / errs[1] < 24.0


@pytest.mark.parametrize("field,value", [("mode", 3), ("base_mass", -1.0), ("base_inertia", (1.0, 1.0, 5.0)),
                                         ("rw_inertia_spin", 0.1), ("arm_mass", (3.7, 0.0, 1, 1, 1, 1)),
                                         ("dt_internal", 0.0), ("quat0_H_B", (0.0, 0.0, 0.0, 0.0))])
def test_bad_parameters_are_refused_by_name(field, value):
    with pytest.raises(InvalidParameter) as e:
        load_params(**{field: value})
    assert e.value.parameter == field


@pytest.mark.parametrize("mode", [ch.FREE_FLOATING, ch.ROTATION_FLOATING])
def test_kinetic_energy_changes_by_the_actuator_work(cm, mode):
    """No external force: the kinetic energy output changes by exactly the accumulated motor work (trapezoidal
    work per 1 ms step: relative error O(h^2))."""
    data = ch.create_data(cm)
    q, v = ch.initial_state_from_params(cm)
    ke0 = ch.observe(cm, data, q, v).kinetic_energy[0]
    work = [0.0]
    tau_arm = lambda t: np.array([2.0, -3.0, 1.5, 0.3, -0.2, 0.1]) * np.cos(2.0 * t)
    q, v = ch.simulate(cm, data, q, v, 0.0, 2.0, mode, tau_arm, np.array([0.3, -0.2, 0.1]), work=work)
    ke = ch.observe(cm, data, q, v).kinetic_energy[0]
    assert ke > 0.1
    assert abs((ke - ke0) - work[0]) < 1e-6 * abs(work[0])


def test_arm_torques_for_gives_the_asked_accelerations(cm):
    """Forward dynamics of the torques from arm_torques_for reproduce the requested arm accelerations (1e-9)."""
    data = ch.create_data(cm)
    rng = np.random.default_rng(11)
    q, v = ch.initial_state_from_params(cm)
    q = pin.integrate(cm.pin_model, q, rng.normal(size=15) * 0.5)
    v = rng.normal(size=15) * 0.2
    ddq = rng.normal(size=6) * 0.3
    tau_rw = np.array([0.1, -0.05, 0.2])
    tau = np.zeros(15)
    tau[cm.v_arm] = ch.arm_torques_for(cm, data, q, v, ddq, tau_rw)
    tau[cm.v_rw] = tau_rw
    a = pin.aba(cm.pin_model, data.pin, q, v, tau)
    assert np.abs(a[cm.v_arm] - ddq).max() < 1e-9


def test_float_generalized_forces_equal_the_array_form(cm):
    """The step loop's generalized forces (wheel limits on plain floats) are generalized_forces exactly."""
    p = cm.params
    rng = np.random.default_rng(21)
    for k in range(200):
        v = rng.normal(size=cm.pin_model.nv) * 10.0
        v[cm.v_rw] = rng.choice([-1.0, 1.0], 3) * p.rw_speed_max * rng.choice([0.5, 1.0, 1.5], 3)
        tau_arm = rng.normal(size=6) * 100.0
        tau_rw = rng.normal(size=3) * 2.0 * p.rw_tau_max
        wrench = rng.normal(size=6)
        if k % 10 == 0:
            tau_arm[k % 6] = tau_rw[k % 3] = np.nan
        for mode in (0, 1, 2):
            for args in ((tau_arm, tau_rw, wrench), (tau_arm, None, None), (tau_arm, list(tau_rw), wrench)):
                ref = ch.generalized_forces(cm, v, mode, *args)
                np.testing.assert_array_equal(ch._generalized_forces_floats(cm, v, mode, *args), ref)


def test_float_quaternion_of_a_rotation_matches_pinocchio():
    """_write_quat (Eigen's algorithm on plain floats) gives _quat (pin.Quaternion, w >= 0) to round-off, on every
    branch (trace > 0 and each largest diagonal element)."""
    rng = np.random.default_rng(4)
    out = np.empty(4)
    for k in range(400):
        R = pin.exp3(rng.normal(size=3) * (0.2, 1.0, 3.0, 3.1)[k % 4])
        ch._write_quat(out, R)
        assert np.abs(out - ch._quat(R)).max() < 1e-15


def test_observe_matches_the_reference_functions(cm):
    """observe (several pinocchio passes, written in place) agrees with the one-quantity functions to round-off."""
    model, data = cm.pin_model, ch.create_data(cm)
    ref_data = model.createData()
    rng = np.random.default_rng(9)
    for _ in range(10):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = rng.normal(size=model.nv)
        out = ch.observe(cm, data, q, v)
        h_lin, h_ang = ch.momentum(cm, ch.create_data(cm), q, v)
        pin.forwardKinematics(model, ref_data, q, v)
        pin.updateFramePlacements(model, ref_data)
        R = ref_data.oMi[cm.base_joint].rotation
        oME = ref_data.oMf[cm.frame_E]
        BME = ref_data.oMi[cm.base_joint].actInv(oME)
        vE = pin.getFrameVelocity(model, ref_data, cm.frame_E, ch.LWA)
        M = pin.crba(model, ref_data, q)
        ref = {"p_H_B": q[0:3], "quat_H_B": q[3:7], "v_B_H": np.concatenate([R @ v[0:3], R @ v[3:6]]),
               "q_arm": q[cm.q_arm], "dq_arm": v[cm.v_arm], "w_rw": v[cm.v_rw], "p_H_E": oME.translation,
               "quat_H_E": ch._quat(oME.rotation), "v_E_H": vE.vector, "p_B_E": BME.translation,
               "quat_B_E": ch._quat(BME.rotation), "p_H_com": ch.center_of_mass(cm, ch.create_data(cm), q),
               "h_lin_H": h_lin, "h_ang_H": h_ang,
               "gjm": ch.generalized_jacobian(cm, ch.create_data(cm), q).reshape(-1),
               "kinetic_energy": np.array([0.5 * v @ M @ v])}
        for name, want in ref.items():
            got = getattr(out, name)
            assert got.shape == want.shape, name
            assert np.abs(got - want).max() < 1e-13 * max(1.0, np.abs(want).max()), name

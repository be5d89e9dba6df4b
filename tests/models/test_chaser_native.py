"""The compiled chaser RK4 step (models.chaser_native) equals models.chaser.step to round-off; its guards hold."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from models import chaser as ch
from models import chaser_native as cn


@pytest.fixture(scope="module")
def cm():
    return ch.build_model()


@pytest.fixture(scope="module")
def native(cm):
    k = cn.compiled_step(cm)
    if k is None:
        pytest.skip("no C compiler: the chaser runs models.chaser.step only")
    return k


def _random_case(cm, rng, wrench: bool, base_wrench: bool, scale: float = 0.5):
    q = pin.randomConfiguration(cm.pin_model, -np.ones(16), np.ones(16))
    v = rng.standard_normal(15) * scale
    tau = rng.standard_normal(15)
    if not base_wrench:
        tau[0:6] = 0.0
    w = rng.standard_normal(6) if wrench else None
    return q, v, tau, w


def _hat(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


_JLOG6_SERIES = [1, 1 / 2, 1 / 12, 0, -1 / 720, 0, 1 / 30240, 0, -1 / 1209600, 0, 1 / 47900160]


def _jlog6_long_series(x):
    """Jlog6(exp6(x)) by its series to ad^10, in numpy: exact to round-off for the small twists of one step."""
    ad = np.block([[_hat(x[3:6]), _hat(x[0:3])], [np.zeros((3, 3)), _hat(x[3:6])]])
    return sum(c * np.linalg.matrix_power(ad, k) for k, c in enumerate(_JLOG6_SERIES))


@pytest.mark.parametrize("wrench,base_wrench", [(False, False), (True, False), (True, True), (False, True)])
def test_compiled_step_equals_the_pinocchio_step(cm, native, wrench, base_wrench, monkeypatch):
    """Same RK4, same equations: equal to 1e-13 to models.chaser.step with its chart derivative exact, and to 1e-11 to
    models.chaser.step as it is (pinocchio's Jlog6 loses digits near 1e-3 rad, see the next test)."""
    rng = np.random.default_rng(7)
    data = ch.create_data(cm)
    cases = [(*_random_case(cm, rng, wrench, base_wrench), float(rng.choice([1e-3, 2e-3, 5e-4]))) for _ in range(40)]
    plain = [ch.step(cm, data, q, v, h, tau, w, ()) for q, v, tau, w, h in cases]

    def exact_dexp_inv(delta, v):
        out = v.copy()
        out[0:6] = _jlog6_long_series(delta[0:6]) @ v[0:6]
        return out

    monkeypatch.setattr(ch, "_dexp_inv", exact_dexp_inv)
    for (q, v, tau, w, h), (qp, vp) in zip(cases, plain):
        qa, va = ch.step(cm, data, q, v, h, tau, w, ())
        qb, vb = native.step(q, v, tau, w, h)
        assert np.abs(qa - qb).max() < 1e-13 and np.abs(qp - qb).max() < 1e-11
        assert np.abs(va - vb).max() < 1e-13 * (1.0 + np.abs(va).max())
        assert np.abs(vp - vb).max() < 1e-11 * (1.0 + np.abs(vp).max())
        # the velocity increment (h times the mean acceleration) to 1e-12 of itself: the dynamics, not only the state
        assert np.abs((va - v) - (vb - v)).max() < 1e-12 * np.abs(va - v).max()


def test_jlog6_series_is_exact_where_pinocchio_loses_digits():
    """Jlog6(exp6(d)) v: the generated series against a longer one (1e-15); pinocchio's closed form there is off by up
    to ~1e-9 for rotation angles 3e-4 .. 2e-3 rad, which is the 1e-13 left between the two steps above."""
    d, v = ca.SX.sym("d", 6), ca.SX.sym("v", 6)
    f = ca.Function("j", [d, v], [cn._jlog6_times(d, v)])
    rng = np.random.default_rng(3)
    for s in (1e-6, 1e-4, 6e-4, 2e-3, 1e-2, cn.MAX_ROTATION_PER_STEP):
        x = rng.standard_normal(6)
        x *= s / np.linalg.norm(x[3:6])
        vv = rng.standard_normal(6)
        ref = _jlog6_long_series(x) @ vv
        assert np.abs(np.array(f(x, vv)).ravel() - ref).max() < 1e-15
        assert np.abs(pin.Jlog6(pin.exp6(x)) @ vv - ref).max() < 1e-8  # pinocchio: the same map, fewer digits


def test_chart_maps_match_pinocchio():
    """exp3, the SE(3) translation map and the quaternion update against their long series (1e-15) and pinocchio,
    across the series threshold (pinocchio's exp6 translation, too, is off by ~1e-14 near 1e-3 rad)."""
    d = ca.SX.sym("d", 6)
    _, b, c = cn._exp3_coeffs(d[3:6])
    W = cn._hat(d[3:6])
    f = ca.Function("e", [d], [cn._exp3(d[3:6]), d[0:3] + b * (W @ d[0:3]) + c * (W @ (W @ d[0:3])),
                               ca.vertcat(*cn._quat_exp(d[3:6]))])
    rng = np.random.default_rng(5)
    for s in (0.0, 1e-7, 1e-3, 0.5 * cn.SERIES_BELOW, 2.0 * cn.SERIES_BELOW, 0.3, 2.0):
        x = rng.standard_normal(6)
        x[3:6] *= s / max(np.linalg.norm(x[3:6]), 1e-300)
        R, p, qe = (np.array(y) for y in f(x))
        M = pin.exp6(x)
        Wx = _hat(x[3:6])
        V = sum(np.linalg.matrix_power(Wx, k) / math.factorial(k + 1) for k in range(30))
        assert np.abs(R - M.rotation).max() < 1e-15 and np.abs(p.ravel() - M.translation).max() < 1e-13
        if s < 0.1:  # the series reference converges fast only for small angles
            assert np.abs(p.ravel() - V @ x[0:3]).max() < 1e-15
        assert np.abs(pin.Quaternion(qe.ravel()).matrix() - M.rotation).max() < 1e-15


def test_simulate_runs_the_compiled_step_and_matches_the_reference(cm, native, monkeypatch):
    """Over 2 s of torques and a contact wrench, simulate() with the compiled step stays within 1e-10 of the pinocchio
    step (HILS_CHASER_NATIVE=0), and both conserve what they should as before (tests/models/test_chaser.py)."""
    tau_arm, tau_rw = np.array([0.5, 0.4, 0.3, 0.02, 0.02, 0.002]), np.array([0.05, -0.05, 0.02])
    wrench = np.array([0.2, 0.1, -0.3, 0.01, 0.0, 0.02])
    runs = []
    for flag in ("1", "0"):
        monkeypatch.setenv("HILS_CHASER_NATIVE", flag)
        data = ch.create_data(cm)
        q, v = ch.initial_state_from_params(cm)
        q, v = ch.simulate(cm, data, q, v, 0.0, 2.0, ch.ROTATION_FLOATING, tau_arm, tau_rw, None, wrench)
        assert (data.native is not None) == (flag == "1")
        runs.append((q, v))
    (q1, v1), (q0, v0) = runs
    assert np.abs(q1 - q0).max() < 1e-10 and np.abs(v1 - v0).max() < 1e-10
    assert np.abs(v1 - ch.initial_state_from_params(cm)[1]).max() > 1e-2  # it moved


def test_guards_leave_other_steps_to_pinocchio(cm, native):
    """Locked joints (mode 0) and a base turning faster than the series bound per step go to models.chaser.step."""
    v = np.zeros(15)
    assert cn.usable((), v, 1e-3) and not cn.usable((6, 7, 8), v, 1e-3)
    v[3] = 1.01 * cn.MAX_ROTATION_PER_STEP / 1e-3
    assert not cn.usable((), v, 1e-3) and cn.usable((), v, 0.5e-3)
    data = ch.create_data(cm)
    q, _ = ch.initial_state_from_params(cm)
    tau = np.zeros(15)
    qa, va = ch.simulate(cm, data, q, v, 0.0, 1e-3, ch.ROTATION_FLOATING, np.zeros(6), np.zeros(3))
    qb, vb = ch.step(cm, data, q, v, 1e-3, tau, None, ())
    assert np.array_equal(qa, qb) and np.array_equal(va, vb)  # the fallback is the reference itself


def test_parameters_are_inputs_of_the_one_library(native):
    """Another parameter set (heavier bus, longer TCP) runs through the same compiled function and still agrees."""
    cm2 = ch.build_model(ch.load_params(base_mass=140.0, tcp_offset=0.25))
    k2 = cn.compiled_step(cm2)
    assert k2 is not None and k2.source == native.source
    rng = np.random.default_rng(11)
    data = ch.create_data(cm2)
    q, v, tau, w = _random_case(cm2, rng, True, True)
    qa, va = ch.step(cm2, data, q, v, 1e-3, tau, w, ())
    qb, vb = k2.step(q, v, tau, w, 1e-3)
    assert np.abs(qa - qb).max() < 1e-12 and np.abs(va - vb).max() < 1e-12 * (1.0 + np.abs(va).max())


def test_compiled_tcp_observation_equals_pinocchio(cm, native, monkeypatch):
    """observe_tcp_into's compiled form (chain of placements, quaternion product, w >= 0) against its pinocchio form
    (forward kinematics, frame placement and velocity, Eigen's matrix-to-quaternion): 1e-15 relative."""
    k = cn.compiled_tcp(cm)
    assert k is not None
    rng = np.random.default_rng(13)
    monkeypatch.setenv("HILS_CHASER_NATIVE", "0")
    ref_data = ch.create_data(cm)  # made with the switch off: the pinocchio form
    for _ in range(200):
        q = pin.randomConfiguration(cm.pin_model, -np.ones(16), np.ones(16))
        v = rng.standard_normal(15)
        a = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        b = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        ch.observe_tcp_into(cm, ref_data, q, v, a)
        k.into(q, v, b)
        for name in ch.TCP_OUTPUTS:
            assert np.abs(a[name] - b[name]).max() < 1e-15 * max(1.0, np.abs(a[name]).max()) * 4, name
        assert b["quat_H_E"][3] >= 0.0
    assert ref_data.tcp is None


def test_compiled_momentum_observation_equals_pinocchio(cm, native, monkeypatch):
    """observe_momentum_into's compiled form (bodies' sums, A = dh/dv, J = d twist_E/dv, gjm by a 6x6 solve) against
    its pinocchio form (ccrba, joint Jacobians, LAPACK solve): 1e-13 relative, the bound observe() itself is held to
    against pinocchio's one-quantity functions (seen: up to 1.7e-14 for h_ang, a sum of cross products about the COM;
    5e-15 for the rest)."""
    k = cn.compiled_momentum(cm)
    assert k is not None
    rng = np.random.default_rng(17)
    monkeypatch.setenv("HILS_CHASER_NATIVE", "0")
    ref_data = ch.create_data(cm)
    for _ in range(100):
        q = pin.randomConfiguration(cm.pin_model, -np.ones(16), np.ones(16))
        v = rng.standard_normal(15)
        a = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        b = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        ch.observe_momentum_into(cm, ref_data, q, v, a)
        k.into(q, v, b)
        for name in ch.MOMENTUM_OUTPUTS:
            assert np.abs(a[name] - b[name]).max() < 1e-13 * max(1.0, np.abs(a[name]).max()), name
    assert ref_data.momentum is None


def test_compiled_kinematics_observation_equals_pinocchio(cm, native, monkeypatch):
    """observe_kinematics_into's compiled form against its pinocchio form: copies exact, the rest 1e-15 relative."""
    k = cn.compiled_kinematics(cm)
    assert k is not None
    rng = np.random.default_rng(19)
    monkeypatch.setenv("HILS_CHASER_NATIVE", "0")
    ref_data = ch.create_data(cm)
    for _ in range(200):
        q = pin.randomConfiguration(cm.pin_model, -np.ones(16), np.ones(16))
        v = rng.standard_normal(15)
        a = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        b = {n: np.empty(s) for n, s in ch._OUTPUT_SIZES.items()}
        ch.observe_kinematics_into(cm, ref_data, q, v, a)
        k.into(q, v, b)
        for name in ch.KINEMATIC_OUTPUTS:
            assert np.abs(a[name] - b[name]).max() < 4e-15 * max(1.0, np.abs(a[name]).max()), name
        for name in ("p_H_B", "quat_H_B", "q_arm", "dq_arm", "w_rw"):
            assert np.array_equal(a[name], b[name])
    assert ref_data.kinematics is None

"""Target model: rigid-body rotation against closed form and invariants, CW against two-body, fixtures, checks."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.cw import clohessy_wiltshire_state
from models.params import DATA_DIR, InvalidParameter
from models.rigid_body import axisymmetric_torque_free_rates, quaternion_to_rotation, rotational_kinetic_energy
from models.target import (Q, box_principal_inertia, initial_state, make_target, propagate_target,
                           target_outputs, target_state_derivative)

MU = 3.986004418e14  # m^3/s^2, Earth GM (WGS-84 / EGM96)
R0 = 6_778_137.0  # m, reference circular orbit radius (400 km altitude)
N0 = np.sqrt(MU / R0**3)  # rad/s
ZERO6 = np.zeros(6)


def _run(model, x, t_end, h, n=0.0, wrench=ZERO6, every=None):
    """Propagate with macro step h to t_end; returns the states at each macro step (including t=0)."""
    xs, t = [x], 0.0
    for _ in range(int(round(t_end / h))):
        x = propagate_target(model, x, t, h, n, wrench)
        t += h
        xs.append(x)
    return np.array(xs)


def test_default_inertia_is_the_box_formula():
    pset = json.loads((DATA_DIR / "target_3u.json").read_text())
    I = box_principal_inertia(pset["mass"]["value"], pset["envelope"]["value"])
    np.testing.assert_allclose(pset["I_T"]["value"], I, rtol=1e-13)
    np.testing.assert_allclose(I, [0.01574253125, 0.01574253125, 0.0025], rtol=1e-13)  # 1.5 kg, 10x10x34.05 cm
    for f in pset["fixtures"]:
        assert f["source"].startswith("assumed")


def test_axisymmetric_torque_free_rates_match_closed_form():
    """I1 = I2 (the 3U box): body rates against the closed form over 60 s, 1e-9 rad/s (measured 2.6e-14)."""
    w0 = np.array([0.3, -0.2, 0.8])
    m = make_target({"w0_T": w0})
    xs = _run(m, initial_state(m), 60.0, 0.5)
    ts = np.arange(len(xs)) * 0.5
    ref = np.array([axisymmetric_torque_free_rates(m.I_T[0], m.I_T[2], w0, t) for t in ts])
    err = np.max(np.abs(xs[:, 10:13] - ref))
    assert err < 1e-9, err


@pytest.mark.parametrize("n", [0.0, N0])
def test_general_inertia_conserves_energy_and_inertial_momentum(n):
    """Triaxial body, torque free, 60 s: energy and inertial angular momentum to 1e-10 relative.

    Measured: 1.6e-14 (energy), 5.7e-14 (momentum). With n != 0 the Hill frame turns at n about z,
    so h in H is rotated back by Rz(n t) before comparing.
    """
    m = make_target({"I_T": [0.02, 0.015, 0.008], "w0_T": [0.4, 0.3, -0.6], "quat0_H_T": [0.1, -0.2, 0.3, 0.9]})
    xs = _run(m, initial_state(m), 60.0, 1.0, n=n)
    E0 = rotational_kinetic_energy(m.I_T, xs[0, 10:13])
    h_in = []
    for k, x in enumerate(xs):
        t = float(k)
        c, s = np.cos(n * t), np.sin(n * t)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        h_in.append(Rz @ target_outputs(m, x, n)["h_ang_T_H"])
    h_in = np.array(h_in)
    dE = max(abs(rotational_kinetic_energy(m.I_T, x[10:13]) / E0 - 1) for x in xs)
    dh = np.max(np.linalg.norm(h_in - h_in[0], axis=1)) / np.linalg.norm(h_in[0])
    assert dE < 1e-10, dE
    assert dh < 1e-10, dh
    assert np.max(np.abs(np.linalg.norm(xs[:, Q], axis=1) - 1)) < 1e-15


def test_cw_closed_form_vs_integrator():
    """Unforced CW from a 100 m offset over one orbit: RK4 (1 s step) vs closed form (measured 3e-12 m, 4e-15 m/s)."""
    p0, v0 = np.array([60.0, 70.0, 38.73]), np.array([0.01, -2 * N0 * 60.0 + 0.02, -0.03])
    m = make_target({"p0_H_T": p0, "v0_H_T": v0, "w0_T": [0, 0, 0], "dt_internal": 1.0})
    T = 2 * np.pi / N0
    h = T / 100
    xs = _run(m, initial_state(m), T, h, n=N0)
    errp = errv = 0.0
    for k, x in enumerate(xs):
        p, v = clohessy_wiltshire_state(N0, p0, v0, k * h)
        errp, errv = max(errp, np.max(np.abs(x[0:3] - p))), max(errv, np.max(np.abs(x[3:6] - v)))
    assert errp < 1e-9 and errv < 1e-12, (errp, errv)


def _two_body_relative(rho0, rhod0, t_eval):
    """Both spacecraft integrated in the full two-body field; the deputy's relative state in the chief's Hill frame."""
    rc0, vc0 = np.array([R0, 0.0, 0.0]), np.array([0.0, np.sqrt(MU / R0), 0.0])  # H = inertial axes at t = 0
    w = np.array([0.0, 0.0, N0])
    y0 = np.concatenate((rc0, vc0, rc0 + rho0, vc0 + rhod0 + np.cross(w, rho0)))

    def f(_, y):
        out = np.empty(12)
        for i in (0, 6):
            r = y[i:i + 3]
            out[i:i + 3] = y[i + 3:i + 6]
            out[i + 3:i + 6] = -MU * r / np.linalg.norm(r) ** 3
        return out

    sol = solve_ivp(f, (0.0, t_eval[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-9, t_eval=t_eval)
    rel = []
    for y in sol.y.T:
        rc, vc, rd, vd = y[0:3], y[3:6], y[6:9], y[9:12]
        x = rc / np.linalg.norm(rc)
        hvec = np.cross(rc, vc)
        z = hvec / np.linalg.norm(hvec)
        R = np.column_stack((x, np.cross(z, x), z))
        wH = np.array([0.0, 0.0, np.linalg.norm(hvec) / (rc @ rc)])
        rho = R.T @ (rd - rc)
        rel.append(np.concatenate((rho, R.T @ (vd - vc) - np.cross(wH, rho))))
    return np.array(rel)


def _cw_vs_two_body(scale):
    rho0 = scale * 100.0 * np.array([0.6, 0.7, 0.3873])  # |rho0| = 100 m for scale 1
    rhod0 = scale * 100.0 * np.array([0.0, -2.0 * N0 * 0.6, 0.0])  # no CW drift
    m = make_target({"p0_H_T": rho0, "v0_H_T": rhod0, "w0_T": [0, 0, 0], "dt_internal": 1.0})
    T = 2 * np.pi / N0
    h = T / 50
    xs = _run(m, initial_state(m), T, h, n=N0)
    ref = _two_body_relative(rho0, rhod0, np.arange(len(xs)) * h)
    return np.linalg.norm(rho0), np.max(np.linalg.norm(xs[:, 0:3] - ref[:, 0:3], axis=1))


def test_cw_against_nonlinear_two_body_within_linearisation_error():
    """100 m apart, one circular orbit: CW error is second order in rho/r.

    Bound: the neglected gravity terms are (3 n^2 / 2 r) * (quadratic form in rho), at most 3 n^2 rho^2 / r.
    A constant forcing eps in CW moves the deputy along-track by at most 3/2 eps t^2 (secular term), so after one
    orbit (n t = 2 pi) |error| <= 3/2 * 3 n^2 rho^2/r * (2 pi/n)^2 = 18 pi^2 rho^2/r = 0.26 m for 100 m at 6778 km.
    Measured: 1.07 cm = 7.26 rho^2/r, well inside; an O(rho) mistake in the model would give metres.
    Doubling rho must quadruple the error (second order): ratio 4 within 5 %.
    """
    rho, err = _cw_vs_two_body(1.0)
    bound = 18 * np.pi**2 * rho**2 / R0
    assert err < bound, (err, bound)
    assert err > 1e-3 * bound  # the comparison sees the nonlinearity, so it is not vacuous
    assert err < 10.0 * rho**2 / R0  # regression pin on the measured 7.26 rho^2/r
    rho2, err2 = _cw_vs_two_body(2.0)
    assert err2 / err == pytest.approx(4.0, rel=0.05)


def test_contact_wrench_at_fixture_moves_and_turns_the_body():
    """A force at G: acceleration f/m, angular acceleration I^-1 (r_TG x f + tau_G) in body axes (n = 0, at rest)."""
    q = np.array([0.2, -0.1, 0.4, 0.88])
    m = make_target({"w0_T": [0, 0, 0], "quat0_H_T": q, "fixture": 1})
    x = initial_state(m)
    wrench = np.array([0.5, -1.0, 2.0, 0.01, 0.02, -0.03])
    dx = target_state_derivative(m, x, 0.0, wrench)
    R = quaternion_to_rotation(x[Q])
    np.testing.assert_allclose(dx[3:6], wrench[:3] / m.mass, rtol=1e-15)
    r_TG = R @ m.fixture.p_T_G
    tau_T = R.T @ (wrench[3:] + np.cross(r_TG, wrench[:3]))
    np.testing.assert_allclose(dx[10:13], tau_T / m.I_T, rtol=1e-13)
    # held force over 2 s from rest with n = 0: p = p0 + f t^2 / (2 m)
    x2 = propagate_target(m, x, 0.0, 2.0, 0.0, np.concatenate((wrench[:3], np.zeros(3))))
    np.testing.assert_allclose(x2[0:3] - x[0:3], wrench[:3] * 4.0 / (2 * m.mass), atol=1e-12)


def test_fixture_outputs_are_consistent():
    m = make_target({"fixture": 2})
    x = initial_state(m)
    n = N0
    y0 = target_outputs(m, x, n)
    np.testing.assert_allclose(y0["p_H_G"], m.p0_H_T + quaternion_to_rotation(m.quat0_H_T) @ [-0.07, 0, 0],
                               atol=1e-15)
    # z_G is the outward normal of the -x face
    np.testing.assert_allclose(quaternion_to_rotation(y0["quat_H_G"])[:, 2],
                               quaternion_to_rotation(m.quat0_H_T) @ [-1.0, 0, 0], atol=1e-15)
    # v_G_H is the rate of p_H_G in H (central difference), its angular part the rate of quat_H_T relative to H
    dt = 1e-3
    yp = target_outputs(m, propagate_target(m, x, 0.0, dt, n, ZERO6), n)
    ym = target_outputs(m, propagate_target(m, x, 0.0, -dt, n, ZERO6), n)
    np.testing.assert_allclose((yp["p_H_G"] - ym["p_H_G"]) / (2 * dt), y0["v_G_H"][:3], atol=1e-8)


def test_bad_parameters_name_the_parameter():
    cases = [({"mass": 0.0}, "mass"), ({"mass": -1.0}, "mass"), ({"I_T": [0.01, -0.01, 0.01]}, "I_T"),
             ({"I_T": [0.01, 0.01, 0.03]}, "I_T"), ({"I_T": [0.01, 0.01]}, "I_T"),
             ({"quat0_H_T": [0, 0, 0, 0]}, "quat0_H_T"), ({"quat0_H_T": [0, 0, np.nan, 1]}, "quat0_H_T"),
             ({"fixture": 7}, "fixture"), ({"dt_internal": 0.0}, "dt_internal"), ({"w0_T": [1, 2]}, "w0_T")]
    for params, name in cases:
        with pytest.raises(InvalidParameter) as e:
            make_target(params)
        assert e.value.parameter == name, params
    # a flat plate (I1 + I2 = I3) is physical
    make_target({"I_T": [0.01, 0.02, 0.03]})
    # quaternions are normalised
    assert np.linalg.norm(make_target({"quat0_H_T": [0, 0, 0, 2.0]}).quat0_H_T) == 1.0


def test_nan_state_raises_naming_component_and_time():
    m = make_target()
    with pytest.raises(RuntimeError, match=r"Target: state not finite at t = 1\.001 s"):
        propagate_target(m, initial_state(m), 1.0, 0.01, N0, np.array([np.nan, 0, 0, 0, 0, 0]))


def test_float_derivative_matches_the_array_form():
    """The fast float form of the state derivative used by rk4_step equals target_state_derivative."""
    from models.target import _derivative_floats, make_target, target_state_derivative
    m = make_target({})
    rng = np.random.default_rng(5)
    for _ in range(10):
        x = rng.normal(size=13)
        x[6:10] /= np.linalg.norm(x[6:10])
        wrench = rng.normal(size=6)
        n = 1.1e-3 * rng.uniform()
        ref = target_state_derivative(m, x, n, wrench)
        fast = _derivative_floats(list(x), n, tuple(wrench[:3]), tuple(wrench[3:]), tuple(m.fixture.p_T_G), m.mass,
                                  tuple(m.I_T))
        assert np.abs(np.array(fast) - ref).max() < 1e-14 * max(1.0, np.abs(ref).max())


def test_float_outputs_match_the_array_form():
    """target_outputs (float form, written in place) equals the array form _target_outputs_arrays to round-off."""
    from models.target import _target_outputs_arrays
    rng = np.random.default_rng(6)
    for fixture in (1, 2, 3):
        m = make_target({"fixture": fixture})
        for _ in range(10):
            x = rng.normal(size=13)
            x[6:10] /= np.linalg.norm(x[6:10])
            n = 1.1e-3 * rng.uniform()
            fast, ref = target_outputs(m, x, n), _target_outputs_arrays(m, x, n)
            assert set(fast) == set(ref)
            for name in ref:
                assert fast[name].shape == ref[name].shape, name
                assert np.abs(fast[name] - ref[name]).max() < 1e-14 * max(1.0, np.abs(ref[name]).max()), name


def test_float_rk4_step_matches_the_array_form():
    """rk4_step (float form) equals classical RK4 over target_state_derivative (array form), quaternion renormalised."""
    from models.target import rk4_step
    m = make_target({"w0_T": [0.3, -0.2, 0.8], "fixture": 1})
    rng = np.random.default_rng(8)
    x = initial_state(m)
    for _ in range(20):
        wrench, n, dt = rng.normal(size=6), 1.1e-3, 1e-3
        f = (lambda y: target_state_derivative(m, y, n, wrench))
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        ref = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        ref[Q] /= np.linalg.norm(ref[Q])
        fast = rk4_step(m, x, dt, n, wrench)
        assert np.abs(fast - ref).max() < 1e-14 * max(1.0, np.abs(ref).max())
        x = fast

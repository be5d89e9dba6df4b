"""The delay compensation of the HIL loop (models/hil_coupling.py): the predictor's lead is exact for a constant
speed, the increment is the relative twist, and the passivity controller turns a delayed, active contact into a
passive one (bounded motion, energy out <= energy in, coefficient of restitution <= 1) on a closed-form toy loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from models.hil_coupling import CouplingParams, CouplingState, impact_step, increment, lead, passivity_step
import pinocchio as pin

H_SIM, H_MAP = 1e-3, 2e-3   # s: the simulation and the mapping steps of capture_hil.py


def test_lead_is_exact_for_a_constant_speed():
    q_prev, q = [0.1, -0.2, 0.3], [0.1 + 0.004, -0.2 - 0.002, 0.3]
    out = lead(q, q_prev, H_MAP, 0.018)
    assert np.allclose(out, [0.1 + 0.004 * 10, -0.2 - 0.002 * 10, 0.3], atol=1e-15)  # 0.018 s = 9 steps ahead
    assert lead(q, None, H_MAP, 0.018) == q and lead(q, q_prev, H_MAP, 0.0) == q


def test_increment_is_the_twist_of_the_fixture_seen_from_the_tcp():
    """A body turning at w about a point c and moving at u: the increment over dt is [u + w x (E - c) + ..., w dt]
    to first order, and exact for the rotation part."""
    w, u, c, dt = np.array([0.3, -0.2, 0.5]), np.array([0.02, 0.01, -0.03]), np.array([0.0, 0.1, 0.05]), 1e-4
    X0 = np.eye(4)
    X0[:3, 3] = [0.01, 0.02, 0.03]
    R1 = pin.exp3(w * dt)
    X1 = np.eye(4)
    X1[:3, :3] = R1
    X1[:3, 3] = c + R1 @ (X0[:3, 3] - c) + u * dt
    d = increment(X0, X1)
    assert np.allclose(d[3:], w * dt, rtol=0, atol=1e-15)
    assert np.allclose(d[:3], (u + np.cross(w, -c)) * dt, rtol=0, atol=1e-6 * dt)  # velocity at E's origin, first order


def _toy(passivity: bool, delay: float, unilateral: bool, T: float = 2.0, v0: float = 0.05):
    """1-D loop: the simulated fixture (m = 0.27 kg, its effective mass at the grasp point) moves at v0 towards the
    TCP; the lab sees its position `delay` late; the lab contact is a spring-damper (1000 N/m, 2 N s/m: ten times
    stiffer than the HIL scenario's compliant grasp interface, 61 rad/s against the light fixture) that pushes only
    in compression when `unilateral`; the measured wrench goes back through passivity_step at 500 Hz and reaches
    the body one mapping step later, as in the master. (At contact.json's 5000 N/m the controller's damping budget,
    30 N s/m, is too small: the loop rings up with it too.)"""
    p = CouplingParams(False, 0.0, 0.0, passivity, 30.0, 0.25)
    st = CouplingState()
    m, k, c = 0.27, 1000.0, 2.0
    x, v = -0.002, v0       # fixture position along the normal (> 0: into the fingers), speed
    hist = [x] * (int(round(delay / H_SIM)) + 2)
    held, sent = np.zeros(6), np.zeros(6)
    xs = []
    for i in range(int(T / H_SIM)):
        hist.append(x)
        xl, vl = hist[-1 - int(round(delay / H_SIM))], (hist[-1 - int(round(delay / H_SIM))]
                                                       - hist[-2 - int(round(delay / H_SIM))]) / H_SIM
        if i % 2 == 0:
            X_sim, X_lab = np.eye(4), np.eye(4)
            X_sim[0, 3], X_lab[0, 3] = -x, -xl   # G seen from E: the fixture comes closer as x grows
            f = k * xl + c * vl if (xl > 0.0 or not unilateral) else 0.0
            f = max(f, 0.0) if unilateral else f
            w_meas = np.zeros(6)
            w_meas[0] = -f                        # on the TCP, pushed away from the fixture (-x of E = +x of G)
            w = passivity_step(p, st, H_MAP, X_sim, X_lab, w_meas)
            impact_step(st, w_meas, H_MAP, False)
            held, sent = sent, w  # the master delivers an output at the next mapping step
        v += H_SIM * (held[0]) / m               # the fixture gets the opposite of the TCP's wrench
        x += H_SIM * v
        xs.append(x)
    return np.array(xs), st


def test_delayed_stiff_contact_is_active_and_the_passivity_controller_makes_it_passive():
    xs, st = _toy(False, 0.018, unilateral=False)
    assert np.abs(xs[-500:]).max() > 1.0                         # 18 ms behind a 10 Hz spring: it rings up
    assert st.e_lab - st.w_sim > 1.0                              # and the simulation got joules it never gave
    xs, st = _toy(True, 0.018, unilateral=False)
    assert np.abs(xs[-500:]).max() < 2e-3                         # bounded, settled near the spring's rest
    assert st.e_lab - st.w_sim < 1e-5                             # out <= in (to the one-step prediction error)
    assert st.e_pc > 0.0


@pytest.mark.parametrize("delay", [0.008, 0.018])
def test_impacts_come_out_too_hard_without_compensation_and_not_with_it(delay):
    _, st = _toy(False, delay, unilateral=True, T=0.5)
    assert st.impacts == 1 and st.cor > 1.05                       # the delay adds energy to the bounce
    _, st = _toy(True, delay, unilateral=True, T=0.5)
    assert st.impacts == 1 and 0.0 <= st.cor <= 1.0
    assert st.e_lab - st.w_sim < 0.1 * 0.5 * 0.27 * 0.05 ** 2  # < 10 % of the approach energy (one-step prediction)

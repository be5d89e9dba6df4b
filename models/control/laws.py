"""The non-MPC control laws: joint-space impedance during contact and PD stow along a quintic."""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def impedance_accel(q: np.ndarray, dq: np.ndarray, q_ref: np.ndarray, omega: float, zeta: float) -> np.ndarray:
    """Joint-space impedance about the configuration at the grasp: ddq = omega^2 (q_ref - q) - 2 zeta omega dq.

    Realised through the arm's own inertia (computed torque), the TCP behaves as a spring-damper of natural frequency
    omega whatever the configuration: soft enough that the held target's momentum is taken up by small joint motions
    (the contact wrench stays at the level of target mass x TCP acceleration), slow enough for the control rate.
    """
    return omega * omega * (q_ref - q) - 2.0 * zeta * omega * dq


def quintic(q0: np.ndarray, q1: np.ndarray, T: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest quintic from q0 to q1 in T: position, velocity, acceleration at t (clamped to [0, T])."""
    s = min(max(t / T, 0.0), 1.0)
    d = q1 - q0
    pos = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T if t < T else np.zeros_like(d)
    acc = d * (60 * s - 180 * s**2 + 120 * s**3) / T**2 if t < T else np.zeros_like(d)
    return pos, vel, acc


def quintic_duration(q0: np.ndarray, q1: np.ndarray, speed: float) -> float:
    """Duration that keeps the quintic's peak joint speed (15/8 of the mean) at `speed`."""
    return max(1.875 * float(np.max(np.abs(q1 - q0))) / speed, 0.5)


def pd_accel(q, dq, q_ref, dq_ref, ddq_ref, omega, zeta) -> np.ndarray:
    """Computed-torque PD: ddq = ddq_ref + omega^2 (q_ref - q) + 2 zeta omega (dq_ref - dq)."""
    return ddq_ref + omega * omega * (q_ref - q) + 2.0 * zeta * omega * (dq_ref - dq)

"""Clohessy-Wiltshire (Hill) relative motion about a circular orbit: equations of motion and closed form."""
from __future__ import annotations

import numpy as np

# Hill frame H (ARCHITECTURE.md): x radial outward, y along-track, z orbit normal; n the reference mean motion.


def clohessy_wiltshire_acceleration(n: float, p: np.ndarray, v: np.ndarray, f_over_m: np.ndarray | None = None
                                    ) -> np.ndarray:
    """Relative acceleration in H (m/s^2): xdd = 3n^2 x + 2n yd, ydd = -2n xd, zdd = -n^2 z, plus force/mass."""
    a = np.array([3.0 * n * n * p[0] + 2.0 * n * v[1], -2.0 * n * v[0], -n * n * p[2]])
    return a if f_over_m is None else a + f_over_m


def clohessy_wiltshire_state(n: float, p0: np.ndarray, v0: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form unforced CW solution: position (m) and velocity (m/s) in H at t from p0, v0 at 0."""
    x0, y0, z0 = p0
    vx0, vy0, vz0 = v0
    nt = n * t
    s, c = np.sin(nt), np.cos(nt)
    p = np.array([
        (4.0 - 3.0 * c) * x0 + s / n * vx0 + 2.0 / n * (1.0 - c) * vy0,
        6.0 * (s - nt) * x0 + y0 - 2.0 / n * (1.0 - c) * vx0 + (4.0 * s - 3.0 * nt) / n * vy0,
        c * z0 + s / n * vz0,
    ])
    v = np.array([
        3.0 * n * s * x0 + c * vx0 + 2.0 * s * vy0,
        -6.0 * n * (1.0 - c) * x0 - 2.0 * s * vx0 + (4.0 * c - 3.0) * vy0,
        -n * s * z0 + c * vz0,
    ])
    return p, v

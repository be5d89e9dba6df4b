"""The target's RK4 step as generated C (models.native): models.target's float-form equations, without the Python per stage.

`build_function` runs the very code of models.target (`_derivative_floats` and the RK4 combination of `_rk4_floats`)
on CasADi symbols instead of floats, so the generated C does the same IEEE operations in the same order: the compiled
step gives the float form's numbers bit for bit (tests/models/test_target.py checks it over random states). The
target's numbers (fixture offset, mass, inertias) are an input, so one library serves every parameter set.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

NAME = "target_rk4"
N_PAR = 7  # r_T_G (3), mass, principal inertias (3)


def pack_params(model) -> np.ndarray:
    r_TG, _q, m, I = model.floats
    return np.array([*r_TG, m, *I], dtype=float)


def build_function() -> ca.Function:
    """target_rk4(x[13], n, force[3], torque_G[3], dt, par[7]) -> x_next[13] (quaternion renormalised; NaN if 0)."""
    from models.target import _derivative_floats

    x, n, f, tg = ca.SX.sym("x", 13), ca.SX.sym("n"), ca.SX.sym("force", 3), ca.SX.sym("torque_G", 3)
    dt, par = ca.SX.sym("dt"), ca.SX.sym("par", N_PAR)
    x0 = [x[i] for i in range(13)]
    fs, ts = (f[0], f[1], f[2]), (tg[0], tg[1], tg[2])
    r_TG, m, I = (par[0], par[1], par[2]), par[3], (par[4], par[5], par[6])
    # the body of models.target._rk4_floats, line for line
    h2 = 0.5 * dt
    k1 = _derivative_floats(x0, n, fs, ts, r_TG, m, I)
    k2 = _derivative_floats([a + h2 * b for a, b in zip(x0, k1)], n, fs, ts, r_TG, m, I)
    k3 = _derivative_floats([a + h2 * b for a, b in zip(x0, k2)], n, fs, ts, r_TG, m, I)
    k4 = _derivative_floats([a + dt * b for a, b in zip(x0, k3)], n, fs, ts, r_TG, m, I)
    s = dt / 6.0
    out = [a + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x0, k1, k2, k3, k4)]
    qx, qy, qz, qw = out[6:10]
    norm = ca.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    nan = ca.SX(float("nan"))
    out[6:10] = [ca.if_else(norm != 0.0, c / norm, nan) for c in (qx, qy, qz, qw)]
    return ca.Function(NAME, [x, n, f, tg, dt, par], [ca.vertcat(*out)],
                       ["x", "n", "force", "torque_G", "dt", "par"], ["x_next"])


class CompiledRK4:
    """`step(x, dt, n, force, torque_G)` -> the next state as a list, through the compiled function."""

    def __init__(self, model, fn):
        self._fn = fn
        self.x, self.n, self.f, self.tg, self.dt, self.par = fn.inputs
        self.x_next = fn.outputs[0]
        self.par[:] = pack_params(model)
        self.source = fn.source

    def step(self, x, dt: float, n: float, force, torque_G) -> list:
        self.x[:] = x
        self.n[0], self.dt[0] = n, dt
        self.f[:], self.tg[:] = force, torque_G
        self._fn.run()
        return self.x_next.tolist()


def compiled_rk4(model, compile_if_missing: bool = True) -> CompiledRK4 | None:
    """The compiled step for this target (compiled once if needed); None without a compiler or with HILS_NATIVE=0."""
    from models import native

    fn = native.load(NAME, __file__, build_function, (13, 1, 3, 3, 1, N_PAR), (13,), compile_if_missing)
    return CompiledRK4(model, fn) if fn is not None else None

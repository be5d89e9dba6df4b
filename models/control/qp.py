"""A dense QP solved by a CasADi conic plugin, warm-started from the previous solution; status and time per solve."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

# MPC status codes (interfaces/controller.py documents them on the mpc_status output)
OK, NOT_CONVERGED, INFEASIBLE, SOLVER_ERROR, IDLE = 0, 1, 2, 3, -1


@dataclass
class QPResult:
    x: np.ndarray
    status: int
    seconds: float
    message: str


def _quiet(fn):
    """Run fn with file descriptor 1 pointed at /dev/null: qpOASES prints a banner on stdout on its first solve."""
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        return fn()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


class DenseQP:
    """min 1/2 x'Hx + g'x  s.t.  lbx <= x <= ubx, lba <= A x <= uba; dense H (n x n) and A (m x n).

    solver: "qpoases" (active set, hot-started by CasADi between calls on the same instance) or "daqp" (dense active
    set); the primal and dual solution of the last call is passed as the warm start of the next.
    """

    def __init__(self, n: int, m: int, solver: str = "qpoases", max_iter: int = 200):
        self.n, self.m, self.solver = n, m, solver
        sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        opts = {"error_on_fail": False}
        if solver == "qpoases":
            opts.update({"printLevel": "none", "nWSR": max_iter, "sparse": False, "schur": False,
                         "enableRegularisation": True})
        elif solver == "daqp":
            opts.update({"daqp": {"iter_limit": max_iter}})
        self._S = _quiet(lambda: ca.conic("mpc_qp", solver, sp, opts))
        self._warm = None
        self._first = True

    def reset(self) -> None:
        self._warm = None

    def solve(self, H, g, A, lba, uba, lbx, ubx) -> QPResult:
        args = dict(h=H, g=g, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        if self._warm is not None:
            args.update(self._warm)
        t0 = time.perf_counter()
        try:
            r = _quiet(lambda: self._S(**args)) if self._first else self._S(**args)
        except RuntimeError as e:
            return QPResult(np.zeros(self.n), SOLVER_ERROR, time.perf_counter() - t0, f"solver error: {e}")
        dt = time.perf_counter() - t0
        self._first = False
        st = self._S.stats()
        x = np.array(r["x"]).reshape(-1)
        if not st.get("success", False) or not np.all(np.isfinite(x)):
            msg = str(st.get("return_status", "failed"))
            self._warm = None
            code = INFEASIBLE if "infeas" in msg.lower() else NOT_CONVERGED
            return QPResult(x, code, dt, f"{self.solver}: {msg}")
        self._warm = {"x0": r["x"], "lam_x0": r["lam_x"], "lam_a0": r["lam_a"]}
        return QPResult(x, OK, dt, "")


def max_violation(x, A, lba, uba, lbx, ubx) -> float:
    """Largest amount by which x breaks its bounds or constraints (0 when feasible)."""
    ax = A @ x
    return float(max(0.0, np.max(lbx - x), np.max(x - ubx), np.max(lba - ax, initial=0.0), np.max(ax - uba, initial=0.0)))

"""A dense QP solved by a CasADi conic plugin, warm-started from the previous solution; status and time per solve."""
from __future__ import annotations

import ctypes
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


_LIBC = ctypes.CDLL(None)


def _quiet(fn):
    """Run fn with file descriptor 1 pointed at /dev/null: qpOASES prints a banner on stdout on its first solve.

    C's stdout buffer is flushed before fd 1 is restored (into /dev/null): on a pipe the banner would otherwise sit
    in that buffer and come out later."""
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        return fn()
    finally:
        _LIBC.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


class DenseQP:
    """min 1/2 x'Hx + g'x  s.t.  lbx <= x <= ubx, lba <= A x <= uba; dense H (n x n) and A (m x n).

    solver: "qpoases" (active set, hot-started by CasADi between calls on the same instance) or "daqp" (dense active
    set); the primal and dual solution of the last call is passed as the warm start of the next.

    The solver runs on numpy arrays bound once to a CasADi FunctionBuffer: no conversion of H and A per call
    (CasADi turns a numpy argument into a DM element by element, 0.85 ms of a 1 ms arm solve). `solve` copies its
    arguments into the bound arrays; a caller may also write them in place (`self.H`, `self.A`, ...) and call
    `solve_bound`.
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
        # CasADi reads the nonzeros column-major: H and A live transposed in C order (Ht[j, i] = H[i, j]); the
        # public H and A are their transposed views, so writing H[i, j] or A[i, j] lands where CasADi reads it
        self._Ht, self._At = np.zeros((n, n)), np.zeros((n, m))
        self.H, self.A = self._Ht.T, self._At.T
        self.g, self.lba, self.uba, self.lbx, self.ubx = (np.zeros(k) for k in (n, m, m, n, n))
        self._x0, self._lam_x0, self._lam_a0 = np.zeros(n), np.zeros(n), np.zeros(m)
        self._x, self._lam_x, self._lam_a, self._cost = np.zeros(n), np.zeros(n), np.zeros(m), np.zeros(1)
        bound_in = {"h": self._Ht, "g": self.g, "a": self._At, "lba": self.lba, "uba": self.uba, "lbx": self.lbx,
                    "ubx": self.ubx, "x0": self._x0, "lam_x0": self._lam_x0, "lam_a0": self._lam_a0}
        bound_out = {"x": self._x, "lam_x": self._lam_x, "lam_a": self._lam_a, "cost": self._cost}
        self._fb, self._eval = _quiet(self._S.buffer)  # a new memory: qpOASES prints its banner here
        self._keep = []  # the bound arrays (and the empty ones for unused inputs) must outlive the buffer
        for i, name in enumerate(self._S.name_in()):
            a = bound_in.get(name)
            if a is None:
                a = np.zeros(self._S.nnz_in(i))  # inputs the dense QP does not use (SOCP data): empty
            assert a.size == self._S.nnz_in(i), (name, a.size, self._S.nnz_in(i))
            self._keep.append(a)
            self._fb.set_arg(i, memoryview(a.reshape(-1)))
        for i, name in enumerate(self._S.name_out()):
            a = bound_out[name]
            assert a.size == self._S.nnz_out(i), (name, a.size, self._S.nnz_out(i))
            self._keep.append(a)
            self._fb.set_res(i, memoryview(a))
        self._first = True

    def reset(self) -> None:
        """Forget the warm start: the next solve starts cold (x0 = 0, multipliers 0, CasADi's defaults)."""
        self._x0[:] = 0.0
        self._lam_x0[:] = 0.0
        self._lam_a0[:] = 0.0

    def solve(self, H, g, A, lba, uba, lbx, ubx) -> QPResult:
        self.H[...] = H
        self.A[...] = A
        self.g[:], self.lba[:], self.uba[:], self.lbx[:], self.ubx[:] = g, lba, uba, lbx, ubx
        return self.solve_bound()

    def solve_bound(self) -> QPResult:
        """Solve with the data now in the bound arrays (H, g, A, lba, uba, lbx, ubx)."""
        t0 = time.perf_counter()
        try:
            _quiet(self._eval) if self._first else self._eval()
        except RuntimeError as e:
            self.reset()
            return QPResult(np.zeros(self.n), SOLVER_ERROR, time.perf_counter() - t0, f"solver error: {e}")
        dt = time.perf_counter() - t0
        self._first = False
        x = self._x.copy()
        st = self._fb.stats()
        if not st.get("success", False) or not np.all(np.isfinite(x)):
            msg = str(st.get("return_status", "failed"))
            self.reset()
            code = INFEASIBLE if "infeas" in msg.lower() else NOT_CONVERGED
            return QPResult(x, code, dt, f"{self.solver}: {msg}")
        self._x0[:], self._lam_x0[:], self._lam_a0[:] = self._x, self._lam_x, self._lam_a
        return QPResult(x, OK, dt, "")


def max_violation(x, A, lba, uba, lbx, ubx) -> float:
    """Largest amount by which x breaks its bounds or constraints (0 when feasible)."""
    ax = A @ x
    return float(max(0.0, np.max(lbx - x), np.max(x - ubx), np.max(lba - ax, initial=0.0), np.max(ax - uba, initial=0.0)))

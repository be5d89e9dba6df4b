"""A CasADi Function evaluated on numpy arrays bound once (FunctionBuffer): no per-call conversion to and from DM."""
from __future__ import annotations

import casadi as ca
import numpy as np


class BufferedFunction:
    """Calls `f` with dense numpy inputs and returns its dense outputs as numpy arrays, bit for bit what
    `np.array(f(*args))` gives, without CasADi's element-by-element conversions (~6 us per 6x6 output, ~20 us per
    input). The returned arrays are fresh copies; `call_views` returns the bound output arrays themselves (valid until
    the next call)."""

    def __init__(self, f: ca.Function):
        self.f = f
        self._fb, self._eval = f.buffer()
        # CasADi reads and writes nonzeros column-major: each bound array is the C-order transpose of the value,
        # exposed through its transposed view (a column vector is stored as it is)
        self._in_t = [np.zeros(f.sparsity_in(i).shape[::-1]) for i in range(f.n_in())]
        self._out_t = [np.zeros(f.sparsity_out(i).shape[::-1]) for i in range(f.n_out())]
        for i, sp in enumerate(f.sparsity_in(i) for i in range(f.n_in())):
            if not sp.is_dense():
                raise ValueError(f"{f.name()}: input {i} is not dense")
            self._fb.set_arg(i, memoryview(self._in_t[i].reshape(-1)))
        # a structurally sparse output (structural zeros, e.g. a Jacobian column) is written into its nonzeros and
        # scattered into the dense array after each call; its structural zeros stay 0.0
        self._scatter = []
        for i in range(f.n_out()):
            sp = f.sparsity_out(i)
            if sp.is_dense():
                self._fb.set_res(i, memoryview(self._out_t[i].reshape(-1)))
            else:
                nz = np.zeros(sp.nnz())
                self._fb.set_res(i, memoryview(nz))
                self._scatter.append((self._out_t[i].reshape(-1), np.array(sp.find(), dtype=np.intp), nz))
        self.inputs = [a.T for a in self._in_t]
        self.outputs = [a.T for a in self._out_t]

    def call_views(self, *args) -> list[np.ndarray]:
        for view, a in zip(self.inputs, args):
            view[...] = np.reshape(a, view.shape)
        self._eval()
        if self._fb.ret() != 0:
            raise RuntimeError(f"{self.f.name()}: evaluation failed (code {self._fb.ret()})")
        for dense, idx, nz in self._scatter:
            dense[idx] = nz
        return self.outputs

    def __call__(self, *args) -> list[np.ndarray]:
        return [np.array(o, order="C") for o in self.call_views(*args)]  # C order, as np.array(DM) gives

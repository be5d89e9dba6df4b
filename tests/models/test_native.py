"""Compiled model steps (models.native): the target's equals its float form bit for bit; switches and names hold."""
from __future__ import annotations

import numpy as np
import pytest

from models import native
from models import target as tg
from models import target_native as tn


@pytest.fixture(scope="module")
def target():
    return tg.make_target({})


def test_compiled_target_step_is_the_float_form_bit_for_bit(target):
    k = tn.compiled_rk4(target)
    if k is None:
        pytest.skip("no C compiler: the target runs its float form only")
    rng = np.random.default_rng(0)
    for _ in range(500):
        x = rng.standard_normal(13)
        x[6:10] /= np.linalg.norm(x[6:10])
        n = float(rng.choice([0.0, 0.00113]))
        f, t = tuple(rng.standard_normal(3)), tuple(0.01 * rng.standard_normal(3))
        dt = float(rng.choice([1e-3, 1e-2]))
        assert k.step(x, dt, n, f, t) == tg._rk4_floats(target, x.tolist(), dt, n, f, t)
    zero = np.zeros(13)  # a zero quaternion: NaN, as the float form gives
    assert np.isnan(k.step(zero, 1e-3, 0.0, (0.0,) * 3, (0.0,) * 3)[6:10]).all()


def test_propagation_with_and_without_the_compiled_step_agree_exactly(target, monkeypatch):
    x0 = tg.initial_state(target)
    w = np.array([0.2, -0.1, 0.05, 0.001, 0.0, -0.002])
    runs = []
    for flag in ("1", "0"):
        monkeypatch.setenv("HILS_NATIVE", flag)
        tg._native.cache_clear()
        x = x0
        for k in range(200):
            x = tg.propagate_target(target, x, k * 1e-3, 1e-3, 0.00113, w)
        runs.append(x)
    tg._native.cache_clear()
    assert np.array_equal(runs[0], runs[1])


def test_library_names_follow_the_source(tmp_path):
    """An edited model gets a new library name: the key hashes the defining module (and native.py, CasADi, flags)."""
    a = tmp_path / "a.py"
    a.write_text("x = 1\n")
    k1 = native.key(a)
    a.write_text("x = 2\n")
    assert native.key(a) != k1 and len(k1) == 16

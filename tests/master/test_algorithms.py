"""The master algorithms on the native C FMUs: Jacobi and Gauss-Seidel numbers, communication points, multi-rate,
algebraic loops, model exchange, and the errors a run reports (discard, NaN, bad connections)."""
from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from master.execution import Execution
from master.recorder import Recorder
from master.system import System
from tests.master.conftest import add_units, rewrite_md, set_unit

H = 1e-3
TWO_PI = 2 * math.pi


def run(system, algorithm, path):
    res = Execution(system, algorithm, [Recorder(path)]).run()
    table = pq.read_table(path) if path.exists() else None
    return res, table


def col(table, name):
    return table[name].to_numpy()


def chain(fmus, versions, k=2.0, offset=0.0, stop=1.0):
    """source -> g1 -> g2 -> ... with versions = (source version, gain1 version, ...)."""
    s = System("chain", start=0.0, stop=stop, step=H)
    s.add("src", fmus["source", versions[0]], {"offset": offset} if offset else {})
    prev = "src.y"
    for n, v in enumerate(versions[1:], 1):
        s.add(f"g{n}", fmus["gain", v], {"k": k})
        s.connect(prev, f"g{n}.u")
        prev = f"g{n}.y"
    return s


VERSION_SETS = {"fmi2": (2, 2, 2, 2), "fmi3": (3, 3, 3, 3), "mixed": (3, 2, 3, 2)}


# ---- Jacobi and Gauss-Seidel on a chain ----------------------------------------------------------

@pytest.mark.parametrize("versions", VERSION_SETS.values(), ids=VERSION_SETS.keys())
def test_jacobi_chain_one_step_delay_per_connection(fmus, versions, tmp_path):
    k = 2.0
    res, tb = run(chain(fmus, versions, k), "jacobi", tmp_path / "out.parquet")
    assert res.error is None and res.loops == [] and res.steps_done == 1000
    t = col(tb, "time")
    assert len(t) == 1001
    assert np.max(np.abs(col(tb, "src.y") - np.sin(TWO_PI * t))) < 1e-12
    for n in range(1, 4):
        y = col(tb, f"g{n}.y")
        expected = k ** n * np.sin(TWO_PI * (t - n * H))
        assert np.max(np.abs(y[n:] - expected[n:])) < 1e-12, n
        assert np.all(y[:n] == 0.0)  # sin(0) propagated through initialization, held until the delay has passed


@pytest.mark.parametrize("versions", VERSION_SETS.values(), ids=VERSION_SETS.keys())
def test_jacobi_initialization_propagates_start_values(fmus, versions, tmp_path):
    """With an offset the t=0 values are non-zero: the initialization exchange carries them through the chain,
    so gain_n(t_k) = k^n * src(max(t_k - n h, 0)) for every k, including k < n."""
    k, off = 2.0, 1.5
    res, tb = run(chain(fmus, versions, k, offset=off), "jacobi", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    for n in range(1, 4):
        expected = k ** n * (np.sin(TWO_PI * np.maximum(t - n * H, 0.0)) + off)
        assert np.max(np.abs(col(tb, f"g{n}.y") - expected)) < 1e-12, n
        assert col(tb, f"g{n}.y")[0] == k ** n * off


@pytest.mark.parametrize("versions", VERSION_SETS.values(), ids=VERSION_SETS.keys())
def test_gauss_seidel_chain_has_no_delay(fmus, versions, tmp_path):
    k = 2.0
    res, tb = run(chain(fmus, versions, k, offset=0.25), "gauss-seidel", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    for n in range(1, 4):
        expected = k ** n * (np.sin(TWO_PI * t) + 0.25)
        assert np.max(np.abs(col(tb, f"g{n}.y") - expected)) < 1e-12, n


def test_gauss_seidel_order_ignores_declaration_order(fmus, tmp_path):
    """Components added downstream-first still step upstream-first."""
    s = System("rev", stop=0.1, step=H)
    s.add("g2", fmus["gain", 2], {"k": 3.0})
    s.add("g1", fmus["gain", 3], {"k": 2.0})
    s.add("src", fmus["source", 2])
    s.connect("g1.y", "g2.u")
    s.connect("src.y", "g1.u")
    res, tb = run(s, "gauss-seidel", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    assert np.max(np.abs(col(tb, "g2.y") - 6.0 * np.sin(TWO_PI * t))) < 1e-12


# ---- communication points ------------------------------------------------------------------------

@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("start,n", [(0.0, 1000), (0.1, 10000)])
def test_communication_points_are_start_plus_k_h(fmus, algorithm, start, n, tmp_path):
    s = System("cp", start=start, stop=start + n * H, step=H)
    s.add("src", fmus["source", 2])
    s.add("g", fmus["gain", 3])
    s.connect("src.y", "g.u")
    res, tb = run(s, algorithm, tmp_path / "out.parquet")
    assert res.error is None and res.steps_done == n
    t = col(tb, "time")
    assert np.array_equal(t, np.arange(n + 1) * H + start)
    # the FMUs saw the same times: the source's output is sin(2 pi t_k) at every recorded point
    assert np.max(np.abs(col(tb, "src.y") - np.sin(TWO_PI * t))) < 1e-12


# ---- multi-rate ----------------------------------------------------------------------------------

def multirate_system(fmus, m, stop=0.2):
    s = System("mr", stop=stop, step=H)
    s.add("src", fmus["source", 2], {"offset": 0.5})
    s.add("int", fmus["integrator", 2], {"x0": 0.25}, step_multiple=m)
    s.add("g", fmus["gain", 2], {"k": 1.0})
    s.connect("src.y", "int.u")
    s.connect("int.x", "g.u")
    return s


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_multirate_integrator_holds_its_input(fmus, algorithm, tmp_path):
    """The integrator steps every 4 base steps (step 4h) on one input value, held for its whole step:
    x(t_{4j}) = x0 + sum_{i<j} u_i * 4h. Jacobi: u_i = u(t_{4i}), the value at the start of its step.
    Gauss-Seidel: the source has already stepped one base step, so u_i = u(t_{4i+1})."""
    m = 4
    res, tb = run(multirate_system(fmus, m), algorithm, tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    u = np.sin(TWO_PI * t) + 0.5
    x = col(tb, "int.x")
    ends = np.arange(0, len(t), m)  # t_{4j}: the end of the integrator's steps
    seen = ends[:-1] + (1 if algorithm == "gauss-seidel" else 0)
    expected = 0.25 + np.concatenate([[0.0], np.cumsum(u[seen] * m * H)])
    assert np.max(np.abs(x[ends] - expected)) < 1e-12


def test_multirate_slow_output_is_held_for_fast_consumers(fmus, tmp_path):
    """libcosim semantics (fixed_step_algorithm transfers a connection only when stepCounter % lcm(m_src, m_dst)
    == 0): a fast consumer of a slow output sees the value of the slow component's last *completed* step,
    x(t_{4j}), during t_{4j} .. t_{4j+3}, never the value at the end of the step still in progress."""
    m = 4
    res, tb = run(multirate_system(fmus, m), "jacobi", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    u = np.sin(TWO_PI * t) + 0.5
    x_end = 0.25 + np.concatenate([[0.0], np.cumsum(u[0:-1:m] * m * H)])  # x(t_{4j}), j = 0, 1, ...
    gu = col(tb, "g.y")  # k = 1: the gain's input, one base step later (Jacobi)
    k = np.arange(1, len(t))
    held = x_end[(k - 1) // m]  # the input the gain stepped on at t_{k-1}: x at the last boundary <= t_{k-1}
    assert np.max(np.abs(gu[1:] - held)) < 1e-12


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_integrator_constant_input(fmus, algorithm, tmp_path):
    s = System("int", stop=1.0, step=H)
    s.add("src", fmus["source", 3], {"frequency": 0.0, "offset": 2.5})
    s.add("int", fmus["integrator", 3], {"x0": 1.0})
    s.connect("src.y", "int.u")
    res, tb = run(s, algorithm, tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    assert np.max(np.abs(col(tb, "int.x") - (1.0 + 2.5 * t))) < 1e-12


# ---- algebraic loops -----------------------------------------------------------------------------

def loop_system(fa, fb):
    s = System("loop", stop=0.05, step=H)
    s.add("a", fa, {"k": 0.5, "c": 1.0})
    s.add("b", fb, {"k": 0.5})
    s.connect("a.y", "b.u")
    s.connect("b.y", "a.u")
    return s


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("versions", [(2, 2), (3, 3), (2, 3)])
def test_algebraic_loop_iterated_to_fixed_point(fmus, algorithm, versions, tmp_path):
    res, tb = run(loop_system(fmus["gain", versions[0]], fmus["gain", versions[1]]), algorithm,
                  tmp_path / "out.parquet")
    assert res.error is None
    assert len(res.loops) == 1
    names = set(res.loops[0])
    assert {"a.y", "b.u", "b.y", "a.u"} <= names
    assert np.max(np.abs(col(tb, "a.y") - 4.0 / 3.0)) < 1e-9
    assert np.max(np.abs(col(tb, "b.y") - 2.0 / 3.0)) < 1e-9


def test_algebraic_loop_without_state_access_is_refused(fmus, tmp_path):
    nostate = rewrite_md(fmus["gain", 2], tmp_path / "gain_nostate.fmu",
                         lambda x: x.replace('canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"'))
    res, tb = run(loop_system(fmus["gain", 2], nostate), "jacobi", tmp_path / "out.parquet")
    assert res.error is not None
    msg = str(res.error)
    assert "algebraic loop" in msg and "cannot get and set" in msg
    for name in ("a.y", "b.u", "b.y", "a.u"):
        assert name in msg
    assert "component b" in msg
    assert res.steps_done == 0


# ---- model exchange ------------------------------------------------------------------------------

@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_model_exchange_fmu(fmus, algorithm, tmp_path):
    s = System("me", stop=1.0, step=1e-2)
    s.add("me", fmus["me_integrator", 2], {"a": 2.0, "x0": 3.0})
    res, tb = run(s, algorithm, tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    exact = 3.0 * np.exp(-2.0 * t)
    assert np.max(np.abs(col(tb, "me.x") - exact) / exact) < 1e-6


def test_model_exchange_fmu_late_start(fmus, tmp_path):
    s = System("me", start=0.5, stop=1.5, step=1e-2)
    s.add("me", fmus["me_integrator", 2], {"a": 2.0, "x0": 3.0})
    res, tb = run(s, "jacobi", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    exact = 3.0 * np.exp(-2.0 * (t - 0.5))
    assert np.max(np.abs(col(tb, "me.x") - exact) / exact) < 1e-6


def test_model_exchange_start_zero_overrides_default_experiment(fmus, tmp_path):
    """The system's start time 0.0 wins over the FMU's DefaultExperiment startTime (0.0 is not 'unset')."""
    fmu = rewrite_md(fmus["me_integrator", 2], tmp_path / "me_de.fmu", lambda x: x.replace(
        'DefaultExperiment startTime="0"', 'DefaultExperiment startTime="0.3"'))
    s = System("me", start=0.0, stop=1.0, step=1e-2)
    s.add("me", fmu, {"a": 2.0, "x0": 3.0})
    res, tb = run(s, "jacobi", tmp_path / "out.parquet")
    assert res.error is None, res.error
    t = col(tb, "time")
    exact = 3.0 * np.exp(-2.0 * t)
    assert np.max(np.abs(col(tb, "me.x") - exact) / exact) < 1e-6


def test_model_exchange_fmu_with_input(fmus, tmp_path):
    """dx/dt = -a x + u with u held constant by a source: x = u/a + (x0 - u/a) exp(-a t)."""
    s = System("me", stop=1.0, step=1e-2)
    s.add("src", fmus["source", 2], {"frequency": 0.0, "offset": 1.0})
    s.add("me", fmus["me_integrator", 2], {"a": 2.0, "x0": 3.0})
    s.connect("src.y", "me.u")
    res, tb = run(s, "jacobi", tmp_path / "out.parquet")
    assert res.error is None
    t = col(tb, "time")
    exact = 0.5 + 2.5 * np.exp(-2.0 * t)
    assert np.max(np.abs(col(tb, "me.x") - exact) / exact) < 1e-6


# ---- run-time failures ---------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_discard_stops_the_run_and_keeps_the_rows(fmus, version, tmp_path):
    s = System("d", stop=1.0, step=H)
    s.add("src", fmus["source", 2])
    s.add("refuser", fmus["discard", version], {"t_discard": 0.5})
    s.connect("src.y", "refuser.u")
    out = tmp_path / "out.parquet"
    res = Execution(s, "jacobi", [Recorder(out, flush_rows=64)]).run()
    assert res.error is not None
    msg = str(res.error)
    assert "discard" in msg and "refuser" in msg
    assert res.error.component == "refuser"
    assert res.error.time == pytest.approx(0.5, abs=1e-9)
    assert "t=0.5 s" in msg
    assert res.steps_done == 500
    tb = pq.read_table(out)
    t = col(tb, "time")
    assert tb.num_rows == 501 and t[-1] == pytest.approx(0.5, abs=1e-12)
    assert np.array_equal(t, np.arange(501) * H)


@pytest.mark.parametrize("version", [2, 3])
def test_nan_output_is_located(fmus, version, tmp_path):
    s = System("n", stop=1.0, step=H)
    s.add("src", fmus["source", 2])
    s.add("bad", fmus["nan", version], {"t_nan": 0.3})
    s.add("g", fmus["gain", 2])
    s.connect("src.y", "bad.u")
    s.connect("bad.y", "g.u")
    out = tmp_path / "out.csv"
    res = Execution(s, "jacobi", [Recorder(out, flush_rows=50)]).run()
    assert res.error is not None
    msg = str(res.error)
    assert "NaN" in msg and "component bad" in msg and "variable y" in msg
    assert res.error.time == pytest.approx(0.3, abs=1e-9)
    import pyarrow.csv as pacsv

    tb = pacsv.read_csv(out)
    t = col(tb, "time")
    assert t[-1] == pytest.approx(0.3, abs=1e-12) or t[-1] == pytest.approx(0.3 - H, abs=1e-12)
    assert tb.num_rows >= 300
    assert np.all(np.isfinite(col(tb, "src.y")))


# ---- bad connections -----------------------------------------------------------------------------

def two(fmus, a=("source", 2), b=("gain", 2), fa=None, fb=None):
    s = System("two", stop=0.01, step=H)
    s.add("src", fa or fmus[a])
    s.add("g", fb or fmus[b])
    return s


def test_unknown_variable_suggests_the_closest(fmus, tmp_path):
    s = two(fmus)
    s.connect("src.yy", "g.u")
    res = Execution(s).run()
    msg = str(res.error)
    assert "unknown variable" in msg and "closest: y" in msg and "component src" in msg and "variable yy" in msg
    s = two(fmus)
    s.connect("src.y", "g.uu")
    msg = str(Execution(s).run().error)
    assert "unknown variable" in msg and "closest: u" in msg and "component g" in msg and "variable uu" in msg
    s = two(fmus)
    s.connect("src.amplitde", "g.u")
    msg = str(Execution(s).run().error)
    assert "closest: amplitude" in msg


def test_type_mismatch(fmus, tmp_path):
    int_gain = rewrite_md(fmus["gain", 2], tmp_path / "gain_int.fmu", lambda x: x.replace(
        '<ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0.0"/>',
        '<ScalarVariable name="u" valueReference="1" causality="input" variability="discrete"><Integer start="0"/>'))
    s = two(fmus, fb=int_gain)
    s.connect("src.y", "g.u")
    res = Execution(s).run()
    assert res.error is not None
    assert "type mismatch" in str(res.error) and "variable u" in str(res.error)


def test_output_to_output_and_input_as_source(fmus):
    s = two(fmus)
    s.connect("src.y", "g.y")
    msg = str(Execution(s).run().error)
    assert "destination has causality output, not input" in msg
    s = two(fmus)
    s.connect("g.u", "src.y")
    msg = str(Execution(s).run().error)
    assert "source has causality input, not output" in msg
    s = two(fmus)
    s.connect("src.amplitude", "g.u")
    assert "source has causality parameter" in str(Execution(s).run().error)


@pytest.mark.parametrize("version", [2, 3])
def test_unit_mismatch(fmus, version, tmp_path):
    src = rewrite_md(fmus["source", version], tmp_path / "src_m.fmu",
                     lambda x: set_unit(add_units(x, ["Hz", "m", "s"]), "y", "m"))
    gain = rewrite_md(fmus["gain", version], tmp_path / "gain_s.fmu",
                      lambda x: set_unit(add_units(x, ["m", "s"]), "u", "s"))
    s = two(fmus, fa=src, fb=gain)
    s.connect("src.y", "g.u")
    res = Execution(s).run()
    assert res.error is not None
    msg = str(res.error)
    assert "unit mismatch" in msg and "'m'" in msg and "'s'" in msg
    # same unit on both ends is fine
    gain_m = rewrite_md(fmus["gain", version], tmp_path / "gain_m.fmu",
                        lambda x: set_unit(add_units(x, ["m", "s"]), "u", "m"))
    s = two(fmus, fa=src, fb=gain_m)
    s.connect("src.y", "g.u")
    assert Execution(s).run().error is None

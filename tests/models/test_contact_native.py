"""The compiled Contact step (models.contact_native) against the float form it replaces, step by step, every branch."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fmus.contact import ContactAdapter
from interfaces.contact import CONTACT
from models import contact_native
from models.contact import relative_motion_floats
from models.rigid_body import rotation_to_quaternion
from tests.models.test_contact_gripper import _ports_along_a_capture

RTOL = 1e-12
_NONE = -7.7e77  # stands for a None in the state (no previous pose or wrench yet)


def _pair():
    """(compiled adapter, float-form adapter); skips where there is no compiler."""
    fast, ref = ContactAdapter({}), ContactAdapter({})
    if fast.native is None:
        pytest.skip("no compiled Contact step (no gcc, or HILS_NATIVE=0 / HILS_CONTACT_NATIVE=0)")
    ref.native = None
    return fast, ref


def _ports(causality: str, bool_ports: bool) -> dict:
    """Port arrays as the FMU shell hands them (Boolean ports as bool arrays), or all float64 (as tests do)."""
    return {p.name: np.array(p.starts(), dtype=bool if (p.type == "Boolean" and bool_ports) else float)
            for p in CONTACT.ports if p.causality == causality}


def _flat_state(a: ContactAdapter) -> np.ndarray:
    st = a.get_state()
    lw, lp, lr = st["ledger"]
    return np.hstack([lw, lp if lp is not None else [_NONE] * 3, np.ravel(lr) if lr is not None else [_NONE] * 9,
                      *[(w if w is not None else [_NONE] * 6) for w in st["history"]], st["peak"], st["engaged"],
                      st["slipping"], st["rest_p"], np.ravel(st["rest_R"]), st["dissipated"], st["stored"],
                      st["work_in"]]).astype(float)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to RTOL relative (scale at least 1), NaN where the other is NaN."""
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return False
    m = ~np.isnan(b)
    return bool(np.all(np.abs(a[m] - b[m]) <= RTOL * np.maximum(1.0, np.abs(b[m]))))


class _Run:
    """Drives the compiled and the float-form adapter with the same inputs and compares them after every call."""

    def __init__(self, bool_ports: bool = True):
        self.fast, self.ref = _pair()
        self.uf, self.yf = _ports("input", bool_ports), _ports("output", bool_ports)
        self.ur, self.yr = _ports("input", bool_ports), _ports("output", bool_ports)
        self.k = 0
        self.exact = self.fast.native.bit_for_bit
        self.worst = 0.0
        self.seen = dict.fromkeys(("free", "pad +y", "pad -y", "palm", "engage", "engaged", "force slip",
                                   "torque slip", "release", "non-finite", "log3 near pi"), 0)

    def call(self, u: dict, h: float = 1e-3) -> None:
        for d in (self.uf, self.ur):
            for n, v in u.items():
                d[n][:] = v
        engaged_before = bool(self.ref.s.engaged)
        rest_before = (self.ref.s.rest_p_E_G.copy(), self.ref.s.rest_R_E_G.copy())
        last_R = self.ref.ledger.last_R
        if self.k == 0:
            self.fast.initialize(0.0, self.uf, self.yf)
            self.ref.initialize(0.0, self.ur, self.yr)
        else:
            self.fast.step(self.k * h, h, self.uf, self.yf)
            self.ref.step(self.k * h, h, self.ur, self.yr)
        for n in self.yr:
            a, b = self.yf[n].astype(float), self.yr[n].astype(float)
            assert _close(a, b), (self.k, n, a, b)
            if self.exact:
                np.testing.assert_array_equal(a, b, err_msg=f"step {self.k}: {n}")
        a, b = _flat_state(self.fast), _flat_state(self.ref)
        assert _close(a, b), (self.k, "state", a, b)
        if self.exact:
            np.testing.assert_array_equal(a, b, err_msg=f"step {self.k}: state")
        m = np.isfinite(a) & np.isfinite(b)
        self.worst = max(self.worst, float(np.max(np.abs(a[m] - b[m]) / np.maximum(1.0, np.abs(b[m])), initial=0.0)))
        self._classify(u, engaged_before, rest_before, last_R)
        self.k += 1

    def _classify(self, u, engaged_before, rest_before, last_R) -> None:
        s, y, seen = self.ref.s, self.yr, self.seen
        x = relative_motion_floats({n: np.asarray(v, float) for n, v in self.ur.items()})
        if not all(np.isfinite(x.R_H_E)):
            seen["non-finite"] += 1
            return
        f_E = np.array(x.R_H_E).reshape(3, 3).T @ y["wrench_G"][0:3]
        if s.engaged:
            seen["engaged"] += 1
            seen["engage"] += not engaged_before
            seen["force slip"] += not np.array_equal(rest_before[0], s.rest_p_E_G) and engaged_before
            seen["torque slip"] += not np.array_equal(rest_before[1], s.rest_R_E_G) and engaged_before
        else:
            seen["release"] += engaged_before
            seen["free"] += not np.any(f_E)
            seen["pad +y"] += f_E[1] < 0.0
            seen["pad -y"] += f_E[1] > 0.0
            seen["palm"] += f_E[2] > 0.0
        if last_R is not None:
            seen["log3 near pi"] += np.trace(x.R_E_G_array @ last_R.T) < -1.0 + 2e-5


def _inputs(R_H_E, p_H_E, r, R_E_G, v_E, v_G, width, grip, grasped, q_scale=1.0) -> dict:
    return {"p_H_E": p_H_E, "quat_H_E": q_scale * rotation_to_quaternion(R_H_E), "v_E_H": v_E,
            "p_H_G": p_H_E + R_H_E @ r, "quat_H_G": rotation_to_quaternion(R_H_E @ R_E_G), "v_G_H": v_G,
            "width": [width], "grip_force": [grip], "grasped": [grasped]}


def _flip():
    return pin.utils.rotate("x", np.pi)  # z_G = -z_E: the approach posture


def test_scripted_capture_every_branch():
    """The made-up capture of test_contact_gripper (approach, pad and palm, grasp, force and torque slip, release),
    then each pad and the palm on their own, a zero and a NaN quaternion: the two forms agree at every call."""
    run = _Run(bool_ports=True)
    for k in range(1500):
        run.call(_ports_along_a_capture(k))
    R, p = pin.utils.rotate("z", 0.4) @ pin.utils.rotate("y", -0.3), np.array([0.2, 0.1, 1.0])
    v_E, v_G = np.array([0.01, -0.02, 0.0, 0.03, 0.0, -0.05]), np.array([0.0, 0.01, 0.02, 0.0, 0.04, 0.0])
    for side in (1.0, -1.0):  # the bar pressed into one pad, then the other
        for k in range(60):
            run.call(_inputs(R, p, np.array([0.001, side * (0.004 + 0.0001 * k), -0.02]), _flip(), v_E, v_G, 0.012,
                             0.0, False))
    for k in range(60):  # the bar against the palm, fingers wide open
        run.call(_inputs(R, p, np.array([0.0, 0.0, -0.035 - 0.00005 * k]), _flip(), v_E, v_G, 0.08, 0.0, False))
    for k in range(20):  # far away: no force
        run.call(_inputs(R, p, np.array([0.0, 0.0, -0.3]), _flip(), v_E, v_G, 0.08, 0.0, False))
    zero = _inputs(R, p, np.array([0.0, 0.0, -0.02]), _flip(), v_E, v_G, 0.012, 40.0, True)
    zero["quat_H_E"] = np.zeros(4)
    run.call(zero)
    nan = dict(zero, quat_H_E=rotation_to_quaternion(R), quat_H_G=np.array([np.nan, 0.0, 0.0, 1.0]))
    run.call(nan)
    for k in range(5):  # everything after a non-finite input stays as the float form has it (NaN where it is NaN)
        run.call(_inputs(R, p, np.array([0.0, 0.0, -0.02]), _flip(), v_E, v_G, 0.012, 40.0, True))
    assert all(run.seen[k] > 0 for k in run.seen if k != "log3 near pi"), run.seen
    assert min(run.seen[k] for k in ("pad +y", "pad -y", "palm", "engaged", "force slip", "torque slip")) > 10, run.seen


@pytest.mark.parametrize("seed", range(6))
def test_random_sequences(seed):
    """Random walks of the relative pose around the grasp pose with random grasp flags, widths, grip forces, step
    sizes, jumps by pi (log3 at its singular branch), non-unit, zero and NaN quaternions: the forms agree each call."""
    rng = np.random.default_rng(seed)
    run = _Run(bool_ports=bool(seed % 2))
    R, p = pin.utils.rotate("z", rng.uniform(-3, 3)) @ pin.utils.rotate("x", rng.uniform(-1, 1)), rng.normal(size=3)
    r, R_E_G = np.array([0.0, 0.0, -0.02]), _flip()
    grasped, grip, width = False, 0.0, 0.03
    n = 800
    for k in range(n):
        r = r + rng.normal(scale=[4e-4, 4e-4, 6e-4])
        r = np.clip(r, [-0.06, -0.03, -0.06], [0.06, 0.03, 0.01])
        R_E_G = R_E_G @ pin.exp3(rng.normal(scale=0.01, size=3))
        if rng.random() < 0.01:
            R_E_G = R_E_G @ pin.utils.rotate("xyz"[rng.integers(3)], np.pi)
        R = R @ pin.exp3(rng.normal(scale=0.005, size=3))
        if rng.random() < 0.02:
            grasped = not grasped
        grip = float(np.clip(grip + rng.normal(scale=3.0), 0.0, 40.0)) if grasped else 0.0
        width = float(np.clip(width + rng.normal(scale=1e-3), 0.0, 0.11))
        v_E, v_G = rng.normal(scale=0.05, size=6), rng.normal(scale=0.05, size=6)
        u = _inputs(R, p, r, R_E_G, v_E, v_G, width, grip, grasped, q_scale=rng.uniform(0.5, 2.0))
        if k > n - 20 and rng.random() < 0.3:
            u["quat_H_E" if rng.random() < 0.5 else "quat_H_G"] = [np.zeros(4), np.full(4, np.nan)][rng.integers(2)]
        run.call(u, h=float(rng.choice([1e-3, 1e-3, 2e-3, 5e-4])))
    assert run.seen["engaged"] > 0 and run.seen["free"] > 0, run.seen
    if seed == 0:
        print(run.seen, "worst relative difference", run.worst)


def test_phased_random_sequence_every_branch():
    """Phases of press, grasp, drag and twist past the caps with jumps by pi, release, with random twists: every
    branch, log3 at its singular branch included."""
    rng = np.random.default_rng(99)
    run = _Run()
    R, p = np.eye(3), np.zeros(3)
    r, R_E_G = np.array([0.0, 0.0, -0.02]), _flip()
    for k in range(3000):
        phase = (k // 150) % 4
        if phase == 0:     # approach and press: pads and palm
            r = np.array([0.0, 0.006 * np.sin(0.05 * k), -0.02 - 0.02 * abs(np.sin(0.013 * k))])
            grasped, grip, width = False, 0.0, 0.012 + 0.01 * abs(np.sin(0.02 * k))
        elif phase == 1:   # grasp and hold
            grasped, grip, width = True, 40.0, 0.01
            r = r + rng.normal(scale=1e-5, size=3)
        elif phase == 2:   # drag and twist beyond the friction caps at a light grip, jumps by pi now and then
            grasped, grip, width = True, 2.0, 0.01
            r = r + np.array([2e-4, 0.0, 0.0])
            R_E_G = R_E_G @ (pin.utils.rotate("z", np.pi) if k % 50 == 0 else pin.exp3(np.array([0.0, 0.0, 0.01])))
        else:              # released
            grasped, grip, width = False, 0.0, 0.08
            r, R_E_G = np.array([0.0, 0.0, -0.02]), _flip()
        run.call(_inputs(R, p, r, R_E_G, rng.normal(scale=0.02, size=6), rng.normal(scale=0.02, size=6), width,
                         grip, grasped))
    assert all(run.seen[k] > 0 for k in run.seen if k != "non-finite"), {k: int(v) for k, v in run.seen.items()}


def test_state_round_trip_between_the_forms():
    """The compiled step's state is the adapter's JSON state: saved from one form, restored into the other, both go on
    with the same numbers; ports of another dtype go through a copy."""
    fast, ref = _pair()
    uf, yf = _ports("input", True), _ports("output", True)
    for k in range(700):
        for n, v in _ports_along_a_capture(k).items():
            uf[n][:] = v
        (fast.initialize(0.0, uf, yf) if k == 0 else fast.step(k * 1e-3, 1e-3, uf, yf))
    ref.set_state(fast.get_state())
    assert _close(_flat_state(ref), _flat_state(fast))
    back = ContactAdapter({})
    back.set_state(ref.get_state())
    ur, yr = _ports("input", True), _ports("output", True)
    ub = {n: (v.astype(np.float32) if n == "width" else v.copy()) for n, v in ur.items()}  # a float32 port: copied
    yb = {n: v.copy() for n, v in yr.items()}
    for k in range(700, 1000):
        for d in (ur, ub):
            for n, v in _ports_along_a_capture(k).items():
                d[n][:] = v
        ref.step(k * 1e-3, 1e-3, ur, yr)
        back.step(k * 1e-3, 1e-3, ub, yb)
        ur["width"][:] = ub["width"]  # the float32 rounding of the width on both sides
        for n in yr:
            assert _close(yb[n].astype(float), yr[n].astype(float)), (k, n)
    assert _close(_flat_state(back), _flat_state(ref))


def test_rebinds_when_the_port_arrays_change():
    """A new dict or a replaced array is seen at the next call (the step reads the arrays it is handed)."""
    fast, ref = _pair()
    u, y = _ports("input", True), _ports("output", True)
    for n, v in _ports_along_a_capture(600).items():
        u[n][:] = v
    fast.initialize(0.0, u, y)
    ref.initialize(0.0, {n: v.copy() for n, v in u.items()}, {n: v.copy() for n, v in y.items()})
    u2 = {n: v.copy() for n, v in u.items()}
    u2["p_H_G"] = u2["p_H_G"] + 0.001
    y2 = {n: v.copy() for n, v in y.items()}
    fast.step(0.0, 1e-3, u2, y2)
    yr = {n: v.copy() for n, v in y.items()}
    ref.step(0.0, 1e-3, u2, yr)
    for n in yr:
        assert _close(y2[n].astype(float), yr[n].astype(float)), n
    assert not np.array_equal(y2["wrench_G"], y["wrench_G"])


def test_fallback_without_the_compiled_step(monkeypatch):
    """HILS_CONTACT_NATIVE=0 (or HILS_NATIVE=0) runs the float form."""
    monkeypatch.setenv("HILS_CONTACT_NATIVE", "0")
    assert ContactAdapter({}).native is None
    monkeypatch.setenv("HILS_CONTACT_NATIVE", "1")
    monkeypatch.setenv("HILS_NATIVE", "0")
    assert contact_native.compiled_step(ContactAdapter({}).p) is None

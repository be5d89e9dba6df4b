"""Limited second-order tracking of a streamed reference: exact linear steps, acceleration and speed saturation."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

# Per axis: a = kp (r - x) + kd (dr - v), with the reference r(tau) = r0 + dr tau linear within a sub-step.
# In the error coordinates e = r - x, de = dr - v the law is e'' = -kp e - kd de: an undriven linear system whose
# transition over a sub-step is exp(A dt), A = [[0, 1], [-kp, -kd]] (closed form below), so a sub-step without
# saturation is exact whatever its length. When |a| would exceed a_max, or |v| v_max, the axis moves with the
# acceleration clipped to +-a_max (constant over the sub-step) and its speed clipped to +-v_max, both exactly.
# Near the ends of its range an axis's speed towards the end is also capped by the braking curve (braking_cap:
# about sqrt(2 a_max d), d the distance left), so that it can always stop inside the range at a_max.


@dataclass(frozen=True)
class Transition:
    """exp(A dt) for A = [[0, 1], [-kp, -kd]]: [[p00, p01], [p10, p11]]."""

    p00: float
    p01: float
    p10: float
    p11: float


def transition(kp: float, kd: float, dt: float) -> Transition:
    """exp(A dt) = e^(sigma dt) [c(dt) I + s(dt) (A - sigma I)], sigma = -kd/2, (A - sigma I)^2 = (kd^2/4 - kp) I:
    c = cos(w dt), s = sin(w dt)/w for w^2 = kp - kd^2/4 > 0; cosh/sinh above; c = 1, s = dt at critical damping."""
    sigma = -0.5 * kd
    beta2 = 0.25 * kd * kd - kp
    if beta2 < -1e-12 * kp:
        w = math.sqrt(-beta2)
        c, s = math.cos(w * dt), math.sin(w * dt) / w
    elif beta2 > 1e-12 * kp:
        b = math.sqrt(beta2)
        c, s = math.cosh(b * dt), math.sinh(b * dt) / b
    else:
        c, s = 1.0, dt
    e = math.exp(sigma * dt)
    # A - sigma I = [[-sigma, 1], [-kp, -kd - sigma]]
    return Transition(e * (c - s * sigma), e * s, -e * s * kp, e * (c + s * (-kd - sigma)))


def constant_acceleration_step(x: float, v: float, a: float, dt: float, v_lo: float,
                               v_hi: float) -> tuple[float, float, bool]:
    """Move dt with acceleration a, the speed kept in [-v_lo, v_hi] (exactly: a bound may be reached mid-step);
    returns (x, v, whether a speed bound was reached)."""
    if (v >= v_hi and a >= 0.0) or (v <= -v_lo and a <= 0.0):
        return x + v * dt, v, True
    v1 = v + a * dt
    if v1 > v_hi or v1 < -v_lo:
        lim = v_hi if v1 > v_hi else -v_lo
        tl = (lim - v) / a
        return x + v * tl + 0.5 * a * tl * tl + lim * (dt - tl), lim, True
    return x + v * dt + 0.5 * a * dt * dt, v1, False


def track_step(x: float, v: float, r0: float, dr: float, dt: float, kp: float, kd: float, a_max: float,
               v_lo: float, v_hi: float, phi: Transition) -> tuple[float, float, bool, bool]:
    """One sub-step of the limited tracker, speed kept in [-v_lo, v_hi]; returns (x, v, limited, capped) at the end:
    limited if the acceleration or a speed bound was active, capped if a speed bound was reached."""
    if v > v_hi or v < -v_lo:  # above a (shrinking) braking-curve cap: brake at a_max, down to the cap
        a = -a_max if v > v_hi else a_max
        v1 = v + a * dt
        if (v > v_hi and v1 >= v_hi) or (v < -v_lo and v1 <= -v_lo):
            return x + v * dt + 0.5 * a * dt * dt, v1, True, True
        lim = v_hi if v > v_hi else -v_lo
        tl = (lim - v) / a
        return x + v * tl + 0.5 * a * tl * tl + lim * (dt - tl), lim, True, True
    e, de = r0 - x, dr - v
    a0 = kp * e + kd * de
    if abs(a0) <= a_max:
        e1 = phi.p00 * e + phi.p01 * de
        de1 = phi.p10 * e + phi.p11 * de
        v1 = dr - de1
        if abs(kp * e1 + kd * de1) <= a_max and -v_lo <= v1 <= v_hi:
            return r0 + dr * dt - e1, v1, False, False
    a = a_max if a0 > a_max else (-a_max if a0 < -a_max else a0)
    x1, v1, capped = constant_acceleration_step(x, v, a, dt, v_lo, v_hi)
    return x1, v1, True, capped


def braking_cap(a_max: float, d: float, dt: float) -> float:
    """The highest speed towards a range end d away that still stops in time when it is held for dt and then
    braked at a_max: v dt + v^2 / (2 a_max) <= d."""
    if d <= 0.0:
        return 0.0
    ad = a_max * dt
    return -ad + math.sqrt(ad * ad + 2.0 * a_max * d)


def brake_step(x: float, v: float, a_brake: float, dt: float) -> tuple[float, float]:
    """Decelerate at a_brake towards rest and stay there (a protective stop's braking)."""
    if v == 0.0:
        return x, 0.0
    sgn = 1.0 if v > 0.0 else -1.0
    ts = abs(v) / a_brake
    if ts >= dt:
        return x + v * dt - 0.5 * sgn * a_brake * dt * dt, v - sgn * a_brake * dt
    return x + v * ts - 0.5 * sgn * a_brake * ts * ts, 0.0


def second_order_gains(omega_n: float, zeta: float) -> tuple[float, float]:
    """(kp, kd) of a natural frequency (rad/s) and damping ratio: kp = omega_n^2, kd = 2 zeta omega_n."""
    return omega_n * omega_n, 2.0 * zeta * omega_n


# ------------------------------------------------------------------------------------------------ streamed axes
# A command stream sampled at `rate_hz` (ticks t0 + k / rate_hz; the input is held over a doStep, so every tick
# inside one doStep reads the same value), each sample taking effect `latency` later. A sample is accepted as the
# reference r_k after two checks: clamped to [lo, hi] (fault RANGE) and rate-limited to v_max / rate_hz from the
# previous accepted sample (fault SPEED, when it asks for more than v_max (1 + speed_tolerance)). As servoJ's `t`
# argument (one command period), the reference then moves linearly from r_{k-1} to r_k over one period from the
# sample's effect time t_k, with speed dr_k = (r_k - r_{k-1}) rate_hz, and holds r_k after t_k + 1 / rate_hz.
# An axis whose speed has to be cut to the braking curve of its range end raises fault LIMIT (it was heading
# into the end faster than it could stop); reaching lo or hi at all stops it there. With halt_on_fault the first fault latches
# a stop: every axis brakes at a_max to rest and holds, commands are ignored until `unlock` (at rest).

FAULT_RANGE = 1   # a command beyond the range was clamped
FAULT_SPEED = 2   # a command asked for more than the speed limit and was rate-limited
FAULT_LIMIT = 4   # an axis headed into the end of its range faster than it could stop (speed cut), or reached it
EPS_T = 1e-9      # s, time tolerance when comparing event times


@dataclass(frozen=True, eq=False)
class StreamedServoParams:
    """Constant figures of n streamed axes (per-axis tuples)."""

    kp: float                   # 1/s^2, stiffness of the tracking law
    kd: float                   # 1/s, damping of the tracking law
    a_max: tuple[float, ...]    # acceleration limits
    v_max: tuple[float, ...]    # speed limits
    lo: tuple[float, ...]       # range
    hi: tuple[float, ...]
    rate_hz: float              # command sampling rate
    latency: float              # s, from sampling to effect
    dt_internal: float          # s, longest sub-step
    speed_tolerance: float      # 1, relative slack of the speed check (round-off)
    halt_on_fault: bool
    # derived per axis: v_max^2 / (2 a_max), the distance to a range end beyond which the braking curve cannot cap
    # the speed below v_max (plus v_max dt, see _integrate)
    free_distance: tuple = field(init=False, default=())

    def __post_init__(self):
        object.__setattr__(self, "free_distance", tuple(vm * vm / (2.0 * am) for vm, am in zip(self.v_max, self.a_max)))


@dataclass
class StreamedServoState:
    """Everything that evolves; to_json/from_json give an exact JSON round trip."""

    t: float
    t0: float
    x: list
    v: list
    acc: list
    k_next: int = 0
    fifo: list = None           # [[t_eff, [cmd...]], ...]
    r0: list = None             # reference at t_ref (the previous accepted sample)
    dr: list = None             # reference speed until t_hold
    t_ref: float = 0.0
    t_hold: float = 0.0         # from here the reference holds `target`
    target: list = None         # the last accepted sample
    last_cmd: list = None
    stopped: bool = False
    fault: int = 0              # latched reason (halt_on_fault) while stopped
    step_fault: int = 0         # faults during the last advance
    limited: bool = False       # a tracking limit (a_max, v_max) was active during the last advance

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_json(cls, d: dict) -> "StreamedServoState":
        s = cls(**d)
        s.fifo = [[float(a), list(b)] for a, b in s.fifo]
        return s


def servo_initial_state(p: StreamedServoParams, t0: float, x0) -> StreamedServoState:
    x0 = [float(v) for v in x0]
    n = len(x0)
    return StreamedServoState(t=float(t0), t0=float(t0), x=list(x0), v=[0.0] * n, acc=[0.0] * n, k_next=0,
                              fifo=[], r0=list(x0), dr=[0.0] * n, t_ref=float(t0), t_hold=float(t0),
                              target=list(x0), last_cmd=list(x0))


def _tick_time(p: StreamedServoParams, s: StreamedServoState, k: int) -> float:
    return s.t0 + k / p.rate_hz


def _accept(p: StreamedServoParams, s: StreamedServoState, t_eff: float, cmd: list) -> int:
    """Check one due command sample against the range and the speed limit; make it the reference."""
    fault = 0
    step_max = [vm / p.rate_hz for vm in p.v_max]
    out = []
    for i, c in enumerate(cmd):
        if c > p.hi[i]:
            c, fault = p.hi[i], fault | FAULT_RANGE
        elif c < p.lo[i]:
            c, fault = p.lo[i], fault | FAULT_RANGE
        d = c - s.last_cmd[i]
        if abs(d) > step_max[i]:
            if abs(d) > step_max[i] * (1.0 + p.speed_tolerance):
                fault |= FAULT_SPEED
            c = s.last_cmd[i] + math.copysign(step_max[i], d)
        out.append(c)
    s.dr = [(c - c0) * p.rate_hz for c, c0 in zip(out, s.last_cmd)]
    s.r0 = s.last_cmd
    s.t_ref = t_eff
    s.t_hold = t_eff + 1.0 / p.rate_hz
    s.target = out
    s.last_cmd = out
    return fault


# transitions by (kp, kd, dt): sub-steps repeat the same few lengths (dt_internal, the rest to an event)
_TRANSITIONS: dict[tuple[float, float, float], Transition] = {}
_TRANSITIONS_MAX = 4096
# relative margin on the braking-curve shortcut of _integrate, far above the round-off of braking_cap (~1e-16)
FREE_MARGIN = 1e-9


def _transition(kp: float, kd: float, dt: float) -> Transition:
    key = (kp, kd, dt)
    phi = _TRANSITIONS.get(key)
    if phi is None:
        if len(_TRANSITIONS) >= _TRANSITIONS_MAX:
            _TRANSITIONS.clear()
        phi = _TRANSITIONS[key] = transition(kp, kd, dt)
    return phi


def _integrate(p: StreamedServoParams, s: StreamedServoState, t_a: float, t_b: float) -> int:
    """Move every axis from t_a to t_b (no event inside); returns FAULT_LIMIT if an axis hit its range.

    Per axis this is track_step with the speed bounds min(v_max, braking_cap) towards either range end, written out
    for the common case: an axis farther from an end than free_distance + v_max dt (where braking_cap >= v_max, so
    the bound is v_max exactly) skips braking_cap, and a sub-step whose linear (exact) motion keeps within a_max and
    the speed bounds is taken inline with track_step's expressions; every other case calls track_step itself. The
    results are the same floats as the plain loop (tests/models/devices/test_servo_fast.py)."""
    dt = t_b - t_a
    if dt <= 0.0:
        return 0
    fault = 0
    n = len(s.x)
    x, v, acc = s.x, s.v, s.acc
    lo, hi, a_max, v_max = p.lo, p.hi, p.a_max, p.v_max
    if s.stopped:
        for i in range(n):
            xi, vi = x[i], v[i]
            x[i], v[i] = brake_step(xi, vi, a_max[i], dt)
            if x[i] > hi[i] or x[i] < lo[i]:
                x[i] = hi[i] if x[i] > hi[i] else lo[i]
                v[i] = 0.0
                fault |= FAULT_LIMIT
            acc[i] = (v[i] - vi) / dt
        return fault
    kp, kd = p.kp, p.kd
    phi = _transition(kp, kd, dt)
    p00, p01, p10, p11 = phi.p00, phi.p01, phi.p10, phi.p11
    hold = t_a >= s.t_hold - EPS_T
    tau = t_a - s.t_ref
    target, r0s, drs = s.target, s.r0, s.dr
    free = p.free_distance
    limited = s.limited
    for i in range(n):
        if hold:
            r, dr = target[i], 0.0
        else:
            dr = drs[i]
            r = r0s[i] + dr * tau
        vm, am = v_max[i], a_max[i]
        xi, vi = x[i], v[i]
        far = (free[i] + vm * dt) * (1.0 + FREE_MARGIN)
        d = hi[i] - xi
        v_hi = vm if d > far else min(vm, braking_cap(am, d, dt))
        d = xi - lo[i]
        v_lo = vm if d > far else min(vm, braking_cap(am, d, dt))
        done = False
        if -v_lo <= vi <= v_hi:
            e, de = r - xi, dr - vi
            a0 = kp * e + kd * de
            if abs(a0) <= am:
                e1 = p00 * e + p01 * de
                de1 = p10 * e + p11 * de
                v1 = dr - de1
                if abs(kp * e1 + kd * de1) <= am and -v_lo <= v1 <= v_hi:
                    x1 = r + dr * dt - e1
                    done = True
        if not done:
            x1, v1, lim, cap = track_step(xi, vi, r, dr, dt, kp, kd, am, v_lo, v_hi, phi)
            limited = limited or lim
            if cap and ((v1 > 0.0 and v_hi < vm) or (v1 < 0.0 and v_lo < vm)):
                fault |= FAULT_LIMIT
        if x1 > hi[i] or x1 < lo[i]:
            x1 = hi[i] if x1 > hi[i] else lo[i]
            v1 = 0.0
            fault |= FAULT_LIMIT
        x[i], v[i] = x1, v1
        acc[i] = (v1 - vi) / dt
    s.limited = limited
    return fault


# Merging sub-steps. The linear sub-steps are exact whatever their length, so a run of sub-steps in which no axis
# meets a limit (|a| <= a_max, |v| <= v_max, the braking curve above v_max, the range) can be taken as one step up to
# the start of the last sub-step, then the last one as before (its length and the acceleration output over it
# unchanged). Whether a run meets no limit is decided before taking it, from a bound over the whole run: in the error
# coordinates the energy V = kp e^2 + de^2 never grows (dV/dt = -2 kd de^2), so by Cauchy-Schwarz
# |a| = |kp e + kd de| <= sqrt(V0 (kp + kd^2)) and |de| <= sqrt(V0), |v| <= |dr| + sqrt(V0), and the axis moves by at
# most (|dr| + sqrt(V0)) T. The sub-steps' positions and speeds then equal the merged step's to round-off; every
# flag is the same (none is raised). Tested against the plain sub-steps (tests/models/devices/test_fast_paths.py).
MERGE = True           # take certified runs of sub-steps as one step (False: every sub-step, as first written)
MERGE_MIN = 3          # sub-steps a run needs before it is merged (two integrations replace it)
MERGE_MARGIN = 1e-6    # relative margin of the bounds, far above round-off


def _merge_run(p: StreamedServoParams, s: StreamedServoState, tau: float, nxt: float, t_end: float,
               tk: float) -> float | None:
    """The start of the last sub-step of the run of sub-steps the loop of advance_streamed_servo would walk from tau
    (its first sub-step ending at nxt) without an event (tick, command taking effect, end of the step, the reference
    starting to hold), if the run has MERGE_MIN sub-steps or more and no axis can meet a limit over it; else None."""
    f0 = s.fifo[0][0] if s.fifo else None
    th = s.t_hold
    hold = tau >= th - EPS_T
    dti = p.dt_internal
    a, b, n = tau, nxt, 1
    while True:  # the loop's own tests and next sub-step, at b
        if b >= t_end - EPS_T or (tk <= b + EPS_T and tk < t_end - EPS_T) or (f0 is not None and f0 <= b + EPS_T) \
                or (b >= th - EPS_T) != hold:
            break
        c = min(t_end, b + dti, tk)
        if f0 is not None:
            c = min(c, f0)
        if th > b + EPS_T:
            c = min(c, th)
        if c <= b + EPS_T:
            c = min(t_end, b + dti)
        a, b, n = b, c, n + 1
    if n < MERGE_MIN:
        return None
    T = b - tau
    kp, kd = p.kp, p.kd
    ka = math.sqrt(kp + kd * kd)
    keep = 1.0 - MERGE_MARGIN
    ref = tau - s.t_ref
    for i in range(len(s.x)):
        if hold:
            r, dr = s.target[i], 0.0
        else:
            dr = s.dr[i]
            r = s.r0[i] + dr * ref
        e, de = r - s.x[i], dr - s.v[i]
        sv = math.sqrt(kp * e * e + de * de)
        vm, am = p.v_max[i], p.a_max[i]
        vb = abs(dr) + sv
        if not (sv * ka < am * keep and vb < vm * keep):
            return None
        room = (p.free_distance[i] + vm * dti) * (1.0 + FREE_MARGIN) + vm * T * (1.0 + MERGE_MARGIN)
        if not (p.hi[i] - s.x[i] > room and s.x[i] - p.lo[i] > room):
            return None
    return a


def _integrate_linear(p: StreamedServoParams, s: StreamedServoState, t_a: float, t_b: float) -> None:
    """Every axis from t_a to t_b by the exact linear transition (a run _merge_run found free of limits)."""
    dt = t_b - t_a
    phi = transition(p.kp, p.kd, dt)  # lengths vary from run to run: not cached
    hold = t_a >= s.t_hold - EPS_T
    tau = t_a - s.t_ref
    x, v, acc = s.x, s.v, s.acc
    for i in range(len(x)):
        if hold:
            r, dr = s.target[i], 0.0
        else:
            dr = s.dr[i]
            r = s.r0[i] + dr * tau
        e, de = r - x[i], dr - v[i]
        e1 = phi.p00 * e + phi.p01 * de
        v1 = dr - (phi.p10 * e + phi.p11 * de)
        acc[i] = (v1 - v[i]) / dt
        x[i], v[i] = r + dr * dt - e1, v1


def _integrate_reference(p: StreamedServoParams, s: StreamedServoState, t_a: float, t_b: float) -> int:
    """_integrate as first written (track_step per axis with both braking caps); the fast form is tested against it."""
    dt = t_b - t_a
    if dt <= 0.0:
        return 0
    fault = 0
    n = len(s.x)
    v_old = list(s.v)
    if s.stopped:
        for i in range(n):
            s.x[i], s.v[i] = brake_step(s.x[i], s.v[i], p.a_max[i], dt)
    else:
        phi = transition(p.kp, p.kd, dt)
        hold = t_a >= s.t_hold - EPS_T
        tau = t_a - s.t_ref
        for i in range(n):
            r, dr = (s.target[i], 0.0) if hold else (s.r0[i] + s.dr[i] * tau, s.dr[i])
            vm, am = p.v_max[i], p.a_max[i]
            v_hi = min(vm, braking_cap(am, p.hi[i] - s.x[i], dt))
            v_lo = min(vm, braking_cap(am, s.x[i] - p.lo[i], dt))
            s.x[i], s.v[i], lim, cap = track_step(s.x[i], s.v[i], r, dr, dt, p.kp, p.kd, am, v_lo, v_hi, phi)
            s.limited = s.limited or lim
            if cap and ((s.v[i] > 0.0 and v_hi < vm) or (s.v[i] < 0.0 and v_lo < vm)):
                fault |= FAULT_LIMIT
    for i in range(n):
        if s.x[i] > p.hi[i] or s.x[i] < p.lo[i]:
            s.x[i] = p.hi[i] if s.x[i] > p.hi[i] else p.lo[i]
            s.v[i] = 0.0
            fault |= FAULT_LIMIT
        s.acc[i] = (s.v[i] - v_old[i]) / dt
    return fault


def _fault(p: StreamedServoParams, s: StreamedServoState, f: int) -> None:
    if not f:
        return
    s.step_fault |= f
    if p.halt_on_fault and not s.stopped:
        s.stopped = True
        s.fault = f
        s.fifo = []


def _next_event(s: StreamedServoState, tau: float, t_end: float, dti: float, tk: float) -> float:
    """End of the sub-step from tau: the first of t_end, the longest sub-step, the next tick, the next due command
    and the end of the reference ramp (a full sub-step when they all coincide with tau)."""
    nxt = min(t_end, tau + dti, tk)
    if s.fifo:
        nxt = min(nxt, s.fifo[0][0])
    if s.t_hold > tau + EPS_T:
        nxt = min(nxt, s.t_hold)
    if nxt <= tau + EPS_T:
        nxt = min(t_end, tau + dti)
    return nxt


def advance_streamed_servo(p: StreamedServoParams, s: StreamedServoState, t: float, h: float, cmd,
                           unlock: bool = False) -> None:
    """Advance from t to t + h with the command input `cmd` held; faults of this advance in s.step_fault."""
    cmd = [float(c) for c in cmd]
    s.step_fault = 0
    s.limited = False
    if s.stopped and unlock and all(v == 0.0 for v in s.v):
        s.stopped = False
        s.fault = 0
        s.fifo = []
        s.last_cmd = list(s.x)
        s.r0 = list(s.x)
        s.target = list(s.x)
        s.dr = [0.0] * len(s.x)
        s.t_ref = s.t_hold = t
    t_end = t + h
    tau = t
    t0, rate, dti = s.t0, p.rate_hz, p.dt_internal
    while True:
        tk = t0 + s.k_next / rate  # _tick_time(p, s, s.k_next)
        while tk <= tau + EPS_T and tk < t_end - EPS_T:
            if not s.stopped:
                s.fifo.append([tk + p.latency, list(cmd)])
            s.k_next += 1
            tk = t0 + s.k_next / rate
        while s.fifo and s.fifo[0][0] <= tau + EPS_T:
            t_eff, c = s.fifo.pop(0)
            if not s.stopped:
                f = _accept(p, s, t_eff, c)
                if f:
                    _fault(p, s, f)
        if tau >= t_end - EPS_T:
            break
        nxt = _next_event(s, tau, t_end, dti, tk)
        if MERGE and not s.stopped:
            last = _merge_run(p, s, tau, nxt, t_end, tk)
            if last is not None:
                _integrate_linear(p, s, tau, last)
                tau = last
                nxt = _next_event(s, tau, t_end, dti, tk)
        f = _integrate(p, s, tau, nxt)
        if f:
            _fault(p, s, f)
        tau = nxt
    s.t = t_end

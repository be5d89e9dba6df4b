"""Delay compensation of the hybrid HIL loop: a predictor on the lab commands, a two-port passivity observer and
controller on the contact wrench fed back to the simulation."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from models.params import InvalidParameter

# The loop. The simulation's E -> G relative pose goes to the lab (LabMapping -> servoJ arms), where the contact
# happens; the Hex-E wrench comes back and acts on the simulated bodies. Every element between the simulation and
# the lab contact delays: the master's one-step coupling, the arms' command latency, servoJ's one-period
# interpolation, the sensor's sampling and low-pass. A stiff contact behind a delay is not passive: it gives back
# more energy than it took (impacts come out too hard, a grasp rings up).
#
# Predictor. A servoJ axis with the speed feed-forward (models/devices/servo.py) follows a command stream sampled at
# a constant speed exactly, one latency plus one command period late (the arm's command_delay output), and the
# master adds one mapping step. So each arm is commanded lead_* seconds ahead (lead_* < 0: that sum, automatically):
# q_cmd = q + lead dq/dt, dq/dt from the last two mapped targets. The UR5e's joints are solved for the carriage
# where it will be when they take effect (measured rail position + lead_ur5e times its measured speed), not where
# it was commanded: the arm absorbs the rail's servo lag.
#
# Passivity (time-domain passivity, two-port: Ryu and Hannaford; De Stefano, Balachandran and Secchi, IEEE T-RO
# 36(1), 2020, for rendered free-floating dynamics). Per mapping call k (interval h):
#   lab side  E_lab += w_meas . d_lab       the work the lab's relative motion d_lab (twist increment of the
#                                           fixture seen from the TCP, [translation at E, rotation], E axes) did
#                                           against the measured wrench w_meas on the TCP: what the contact took in
#   sim side  W_sim += w_applied . d_sim    the same for the simulated relative motion against the wrench that
#                                           was in force over the interval (applied two calls ago: the master
#                                           delivers an output one call later, the bodies hold it over the next)
# The lab contact is passive, so an ideal loop has W_sim = E_lab; injected = E_lab - W_sim is the energy the loop
# created. With `passivity` on, whenever max(E_lab, 0) > W_sim (the two-port bound, or the one-port one W_sim >= 0
# where the lab reading itself is not passive: sensor lag, tool inertia) the controller adds a damping wrench on the simulated
# relative motion, w_pc = lambda [c_lin d, c_rot theta] / h (d, theta: the last simulated increment, the prediction
# of the next), lambda in [0, 1] chosen to take the whole excess out over one interval, capped at the damping
# c_lin <= pc_damping_max, c_rot <= pc_rot_damping_max (what an explicit 1 kHz step of the light target bears).
# The wrench pair stays internal (equal and opposite about E), so momentum is untouched.

@dataclass(frozen=True)
class CouplingParams:
    predictor: bool
    lead_ur5e: float          # s; < 0: the arm's command delay + one mapping step
    lead_ur10: float          # s; < 0: likewise
    passivity: bool
    pc_damping_max: float     # N s/m
    pc_rot_damping_max: float  # N m s/rad


def make_coupling(p: Mapping[str, Any]) -> CouplingParams:
    vals = {}
    for name in ("lead_ur5e", "lead_ur10", "pc_damping_max", "pc_rot_damping_max"):
        v = float(np.asarray(p[name], float).reshape(-1)[0])
        if not math.isfinite(v) or (v < 0.0 and not name.startswith("lead")):
            raise InvalidParameter(name, f"must be >= 0, got {p[name]!r}")
        vals[name] = v
    for name in ("predictor", "passivity"):
        vals[name] = bool(np.asarray(p[name]).reshape(-1)[0])
    return CouplingParams(**vals)


@dataclass
class CouplingState:
    """What the predictor and the passivity observer remember between calls (JSON round trip exact)."""

    q5_prev: list | None = None       # the last mapped UR5e / UR10 targets before the lead
    q10_prev: list | None = None
    s_meas_prev: float | None = None  # m, the last measured rail position
    X_sim_prev: list | None = None    # simulated T_E_G at the last call (4 x 4 nested lists)
    X_lab_prev: list | None = None    # measured T_E_G at the last call
    w_meas_prev: list | None = None   # the measured wrench at the last call (E axes)
    applied: list = field(default_factory=lambda: [None, None])  # wrenches output one and two calls ago (E axes)
    d_sim_prev: list = field(default_factory=lambda: [0.0] * 6)   # the last simulated increment [d, theta]
    e_lab: float = 0.0                # J
    w_sim: float = 0.0                # J
    e_pc: float = 0.0                 # J, taken out by the passivity controller (its share of w_sim)
    in_impact: bool = False           # impact monitor: a contact without a grasp is under way
    n: list | None = None             # its normal (direction of the first force on the TCP)
    v_in: float = 0.0                 # m/s, approach speed along n when it began
    impacts: int = 0                  # completed impacts (contact, then separation, no grasp)
    cor: float = -1.0                 # coefficient of restitution of the last completed impact (-1: none yet)

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_json(cls, d: dict) -> "CouplingState":
        return cls(**d)


# ------------------------------------------------------------------------------------------------- predictor

def lead_time(lead_param: float, command_delay: float, h: float) -> float:
    """The lead of one arm: the parameter, or (when it is < 0) the arm's command delay plus one mapping step h (the
    master hands a mapping output to the arm one step later)."""
    return lead_param if lead_param >= 0.0 else max(0.0, float(command_delay)) + h


def lead(q: list, q_prev: list | None, h: float, tau: float) -> list:
    """q + tau dq/dt with dq/dt = (q - q_prev) / h (q itself when there is no previous target or tau = 0)."""
    if q_prev is None or tau == 0.0 or h <= 0.0:
        return list(q)
    c = tau / h
    return [a + c * (a - b) for a, b in zip(q, q_prev)]


def rail_for_ur5e(lead_s: float, st: CouplingState, s_meas: float, h: float) -> float:
    """Where the carriage will be when the UR5e's next targets take effect: s_meas + lead_s ds/dt."""
    s_prev = st.s_meas_prev
    st.s_meas_prev = float(s_meas)
    if s_prev is None or h <= 0.0:
        return float(s_meas)
    return float(s_meas + lead_s * (s_meas - s_prev) / h)


# ------------------------------------------------------------------------------------------------- passivity

def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


def increment(X_prev, X) -> list:
    """[d, theta] of the fixture seen from the TCP between two T_E_G (4 x 4, arrays or nested lists): theta =
    log(R R_prev^T), d the displacement of the fixture's material point at E's origin, d = dp - theta x p_mid (first
    order in the step), E axes. On floats: it runs twice per mapping call."""
    if isinstance(X, np.ndarray):
        X = X.tolist()
    if isinstance(X_prev, np.ndarray):
        X_prev = X_prev.tolist()
    (a00, a01, a02, ax), (a10, a11, a12, ay), (a20, a21, a22, az) = X[0], X[1], X[2]
    (b00, b01, b02, bx), (b10, b11, b12, by), (b20, b21, b22, bz) = X_prev[0], X_prev[1], X_prev[2]
    # R_d = R R_prev^T, the entries the log needs
    r00, r11, r22 = a00 * b00 + a01 * b01 + a02 * b02, a10 * b10 + a11 * b11 + a12 * b12, a20 * b20 + a21 * b21 + a22 * b22
    r21, r12 = a20 * b10 + a21 * b11 + a22 * b12, a10 * b20 + a11 * b21 + a12 * b22
    r02, r20 = a00 * b20 + a01 * b21 + a02 * b22, a20 * b00 + a21 * b01 + a22 * b02
    r10, r01 = a10 * b00 + a11 * b01 + a12 * b02, a00 * b10 + a01 * b11 + a02 * b12
    a = math.acos(max(-1.0, min(1.0, 0.5 * (r00 + r11 + r22 - 1.0))))
    k = 0.5 * (a / math.sin(a) if a > 1e-9 else 1.0)
    tx, ty, tz = k * (r21 - r12), k * (r02 - r20), k * (r10 - r01)
    mx, my, mz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
    return [ax - bx - (ty * mz - tz * my), ay - by - (tz * mx - tx * mz), az - bz - (tx * my - ty * mx), tx, ty, tz]


def passivity_step(p: CouplingParams, st: CouplingState, h: float, X_sim: np.ndarray, X_lab: np.ndarray,
                   w_meas: np.ndarray) -> np.ndarray:
    """Update the two ledgers with the interval that just ended and return the wrench to apply to the simulation
    (E axes, [force, torque about E] on the TCP): w_meas plus, with `passivity`, the controller's damping."""
    wm = [float(x) for x in w_meas]
    X_lab, X_sim = X_lab.tolist(), X_sim.tolist()
    if st.X_lab_prev is not None:
        d_lab = increment(st.X_lab_prev, X_lab)
        wp = st.w_meas_prev  # the sensor's samples at both ends of the interval
        st.e_lab += 0.5 * (_dot(wm, d_lab) + _dot(wp, d_lab))
    if st.X_sim_prev is not None:
        d_sim = increment(st.X_sim_prev, X_sim)
        held = st.applied[0]
        if held is not None:
            st.w_sim += _dot(held, d_sim)
        st.d_sim_prev = d_sim
    st.X_lab_prev, st.X_sim_prev = X_lab, X_sim
    st.w_meas_prev = wm
    w = wm
    if p.passivity and h > 0.0:
        # what the loop will have created once the wrench already on its way (output last call) and this one have
        # acted, each over a repeat of the last increment
        d = st.d_sim_prev
        pending = _dot(st.applied[1], d) if st.applied[1] is not None else 0.0
        # the stricter of the two-port bound (no more out than the lab took in) and the one-port one (no net energy
        # out at all): a lab reading that is not passive itself (sensor lag, tool inertia) must not loosen it
        excess = max(st.e_lab, 0.0) - st.w_sim - pending - _dot(wm, d)
        dd = (p.pc_damping_max * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
              + p.pc_rot_damping_max * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]))
        if excess > 0.0 and dd > 0.0:
            lam = min(1.0, excess / (dd / h))
            cl, cr = lam * p.pc_damping_max / h, lam * p.pc_rot_damping_max / h
            w_pc = [cl * d[0], cl * d[1], cl * d[2], cr * d[3], cr * d[4], cr * d[5]]
            st.e_pc += _dot(w_pc, d)
            w = [a + b for a, b in zip(wm, w_pc)]
    st.applied = [st.applied[1], w]
    return np.array(w)


def impact_step(st: CouplingState, w_port: np.ndarray, h: float, grasped: bool) -> None:
    """Coefficient of restitution of each impact the simulation feels: the contact begins with the first force on
    the TCP (normal n along it), ends when the force is gone; cor = -v_out / v_in, v the simulated speed of the
    fixture towards the TCP along n (the last increment over h) at both moments. A contact that ends in a grasp, or
    that fades below the deadband while the fixture still closes in, is no impact."""
    fx, fy, fz = (float(x) for x in w_port[:3])
    nf = math.sqrt(fx * fx + fy * fy + fz * fz)
    k = 1.0 / h if h > 0.0 else 0.0
    vx, vy, vz = (k * x for x in st.d_sim_prev[:3])
    if not st.in_impact:
        if nf > 0.0 and not grasped:
            st.in_impact, st.n = True, [fx / nf, fy / nf, fz / nf]
            st.v_in = (vx * fx + vy * fy + vz * fz) / nf
    elif grasped:
        st.in_impact = False
    elif nf == 0.0:
        st.in_impact = False
        n = st.n
        v_out = vx * n[0] + vy * n[1] + vz * n[2]
        if st.v_in > 0.0 and v_out <= 0.0:  # a bounce; a contact that fades while still closing is none
            st.cor = -v_out / st.v_in
            st.impacts += 1

"""Collision preview of a lab trajectory: limits, speeds, and distances with subdivision so nothing passes through."""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from master.errors import HilsError
from twin.collision import CHUNK, CLEARANCE_HORIZON_M, GROUPS, CollisionModel
from twin.trajectory import Trajectory
from twin.urdf import arm_parameters

DEFAULT_MARGIN_M = 0.02   # m; issue 6: `--margin 0.02`
SUBSTEP_FRACTION = 0.5    # 1; issue 6: subdivide until no point of any link moves more than half the margin
LB_SLACK_M = 1e-9         # m; the coal distances carry ~1e-12 m of solver tolerance; bounds are lowered by this
MAX_CHECKED_CONFIGS = 20_000_000  # assumed: a memory guard (about 2 GB of configurations); beyond it, refuse
LIMIT_TOL = 1e-9          # rad or m; round-off allowed on the limits
WINDOW = 16               # checked configurations per culling window (32 ms at 500 Hz); tuned in bench/twin_bench.py


@dataclass
class Event:
    """A distance event: contact (distance < 0) or margin violation (distance < margin) or the minimum clearance."""

    kind: str
    time: float
    body_a: str
    body_b: str
    distance: float
    point_a: list
    point_b: list
    contact_only: bool = False  # the pair is on the contact-only list (the margin does not apply to it)


@dataclass
class LimitViolation:
    kind: str           # "joint limit", "joint speed", "rail limit", "rail speed"
    column: str
    time: float
    row: int
    value: float
    limit: float


@dataclass
class PairViolation:
    body_a: str
    body_b: str
    t_start: float
    t_end: float
    min_distance: float
    contact: bool


@dataclass
class PreviewResult:
    source: str
    margin: float
    samples: int
    checked: int                       # configurations checked (samples plus subdivisions)
    queries: int                       # exact coal distance queries
    pair_count: int
    wall_s: float
    first_violation: Event | None
    first_contact: Event | None
    min_clearance: Event | None
    pair_violations: list
    limit_violations: list
    violation_count: int = 0                                  # (configuration, shape pair) violations
    time: np.ndarray = field(repr=False, default=None)        # checked times
    clearance: np.ndarray = field(repr=False, default=None)   # (checked, len(GROUPS)), capped at the horizon
    subdivided: bool = True

    @property
    def collision_clear(self) -> bool:
        return self.first_violation is None and self.first_contact is None

    @property
    def limits_clear(self) -> bool:
        return not self.limit_violations

    @property
    def clear(self) -> bool:
        return self.collision_clear and self.limits_clear

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k not in ("time", "clearance")}
        d.update(clear=self.clear, collision_clear=self.collision_clear, limits_clear=self.limits_clear,
                 clearance_groups=list(GROUPS), clearance_horizon=CLEARANCE_HORIZON_M)
        return d

    def text(self) -> str:
        lines = [f"preview of {self.source}: {'CLEAR' if self.clear else 'NOT CLEAR'} "
                 f"(margin {self.margin:g} m; {self.samples} samples, {self.checked} configurations checked, "
                 f"{self.queries} distance queries, {self.pair_count} shape pairs within reach, {self.wall_s:.2f} s)"]
        for label, e in (("first contact", self.first_contact), ("first margin violation", self.first_violation)):
            if e is not None:
                lines.append(f"  {label}: t = {e.time:.6g} s, {e.body_a} / {e.body_b}, distance {e.distance:+.4f} m")
        if self.min_clearance is not None:
            e = self.min_clearance
            lines.append(f"  minimum clearance: {e.distance:+.4f} m at t = {e.time:.6g} s ({e.body_a} / {e.body_b}"
                         f"{', contact-only pair' if e.contact_only else ''})")
        for v in self.pair_violations[:20]:
            lines.append(f"  {'contact' if v.contact else 'margin '} {v.body_a} / {v.body_b}: t = {v.t_start:.6g} .. "
                         f"{v.t_end:.6g} s, min {v.min_distance:+.4f} m")
        if len(self.pair_violations) > 20:
            lines.append(f"  ... {len(self.pair_violations) - 20} more pair intervals in preview.json")
        for v in self.limit_violations:
            lines.append(f"  {v.kind}: {v.column} = {v.value:.6g} (limit {v.limit:.6g}) first at t = {v.time:.6g} s, "
                         f"row {v.row}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------------------------------------------------
def limit_violations(traj: Trajectory, rail_length: float, rail_speed_max: float) -> list[LimitViolation]:
    """First violation per column of the joint/rail ranges (lab_arms.json, lab_layout.json) and of the speeds."""
    lo = np.concatenate([[0.0], arm_parameters("ur5e")["q_min"], arm_parameters("ur10")["q_min"]])
    hi = np.concatenate([[rail_length], arm_parameters("ur5e")["q_max"], arm_parameters("ur10")["q_max"]])
    vmax = np.concatenate([[rail_speed_max], arm_parameters("ur5e")["dq_max"], arm_parameters("ur10")["dq_max"]])
    c, t = traj.config, traj.time
    out = []
    for j in range(c.shape[1]):
        rail = j == 0
        bad = np.where((c[:, j] < lo[j] - LIMIT_TOL) | (c[:, j] > hi[j] + LIMIT_TOL))[0]
        if bad.size:
            k = bad[0]
            lim = lo[j] if c[k, j] < lo[j] else hi[j]
            out.append(LimitViolation("rail limit" if rail else "joint limit", traj.columns[j], float(t[k]),
                                      traj.row(k), float(c[k, j]), float(lim)))
        if len(t) > 1:
            v = np.diff(c[:, j]) / np.diff(t)
            bad = np.where(np.abs(v) > vmax[j] * (1 + 1e-9) + LIMIT_TOL)[0]
            if bad.size:
                k = bad[0]
                out.append(LimitViolation("rail speed" if rail else "joint speed", traj.columns[j], float(t[k + 1]),
                                          traj.row(k + 1), float(v[k]), float(vmax[j])))
    return out


def subdivide(cm: CollisionModel, t: np.ndarray, config: np.ndarray, margin: float, enabled: bool = True):
    """(interval index, fraction) of every configuration to check, with every interval split so that no point of any
    link moves more than SUBSTEP_FRACTION * margin between two checked configurations (a conservative bound)."""
    n = len(t)
    if n == 1:
        return np.zeros(1, np.int64), np.zeros(1)
    if not enabled:  # sample-only checking (for comparison)
        k = np.arange(n)
        return np.minimum(k, n - 2), (k == n - 1).astype(float)
    d = cm.max_displacement(np.diff(config, axis=0))
    steps = np.maximum(1, np.ceil(d / (SUBSTEP_FRACTION * margin) - 1e-12)).astype(np.int64)
    total = int(steps.sum()) + 1
    if total > MAX_CHECKED_CONFIGS:
        k = int(np.argmax(steps))
        raise HilsError(f"the trajectory needs {total} configurations checked (a jump of {d[k]:.3g} m of link motion "
                        f"between rows {k + 1} and {k + 2}); refusing", variable="time", time=float(t[k + 1]))
    interval = np.repeat(np.arange(n - 1), steps)
    start = np.repeat(np.cumsum(steps) - steps, steps)
    frac = (np.arange(total - 1) - start) / np.repeat(steps, steps)
    return np.concatenate([interval, [n - 2]]), np.concatenate([frac, [1.0]])


def preview(cm: CollisionModel, traj: Trajectory, margin: float = DEFAULT_MARGIN_M, subdivide_motion: bool = True,
            rail_length: float | None = None, rail_speed_max: float | None = None) -> PreviewResult:
    """Check every sample (and the subdivisions between samples) of a trajectory against every body pair.

    Culling works on windows of WINDOW checked configurations: at the window's first configuration (its anchor) a
    cheap lower bound of every pair's distance is computed (bounding spheres, or a sphere against a static box); the
    bound minus how far the pair can move within the window (the motion bound of the subdivision) is a lower bound for
    the whole window. Every pair whose window bound is under its threshold (the margin; 0 for contact-only pairs) is
    computed exactly (coal, through pinocchio's GeometryModel) at the anchor; if that distance minus the window's
    motion bound is still under the threshold, at every configuration of the window. So no contact and no margin
    violation at a checked configuration is missed. The clearance curve is the exact minimum
    per pair group at the anchors (branch and bound up to CLEARANCE_HORIZON_M).
    """
    if not (margin > 0.0 and math.isfinite(margin)):
        raise HilsError(f"margin must be a finite number > 0 m, got {margin}", variable="margin")
    t0 = _time.perf_counter()
    lay = cm.kin.scene.layout
    limits = limit_violations(traj, rail_length or lay.rail_length, rail_speed_max or lay.rail_speed_max)
    interval, frac = subdivide(cm, traj.time, traj.config, margin, subdivide_motion)
    if len(traj.time) == 1:
        cfg, times = traj.config.copy(), traj.time.copy()
    else:
        dt, dc = np.diff(traj.time), np.diff(traj.config, axis=0)
        cfg = traj.config[:-1][interval] + frac[:, None] * dc[interval]
        times = traj.time[:-1][interval] + frac * dt[interval]
    M = len(times)
    Q = np.ascontiguousarray(cm.kin.q(cfg))
    pairs = cm.reachable_pairs((float(cfg[:, 0].min()), float(cfg[:, 0].max())), CLEARANCE_HORIZON_M)
    thr = np.where(cm.pair_contact_only[pairs], 0.0, margin)
    P = len(pairs)
    kp = cm.motion_coeff[cm.pair_a[pairs]] + cm.motion_coeff[cm.pair_b[pairs]]   # (P, 13): pair motion bound
    anchors = np.arange(0, M, WINDOW)
    last = np.minimum(anchors + WINDOW - 1, M - 1)
    csum = np.vstack([np.zeros((1, cfg.shape[1])), np.cumsum(np.abs(np.diff(cfg, axis=0)), axis=0)])
    motion = (csum[last] - csum[anchors]) @ kp.T                         # (windows, P)
    q = _Queries(cm, Q)
    groups = [np.where(cm.pair_group[pairs] == g)[0] for g in range(len(GROUPS))]
    clearance = np.full((len(anchors), len(GROUPS)), CLEARANCE_HORIZON_M)
    best_pair = np.full((len(anchors), len(GROUPS)), -1)
    viol = []   # (m, k, d)
    for s in range(0, len(anchors), CHUNK):
        e = min(len(anchors), s + CHUNK)
        R, p = cm.placements(cfg[anchors[s:e]])
        lb = cm.lower_bounds(R, p, pairs) - LB_SLACK_M
        D = np.full(lb.shape, np.nan)
        for g, cols in enumerate(groups):  # branch and bound at the anchors
            if cols.size == 0:
                continue
            while True:
                Dg = D[:, cols]
                best = np.fmin(np.min(np.where(np.isnan(Dg), np.inf, Dg), axis=1), CLEARANCE_HORIZON_M)
                cand = np.where(np.isnan(Dg), lb[:, cols], np.inf)
                j = np.argmin(cand, axis=1)
                rows = np.where(cand[np.arange(len(j)), j] < best)[0]
                if rows.size == 0:
                    break
                for r, k in zip(rows.tolist(), cols[j[rows]].tolist()):
                    q.at(anchors[s + r])
                    D[r, k] = q.distance(int(pairs[k]))
            Dg = np.where(np.isnan(D[:, cols]), np.inf, D[:, cols])
            arg = np.argmin(Dg, axis=1)
            val = Dg[np.arange(len(arg)), arg]
            hit = val < CLEARANCE_HORIZON_M
            clearance[s:e, g] = np.where(hit, val, CLEARANCE_HORIZON_M)
            best_pair[s:e, g] = np.where(hit, pairs[cols[arg]], -1)
        mot = motion[s:e]
        active = (lb - mot) < thr[None, :]
        for r in np.where(active.any(axis=1))[0].tolist():
            ks = np.where(active[r])[0].tolist()
            a = int(anchors[s + r])
            q.at(a)
            keep = []
            for k in ks:  # exact at the anchor; a pair that stays above its threshold all window long is done
                d = D[r, k] if not np.isnan(D[r, k]) else q.distance(int(pairs[k]))
                if d < thr[k]:
                    viol.append((a, int(pairs[k]), d))
                if d - mot[r, k] < thr[k]:
                    keep.append(k)
            th = thr[keep].tolist()
            gk = pairs[keep].tolist()
            for m in range(a + 1, int(last[s + r]) + 1):
                q.at(m)
                for k, tk in zip(gk, th):
                    d = q.distance(k)
                    if d < tk:
                        viol.append((m, k, d))
    vm = np.array([v[0] for v in viol], np.int64)
    vk = np.array([v[1] for v in viol], np.int64)
    vd = np.array([v[2] for v in viol], float)
    first_violation = first_contact = None
    if vm.size:
        m0 = vm.min()
        k0 = vk[vm == m0][np.argmin(vd[vm == m0])]
        first_violation = _event(cm, cfg[m0], "contact" if vd[(vm == m0) & (vk == k0)][0] < 0 else "margin",
                                 times[m0], k0)
        neg = vd < 0.0
        if neg.any():
            m1 = vm[neg].min()
            sel = neg & (vm == m1)
            first_contact = _event(cm, cfg[m1], "contact", times[m1], vk[sel][np.argmin(vd[sel])])
    # minimum clearance: the anchors' exact minima and every exact violation value
    cands = []
    flat = clearance.min(axis=1)
    if flat.size and flat.min() < CLEARANCE_HORIZON_M:
        r = int(np.argmin(flat))
        cands.append((float(flat[r]), int(anchors[r]), int(best_pair[r, int(np.argmin(clearance[r]))])))
    if vd.size:
        i = int(np.argmin(vd))
        cands.append((float(vd[i]), int(vm[i]), int(vk[i])))
    min_event = None
    if cands:
        d, m, k = min(cands)
        min_event = _event(cm, cfg[m], "minimum", times[m], k)
    pair_viol = _pair_intervals(cm, times, vm, vk, vd)
    return PreviewResult(traj.source, float(margin), len(traj.time), M, q.count, P, _time.perf_counter() - t0,
                         first_violation, first_contact, min_event, pair_viol, limits, int(vm.size), times[anchors],
                         clearance, subdivide_motion)


class _Queries:
    """Exact distances through pinocchio: placements updated once per configuration, then one coal query per pair."""

    def __init__(self, cm: CollisionModel, Q: np.ndarray):
        self.model, self.data = cm.kin.model, cm.kin.model.createData()
        self.gm = cm.geometry_model
        self.gd = self.gm.createData()
        self.Q = Q
        self.current = -1
        self.count = 0

    def at(self, m: int) -> None:
        if m != self.current:
            pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd, self.Q[m])
            self.current = m

    def distance(self, k: int) -> float:
        self.count += 1
        return pin.computeDistance(self.gm, self.gd, k).min_distance


def _event(cm: CollisionModel, config: np.ndarray, kind: str, t: float, k: int) -> Event:
    R, p = cm.placements(config[None])
    d, pa, pb = cm.distance(int(k), R[0], p[0])
    a, b = cm.pair_bodies(int(k))
    return Event(kind, float(t), a, b, d, pa.tolist(), pb.tolist(), bool(cm.pair_contact_only[int(k)]))


def _pair_intervals(cm: CollisionModel, times, vm, vk, vd) -> list[PairViolation]:
    """Contiguous runs (in checked configurations) of violations per body pair."""
    per = {}
    for m, k, d in zip(vm.tolist(), vk.tolist(), vd.tolist()):
        per.setdefault(cm.pair_bodies(k), []).append((m, d))
    res = []
    for (a, b), items in per.items():
        items.sort()
        run = None
        for m, d in items:
            if run is not None and m - run[1] <= 1:
                run[1], run[2] = m, min(run[2], d)
            else:
                if run is not None:
                    res.append(PairViolation(a, b, float(times[run[0]]), float(times[run[1]]), run[2], run[2] < 0.0))
                run = [m, m, d]
        res.append(PairViolation(a, b, float(times[run[0]]), float(times[run[1]]), run[2], run[2] < 0.0))
    return sorted(res, key=lambda v: (v.t_start, v.min_distance))


# ----------------------------------------------------------------------------------------------------------------------
def write_report(result: PreviewResult, directory: Path | str) -> dict[str, Path]:
    """preview.json and clearance.png into directory."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    js = directory / "preview.json"
    js.write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    png = directory / "clearance.png"
    plot_clearance(result, png)
    return {"json": js, "png": png}


def plot_clearance(result: PreviewResult, path: Path | str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.2), dpi=110)
    for g, name in enumerate(GROUPS):
        c = result.clearance[:, g]
        if np.all(c >= CLEARANCE_HORIZON_M):
            continue
        ax.plot(result.time, c, lw=1.0, label=name)
    ax.axhline(result.margin, color="tab:orange", ls="--", lw=1, label=f"margin {result.margin:g} m")
    ax.axhline(0.0, color="k", lw=0.8)
    for e, col in ((result.first_violation, "tab:orange"), (result.first_contact, "tab:red")):
        if e is not None:
            ax.axvline(e.time, color=col, lw=1)
            ax.annotate(f"{e.kind} t={e.time:.3g} s\n{e.body_a} / {e.body_b}\n{e.distance:+.3f} m", (e.time, e.distance),
                        fontsize=7, color=col, xytext=(5, 5), textcoords="offset points")
    ax.set_ylim(min(-0.02, float(np.nanmin(result.clearance)) - 0.01), CLEARANCE_HORIZON_M)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"clearance (m), capped at {CLEARANCE_HORIZON_M:g}")
    ax.set_title(f"collision preview: {'clear' if result.clear else 'NOT clear'} ({Path(result.source).name})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)

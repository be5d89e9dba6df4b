"""Space segment: the SGP4 orbit drives the tumbling 3U target's Hill-frame motion beside the free chaser.

This is the most complete real system until the capture controller exists (issue 4): Orbit (1 Hz) feeds the
orbit rate to Target (1 kHz); Chaser (1 kHz, rotation-floating, no torques yet) floats with its arm stowed.
Run it with `hils run master/scripts/space_segment.py`; change any parameter with --set, e.g.
`--set target.w0_T[3]=0.05`.
"""
from fmus.build import build
from master.system import System

STOP_S = 10.0  # s of simulated time; assumed: long enough to see the tumble and the CW drift
STEP_S = 1e-3  # s, base step: dynamics at 1 kHz (ARCHITECTURE.md)
ORBIT_MULTIPLE = 1000  # the orbit steps at 1 Hz (ARCHITECTURE.md)
DECIMATION = 10  # record at 100 Hz


def system() -> System:
    s = System("space_segment", start=0.0, stop=STOP_S, step=STEP_S,
               description="Orbit -> Target (CW relative motion, tumble) beside a rotation-floating Chaser")
    s.add("orbit", build("Orbit"), step_multiple=ORBIT_MULTIPLE)
    s.add("target", build("Target"))
    s.add("chaser", build("Chaser"))
    s.connect("orbit.n_orbit", "target.n_orbit")
    return s


def summarize(run_dir, result) -> dict:
    """Figures a reader checks first: how far the target drifted and how fast it tumbles."""
    import numpy as np
    import pyarrow.parquet as pq

    t = pq.read_table(run_dir / "signals.parquet")
    p = np.stack([t.column(f"target.p_H_T[{i}]").to_numpy() for i in (1, 2, 3)], axis=1)
    w = np.stack([t.column(f"target.w_T[{i}]").to_numpy() for i in (1, 2, 3)], axis=1)
    h = np.stack([t.column(f"chaser.h_ang_H[{i}]").to_numpy() for i in (1, 2, 3)], axis=1)
    return {"target_drift_m": float(np.linalg.norm(p[-1] - p[0])),
            "target_rate_deg_s": float(np.degrees(np.linalg.norm(w[-1]))),
            "chaser_angular_momentum_Nms": float(np.abs(h).max())}

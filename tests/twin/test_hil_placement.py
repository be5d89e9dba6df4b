"""The lab placement of the hybrid mapping, checked in the twin: a recorded HIL capture replayed through LabMapping is
collision-free with margin, away from singularities and limits, and starts where the devices start."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from models.hybrid import LabMappingState, make_lab_mapping, sim_to_lab
from models.params import load_parameter_set
from models.ur_ik import singularity_measures
from twin.preview import preview
from twin.trajectory import Trajectory

# The chaser and target poses of a HIL capture (master/scripts/capture_hil.py with the devices.json placement, the
# default scenario), recorded at 100 Hz and kept at 25 Hz: reach 0-7.7 s, close 7.7-8.3 s, hold 8.3-11 s, stow
# 11-16.7 s. After 16.7 s that run's delayed lab contact loop lost the grasp (fingers into the mock-up body): not
# a placement matter, left out.
POSES = Path(__file__).parent / "data" / "hil_capture_poses.csv"
SUBSTEPS = 4                 # 1; replayed at 100 Hz (linear / normalised-linear interpolation between the samples)
MARGIN_M = 0.03              # m; the stated clearance: every pair but the gripper's contact-only pairs
RAIL_BEAM_CLEARANCE_M = 0.1  # m; the UR5e's arm links to the rail beam and carriage (were 0.11 m inside before)
SINGULARITY_MIN = {"ur5e": (0.8, 0.8, 0.9), "ur10": (0.45, 0.9, 0.9)}  # shoulder, |sin q3|, |sin q5|
LIMIT_MARGIN_RAD = 3.0       # rad; every joint at least this far from +-2 pi


def _poses():
    with POSES.open() as f:
        rows = list(csv.reader(f))
    head, a = rows[0], np.array(rows[1:], float)
    col = {n: i for i, n in enumerate(head)}
    vec = (lambda p, n: a[:, [col[f"{p}[{i}]"] for i in range(1, n + 1)]])
    return a[:, col["time"]], a[:, col["phase"]], [vec("p_B_E", 3), vec("quat_B_E", 4), vec("p_H_B", 3),
                                                   vec("quat_H_B", 4), vec("p_H_G", 3), vec("quat_H_G", 4)]


def _replay():
    """The lab commands (rail, UR5e, UR10) and violation masks of the recorded poses through the default mapping."""
    t, _, u = _poses()
    m = make_lab_mapping()
    st = LabMappingState()
    h = (t[1] - t[0]) / SUBSTEPS
    T, C, V = [], [], []
    for k in range(len(t)):
        for f in ([1.0] if k == 0 else [(i + 1) / SUBSTEPS for i in range(SUBSTEPS)]):
            j = max(k - 1, 0)
            x = []
            for v in u:
                a, b = v[j], v[k]
                if v.shape[1] == 4:
                    b = b if a @ b >= 0.0 else -b
                    q = (1.0 - f) * a + f * b
                    x.append(q / np.linalg.norm(q))
                else:
                    x.append(a + f * (b - a))
            r = sim_to_lab(m, st, h, *x)
            T.append(t[j] + f * (t[k] - t[j]))
            C.append([r.rail_s_cmd, *r.q_ur5e_cmd, *r.q_ur10_cmd])
            V.append(r.violation_mask)
    return m, np.array(T), np.array(C), np.array(V)


@pytest.fixture(scope="module")
def replayed():
    return _replay()


def test_recorded_capture_is_collision_free_in_the_twin(replayed, cm):
    """The whole recorded reach, close, hold and stow: no workspace violation, and the twin's preview (every
    configuration, subdivided) finds no contact and no pair closer than MARGIN_M but the gripper with the mock-up
    (contact-only by design); the UR5e arm stays RAIL_BEAM_CLEARANCE_M off the rail beam and the carriage."""
    m, t, C, V = replayed
    assert not V.any(), f"workspace violation at t = {t[np.argmax(V != 0)]:.3f} s"
    r = preview(cm, Trajectory(str(POSES), t, C, tuple(f"c{i}" for i in range(13)), 1), MARGIN_M)
    assert r.clear, r.text()
    assert r.first_contact is None and r.min_clearance.distance > 0.0
    lab = {"rail", "carriage"}
    arm = {"ur5e_upper_arm", "ur5e_forearm", "ur5e_wrist1", "ur5e_wrist2", "ur5e_wrist3", "ur5e_hexe", "ur5e_rg2",
           "ur5e_d415"}
    worst = math.inf
    for c in C[::25]:
        for a, b, d in cm.distances_at(c):
            if {a, b} & lab and {a, b} & arm:
                worst = min(worst, d)
    assert worst >= RAIL_BEAM_CLEARANCE_M, worst


def test_recorded_capture_keeps_the_arms_off_singularities_and_limits(replayed):
    m, _, C, _ = replayed
    for name, kin, q in (("ur5e", m.ur5e, C[:, 1:7]), ("ur10", m.ur10, C[:, 7:13])):
        sm = np.abs(np.array([singularity_measures(kin, x) for x in q])).min(axis=0)
        assert np.all(sm >= SINGULARITY_MIN[name]), (name, sm)
        margin = np.minimum(np.array(kin.q_max) - q, q - np.array(kin.q_min)).min()
        assert margin >= LIMIT_MARGIN_RAD, (name, margin)
    lo, hi = m.rail_margin, m.rail_length - m.rail_margin
    assert lo + 1.0 <= C[:, 0].min() and C[:, 0].max() <= hi - 1.0  # the carriage at least 1 m from the end stops


def test_devices_start_where_the_mapping_commands_first(replayed):
    """devices.json ur5e.q0, ur10.q0 and rail.s0 are the mapping's first command (rounded to 0.1 mrad / 0.1 mm), so
    no arm or rail jumps at t0."""
    _, _, C, _ = replayed
    dev = load_parameter_set("devices.json")
    assert abs(C[0, 0] - dev["rail"]["s0"]["value"]) <= 5e-5 + 1e-12
    assert np.abs(C[0, 1:7] - dev["ur5e"]["q0"]["value"]).max() <= 5e-5 + 1e-12
    assert np.abs(C[0, 7:13] - dev["ur10"]["q0"]["value"]).max() <= 5e-5 + 1e-12

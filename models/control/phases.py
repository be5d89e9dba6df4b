"""Capture phases and abort reasons as named constants; the codes and texts are declared in interfaces/controller.py."""
from __future__ import annotations

from interfaces.controller import ABORT_REASONS as _REASONS, PHASES as _PHASES

APPROACH, REACH, CLOSE, HOLD, STOW, DONE, ABORT = range(7)
(NONE, OUT_OF_REACH, TUMBLE_TOO_FAST, REACH_TIMEOUT, GRASP_TIMEOUT, MPC_FAILED, WRENCH_LIMIT, LIMITS_INFEASIBLE,
 GRASP_LOST, LAB_FAULT) = range(10)
PHASE_NAMES = dict(enumerate(_PHASES))
ABORT_REASONS = dict(enumerate(_REASONS))
assert len(PHASE_NAMES) == ABORT + 1 and len(ABORT_REASONS) == LAB_FAULT + 1

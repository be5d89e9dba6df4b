"""Controller FMU adapter: maps the Controller ports to models.control.controller; no control law here.

The FMU's step must equal the parameter control_period (the laws predict one period ahead). State: the supervisor's
phase, timers and references (the MPC warm start is not part of it: a restored controller solves cold once).
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from fmus.adapter import ModelAdapter, Values
from interfaces.controller import CONTROLLER
from models.control.controller import CaptureController, Measurements, load_controller_params

_MEAS = tuple(f.name for f in fields(Measurements))
_STATE = ("phase", "reason", "t_phase", "standoff", "t_capture", "closed")


class ControllerAdapter(ModelAdapter):
    component = CONTROLLER

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        self.ctl = CaptureController(load_controller_params(
            {p.name: params[p.name] for p in CONTROLLER.parameters if p.name in params}))

    def _measure(self, u: Values) -> Measurements:
        kw = {n: (bool(u[n][0]) if n == "grasp_detected" else int(u[n][0]) if n == "lab_fault" else u[n])
              for n in _MEAS}
        return Measurements(**kw)

    def _write(self, cmd, y: Values) -> None:
        y["tau_arm"][:], y["tau_rw"][:] = cmd.tau_arm, cmd.tau_rw
        y["gripper_cmd"][0] = cmd.gripper_close
        y["phase"][0], y["abort_reason"][0] = cmd.phase, cmd.abort_reason
        y["mpc_solve_s"][0], y["mpc_status"][0], y["mpc_violation"][0] = cmd.mpc_solve_s, cmd.mpc_status, cmd.mpc_violation
        y["grasp_pos_err"][0], y["grasp_att_err"][0] = cmd.pos_err, cmd.att_err
        y["grasp_rel_speed"][0], y["grasp_rel_rate"][0] = cmd.rel_speed, cmd.rel_rate

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.ctl.reset()
        y["phase"][0], y["abort_reason"][0], y["mpc_status"][0] = self.ctl.phase, self.ctl.reason, -1

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        if abs(h - self.ctl.p.control_period) > 1e-9:
            raise RuntimeError(f"step size {h} s differs from the parameter control_period "
                               f"{self.ctl.p.control_period} s; run the Controller with step_multiple = "
                               f"control_period / base step")
        self._write(self.ctl.step(float(t), self._measure(u)), y)

    def get_state(self) -> Any:
        c = self.ctl
        s = {k: getattr(c, k) for k in _STATE}
        s.update(u_prev=c.u_prev.tolist(), tau_rw_prev=c.tau_rw_prev.tolist(),
                 R_base_ref=None if c.R_base_ref is None else c.R_base_ref.tolist(),
                 hold_ref=None if c.hold_ref is None else c.hold_ref.tolist(),
                 stow=None if c.stow is None else [c.stow[0].tolist(), c.stow[1], c.stow[2]])
        return s

    def set_state(self, s: Any) -> None:
        c = self.ctl
        for k in _STATE:
            setattr(c, k, s[k])
        c.u_prev, c.tau_rw_prev = np.array(s["u_prev"]), np.array(s["tau_rw_prev"])
        c.R_base_ref = None if s["R_base_ref"] is None else np.array(s["R_base_ref"])
        c.hold_ref = None if s["hold_ref"] is None else np.array(s["hold_ref"])
        c.stow = None if s["stow"] is None else (np.array(s["stow"][0]), s["stow"][1], s["stow"][2])
        c.arm.qp.reset()
        c.base.qp.reset()

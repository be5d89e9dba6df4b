"""Orbit FMU adapter: maps the Orbit ports to models.orbit (SGP4 environment); no physics here.

Parameters: tle_line1, tle_line2, epoch_utc (String). Outputs: r_TEME, v_TEME, n_orbit, quat_TEME_H, omega_H,
s_TEME, s_H, shadow, t_utc_jd. No inputs. Every output is a function of time only, so the state is the time.
"""
from __future__ import annotations

from typing import Any

from fmus.adapter import ModelAdapter, Values
from interfaces.orbit import ORBIT
from models.orbit import make_orbit, orbit_environment


class OrbitAdapter(ModelAdapter):
    component = ORBIT

    def __init__(self, params: dict[str, Any]):
        super().__init__(params)
        p = {port.name: params.get(port.name, port.start) for port in ORBIT.parameters}
        self.model = make_orbit(p["tle_line1"], p["tle_line2"], p["epoch_utc"])
        self.t0 = 0.0
        self.t = 0.0

    def _write(self, y: Values) -> None:
        for name, value in orbit_environment(self.model, self.t - self.t0).items():
            y[name][:] = value

    def initialize(self, t0: float, u: Values, y: Values) -> None:
        self.t0 = self.t = float(t0)
        self._write(y)

    def step(self, t: float, h: float, u: Values, y: Values) -> None:
        self.t = float(t) + float(h)
        self._write(y)

    def get_state(self) -> Any:
        return {"t0": self.t0, "t": self.t}

    def set_state(self, state: Any) -> None:
        self.t0, self.t = float(state["t0"]), float(state["t"])

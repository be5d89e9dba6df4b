"""Runs a model-exchange-only FMU as a co-simulation slave: fmpy's CVode integrates between communication points."""
from __future__ import annotations

from master.errors import HilsError


class _HeldInput:
    """Inputs are held between communication points: nothing to apply inside a step."""

    def apply(self, t):  # noqa: D401 - fmpy's solver calls this
        return None


class ModelExchangeStepper:
    """doStep(t, h) for an ME FMU: integrate with CVode to t+h, handling time and state events on the way."""

    rtol = 1e-8  # relative tolerance of CVode; assumed: tight enough for 1e-6 agreement with closed forms

    def __init__(self, slave):
        self.slave = slave
        self.fmu = slave.fmu
        md = slave.md
        self.v3 = slave.version == 3
        f = self.fmu
        self._event_update()
        f.enterContinuousTimeMode()
        from fmpy.sundials import CVodeSolver

        self.solver = CVodeSolver(
            nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
            get_x=f.getContinuousStates, set_x=f.setContinuousStates,
            get_dx=f.getContinuousStateDerivatives if self.v3 else f.getDerivatives,
            get_z=f.getEventIndicators, get_nominals=f.getNominalsOfContinuousStates,
            set_time=f.setTime, input=_HeldInput(), startTime=self._t0(), relativeTolerance=self.rtol,
            maxNumSteps=100000)

    def _t0(self) -> float:
        de = self.slave.md.defaultExperiment
        start = getattr(self.slave, "start_time", None)
        if start is not None:
            return float(start)
        return float(de.startTime) if de is not None and de.startTime is not None else 0.0

    def _event_update(self):
        """Iterate discrete states to a fixed point; returns the next time event or None."""
        f = self.fmu
        need, terminate, next_time = True, False, None
        while need and not terminate:
            r = f.updateDiscreteStates() if self.v3 else f.newDiscreteStates()
            need, terminate = r[0], r[1]
            next_time = r[5] if r[4] else None
        if terminate:
            raise self.slave.failure("the FMU asked to terminate the simulation")
        return next_time

    def step(self, t: float, h: float) -> None:
        f = self.fmu
        t_end = t + h
        time = t
        try:
            while time < t_end - 1e-15 * max(1.0, abs(t_end)):
                state_event, roots, time = self.solver.step(time, t_end)
                f.setTime(time)
                step_event, terminate = f.completedIntegratorStep()
                if terminate:
                    raise self.slave.failure("the FMU asked to terminate the simulation", time=time)
                if state_event or step_event:
                    f.enterEventMode()
                    self._event_update()
                    f.enterContinuousTimeMode()
                    self.solver.reset(time)
        except HilsError:
            raise
        except Exception as e:  # CVode or FMU failure
            raise self.slave.failure("model-exchange integration failed", e, time=time) from e

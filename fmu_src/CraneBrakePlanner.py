"""CraneBrakePlanner: the emergency-braking planner as an FMI 2.0 co-simulation FMU.

A variable table over `cranebrake.controller.EStopController`; no physics here. Latency: the command
is a direct-feedthrough output, so a master that sets the inputs before reading `a_cmd` gets the
e-stop reaction in the same communication step; a master that reads first gets it one step later,
planned from the state predicted at that instant.

Errors (the status contract of docs/importing.md): NaN/inf or out-of-[min, max] values are refused when
set; `exit_initialization_mode` raises ValueError (-> fmi2Error) for a parameter set the library
rejects; `do_step` raises ValueError (-> fmi2Error, nothing changed) for a bad step size, an unusable
measurement (theta outside +-pi/2) or a step the plan cannot be realised over.
"""
from __future__ import annotations

from .cranebrake.controller import EStopController, Measurement
from .cranebrake.rig import Rig
from .fmi_table import TableSlave

SHAPERS = {1: "steps", 2: "poly", 3: "time-optimal"}

VARIABLES = {
    "e_stop": dict(type="Boolean", causality="input", variability="discrete", start=False,
                   description="Emergency stop request; latches at the first communication point where it is true"),
    "a_ref": dict(type="Real", causality="input", variability="continuous", start=0.0, unit="m/s2",
                  description="Operator/drive acceleration command, passed through (clipped to a_max) until the e-stop"),
    "v_trolley": dict(type="Real", causality="input", variability="continuous", start=0.0, unit="m/s",
                      description="Measured trolley velocity"),
    "theta": dict(type="Real", causality="input", variability="continuous", start=0.0, unit="rad",
                  description="Measured swing angle (positive: payload behind the trolley, x_p = x - L*theta)"),
    "dtheta": dict(type="Real", causality="input", variability="continuous", start=0.0, unit="rad/s",
                   description="Measured swing rate"),
    "L": dict(type="Real", causality="parameter", variability="fixed", start=0.5, unit="m", min=1e-3, max=1e3,
              description="Cable length (> 0)"),
    "g": dict(type="Real", causality="parameter", variability="fixed", start=9.81, unit="m/s2", min=1e-3, max=1e3,
              description="Gravitational acceleration (> 0)"),
    "a_max": dict(type="Real", causality="parameter", variability="fixed", start=0.9, unit="m/s2", min=1e-6,
                  max=1e3, description="Trolley acceleration limit (> 0); the command never exceeds it"),
    "v_max": dict(type="Real", causality="parameter", variability="fixed", start=0.0, unit="m/s", min=0.0,
                  max=1e3, description="Trolley speed limit during the stop (>= 0; 0 = no limit)"),
    "shaper": dict(type="Integer", causality="parameter", variability="fixed", start=1, min=1, max=3,
                   description="Shaping family: 1 = equal steps (eqs. 3-17), 2 = polynomial (eqs. 18-25), "
                               "3 = time-optimal (bang-bang, the physical limit; n_inputs ignored)"),
    "n_inputs": dict(type="Integer", causality="parameter", variability="fixed", start=4, min=3, max=12,
                     description="Number of shaping inputs N (steps or polynomial coefficients), 3..12"),
    "cycle_time": dict(type="Real", causality="parameter", variability="fixed", start=0.0, unit="s", min=0.0,
                       max=1.0, description="Controller cycle for the plan grid (>= 0; 0 = the communication "
                                            "step size seen at the e-stop)"),
    "robust_tolerance": dict(type="Real", causality="parameter", variability="fixed", start=0.0, unit="1",
                             min=0.0, max=0.49, description="Relative cable-length error E the stop tolerates: "
                             "residual swing <= 5 % of the swing at the end of braking for L(1 +- E); 0 = exact L"),
    "e_stop_time": dict(type="Real", causality="parameter", variability="fixed", start=-1.0, unit="s",
                        description="Scheduled e-stop for test benches whose inputs cannot change at run time "
                                    "(e.g. an SSP in FMPy): the e-stop is requested from this time on; < 0 = none"),
    "a_cmd": dict(type="Real", causality="output", variability="continuous", initial="exact", start=0.0,
                  unit="m/s2", getter="_a_cmd",
                  description="Trolley acceleration command, to be held until the next communication point"),
    "braking": dict(type="Boolean", causality="output", variability="discrete", initial="exact", start=False,
                    getter="_braking", description="True from the e-stop until trolley and payload are at rest"),
    "plan_feasible": dict(type="Boolean", causality="output", variability="discrete", initial="exact",
                          start=True, getter="_feasible",
                          description="False when no shaping family met the limits (full deceleration is used)"),
    "stop_time": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                      unit="s", getter="_stop_time", description="Predicted time from the e-stop to rest"),
    "safety_limit": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                         unit="m", getter="_safety_limit",
                         description="Safety limit X: payload's farthest point, relative to the trolley at the plan start"),
    "residual_swing": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                           unit="rad", getter="_residual",
                           description="Measured swing amplitude when the plan ended (how well it stopped)"),
}
DEFAULT_EXPERIMENT = dict(startTime=0.0, stopTime=5.0, stepSize=0.001)


class CraneBrakePlanner(TableSlave):
    description = "Shaped-input emergency braking planner for overhead cranes (Al-Fadhli et al. 2025)"
    VARIABLES = VARIABLES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._controller = None
        self._now = 0.0
        self._step = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._now = float(start_time)

    def exit_initialization_mode(self):
        # Declared [min, max] of every parameter (L, g, a_max > 0; v_max >= 0; shaper 1..3; n_inputs 3..12;
        # cycle_time in [0, 1]) and finiteness; then the library's own validation.
        problem = self.invalid_parameter()
        if problem is None:
            try:
                rig = Rig(self.L, self.a_max, self.g, None if self.v_max == 0 else self.v_max)
                self._controller = EStopController(rig, SHAPERS[self.shaper], self.n_inputs,
                                                   self.cycle_time or None, log=self.report,
                                                   robust=self.robust_tolerance)
            except ValueError as exc:
                problem = str(exc)
        if problem:
            self._controller = None
            raise ValueError(f"invalid parameter: {problem}")

    def do_step(self, current_time, step_size):
        bad = self.bad_step(step_size)
        if bad:
            raise ValueError(bad)
        previous, self._now = self._now, current_time
        m = self._measurement()
        bad = m.bad_value()
        try:
            if bad:
                raise ValueError(f"input {bad[0]} = {bad[1]!r} is invalid ({bad[2]})")
            self._controller.step(current_time, step_size, m)
        except ValueError:
            self._now = previous     # a refused step changes nothing
            raise
        self._now = current_time + step_size
        self._step = step_size

    def _measurement(self) -> Measurement:
        scheduled = 0.0 <= self.e_stop_time <= self._now + 1e-9 * max(self._step, 1e-9)
        return Measurement(bool(self.e_stop) or scheduled, self.a_ref, self.v_trolley, self.theta, self.dtheta)

    # -- outputs (getters) -------------------------------------------------------------------------
    def _a_cmd(self):
        if self._controller is None:
            return 0.0
        return self._controller.command(self._now, self._measurement())

    def _braking(self):
        return bool(self._controller and self._controller.braking)

    def _feasible(self):
        return bool(self._controller is None or self._controller.feasible)

    def _stop_time(self):
        return float(self._controller.stop_time) if self._controller else 0.0

    def _safety_limit(self):
        return float(self._controller.safety_limit) if self._controller else 0.0

    def _residual(self):
        return float(self._controller.residual_swing) if self._controller else 0.0

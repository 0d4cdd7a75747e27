"""CraneBrakePlanner: the emergency-braking planner as an FMI 2.0 co-simulation FMU.

A variable table over `cranebrake.controller.EStopController`; no physics here. Latency: the command
is a direct-feedthrough output, so a master that sets the inputs before reading `a_cmd` gets the
e-stop reaction in the same communication step; a master that reads first gets it one step later,
planned from the state predicted at that instant.

Real time: the controller runs with `background=True`: at the e-stop `a_cmd` is -a_max at once (the
braking stage, eq. 11, in closed form) and the shaping stage is planned on a worker thread inside
this process while the trolley brakes; the first call that needs the plan waits for it, so results
equal the synchronous plan's. Each FMI call holds the GIL only for its own work (the runtime takes
the GIL per call), so the worker plans between the host's calls. fmi2Terminate and fmi2FreeInstance
cancel a plan still in the making and wait for the worker to let go of it (`free`), so the host may
exit right after (CRANEBRAKE_PLAN_IN_BACKGROUND=0: plan in the calls, as before issue 11).

Errors (the status contract of docs/importing.md): NaN/inf or out-of-[min, max] values are refused when
set; `exit_initialization_mode` raises ValueError (-> fmi2Error) for a parameter set the library
rejects; `do_step` raises ValueError (-> fmi2Error, nothing changed) for a bad step size, an unusable
measurement (theta outside +-pi/2) or a step the plan cannot be realised over.
"""
from __future__ import annotations

from .cranebrake import background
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
                          description="False when the requested shaping family (shaper, n_inputs, "
                                      "robust_tolerance) cannot meet the limits (see shaper_active)"),
    "stop_time": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                      unit="s", getter="_stop_time", description="Predicted time from the e-stop to rest (0 until the "
                      "shaping plan is ready: it is made during the braking stage)"),
    "safety_limit": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                         unit="m", getter="_safety_limit",
                         description="Safety limit X: payload's farthest point, relative to the trolley at the plan start"),
    "residual_swing": dict(type="Real", causality="output", variability="discrete", initial="exact", start=0.0,
                           unit="rad", getter="_residual",
                           description="Measured swing amplitude when the plan ended (how well it stopped)"),
    "rear_limit": dict(type="Real", causality="parameter", variability="fixed", start=-1.0, unit="m", max=1e3,
                       description="Rear limit R: trolley and payload stay within R behind the trolley's position "
                                   "at the plan start, in both stages (>= 0; < 0 = none)"),
    # appended after the original outputs: every earlier value reference stays
    "shaper_active": dict(type="Integer", causality="output", variability="discrete", initial="exact", start=1,
                          getter="_shaper_active",
                          description="Shaping family actually running, codes as shaper (1 steps, 2 poly, "
                                      "3 time-optimal); 0 = the full-deceleration fallback (no swing control)"),
    "fallback": dict(type="Boolean", causality="output", variability="discrete", initial="exact", start=False,
                     getter="_fallback",
                     description="True when the requested family was infeasible and another plan runs"),
    "n_inputs_active": dict(type="Integer", causality="output", variability="discrete", initial="exact",
                            start=4, getter="_n_inputs_active",
                            description="N of the running shaping family (0 for time-optimal and full "
                                        "deceleration, which take no N)"),
}
CODES = {name: code for code, name in SHAPERS.items()}
# = `cranebrake cosim`'s default run and the SSP's: e-stop at 1 s, predicted rest 1.58 s later, 1 s to watch
DEFAULT_EXPERIMENT = dict(startTime=0.0, stopTime=3.58, stepSize=0.001)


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
        # cycle_time in [0, 1]; rear_limit <= 1e3, < 0 = none) and finiteness; then the library's own validation.
        problem = self.invalid_parameter()
        if problem is None:
            try:
                rig = Rig(self.L, self.a_max, self.g, None if self.v_max == 0 else self.v_max,
                          None if self.rear_limit < 0 else self.rear_limit)
                self._controller = EStopController(rig, SHAPERS[self.shaper], self.n_inputs,
                                                   self.cycle_time or None, log=self.report,
                                                   robust=self.robust_tolerance,
                                                   background=background.enabled())
            except ValueError as exc:
                problem = str(exc)
            else:
                if not self._controller.background:
                    self.report("info", f"planning in the foreground ({background.ENVIRONMENT}=0): the "
                                "e-stop step makes the plan")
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

    def _running(self):
        """(code, N) of the family running; the requested one until a plan says otherwise."""
        c = self._controller
        running = c.running if c else (SHAPERS.get(self.shaper, "steps"), self.n_inputs)
        if running is None:
            return 0, 0
        family, n = running
        return CODES[family], (n if family in ("steps", "poly") else 0)

    def _shaper_active(self):
        return int(self._running()[0])

    def _n_inputs_active(self):
        return int(self._running()[1])

    def _fallback(self):
        return bool(self._controller and self._controller.fallback)

    def terminate(self):
        self.free()

    def free(self):
        """Cancel a plan still in the making and wait for it (the host may exit next); idempotent."""
        if self._controller is not None:
            self._controller.close()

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
from .cranebrake.families import FAMILIES, FAMILY_CODES, FULL_DECELERATION_CODE, family_of_code
from .cranebrake.fmu_request import fields_from_fmu
from .cranebrake.request import FIELDS, StopRequest
from .cranebrake.schema import fmu_fields
from .fmi_table import TableSlave

_CODES = ", ".join(f"{f.code} = {f.name}" for f in FAMILIES.values())
_NO_N = ", ".join(f.name for f in FAMILIES.values() if not f.uses_inputs)
FIXED, DISCRETE_OUT = dict(causality="parameter", variability="fixed"), dict(
    causality="output", variability="discrete", initial="exact")

# name -> spec; type, unit, min, max, start and description come from the schema (cranebrake/schema.py),
# the quantity of each variable named here. Order = value-reference order: append, never reorder.
VARIABLES = {
    "e_stop": dict(causality="input", variability="discrete", **fmu_fields("e_stop")),
    "a_ref": dict(causality="input", variability="continuous", **fmu_fields("a_ref")),
    "v_trolley": dict(causality="input", variability="continuous",
                      **fmu_fields("v_trolley", "Measured trolley velocity")),
    "theta": dict(causality="input", variability="continuous",
                  **fmu_fields("theta", "Measured swing angle (positive: payload behind the trolley, "
                                        "x_p = x - L*theta)")),
    "dtheta": dict(causality="input", variability="continuous", **fmu_fields("dtheta", "Measured swing rate")),
    "L": dict(**FIXED, **fmu_fields("length")),
    "g": dict(**FIXED, **fmu_fields("gravity")),
    "a_max": dict(**FIXED, **fmu_fields("a_max")),
    "v_max": dict(**FIXED, **fmu_fields("v_max", start=0.0)),
    "shaper": dict(**FIXED, type="Int32", start=FAMILY_CODES["steps"], min=min(FAMILY_CODES.values()),
                   max=max(FAMILY_CODES.values()), description=f"Shaping family (cranebrake/families.py): {_CODES}; "
                                                               f"{_NO_N} ignores n_inputs"),
    "n_inputs": dict(**FIXED, **fmu_fields("inputs")),
    "cycle_time": dict(**FIXED, **fmu_fields("cycle_time", start=0.0)),
    "robust_tolerance": dict(**FIXED, **fmu_fields("robust")),
    "e_stop_time": dict(**FIXED, **fmu_fields("estop_time", "Scheduled e-stop for test benches whose inputs cannot "
                                              "change at run time (e.g. an SSP in FMPy): the e-stop is requested "
                                              "from this time on; < 0 = none", start=-1.0)),
    "a_cmd": dict(causality="output", variability="continuous", initial="exact", getter="_a_cmd",
                  **fmu_fields("a_cmd")),
    "braking": dict(**DISCRETE_OUT, getter="_braking", **fmu_fields("braking")),
    "plan_feasible": dict(**DISCRETE_OUT, getter="_feasible", **fmu_fields(
        "plan_feasible", "False when the requested shaping family (shaper, n_inputs, robust_tolerance) cannot "
                         "meet the limits (see shaper_active)", start=True)),
    "stop_time": dict(**DISCRETE_OUT, getter="_stop_time", **fmu_fields(
        "stop_time", "Predicted time from the e-stop to rest (0 until the shaping plan is ready: it is made "
                     "during the braking stage)", start=0.0)),
    "safety_limit": dict(**DISCRETE_OUT, getter="_safety_limit", **fmu_fields("safety_limit", start=0.0)),
    "residual_swing": dict(**DISCRETE_OUT, getter="_residual", **fmu_fields(
        "residual_swing_amplitude", "Measured swing amplitude when the plan ended (how well it stopped)", start=0.0)),
    "rear_limit": dict(**FIXED, **fmu_fields("rear_limit", start=-1.0)),
    # appended after the original outputs: every earlier value reference stays
    "shaper_active": dict(**DISCRETE_OUT, getter="_shaper_active", **fmu_fields(
        "shaper_active", f"Shaping family actually running, codes as shaper; {FULL_DECELERATION_CODE} = the "
                         "full-deceleration fallback (no swing control)", start=FAMILY_CODES["steps"])),
    "fallback": dict(**DISCRETE_OUT, getter="_fallback", **fmu_fields(
        "fallback", "True when the requested family was infeasible and another plan runs", start=False)),
    "n_inputs_active": dict(**DISCRETE_OUT, getter="_n_inputs_active", **fmu_fields("inputs_active", start=4)),
}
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
        # Declared [min, max] of every parameter (the schema's FMU ranges) and finiteness; then the library's
        # own validation of the request the parameters make (the open ends: v_max 0 and rear_limit < 0 are
        # "none"); its state (speed, swing) is measured at the e-stop.
        problem = self.invalid_parameter()
        if problem is None:
            try:
                r = self.request()
                self._controller = EStopController(r.rig, r.family, r.inputs, r.cycle_time, log=self.report,
                                                   robust=r.robust, background=background.enabled())
            except ValueError as exc:
                problem = str(exc)
            else:
                if not self._controller.background:
                    self.report("info", f"planning in the foreground ({background.ENVIRONMENT}=0): the "
                                "e-stop step makes the plan")
        if problem:
            self._controller = None
            raise ValueError(f"invalid parameter: {problem}")

    def request(self) -> StopRequest:
        """The request of the parameters, each read from the variable of its quantity (the schema's FMU
        names, cranebrake/fmu_request.py), at rest: the controller plans from the state measured at the
        e-stop."""
        values = {name: getattr(self, name) for name in VARIABLES}
        return StopRequest(speed=0.0, **fields_from_fmu(values, FIELDS))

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
        running = c.running if c else (family_of_code(self.shaper).name, self.n_inputs)
        if running is None:
            return FULL_DECELERATION_CODE, 0
        family = FAMILIES[running[0]]
        return family.code, (running[1] if family.uses_inputs else 0)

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

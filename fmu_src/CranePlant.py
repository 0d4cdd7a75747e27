"""CranePlant: overhead-crane trolley + pendulum payload as an FMI 2.0 CS FMU.

Thin glue over :class:`cranebrake.plant.CranePlantModel` (built by ``build_fmu.py``; the
``cranebrake`` package is bundled in the FMU's resources, the host only needs numpy and scipy).

``VARIABLES`` below is the single source of truth for the FMU interface: ``fmi_table.TableSlave``
dispatches the importer's calls through it, and ``build_fmu.py`` writes modelDescription.xml from it.

Error handling (the status contract of docs/importing.md): a NaN/inf or out-of-[min, max] value is
refused when it is set (fmi2Error, value not taken, the log names the variable and the value); the
parameters are checked again at ``fmi2ExitInitializationMode``; a communication step size that is not
finite and positive, or a step the integrator cannot take, is refused with fmi2Error and leaves the
state unchanged. Outputs are never NaN: they are the state after the last successful step.
"""
from __future__ import annotations

import math

from .cranebrake.plant import CranePlantModel
from .fmi_table import TableSlave

# name -> spec.  Keys: type (Float64/Int32/Boolean), causality, variability,
# initial (optional), start (inputs/parameters), unit (every Float64), min/max
# (optional), description.  Order = value-reference order.
VARIABLES = {
    "a_trolley": dict(
        type="Float64", causality="input", variability="continuous", start=0.0, unit="m/s2",
        description="Trolley acceleration command, held constant over each communication step",
    ),
    "L": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.5, unit="m",
        min=1e-3, max=1e3,
        description="Rope length from trolley pivot to payload centre of mass (> 0)",
    ),
    "g": dict(
        type="Float64", causality="parameter", variability="fixed", start=9.81, unit="m/s2",
        min=1e-3, max=1e3,
        description="Gravitational acceleration (> 0)",
    ),
    "x0": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.0, unit="m",
        description="Initial trolley position",
    ),
    "v0": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.27, unit="m/s",
        description="Initial trolley velocity (positive = direction of travel)",
    ),
    "theta0": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.0, unit="rad",
        min=-math.pi / 2, max=math.pi / 2,
        description="Initial rope angle from the vertical (positive = payload behind trolley)",
    ),
    "dtheta0": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.0, unit="rad/s",
        description="Initial rope angular rate",
    ),
    "nonlinear": dict(
        type="Boolean", causality="parameter", variability="fixed", start=False,
        description="false: linearised pendulum (exact matrix-exponential step); "
                    "true: nonlinear pendulum (DOP853, rtol 1e-12)",
    ),
    "damping": dict(
        type="Float64", causality="parameter", variability="fixed", start=0.0, unit="1/s",
        min=0.0,
        description="Viscous rope damping c in theta'' = ... - c*theta' (>= 0)",
    ),
    "x_trolley": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m",
        description="Trolley position",
    ),
    "v_trolley": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m/s",
        description="Trolley velocity",
    ),
    "theta": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="rad",
        description="Rope angle from the vertical (positive = payload behind trolley)",
    ),
    "dtheta": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="rad/s",
        description="Rope angular rate",
    ),
    "x_payload": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m",
        description="Payload horizontal position: x - L*theta (linear) or x - L*sin(theta)",
    ),
    "v_payload": dict(
        type="Float64", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m/s",
        description="Payload horizontal velocity: v - L*dtheta (linear) or v - L*dtheta*cos(theta)",
    ),
}

#: Read by build_fmu.py for <DefaultExperiment>.
# = `cranebrake cosim`'s default run and the SSP's: e-stop at 1 s, predicted rest 1.58 s later, 1 s to watch
DEFAULT_EXPERIMENT = dict(startTime=0.0, stopTime=3.58, stepSize=0.001)

_PARAMS = ("L", "g", "x0", "v0", "theta0", "dtheta0", "nonlinear", "damping")


class CranePlant(TableSlave):
    description = "Overhead crane trolley with pendulum payload (acceleration-driven trolley)"
    VARIABLES = VARIABLES

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # outputs (and so the exact start values in the XML) = initial state for the default parameters
        self._publish(CranePlantModel(**{p: VARIABLES[p]["start"] for p in _PARAMS}))
        self._model = None

    def _publish(self, model: CranePlantModel) -> None:
        (self.x_trolley, self.v_trolley, self.theta, self.dtheta, self.x_payload,
         self.v_payload) = model.output_values()

    def exit_initialization_mode(self):
        problem = self.invalid_parameter()
        if problem:
            raise ValueError(f"invalid parameter: {problem}")
        try:
            self._model = CranePlantModel(**{p: getattr(self, p) for p in _PARAMS})
        except (ValueError, TypeError) as exc:
            raise ValueError(f"invalid parameter: {exc}") from None
        self._publish(self._model)

    def do_step(self, current_time, step_size):
        if not (step_size.__class__ is float and 0.0 < step_size < math.inf):  # the common case, fast
            bad = self.bad_step(step_size)
            if bad:
                raise ValueError(bad)
        try:
            self._model.advance(self.a_trolley, step_size)   # a_trolley: finite (checked when set)
        except (ValueError, RuntimeError) as exc:
            raise ValueError(f"step failed: {exc}") from None
        self._publish(self._model)

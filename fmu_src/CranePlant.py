"""CranePlant: overhead-crane trolley + pendulum payload, FMI 2.0 and 3.0 CS FMU.

``VARIABLES`` below is the single source of truth for the FMU interface: ``build_fmu.py`` writes
modelDescription.xml and the native FMU's C variable table (``sources/config.h``, ``sources/variables.c``) from it.
The shipped FMU is native C (fmu_src/models/CranePlant/model.c over the C core's cb_plant.c; no Python inside);
the class below is the same plant on the Python runtime (``fmi_table.TableSlave`` over
:class:`cranebrake.plant.CranePlantModel`): the build reads the output start values from it, and the tests build it
to check the native FMU against it (tests/fmu/test_native_fmu.py, tests/cosim/test_native_plant_loop.py).

Error handling (the status contract of docs/importing.md): a NaN/inf or out-of-[min, max] value is
refused when it is set (fmi2Error, value not taken, the log names the variable and the value); the
parameters are checked again at ``fmi2ExitInitializationMode``; a communication step size that is not
finite and positive, or a step the integrator cannot take, is refused with fmi2Error and leaves the
state unchanged. Outputs are never NaN: they are the state after the last successful step.
"""
from __future__ import annotations

import math

from .cranebrake.plant import CranePlantModel
from .cranebrake.schema import fmu_fields
from .fmi_table import TableSlave

FIXED = dict(causality="parameter", variability="fixed")
OUTPUT = dict(causality="output", dependencies=[], variability="continuous", initial="exact")

# name -> spec.  Keys: type (Float64/Int32/Boolean), causality, variability, initial (optional), start
# (inputs/parameters), unit (every Float64), min/max (optional), description; type, unit, min, max, start and
# description come from the schema (cranebrake/schema.py), the quantity of each variable named here.
# Order = value-reference order.
VARIABLES = {
    "a_trolley": dict(causality="input", variability="continuous", **fmu_fields(
        "a_cmd", "Trolley acceleration command, held constant over each communication step")),
    "L": dict(**FIXED, **fmu_fields("length")),
    "g": dict(**FIXED, **fmu_fields("gravity")),
    "x0": dict(**FIXED, **fmu_fields("x0")),
    "v0": dict(**FIXED, **fmu_fields("v0")),
    "theta0": dict(**FIXED, **fmu_fields("theta0")),
    "dtheta0": dict(**FIXED, **fmu_fields("dtheta0")),
    "nonlinear": dict(**FIXED, **fmu_fields("nonlinear", "false: linearised pendulum (exact matrix-exponential "
                                            "step); true: nonlinear pendulum (DOP853, rtol 1e-12)")),
    "damping": dict(**FIXED, **fmu_fields("damping")),
    # outputs: their start values are the slave's initial state (published in __init__)
    "x_trolley": dict(**OUTPUT, **fmu_fields("x_trolley", "Trolley position", start=None)),
    "v_trolley": dict(**OUTPUT, **fmu_fields("v_trolley", "Trolley velocity", start=None)),
    "theta": dict(**OUTPUT, **fmu_fields("theta", "Rope angle from the vertical (positive = payload behind trolley)",
                                         start=None)),
    "dtheta": dict(**OUTPUT, **fmu_fields("dtheta", "Rope angular rate", start=None)),
    "x_payload": dict(**OUTPUT, **fmu_fields("x_payload", start=None)),
    "v_payload": dict(**OUTPUT, **fmu_fields("v_payload", start=None)),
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

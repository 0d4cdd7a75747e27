"""CranePlant: overhead-crane trolley + pendulum payload as an FMI 2.0 CS FMU.

Thin pythonfmu wrapper around :class:`cranebrake.plant.CranePlantModel`
(built by ``build_fmu.py``; the ``cranebrake`` package is bundled in the
FMU's resources, the host only needs numpy and scipy).

``VARIABLES`` below is the single source of truth for the FMU interface:
``fmi_table.TableSlave`` registers the variables from it, and
``build_fmu.py`` reads it to add ``unit``/``min``/``max``/``description`` to
modelDescription.xml.

Error handling (pythonfmu 0.7 C++ wrapper, ``PySlaveInstance.cpp`` /
``fmi_functions.cpp``):

* a Python exception escaping *any* callback (``__init__``, ``setup_experiment``,
  ``enter/exit_initialization_mode``, ``do_step``, ``get_*``/``set_*``,
  ``terminate``) becomes ``cppfmu::FatalError`` -> the FMI call returns
  **fmi2Fatal** after logging "Fatal py exception encountered: ..."; the
  wrapper also drops its reference to the Python instance, so the FMU
  instance is unusable afterwards;
* ``do_step`` returning a falsy value -> **fmi2Discard**
  (``fmi2GetRealStatus(fmi2LastSuccessfulTime)`` reports the start of the step);
* return values of the other callbacks are ignored -> fmi2OK;
* there is no way to return fmi2Error or fmi2Warning from Python;
  ``self.log(msg, Fmi2Status.error)`` only sets the status of the *log message*
  passed to the importer's logger callback;
* log messages (of any status) only reach the importer's logger when the
  instance was created with ``loggingOn=fmi2True`` (FMPy: ``debug_logging=True``
  or ``FMU2Slave.instantiate(loggingOn=True)``).

This FMU therefore never raises (every exception is caught at the boundary:
after an escaping one pythonfmu drops the instance, and a host calling
``fmi2DoStep`` on it then segfaults): invalid parameters (NaN/inf, or outside
the ``min``/``max`` declared in ``VARIABLES``: L, g in [1e-3, 1e3],
|theta0| <= pi/2, damping >= 0) are reported in ``exit_initialization_mode`` with an error-level
log message naming the variable and its value, and every subsequent
``do_step`` returns False (fmi2Discard) and logs again; a non-finite
``a_trolley`` input, or a communication step size that is not finite and
positive, makes that step return fmi2Discard too (the state is left
unchanged).  Outputs are never NaN: they keep their last valid values.
"""
from __future__ import annotations

import math

from fmi_table import TableSlave

from cranebrake.plant import CranePlantModel

# name -> spec.  Keys: type (Real/Integer/Boolean), causality, variability,
# initial (optional), start (inputs/parameters), unit (every Real), min/max
# (optional), description.  Order = value-reference order.
VARIABLES = {
    "a_trolley": dict(
        type="Real", causality="input", variability="continuous", start=0.0, unit="m/s2",
        description="Trolley acceleration command, held constant over each communication step",
    ),
    "L": dict(
        type="Real", causality="parameter", variability="fixed", start=0.5, unit="m",
        min=1e-3, max=1e3,
        description="Rope length from trolley pivot to payload centre of mass (> 0)",
    ),
    "g": dict(
        type="Real", causality="parameter", variability="fixed", start=9.81, unit="m/s2",
        min=1e-3, max=1e3,
        description="Gravitational acceleration (> 0)",
    ),
    "x0": dict(
        type="Real", causality="parameter", variability="fixed", start=0.0, unit="m",
        description="Initial trolley position",
    ),
    "v0": dict(
        type="Real", causality="parameter", variability="fixed", start=0.27, unit="m/s",
        description="Initial trolley velocity (positive = direction of travel)",
    ),
    "theta0": dict(
        type="Real", causality="parameter", variability="fixed", start=0.0, unit="rad",
        min=-math.pi / 2, max=math.pi / 2,
        description="Initial rope angle from the vertical (positive = payload behind trolley)",
    ),
    "dtheta0": dict(
        type="Real", causality="parameter", variability="fixed", start=0.0, unit="rad/s",
        description="Initial rope angular rate",
    ),
    "nonlinear": dict(
        type="Boolean", causality="parameter", variability="fixed", start=False,
        description="false: linearised pendulum (exact matrix-exponential step); "
                    "true: nonlinear pendulum (DOP853, rtol 1e-12)",
    ),
    "damping": dict(
        type="Real", causality="parameter", variability="fixed", start=0.0, unit="1/s",
        min=0.0,
        description="Viscous rope damping c in theta'' = ... - c*theta' (>= 0)",
    ),
    "x_trolley": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m",
        description="Trolley position",
    ),
    "v_trolley": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m/s",
        description="Trolley velocity",
    ),
    "theta": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="rad",
        description="Rope angle from the vertical (positive = payload behind trolley)",
    ),
    "dtheta": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="rad/s",
        description="Rope angular rate",
    ),
    "x_payload": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m",
        description="Payload horizontal position: x - L*theta (linear) or x - L*sin(theta)",
    ),
    "v_payload": dict(
        type="Real", causality="output", dependencies=[], variability="continuous", initial="exact", unit="m/s",
        description="Payload horizontal velocity: v - L*dtheta (linear) or v - L*dtheta*cos(theta)",
    ),
}

#: Read by build_fmu.py for <DefaultExperiment>.
# = `cranebrake cosim`'s default run and the SSP's: e-stop at 1 s, predicted rest 1.58 s later, 1 s to watch
DEFAULT_EXPERIMENT = dict(startTime=0.0, stopTime=3.58, stepSize=0.001)

_PARAMS = ("L", "g", "x0", "v0", "theta0", "dtheta0", "nonlinear", "damping")


class CranePlant(TableSlave):
    author = "cranebrake"
    description = "Overhead crane trolley with pendulum payload (acceleration-driven trolley)"
    VARIABLES = VARIABLES

    def __init__(self, **kwargs):
        # Outputs (and so the exact start values in the XML) = initial state
        # for the default parameters; set before registration reads them.
        self._publish(CranePlantModel(**{p: VARIABLES[p]["start"] for p in _PARAMS}))
        super().__init__(**kwargs)
        self._model = None
        self._error = None

    def _publish(self, model: CranePlantModel) -> None:
        (self.x_trolley, self.v_trolley, self.theta, self.dtheta, self.x_payload,
         self.v_payload) = model.output_values()

    def _fail(self, msg: str) -> bool:
        self.report("error", msg)
        return False

    def exit_initialization_mode(self):
        try:
            problem = self.invalid_parameter()
            if problem:
                raise ValueError(problem)
            self._model = CranePlantModel(**{p: getattr(self, p) for p in _PARAMS})
        except Exception as exc:  # noqa: BLE001 - an escaping exception is fmi2Fatal
            self._model = None
            self._error = f"invalid parameter: {exc}" if isinstance(exc, (ValueError, TypeError)) else \
                f"initialization failed: {type(exc).__name__}: {exc}"
            self._fail(self._error)
            return
        self._error = None
        self._publish(self._model)

    def do_step(self, current_time, step_size):
        if self._model is None:
            return self._fail(self._error or "do_step called before initialization")
        if not (step_size.__class__ is float and 0.0 < step_size < math.inf):  # the common case, fast
            bad = self.bad_step(step_size)
            if bad:
                return self._fail(bad)
        a = self.a_trolley
        if not (isinstance(a, (int, float)) and math.isfinite(a)):
            return self._fail(f"invalid input a_trolley = {a!r} at t = {current_time!r} s")
        try:
            self._model.advance(a, step_size)
        except (ValueError, RuntimeError) as exc:
            return self._fail(f"step at t = {current_time!r} s failed: {exc}")
        except Exception as exc:  # noqa: BLE001 - an escaping exception is fmi2Fatal
            return self.unexpected(f"step at t = {current_time!r} s", exc)
        self._publish(self._model)
        return True

"""One e-stop experiment: :class:`Scenario` (its parameters, their validation, and the FMU parameter
names they map to) and the default horizon.

Default horizon (``Scenario.sim_end=None``): e-stop time + the predicted e-stop-to-rest time + the one
step of latency when the plan starts one step late + 1 s (:data:`SETTLE_TIME`) to watch the payload
settle, rounded up to a whole number of steps.
"""
from __future__ import annotations

import math
import numbers
import sys
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from typing import Dict, Optional

from cranebrake.fmu_request import fields_to_fmu, planner_variables
from cranebrake.request import FIELDS, StopRequest
from cranebrake.schema import FAMILY_NAMES, QUANTITIES, check, check_optional, require_finite

__all__ = ["Scenario", "SWEEP_KEYS", "check_field", "SHAPER_CODES", "SETTLE_TIME", "MAX_STEPS",
           "predicted_stop_time", "UNCONNECTED_INPUTS"]


def __getattr__(name: str):
    """SHAPER_CODES, the planner FMU's `shaper` codes (the family table's), loaded on first use: the
    command line builds its options from this module without loading the solvers."""
    if name == "SHAPER_CODES":
        from cranebrake.families import FAMILY_CODES
        return FAMILY_CODES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


SETTLE_TIME = 1.0          # s watched after the predicted rest (default horizon)
MAX_STEPS = 10_000_000     # refuse absurd horizons
#: The request fields a co-simulation does not set: the trolley cruises with the payload at rest, and the
#: planner FMU searches the shortest shaping time (it has no parameter for these)
NOT_IN_COSIM = ("angle", "rate", "shaping_time", "max_shaping_time")
#: The planner FMU's inputs the plant does not drive: the cosim gives them their schema default
UNCONNECTED_INPUTS = ("e_stop", "a_ref")


@dataclass(frozen=True, kw_only=True)
class Scenario(StopRequest):
    """One e-stop experiment: a `StopRequest` (the rig, the trolley speed at the e-stop, the plan options)
    plus the simulation settings. The trolley cruises at ``speed`` (payload at rest, x = 0 at t = 0, no
    operator command) until the e-stop at ``estop_time``; then the planner brings it to rest.

    Fields are the schema's quantities (cranebrake/schema.py, docs/reference.md; SI units): the request's,
    with defaults (length 0.5 m, a_max 0.9 m/s², speed 0.27 m/s; v_max 0 = no limit, as in TOML; inputs
    within the planner FMU's range 3..12; cycle_time None = the step), and estop_time (s), step (the
    communication step = the planner's cycle, s), sim_end (the end of the simulation, s; None = default
    horizon, see the module docstring; rounded up to a whole number of steps), nonlinear (nonlinear
    pendulum plant). Invalid values raise ValueError naming the value.
    """

    length: float = 0.5
    a_max: float = 0.9
    speed: float = 0.27
    estop_time: float = 1.0
    step: float = 0.001
    sim_end: Optional[float] = None
    nonlinear: bool = False

    def __post_init__(self) -> None:
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        for key in SWEEP_KEYS:
            put(key, check_field(key, getattr(self, key)))
        for key in NOT_IN_COSIM:
            default = next(f.default for f in fields(StopRequest) if f.name == key)
            if getattr(self, key) != default:
                raise ValueError(f"{key} is not a co-simulation setting (the trolley cruises with the payload at "
                                 f"rest until the e-stop; the planner FMU searches its shaping time), got "
                                 f"{getattr(self, key)!r}")
        super().__post_init__()
        if self.sim_end is not None:
            if not self.sim_end > self.estop_time:
                raise ValueError(f"sim_end must be > estop_time ({self.estop_time!r} s), "
                                 f"got {self.sim_end!r}")
            self._check_steps(self.sim_end)

    def _check_steps(self, horizon: float) -> int:
        n = int(math.ceil(horizon / self.step - 1e-9))
        if n > MAX_STEPS:
            raise ValueError(f"sim_end {horizon!r} s / step {self.step!r} s gives {n} steps "
                             f"(at most {MAX_STEPS})")
        return max(n, 1)

    # -- derived ---------------------------------------------------------------------------------
    def request(self) -> StopRequest:
        """The request the planner FMU plans at the e-stop of this scenario (on the step's grid)."""
        values = {name: getattr(self, name) for name in FIELDS}
        return StopRequest(**{**values, "cycle_time": self.cycle_time or self.step})

    @property
    def omega(self) -> float:
        return math.sqrt(self.gravity / self.length)

    @property
    def estop_index(self) -> int:
        """Index of the first communication point t_k = k·h at or after ``estop_time``."""
        return int(math.ceil(self.estop_time / self.step - 1e-9))

    def n_steps(self, latency_steps: int = 0, predicted: Optional[float] = None) -> int:
        """Number of communication steps of the run (see the module docstring for the default);
        ``predicted``: the e-stop-to-rest time to use for the default horizon (None: this host's
        :func:`predicted_stop_time`)."""
        if self.sim_end is not None:
            return self._check_steps(self.sim_end)
        if predicted is None:
            predicted = predicted_stop_time(self)
        horizon = self.estop_index * self.step + predicted + latency_steps * self.step + SETTLE_TIME
        return self._check_steps(horizon)

    def planner_parameters(self, scheduled_estop: bool = False) -> Dict[str, object]:
        """Every planner FMU parameter (and the start value of each input the plant does not drive) for this
        scenario: the schema's FMU name of each field (cranebrake/fmu_request.py); e_stop_time < 0 = no
        scheduled e-stop."""
        estop_time = self.estop_time if scheduled_estop else -1.0
        values = fields_to_fmu({**{name: getattr(self, name) for name in FIELDS}, "estop_time": estop_time})
        values.update({variable: QUANTITIES[name].default
                       for variable, name in planner_variables(UNCONNECTED_INPUTS).items()})
        return values

    def schedule_parameters(self, scheduled_estop: bool = False) -> Dict[str, object]:
        """The e-stop schedule FMU's parameter (EStopSchedule.e_stop_time, s): the e-stop time, or, when the
        planner's e_stop_time schedules it (``scheduled_estop``), never (the largest finite time: the FMU takes
        no infinity)."""
        return {"e_stop_time": sys.float_info.max if scheduled_estop else self.estop_time}

    def plant_parameters(self) -> Dict[str, object]:
        """Every plant FMU parameter (and input start value) for this scenario."""
        return {"L": self.length, "g": self.gravity, "x0": 0.0, "v0": self.speed, "theta0": 0.0,
                "dtheta0": 0.0, "nonlinear": self.nonlinear, "damping": 0.0, "a_trolley": 0.0}

    def as_dict(self) -> dict:
        return asdict(self)


#: The Scenario fields a TOML sweep sets, in the order of its columns: the quantities with a TOML key
SWEEP_KEYS = ("length", "speed", "a_max", "gravity", "v_max", "family", "inputs", "estop_time", "step", "sim_end",
              "nonlinear", "robust", "rear_limit")
assert set(SWEEP_KEYS) == {q.name for q in QUANTITIES.values() if q.toml}, "a TOML key without its sweep column"


def check_field(field: str, value, label: str | None = None):
    """`value` of the Scenario field `field` converted, or ValueError naming `label` (default: the field)
    and the value. The checks of one field alone; Scenario adds those between fields (sim_end > estop_time,
    the number of steps). v_max 0 (or None) is no limit: None."""
    label = label or field
    if field == "v_max":
        if value is None:
            return None
        v_max = require_finite(label, value)
        if v_max != 0.0 and not QUANTITIES["v_max"].range.contains(v_max):
            raise ValueError(f"{label} must be within [0, {QUANTITIES['v_max'].range.high:g}] m/s (0 = no limit), "
                             f"got {v_max!r}")
        return v_max or None
    if field == "family":
        if not isinstance(value, str) or value not in FAMILY_NAMES:
            raise ValueError(f"{label} must be one of {', '.join(FAMILY_NAMES)}, got {value!r}")
        return value
    if field == "inputs":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f"{label} must be an integer within {QUANTITIES['inputs'].fmu_range.text(True)}, "
                             f"got {value!r}")
        return check("inputs", value, label, fmu=True)
    if field == "sim_end":
        return None if value is None else require_finite(label, value)
    if field == "rear_limit":
        return check_optional("rear_limit", value, label)
    return check(field, value, label)


@lru_cache(maxsize=256)
def _predicted(request: StopRequest) -> float:
    from cranebrake.controller import EStopController, Measurement

    controller = EStopController(request.rig, request.family, request.inputs, cycle_time=request.cycle_time,
                                 log=lambda *_: None, robust=request.robust)
    e_stop = Measurement(True, 0.0, request.speed, 0.0, 0.0)
    controller.command(0.0, e_stop)   # latches at t = 0 (the cycle is given)
    controller.step(0.0, request.cycle_time, e_stop)
    return float(controller.stop_time)


def predicted_stop_time(scenario: Scenario) -> float:
    """Predicted e-stop-to-rest time (s) of the plan the planner FMU makes for this scenario
    (the state at the e-stop is cruise: v = speed, θ = θ' = 0, linear and nonlinear plant alike)."""
    return _predicted(scenario.request())

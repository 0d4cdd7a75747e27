"""One e-stop experiment: :class:`Scenario` (its parameters, their validation, and the FMU parameter
names they map to) and the default horizon.

Default horizon (``Scenario.sim_end=None``): e-stop time + the predicted e-stop-to-rest time + the one
step of latency when the plan starts one step late + 1 s (:data:`SETTLE_TIME`) to watch the payload
settle, rounded up to a whole number of steps.
"""
from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import InitVar, asdict, dataclass
from functools import lru_cache
from typing import Dict, Optional

from cranebrake.schema import FAMILY_NAMES
from cranebrake.rig import Rig
from cranebrake.schema import QUANTITIES, check, check_optional, require_finite

__all__ = ["Scenario", "SCENARIO_KEYS", "TOML_KEYS", "scenario_keys", "check_field", "primary_key", "SHAPER_CODES", "SETTLE_TIME", "MAX_STEPS", "predicted_stop_time"]


def __getattr__(name: str):
    """SHAPER_CODES, the planner FMU's `shaper` codes (the family table's), loaded on first use: the
    command line builds its options from this module without loading the solvers."""
    if name == "SHAPER_CODES":
        from cranebrake.families import FAMILY_CODES
        return FAMILY_CODES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Scenario field (= its published TOML key, sweep column) -> its quantity in cranebrake/schema.py
SCENARIO_KEYS = {q.scenario_field: q.name for q in QUANTITIES.values() if q.toml}
#: Every TOML key -> the Scenario field it sets: the quantity's name (a_max, v_max, family) and the
#: published spelling it renamed (accel, vmax, shaper: deprecated aliases, still accepted, the field's name)
TOML_KEYS = {key: q.scenario_field for q in QUANTITIES.values() if q.toml for key in (q.toml, *q.toml_aliases)}
SETTLE_TIME = 1.0          # s watched after the predicted rest (default horizon)
MAX_STEPS = 10_000_000     # refuse absurd horizons


DEPRECATED_STOP_TIME = ("Scenario stop_time (the end of the simulation) is deprecated: use sim_end; stop_time "
                        "means the time from the e-stop to rest")


@dataclass(frozen=True)
class Scenario:
    """One e-stop experiment. The trolley cruises at ``speed`` (payload at rest, x = 0 at t = 0, no
    operator command) until the e-stop at ``estop_time``; then the planner brings it to rest.

    SI units: length L (m), speed (m/s, either sign), accel a_max (m/s²), gravity (m/s²), vmax (m/s,
    0 = no speed limit), shaper (a family of cranebrake/families.py), inputs N (3..12, the planner FMU's
    range), estop_time (s), step (the
    communication step = the planner's cycle, s), sim_end (the end of the simulation, s; None = default
    horizon, see the module docstring; rounded up to a whole number of steps; ``stop_time=`` is its
    deprecated alias for one release: stop_time means e-stop to rest everywhere else), nonlinear (nonlinear pendulum plant), robust
    (tolerated relative cable-length error E of the plan, the planner's robust_tolerance).
    The fields keep the published spellings accel, vmax, shaper (the sweep columns, a contract) of the
    quantities a_max, v_max, family; a TOML table may use either (:func:`scenario_keys`).
    Invalid values raise ValueError naming the value. Every range is the schema's (cranebrake/schema.py,
    docs/reference.md; the quantity of each field: SCENARIO_KEYS), inputs the planner FMU's.
    """

    length: float = 0.5
    speed: float = 0.27
    accel: float = 0.9
    gravity: float = 9.81
    vmax: float = 0.0
    shaper: str = "steps"
    inputs: int = 4
    estop_time: float = 1.0
    step: float = 0.001
    sim_end: Optional[float] = None
    nonlinear: bool = False
    robust: float = 0.0
    rear_limit: Optional[float] = None
    stop_time: InitVar[Optional[float]] = None   # deprecated alias of sim_end (one release)

    def __post_init__(self, stop_time: Optional[float] = None) -> None:
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        if stop_time is not None:
            warnings.warn(DEPRECATED_STOP_TIME, DeprecationWarning, stacklevel=3)
            if self.sim_end is not None and self.sim_end != stop_time:
                raise ValueError(f"sim_end {self.sim_end!r} and its deprecated alias stop_time {stop_time!r} differ")
            put("sim_end", stop_time)
        for key in FIELD_ORDER:
            put(key, check_field(key, getattr(self, key)))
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
    def rig(self) -> Rig:
        return Rig(self.length, self.accel, self.gravity, self.vmax or None, self.rear_limit)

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
        """Every planner FMU parameter (and input start value) for this scenario."""
        return {"L": self.length, "g": self.gravity, "a_max": self.accel, "v_max": self.vmax,
                "shaper": __getattr__("SHAPER_CODES")[self.shaper], "n_inputs": self.inputs, "cycle_time": 0.0,
                "e_stop_time": self.estop_time if scheduled_estop else -1.0, "robust_tolerance": self.robust,
                "e_stop": False, "a_ref": 0.0, "rear_limit": -1.0 if self.rear_limit is None else self.rear_limit}

    def plant_parameters(self) -> Dict[str, object]:
        """Every plant FMU parameter (and input start value) for this scenario."""
        return {"L": self.length, "g": self.gravity, "x0": 0.0, "v0": self.speed, "theta0": 0.0,
                "dtheta0": 0.0, "nonlinear": self.nonlinear, "damping": 0.0, "a_trolley": 0.0}

    def as_dict(self) -> dict:
        return asdict(self)


def scenario_keys(table: dict, where: str = "scenario") -> dict:
    """`table` (TOML key -> value) with every key under its Scenario field: a_max -> accel, v_max -> vmax,
    family -> shaper (TOML_KEYS); other keys unchanged. ValueError naming both when a table spells one
    quantity twice (e.g. a_max and its deprecated alias accel)."""
    out, spelled = {}, {}
    for key, value in table.items():
        field = TOML_KEYS.get(key, key)
        if field in out:
            raise ValueError(f"{where} has both {spelled[field]} and {key}, two spellings of "
                             f"{SCENARIO_KEYS.get(field, field)} (use {QUANTITIES[SCENARIO_KEYS[field]].toml})")
        out[field], spelled[field] = value, key
    return out


def primary_key(field: str) -> str:
    """The TOML key of a Scenario field under its quantity's name (accel -> a_max, vmax -> v_max,
    shaper -> family; the others are their own)."""
    return QUANTITIES[SCENARIO_KEYS[field]].toml


#: The Scenario fields in the order they are checked (the first invalid one is reported).
FIELD_ORDER = ("length", "speed", "accel", "gravity", "step", "estop_time", "nonlinear", "robust", "vmax",
               "shaper", "inputs", "sim_end", "rear_limit")


def check_field(field: str, value, label: str | None = None):
    """`value` of the Scenario field `field` converted, or ValueError naming `label` (default: the field)
    and the value. The checks of one field alone; Scenario adds those between fields (sim_end > estop_time,
    the number of steps)."""
    label = label or field
    if field == "vmax":
        vmax = require_finite(label, value)
        if vmax != 0.0 and not QUANTITIES["v_max"].range.contains(vmax):
            raise ValueError(f"{label} must be within [0, {QUANTITIES['v_max'].range.high:g}] m/s (0 = no limit), "
                             f"got {vmax!r}")
        return vmax
    if field == "shaper":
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
    return check(SCENARIO_KEYS[field], value, label)


def _deprecated_stop_time(self) -> Optional[float]:
    """Deprecated: the end of the simulation, now :attr:`Scenario.sim_end`."""
    warnings.warn(DEPRECATED_STOP_TIME, DeprecationWarning, stacklevel=2)
    return self.sim_end


Scenario.stop_time = property(_deprecated_stop_time)   # read access of the old name, for one release


@lru_cache(maxsize=256)
def _predicted(length, accel, gravity, vmax, speed, shaper, inputs, step, robust, rear_limit=None) -> float:
    from cranebrake.controller import EStopController, Measurement

    controller = EStopController(Rig(length, accel, gravity, vmax or None, rear_limit), shaper, inputs,
                                 cycle_time=step, log=lambda *_: None, robust=robust)
    e_stop = Measurement(True, 0.0, speed, 0.0, 0.0)
    controller.command(0.0, e_stop)   # latches at t = 0 (the cycle is given)
    controller.step(0.0, step, e_stop)
    return float(controller.stop_time)


def predicted_stop_time(scenario: Scenario) -> float:
    """Predicted e-stop-to-rest time (s) of the plan the planner FMU makes for this scenario
    (the state at the e-stop is cruise: v = speed, θ = θ' = 0, linear and nonlinear plant alike)."""
    s = scenario
    return _predicted(s.length, s.accel, s.gravity, s.vmax, s.speed, s.shaper, s.inputs, s.step, s.robust,
                      s.rear_limit)


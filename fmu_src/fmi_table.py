"""The FMU slave built from a variable table (bundled into each FMU; no FMI imports, no FMI version).

Each FMU glue module declares `VARIABLES = {name: spec}` (type: Float64, Int32 or Boolean, the neutral
names the fmi2/fmi3 runtimes map to their standard; causality, variability, initial, start, unit, min, max,
description; outputs may name a `getter` method: direct feedthrough) — the one place
its interface is written. Value references are the table's positions (0, 1, ...). `build_fmu.py` reads
the same table to write modelDescription.xml; `fmi2_runtime.Runtime` dispatches the importer's calls
through `fmi_tables()`.

What the slave promises the runtime: a rejected call (a bad value, a parameter set the model cannot
use, a step it cannot take) raises ValueError with a message naming the variable and the value, and
changes nothing; any other exception means the glue is broken. Values are checked when they are set
(finite, declared [min, max]); outputs keep their last valid values.

Subclasses override `setup_experiment`, `enter_initialization_mode`, `exit_initialization_mode`,
`do_step`, `terminate` and `free` as needed, and log through `report(level, message)`.
"""
from __future__ import annotations

import math

KINDS = ("Float64", "Int32", "Boolean")     # the neutral value types; fmi2/fmi3 runtimes map them
_LEVELS = {"info": 0, "warning": 1, "error": 3}


class TableSlave:
    """Start values of the subclass's VARIABLES table become attributes."""

    VARIABLES: dict = {}

    def __init__(self, instance_name: str = "", log=None):
        self.instance_name = instance_name
        self._log = log
        for name, spec in self.VARIABLES.items():
            if "start" in spec:
                setattr(self, name, spec["start"])

    # -- the tables the runtime dispatches through ---------------------------------------------------
    def fmi_tables(self) -> tuple[list, list]:
        """Per kind (Float64, Int32, Boolean): {value reference: (name, getter or None)} for reading and
        {value reference: (name, check(value, running) -> problem or None)} for writing."""
        readers = [{} for _ in KINDS]
        writers = [{} for _ in KINDS]
        for vr, (name, spec) in enumerate(self.VARIABLES.items()):
            kind = KINDS.index(spec["type"])
            getter = getattr(self, spec["getter"]) if "getter" in spec else None
            readers[kind][vr] = (name, getter)
            writers[kind][vr] = (name, _checker(name, spec))
        return readers, writers

    def start_values(self) -> dict:
        """Every variable's value now (a fresh slave: the start values modelDescription.xml declares)."""
        return {name: getattr(self, spec["getter"])() if "getter" in spec else getattr(self, name)
                for name, spec in self.VARIABLES.items()}

    # -- life cycle hooks (the defaults do nothing) ----------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        pass

    def enter_initialization_mode(self):
        pass

    def exit_initialization_mode(self):
        pass

    def do_step(self, current_time, step_size):
        pass

    def terminate(self):
        pass

    def free(self):
        """The instance is going away (FMI free, or reset to a new slave): stop anything it runs beside
        the calls (the planner's background plan). Called by every FMI runtime; no FMI version here."""

    # -- helpers for the glue ----------------------------------------------------------------------------
    def report(self, level: str, message: str) -> None:
        """Log at the given level (info, warning, error) through the importer's logger."""
        if self._log is not None:
            self._log(_LEVELS.get(level, 3), f"{self.instance_name}: {message}")

    def invalid_parameter(self) -> str | None:
        """'parameter NAME = VALUE ...' for the first parameter that is not finite or is outside the
        [min, max] declared in VARIABLES, else None."""
        for name, spec in self.VARIABLES.items():
            if spec["causality"] == "parameter":
                problem = _value_problem(name, spec, getattr(self, name))
                if problem:
                    return problem
        return None

    @staticmethod
    def bad_step(step_size) -> str | None:
        """Why a communication step size is unusable (not finite, or not > 0), else None."""
        if not (math.isfinite(step_size) and step_size > 0.0):
            return f"communication step size must be finite and > 0, got {step_size!r}"
        return None


def _bounds(spec) -> str:
    lo, hi = spec.get("min"), spec.get("max")
    return f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"


def _value_problem(name: str, spec: dict, value) -> str | None:
    """Why `value` is not a valid value of the variable (not finite, outside [min, max]), else None."""
    if spec["type"] == "Boolean":
        return None
    what = f"{spec['causality']} {name} = {value!r}"
    if spec["type"] == "Float64" and not math.isfinite(value):
        return f"{what} is not finite"
    lo, hi = spec.get("min"), spec.get("max")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        return f"{what} is outside {_bounds(spec)}"
    return None


def _checker(name: str, spec: dict):
    """check(value, running) -> why the importer may not set `value` now, else None (specialised per
    variable: the importer calls it for every value it sets)."""
    causality = spec["causality"]
    fixed = causality == "parameter" and spec.get("variability", "fixed") == "fixed"
    lo = spec.get("min", -math.inf)
    hi = spec.get("max", math.inf)
    lo, hi = (-math.inf if lo is None else lo), (math.inf if hi is None else hi)
    real = spec["type"] == "Float64"

    def refused(value):
        return f"{_value_problem(name, spec, value)}: value not taken"

    if causality not in ("parameter", "input"):
        article = "an" if causality[0] in "aeiou" else "a"
        return lambda value, running: f"{name} is {article} {causality} and cannot be set"
    if spec["type"] == "Boolean":
        if fixed:
            return lambda value, running: (f"{name} is a fixed parameter and cannot be set after "
                                           f"initialization") if running else None
        return lambda value, running: None
    if fixed:
        def check(value, running):
            if running:
                return f"{name} is a fixed parameter and cannot be set after initialization"
            if not (lo <= value <= hi) or (real and not -math.inf < value < math.inf):
                return refused(value)
            return None
        return check
    if real and lo == -math.inf and hi == math.inf:     # the usual input: any finite value
        return lambda value, running: None if -math.inf < value < math.inf else refused(value)
    return lambda value, running: (None if lo <= value <= hi and (not real or -math.inf < value < math.inf)
                                   else refused(value))

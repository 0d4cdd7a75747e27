"""FMI plumbing shared by the cranebrake FMUs (bundled into each): a pythonfmu slave built from a table.

Each FMU script declares `VARIABLES = {name: spec}` (type, causality, variability, initial, start, unit,
min, max, description) — the one place its interface is written; `build_fmu.py` reads the same table
to complete modelDescription.xml. Outputs may name a `getter` method of the slave (direct feedthrough).

pythonfmu's status mapping (0.7): an exception escaping a callback becomes fmi2Fatal and kills the
instance; do_step returning False becomes fmi2Discard; there is no way to return fmi2Error. So bad
parameters and inputs are logged at error level, naming the variable and the value, and the step is
discarded; outputs keep their last valid values (never NaN).
"""
from __future__ import annotations

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_LEVELS = {"info": Fmi2Status.ok, "warning": Fmi2Status.warning, "error": Fmi2Status.error}


class TableSlave(Fmi2Slave):
    """Registers the subclass's VARIABLES table; start values become attributes."""

    VARIABLES: dict = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, spec in self.VARIABLES.items():
            if "start" in spec:
                setattr(self, name, spec["start"])
            kw = {k: getattr(enum, spec[k]) for k, enum in (("causality", Fmi2Causality),
                  ("variability", Fmi2Variability), ("initial", Fmi2Initial)) if k in spec}
            if "getter" in spec:
                kw["getter"] = getattr(self, spec["getter"])
            self.register_variable(_TYPES[spec["type"]](name, description=spec.get("description"), **kw))

    def report(self, level: str, message: str) -> None:
        """Log through the importer's logger callback at the given level (info, warning, error)."""
        self.log(f"{self.instance_name}: {message}", _LEVELS.get(level, Fmi2Status.error),
                 category="logStatusError" if level == "error" else "logAll")

    def bad_real(self, names) -> tuple[str, float] | None:
        """The first of `names` whose current value is NaN or infinite, as (name, value)."""
        for name in names:
            value = getattr(self, name)
            if not math.isfinite(value):
                return name, value
        return None

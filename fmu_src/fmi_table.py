"""FMI plumbing shared by the cranebrake FMUs (bundled into each): a pythonfmu slave built from a table.

Each FMU script declares `VARIABLES = {name: spec}` (type, causality, variability, initial, start, unit,
min, max, description) — the one place its interface is written; `build_fmu.py` reads the same table
to complete modelDescription.xml. Outputs may name a `getter` method of the slave (direct feedthrough).

pythonfmu's status mapping (0.7): an exception escaping a callback becomes fmi2Fatal and kills the
instance; do_step returning False becomes fmi2Discard; there is no way to return fmi2Error. So bad
parameters and inputs are logged at error level, naming the variable and the value, and the step is
discarded; outputs keep their last valid values (never NaN).

No exception may escape a callback: besides fmi2Fatal, pythonfmu then drops the Python instance and a
host that calls fmi2DoStep on it afterwards crashes (segmentation fault). So output getters are guarded
here (an exception is logged and the output keeps its last value), and the slaves' do_step and
exit_initialization_mode catch every exception (`unexpected` logs it).

Per-call cost: the importer calls get_real/set_real/... several times per communication step, so the
slave keeps, per variable type, a table value reference -> attribute name (or getter) instead of
pythonfmu's per-call isinstance checks and lambdas. The behaviour is pythonfmu's: a value reference
of another type, or an unknown one, goes to pythonfmu's own implementation (TypeError / KeyError).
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
        # per type: {value reference: attribute name} (plain variables), {value reference: getter}
        # (outputs with a getter), {value reference: attribute name} (settable variables)
        plain = {Real: {}, Integer: {}, Boolean: {}}
        getters = {Real: {}, Integer: {}, Boolean: {}}
        settable = {Real: {}, Integer: {}, Boolean: {}}
        for name, spec in self.VARIABLES.items():
            if "start" in spec:
                setattr(self, name, spec["start"])
            kw = {k: getattr(enum, spec[k]) for k, enum in (("causality", Fmi2Causality),
                  ("variability", Fmi2Variability), ("initial", Fmi2Initial)) if k in spec}
            if "getter" in spec:
                kw["getter"] = self._guarded(name, getattr(self, spec["getter"]), spec.get("start", 0.0))
            kind = _TYPES[spec["type"]]
            var = kind(name, description=spec.get("description"), **kw)
            self.register_variable(var)
            vr = var.value_reference
            if "getter" in spec:
                getters[kind][vr] = var.getter
            else:           # pythonfmu's default getter: getattr(self, name)
                plain[kind][vr] = name
            if var.setter is not None:   # pythonfmu's default setter: setattr(self, name, value)
                settable[kind][vr] = name
        self._plain, self._getters, self._settable = plain, getters, settable

    # -- the importer's getters and setters: pythonfmu's semantics, dispatched through the tables ----
    # (a value reference of another type, or an unknown one, goes to pythonfmu: TypeError / KeyError)
    def _get(self, kind, convert, vrs, fallback):
        plain, getters = self._plain[kind], self._getters[kind]
        try:
            return [convert(getattr(self, plain[vr]) if vr in plain else getters[vr]()) for vr in vrs]
        except KeyError:
            return fallback(vrs)

    def _set(self, kind, vrs, values, fallback):
        names = self._settable[kind]
        try:
            for vr, value in zip(vrs, values):
                setattr(self, names[vr], value)
        except KeyError:
            fallback(vrs, values)

    def get_real(self, vrs):
        return self._get(Real, float, vrs, super().get_real)

    def get_integer(self, vrs):
        return self._get(Integer, int, vrs, super().get_integer)

    def get_boolean(self, vrs):
        return self._get(Boolean, bool, vrs, super().get_boolean)

    def set_real(self, vrs, values):
        self._set(Real, vrs, values, super().set_real)

    def set_integer(self, vrs, values):
        self._set(Integer, vrs, values, super().set_integer)

    def set_boolean(self, vrs, values):
        self._set(Boolean, vrs, values, super().set_boolean)

    def _guarded(self, name: str, getter, start):
        """`getter` that never raises nor returns NaN/inf: on failure, log and return the last good value."""
        last = [start]

        def get():
            try:
                value = getter()
            except Exception as exc:  # noqa: BLE001 - an escaping exception is fmi2Fatal
                self.unexpected(f"output {name}", exc)
                return last[0]
            if isinstance(value, float) and not math.isfinite(value):
                self.report("error", f"output {name} = {value!r} is not finite: kept {last[0]!r}")
                return last[0]
            last[0] = value
            return value

        return get

    def invalid_parameter(self) -> str | None:
        """'parameter NAME = VALUE ...' for the first parameter that is not finite or is outside the
        [min, max] declared in VARIABLES, else None."""
        for name, spec in self.VARIABLES.items():
            if spec["causality"] != "parameter" or spec["type"] == "Boolean":
                continue
            value = getattr(self, name)
            lo, hi = spec.get("min"), spec.get("max")
            if spec["type"] == "Real" and not math.isfinite(value):
                return f"parameter {name} = {value!r} is not finite"
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                return f"parameter {name} = {value!r} is outside [{lo if lo is not None else '-inf'}, " \
                       f"{hi if hi is not None else 'inf'}]"
        return None

    def unexpected(self, where: str, exc: BaseException) -> bool:
        """Log an exception caught at the FMI boundary; returns False (do_step: fmi2Discard)."""
        self.report("error", f"{where} failed: {type(exc).__name__}: {exc}")
        return False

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

    @staticmethod
    def bad_step(step_size) -> str | None:
        """Why a communication step size is unusable (not finite, or not > 0), else None."""
        if not (math.isfinite(step_size) and step_size > 0.0):
            return f"communication step size must be finite and > 0, got {step_size!r}: step discarded"
        return None

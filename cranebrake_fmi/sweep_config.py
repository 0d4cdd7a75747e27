"""A sweep's TOML config: read, validated whole, expanded into one dict of Scenario fields per scenario.

Keys are the quantities' names with a TOML key (docs/reference.md; `scenario.SWEEP_KEYS`): length, gravity,
a_max, v_max, rear_limit, speed, family, inputs, robust, estop_time, step, sim_end, nonlinear. Anything
else is a ValueError naming it and the known names close to it (or, for a key 0.2.0 removed, its
replacement). Every fixed value and every value of
every list gets the check a `Scenario` gives that field, and every combination the checks between fields
(sim_end > estop_time, the number of steps): a bad one is a ValueError naming the key and the value.

Imports only the standard library and the schema at import time (the CLI loads it for every command).
"""
from __future__ import annotations

import itertools

from cranebrake.schema import QUANTITIES

TABLES = ("scenario", "sweep")


def _sweep_keys() -> tuple:
    from .scenario import SWEEP_KEYS
    return SWEEP_KEYS


def load_config(path) -> tuple[dict, dict]:
    """Read a sweep TOML file: ({fixed key: value}, {swept key: [values]}). ValueError on bad content."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ValueError(f"cannot read sweep config {path}: {exc.strerror or exc}") from None
    return parse_config(doc, str(path))


def parse_config(doc: dict, where: str = "sweep config") -> tuple[dict, dict]:
    """({fixed key: value}, {swept key: [values]}) of a config validated whole: every key known, every
    fixed value and every value of every list checked as a Scenario checks that field, and every
    combination a valid Scenario. ValueError naming the key and the value."""
    unknown_tables = sorted(set(doc) - set(TABLES))
    if unknown_tables:
        raise ValueError(f"{where}: unknown table(s) {', '.join(map(repr, unknown_tables))} "
                         "(only [scenario] and [sweep])")
    fixed, axes = doc.get("scenario", {}), doc.get("sweep", {})
    for name, table in (("scenario", fixed), ("sweep", axes)):
        if not isinstance(table, dict):
            raise ValueError(f"{where}: [{name}] must be a table")
    known = _sweep_keys()
    unknown = [k for k in [*fixed, *axes] if k not in known]
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(repr(k) + _hint(k) for k in sorted(unknown))}; "
                         f"known: {', '.join(known)}")
    both = sorted(set(fixed) & set(axes))
    if both:
        raise ValueError(f"{where}: key(s) {', '.join(map(repr, both))} in both [scenario] and [sweep]")
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: [sweep] {key} must be a non-empty list, got {values!r}")
        for v in values:
            if isinstance(v, (list, dict)):
                raise ValueError(f"{where}: [sweep] {key} holds a non-scalar value {v!r}")
    for key, v in fixed.items():
        if isinstance(v, (list, dict)):
            raise ValueError(f"{where}: [scenario] {key} must be a scalar (lists go in [sweep]), got {v!r}")
        check_value(f"{where}: [scenario]", key, v)
    for key, values in axes.items():
        for v in values:
            check_value(f"{where}: [sweep]", key, v)
    _check_combinations(fixed, axes, where)
    return dict(fixed), dict(axes)


#: The keys 0.2.0 removed, named in the error (they are not accepted)
REMOVED = {"accel": "a_max", "vmax": "v_max", "shaper": "family", "stop_time": "sim_end"}


def _hint(key: str) -> str:
    """' (did you mean a_max?)' for a key close to a known one, ' (removed in 0.2.0: use a_max)' for a
    removed one; '' when none is close."""
    import difflib

    if key in REMOVED:
        return f" (removed in 0.2.0: use {REMOVED[key]})"
    close = difflib.get_close_matches(key, _sweep_keys(), n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(close)}?)" if close else ""


def check_value(where: str, key: str, value) -> None:
    """ValueError naming `where` (the table), the key and the value unless a TOML value is of the
    quantity's type and passes the Scenario's check of that field (range, family, ...)."""
    from .scenario import check_field

    check_type(f"{where} {key}", key, value)
    check_field(key, coerce(key, value), f"{where} {key}")


def _check_combinations(fixed: dict, axes: dict, where: str) -> None:
    """ValueError naming the swept keys and values of the first combination that is not a valid
    Scenario (the checks between fields, e.g. sim_end > estop_time)."""
    from .scenario import Scenario

    for values in expand(fixed, axes):
        try:
            Scenario(**values)
        except ValueError as exc:
            swept = ", ".join(f"{k} = {values[k]!r}" for k in axes)
            raise ValueError(f"{where}: " + (f"the scenario with {swept}: " if swept else "[scenario]: ")
                             + str(exc)) from None


KINDS = {"Boolean": "a boolean", "Int32": "an integer", "String": "a string", "Float64": "a number"}


def check_type(where: str, key: str, value) -> None:
    """ValueError (exit 2) naming the key and the value when a TOML value has the wrong type for the
    quantity (a number for Float64, an integer for Int32, a string for the family, a boolean)."""
    kind = QUANTITIES[key].type
    if kind == "Boolean":
        ok = isinstance(value, bool)
    elif kind == "Int32":
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind == "String":
        ok = isinstance(value, str)
    else:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok:
        raise ValueError(f"{where} = {value!r} has the wrong type: {key} must be {KINDS[kind]}")


def coerce(key: str, value):
    """TOML integers for Float64 quantities become floats (so a column has one type); nothing else changes."""
    if QUANTITIES[key].type == "Float64" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def expand(fixed: dict, axes: dict) -> list[dict]:
    """The cartesian product of the [sweep] lists over the [scenario] values: one dict per scenario,
    holding only the keys the config gave (the Scenario defaults fill the rest). First key slowest."""
    base = {k: coerce(k, v) for k, v in fixed.items()}
    keys = list(axes)
    out = []
    for combo in itertools.product(*(axes[k] for k in keys)):
        values = dict(base)
        values.update({k: coerce(k, v) for k, v in zip(keys, combo)})
        out.append(values)
    return out


def scenario_warnings(scenarios: list[dict]) -> list[str]:
    """The plausibility warnings (cranebrake/plausibility.py) of the scenarios' values, each once, naming
    the TOML key (v_max 0 = no limit)."""
    from cranebrake.plausibility import plausibility_warnings

    out: dict[str, None] = {}
    for values in scenarios:
        named = {k: (v or None) if k == "v_max" else v for k, v in values.items() if k in QUANTITIES}
        out.update(dict.fromkeys(plausibility_warnings(named, {n: n for n in named})))
    return list(out)

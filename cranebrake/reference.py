"""docs/reference.md, generated from the schema (cranebrake/schema.py) and the family table (families.py).

`.venv/bin/python docs/scripts/reference.py` writes it; tests/unit/test_schema.py checks the committed file is
what this module renders.
"""
from __future__ import annotations

from .families import FAMILIES, FULL_DECELERATION_CODE
from .schema import DEFAULT_MAX_PERIODS, MAX_SEARCH_PERIODS, PLAUSIBLE_NOTE, QUANTITIES, Quantity

GROUPS = (
    ("The rig", ("length", "gravity", "a_max", "v_max", "rear_limit")),
    ("The state at the e-stop", ("speed", "angle", "rate")),
    ("The plan options", ("family", "inputs", "shaping_time", "max_shaping_time", "cycle_time", "robust")),
    ("The co-simulation", ("estop_time", "step", "sim_end", "nonlinear")),
    ("The plant FMU only", ("x0", "v0", "theta0", "dtheta0", "damping")),
    ("The signals between planner and plant", ("e_stop", "a_ref", "a_cmd", "v_trolley", "x_trolley", "theta",
                                               "dtheta", "x_payload", "v_payload", "braking")),
    ("What a stop reports", ("stop_time", "plan_start_delay", "safety_limit", "payload_max_excursion",
                             "residual_swing_amplitude", "peak_acceleration", "final_trolley_velocity",
                             "peak_reverse_speed", "reverses_faster_than_travel", "trolley_min_position",
                             "payload_min_position", "plan_feasible", "shaper_active", "inputs_active", "fallback")),
)

KEPT = (
    "FMU variable names are contracts and never change; `cranebrake.schema.fmu_variables` maps each to its "
    "quantity (the FMU column of the tables), and the planner FMU builds its request through that map.",
    "FMU `L` and `g` are `length` and `gravity`; FMU `shaper` is the family's integer code; FMU `n_inputs` is "
    "`inputs`; FMU `robust_tolerance` (and the plan JSON key) is `robust`; FMU `e_stop_time` is `estop_time`.",
    "The other spellings of earlier releases were removed in 0.2.0: CHANGELOG.md lists them with their "
    "replacements.",
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else "-"


def _code(text: str) -> str:
    if not text:
        return "-"
    return ", ".join(f"`{part.strip()}`" if " " not in part.strip() else part.strip()
                     for part in text.split(", ")).replace("|", "\\|")


def _default(q: Quantity) -> str:
    if q.default is None:
        return q.none or "-"
    return f"{q.default}" if not isinstance(q.default, bool) else str(q.default).lower()


def _row(q: Quantity) -> str:
    fmu_range = q.range_text(fmu=True) if q.fmu_range is not None else ""
    rng = " \\| ".join(FAMILIES) if q.name == "family" else q.range_text()
    cells = [f"`{q.name}`", _cell(q.meaning), q.display_unit, rng + (f"; FMU {fmu_range}" if fmu_range else ""),
             _cell(_default(q)), _code(q.flag), _code(q.toml), _code(q.json), _code(q.csv), _code(q.fmu),
             _code(q.python)]
    return "| " + " | ".join(cells) + " |"


def render() -> str:
    """The whole of docs/reference.md."""
    out = ["# Reference: every quantity, its range and where it appears", "",
           "Generated from `cranebrake/schema.py` and `cranebrake/families.py` by `docs/scripts/reference.py`; "
           "do not edit (tests/unit/test_schema.py checks it is up to date).", "",
           "One quantity has one definition: its name (the Python attribute and JSON key where it can be), unit "
           "(SI; FMI spelling in the FMUs), range, default and meaning. `cranebrake.schema.check(name, value)` is "
           "the one validation (a ValueError naming the parameter and the value): `Rig`, `EStopState`, "
           "`plan_stop`, `Scenario` (so the TOML keys), the command-line flags and the FMU tables (their "
           "min/max, checked when set and at initialization) all use it. Ranges: `[a, b]` closed, `(a, b)` "
           "open ends; integers `a..b`.", ""]
    head = ("| quantity | meaning | unit | range | default | flag | TOML key | JSON key | CSV column | FMU variable "
            "| Python |")
    for title, names in GROUPS:
        out += [f"## {title}", "", head, "|" + "---|" * 11]
        out += [_row(QUANTITIES[n]) for n in names]
        out.append("")
    out += ["## Why the ranges are what they are", "",
            "Before this table the same quantity had different ranges in different layers (the length > 0 in "
            "`plan`, [0.001, 1000] in `cosim`, up to 1e4 m in `rig.py`; inputs 3..64 in plan, 3..12 in cosim; "
            "`plan` refused a speed limit of 0 while cosim's 0 meant no limit). Each quantity now has one range; every "
            "value valid in both layers before keeps its result. Where the FMU has another range, it is for "
            "the reason given.", ""]
    for q in QUANTITIES.values():
        lines = [part for part in (q.note, f"FMU: {q.fmu_reason}" if q.fmu_reason else "") if part]
        if lines:
            out.append(f"- `{q.name}`: " + "; ".join(lines) + ".")
    out += ["", f"- Shaping times (`--shaping-time`, `--max-shaping-time`, `singular-times --max-time`) are at "
                f"most {MAX_SEARCH_PERIODS} swing periods of the rig; the longest searched by default is "
                f"{DEFAULT_MAX_PERIODS} periods.", ""]
    out += ["## Plausible values: a warning, not an error", "",
            "A value within its range but outside what real overhead cranes have is planned as given, with a "
            "warning on stderr (text and `--json` mode alike) and in the JSON's `warnings` list (a list of "
            "strings, empty when none) of `plan`, `compare`, `cosim` and the `sweep` summary; the exit status "
            "does not change (cranebrake/plausibility.py). The ranges are " + PLAUSIBLE_NOTE + ".", "",
            "| quantity | plausible | unit |", "|---|---|---|"]
    out += [f"| `{q.name}` | {q.plausible.text()} | {q.display_unit} |" for q in QUANTITIES.values()
            if q.plausible is not None]
    out += ["", "## The shaping families", "",
            "A new family is one entry in `FAMILIES` (cranebrake/families.py) plus its solver; its `code` is the "
            "planner FMU's `shaper` value and `shaper_active` output (never renumbered).", "",
            "| family | FMU code | takes N | what it is |", "|---|---|---|---|"]
    out += [f"| `{f.name}` | {f.code} | {'yes' if f.uses_inputs else 'no'} | {f.summary} |" for f in FAMILIES.values()]
    out += [f"| full deceleration (fallback) | {FULL_DECELERATION_CODE} | no | shaper_active only: no shaping "
            "family met the limits, no swing control |", ""]
    out += ["## Published names kept, and what they mean", "",
            "Flags, JSON keys, TOML keys and CSV columns are the quantity's name wherever the layer can spell "
            "it; the flags spell it with hyphens. Where a published name differs (the FMU variables), it is "
            "kept and mapped here.", ""]
    out += [f"- {line}" for line in KEPT]
    out.append("")
    return "\n".join(out) + "\n"

"""The table of shaping families (paper eqs. 3 and 18; method.md §4, §7): one entry per family.

A new family is one entry in `FAMILIES` plus its solver: a basis (bases.py; the LP of feasibility.py
solves it) or a solver of its own (time-optimal: optimal.py). Each entry carries the integer `code` the
planner FMU's `shaper` parameter and `shaper_active` output use; `FULL_DECELERATION_CODE` (0) is the
fallback with no swing control. The table sits above its solvers: nothing below imports it.
"""
from __future__ import annotations

from .bases import POLY, STEPS, Basis, Family, equal_steps, polynomial, snap_to_grid
from .optimal import shortest_time_optimal
from .schema import FAMILY_NAMES, QUANTITIES, check

__all__ = ["FAMILIES", "FAMILY_CODES", "FULL_DECELERATION_CODE", "MAX_INPUTS", "Basis", "Family", "check_inputs",
           "equal_steps", "family_of_code", "get_family", "polynomial", "snap_to_grid"]

FAMILIES: dict[str, Family] = {f.name: f for f in (
    STEPS,
    POLY,
    Family("time-optimal", 3, "bang-bang, the shortest stop within X (method.md §7); N is ignored",
           None, time_unit=lambda n, h: h, inputs_from=lambda p, T: [], solver=shortest_time_optimal),
)}
FAMILY_CODES: dict[str, int] = {f.name: f.code for f in FAMILIES.values()}   # the FMU's `shaper` codes
assert tuple(FAMILIES) == FAMILY_NAMES, "schema.FAMILY_NAMES lists the families of this table"
FULL_DECELERATION_CODE = 0      # shaper_active when no shaping family met the limits
assert len(set(FAMILY_CODES.values()) | {FULL_DECELERATION_CODE}) == len(FAMILIES) + 1, "family codes collide"
MAX_INPUTS = int(QUANTITIES["inputs"].range.high)


def get_family(name: str) -> Family:
    """The family called `name`, or ValueError naming it."""
    if not isinstance(name, str) or name not in FAMILIES:
        raise ValueError(f"unknown shaping family {name!r}; known: {', '.join(FAMILIES)}")
    return FAMILIES[name]


def family_of_code(code: int) -> Family:
    """The family whose FMU code is `code`, or ValueError naming it."""
    for family in FAMILIES.values():
        if family.code == code:
            return family
    raise ValueError(f"unknown shaping family code {code!r}; known: "
                     + ", ".join(f"{c} = {n}" for n, c in FAMILY_CODES.items()))


def check_inputs(n: int) -> int:
    """N as int, or ValueError naming it unless it is an integer within the schema's range (≥ 3: three end
    conditions)."""
    return check("inputs", n)

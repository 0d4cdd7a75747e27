"""The planner FMU's variables and the request fields they hold, mapped by the schema's FMU names.

`schema.fmu_variables("Planner")` says which quantity each planner FMU variable holds (L -> length,
shaper -> family, ...); this module converts the values: the FMU's "no value" (v_max 0, rear_limit < 0,
cycle_time 0) is the library's None, and the family is its integer code (families.py).
"""
from __future__ import annotations

from typing import Mapping

from .schema import QUANTITIES, fmu_variables, from_fmu, to_fmu

PLANNER = "Planner"


def planner_variables(names) -> dict[str, str]:
    """{planner FMU variable: quantity} of the quantities `names`, in the schema's order."""
    wanted = set(names)
    return {variable: name for variable, name in fmu_variables(PLANNER).items() if name in wanted}


def fields_from_fmu(values: Mapping[str, object], names) -> dict[str, object]:
    """{quantity: library value} of the quantities `names` from the planner FMU's variable values
    (`values`: {FMU variable: value})."""
    from .families import family_of_code

    out = {}
    for variable, name in planner_variables(names).items():
        value = values[variable]
        out[name] = family_of_code(value).name if QUANTITIES[name].type == "String" else from_fmu(name, value)
    return out


def fields_to_fmu(fields: Mapping[str, object]) -> dict[str, object]:
    """{planner FMU variable: FMU value} of the quantities in `fields` ({quantity: library value}) that
    are planner FMU variables."""
    from .families import FAMILY_CODES

    out = {}
    for variable, name in planner_variables(fields).items():
        value = fields[name]
        out[variable] = FAMILY_CODES[value] if QUANTITIES[name].type == "String" else to_fmu(name, value)
    return out

"""Values a real overhead crane does not have (schema `plausible` ranges): a warning, never an error.

`plan --speed 27` (cm/s typed as m/s) plans a 31 s stop with X = 405 m and `--length 500` (mm) a 21 m
reversal: valid numbers, most likely unit slips. The command lines print these warnings on stderr and list
them in their JSON (`warnings`); the exit status stays what the run gives.
"""
from __future__ import annotations

from typing import Mapping, Optional

from .schema import QUANTITIES

__all__ = ["plausibility_warnings"]


def plausibility_warnings(values: Mapping[str, object], labels: Optional[Mapping[str, str]] = None) -> list[str]:
    """One line per value outside its quantity's plausible range: `values` maps quantity names to values
    (None and quantities without a plausible range are skipped), `labels` names them as the caller's user
    wrote them (a flag, a TOML key; default: the quantity's name)."""
    out = []
    for name, value in values.items():
        q = QUANTITIES[name]
        if value is None or q.plausible is None or isinstance(value, bool) or q.plausible.contains(float(value)):
            continue
        label = (labels or {}).get(name, name)
        unit = f" {q.display_unit}" if q.display_unit != "-" else ""
        out.append(f"{label} {float(value):g}{unit} is outside what real overhead cranes have "
                   f"({q.plausible.text()}{unit}): a unit slip? It is used as given")
    return out

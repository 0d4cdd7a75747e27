"""Times that are whole numbers of communication steps, written without float noise."""
from __future__ import annotations

from decimal import Decimal

__all__ = ["on_grid"]


def on_grid(t: float, step: float) -> float:
    """`t`, a whole number k of steps `step`, as k·step computed in decimal: the float nearest the
    decimal product, so it prints short (1.58, not 1.5800000000000003 as t_k - t_e of accumulated times)."""
    return float(Decimal(round(t / step)) * Decimal(repr(float(step))))

"""Singular shaping times of the N = 3 families (eqs. 17 and 25; method.md §4).

With N = 3 the end conditions are a square system; where its determinant vanishes the inputs blow up.
For steps this is w T = 3kπ (eq. 17); for the degree-2 polynomial the roots of eq. 25 — in both, T is
the shaping duration. The zeros are found on the scaled determinant by a scan and Brent's method.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from .conditions import singular_measure
from .families import get_family
from .rig import Rig
from .schema import check_duration


def singular_times(rig: Rig, family: str, max_time: float, inputs: int = 3, per_period: int = 200) -> list[float]:
    """Shaping durations T ≤ max_time (s, ascending) at which the N = 3 condition matrix is singular."""
    basis = get_family(family).basis
    if inputs != 3:
        raise ValueError(f"singular times are defined for N = 3 (a square system), got inputs = {inputs!r}")
    max_time = check_duration("max_shaping_time", max_time, rig.period, "max time")
    det = lambda T: singular_measure(basis(T, 3, None), rig)
    grid = np.linspace(max_time / (per_period * max_time / rig.period + 1), max_time,
                       int(per_period * max_time / rig.period) + 2)
    values = np.array([det(T) for T in grid])
    roots = []
    for i in np.nonzero(np.sign(values[1:]) * np.sign(values[:-1]) < 0)[0]:
        roots.append(float(brentq(det, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14)))
    return roots

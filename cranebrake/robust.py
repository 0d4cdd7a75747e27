"""Robust shaping: bound the residual swing over a band of cable lengths L(1 ± E) (issue: robust option).

The plan is exact for the nominal L. For an actual length L' (w' = sqrt(g/L')) the swing left at the end
is |R(w')| / (L' w') with (method.md §1, from the e-stop at t = 0)

    R(w') = L' z0(w') + ∫_0^{t_b} (-a) e^{-i w' t} dt + e^{-i w' t_b} Σ_j p_j ∫_0^T b_j(s) e^{-i w' s} ds,

which is linear in the inputs p. Requiring |R(w')| ≤ 5 % of the swing at t_d, times L' w', at samples of
w' over the band is a minimax over the L interval; |R| ≤ c is imposed as the 8 half-planes of an
inscribed octagon, so every row is linear and the LP machinery of feasibility.py applies unchanged.
The terms, rows and check are computed by the C core (cranebrake/core/cb_robust.c, through ctypes).
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from . import _core
from ._core import lib
from .bases import Basis
from .response import PlantState
from .rig import Rig
from .schema import check

RESIDUAL_FRACTION = 0.05   # residual ≤ 5 % of the swing amplitude at t_d
SAMPLES = 41               # lengths sampled across the band in the LP
CHECK_SAMPLES = 201        # lengths checked afterwards


def check_tolerance(tolerance: float) -> float:
    """E as float within the schema's range of `robust`, or ValueError naming it."""
    return check("robust", tolerance, "robust tolerance")


@dataclass(frozen=True)
class RobustBand:
    """The band L(1 ± E) for one e-stop: initial state, braking duration t_b and the allowed residual."""

    rig: Rig
    tolerance: float
    speed: float
    angle: float
    rate: float
    braking_time: float
    allowed: float  # rad: RESIDUAL_FRACTION × nominal swing amplitude at t_d
    braking_breaks: tuple = ()  # a braking command other than -a over [0, t_b] (limited_braking.py)
    braking_levels: tuple = ()

    def lengths(self, n: int) -> np.ndarray:
        return self.rig.length * np.linspace(1 - self.tolerance, 1 + self.tolerance, n)

    def __post_init__(self):
        breaks = np.ascontiguousarray(self.braking_breaks if self.braking_levels else (), dtype=float)
        levels = np.ascontiguousarray(self.braking_levels, dtype=float)
        if len(levels) and len(breaks) != len(levels) + 1:
            raise ValueError(f"the braking has {len(breaks)} breaks for {len(levels)} levels")
        rig = self.rig
        c = _core.RobustBand(rig.length, rig.gravity, rig.a_max, self.tolerance, self.angle, self.rate,
                             self.braking_time, self.allowed, len(levels), breaks.ctypes.data, levels.ctypes.data)
        object.__setattr__(self, "_c", (ctypes.byref(c), c, breaks, levels))  # (the arrays kept alive)

    def __reduce__(self):  # (pickle and copy: the core's view of the arrays is made again)
        return RobustBand, (self.rig, self.tolerance, self.speed, self.angle, self.rate, self.braking_time,
                            self.allowed, self.braking_breaks, self.braking_levels)

    def _terms(self, basis: Basis, n: int):
        """Per sampled length: (constant part of R, moments of the basis (n × N), bound on |R|)."""
        const, moments, bound = np.empty(n, complex), np.empty((n, basis.size), complex), np.empty(n)
        args = (self._c[0], basis._c, n, const.ctypes.data, moments.ctypes.data, bound.ctypes.data)
        _core.check(lib.cb_robust_terms(*args, None, 0), "cb_robust_terms",
                    lambda reason, size: lib.cb_robust_terms(*args, reason, size))
        return const, moments, bound

    def rows(self, basis: Basis, margin: float = 0.98):
        """A_ub p ≤ b_ub imposing |R(w')| ≤ margin × bound through the inscribed octagon."""
        A, b = np.empty((8 * SAMPLES, basis.size)), np.empty(8 * SAMPLES)
        work = np.empty(lib.cb_robust_work_size(SAMPLES, basis.size))
        args = (self._c[0], basis._c, float(margin), work.ctypes.data, len(work), A.ctypes.data, b.ctypes.data)
        _core.check(lib.cb_robust_rows(*args, None, 0), "cb_robust_rows",
                    lambda reason, size: lib.cb_robust_rows(*args, reason, size))
        return A, b

    def worst_ratio(self, basis: Basis, p) -> float:
        """max over the band of residual / allowed residual (≤ 1 means the band is met)."""
        p = np.ascontiguousarray(p, dtype=float)
        if p.shape != (basis.size,):
            raise ValueError(f"{basis.size} inputs needed, p has shape {p.shape}")
        work, out = np.empty(lib.cb_robust_work_size(CHECK_SAMPLES, basis.size)), ctypes.c_double()
        args = (self._c[0], basis._c, p.ctypes.data, work.ctypes.data, len(work), ctypes.byref(out))
        _core.check(lib.cb_robust_worst_ratio(*args, None, 0), "cb_robust_worst_ratio",
                    lambda reason, size: lib.cb_robust_worst_ratio(*args, reason, size))
        return out.value


def robust_band(rig: Rig, travel_state, braking_time: float, swing_at_td: PlantState, tolerance: float,
                braking_breaks=(), braking_levels=()):
    """The band for an e-stop from `travel_state` braked for `braking_time` (at -a, or with the given
    braking command); None when E = 0."""
    if tolerance == 0.0:
        return None
    allowed = RESIDUAL_FRACTION * abs(swing_at_td.z) / rig.omega
    return RobustBand(rig, tolerance, travel_state.speed, travel_state.angle, travel_state.rate,
                      braking_time, allowed, tuple(braking_breaks), tuple(braking_levels))

"""Robust shaping: bound the residual swing over a band of cable lengths L(1 ± E) (issue: robust option).

The plan is exact for the nominal L. For an actual length L' (w' = sqrt(g/L')) the swing left at the end
is |R(w')| / (L' w') with (method.md §1, from the e-stop at t = 0)

    R(w') = L' z0(w') + ∫_0^{t_b} (-a) e^{-i w' t} dt + e^{-i w' t_b} Σ_j p_j ∫_0^T b_j(s) e^{-i w' s} ds,

which is linear in the inputs p. Requiring |R(w')| ≤ 5 % of the swing at t_d, times L' w', at samples of
w' over the band is a minimax over the L interval; |R| ≤ c is imposed as the 8 half-planes of an
inscribed octagon, so every row is linear and the LP machinery of feasibility.py applies unchanged.

Frozen pure-Python original of cranebrake/robust.py (issue 20's oracle)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cranebrake.rig import Rig
from cranebrake.schema import check

from .bases import Basis
from .conditions import complex_times_real, swing_moments_of
from .response import PlantState

RESIDUAL_FRACTION = 0.05   # residual ≤ 5 % of the swing amplitude at t_d
SAMPLES = 41               # lengths sampled across the band in the LP
CHECK_SAMPLES = 201        # lengths checked afterwards
DIRECTIONS = np.exp(-1j * np.pi / 4 * np.arange(8))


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

    def _terms(self, basis: Basis, n: int):
        """Per sampled length: (constant part of R, moments of the basis (n × N), bound on |R|)."""
        L = self.lengths(n)
        w = np.sqrt(self.rig.gravity / L)
        a, tb = self.rig.a_max, self.braking_time
        z0 = self.rate + 1j * w * self.angle
        if self.braking_levels:  # Σ_j level_j ∫ e^{-iw't} over the j-th piece of the braking
            e = np.exp(-1j * w[:, None] * np.asarray(self.braking_breaks)[None, :])
            const = L * z0 + (np.asarray(self.braking_levels)[None, :] * (e[:, :-1] - e[:, 1:])).sum(axis=1) / (1j * w)
        else:
            const = L * z0 - a * (1 - np.exp(-1j * w * tb)) / (1j * w)
        moments = swing_moments_of(basis, w) * np.exp(-1j * w * tb)[:, None]
        return const, moments, self.allowed * L * w

    def rows(self, basis: Basis, margin: float = 0.98):
        """A_ub p ≤ b_ub imposing |R(w')| ≤ margin × bound through the inscribed octagon."""
        const, moments, bound = self._terms(basis, SAMPLES)
        A = (DIRECTIONS[None, :, None] * moments[:, None, :]).real.reshape(-1, basis.size)
        b = (margin * bound * math.cos(math.pi / 8))[:, None] - (DIRECTIONS[None, :] * const[:, None]).real
        return A, b.ravel()

    def worst_ratio(self, basis: Basis, p) -> float:
        """max over the band of residual / allowed residual (≤ 1 means the band is met)."""
        const, moments, bound = self._terms(basis, CHECK_SAMPLES)
        return float(np.max(np.abs(const + complex_times_real(moments, np.asarray(p, float))) / bound))


def robust_band(rig: Rig, travel_state, braking_time: float, swing_at_td: PlantState, tolerance: float,
                braking_breaks=(), braking_levels=()):
    """The band for an e-stop from `travel_state` braked for `braking_time` (at -a, or with the given
    braking command); None when E = 0."""
    if tolerance == 0.0:
        return None
    allowed = RESIDUAL_FRACTION * abs(swing_at_td.z) / rig.omega
    return RobustBand(rig, tolerance, travel_state.speed, travel_state.angle, travel_state.rate,
                      braking_time, allowed, tuple(braking_breaks), tuple(braking_levels))

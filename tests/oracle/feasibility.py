"""Limits and feasibility of the shaping stage (method.md §5).

For a fixed shaping time T every limit is linear in the family's inputs p:
  |u''| ≤ a_max,  u ≤ X,  x_p ≤ X,  |u'| ≤ v_max and u, x_p ≥ -R (when given), plus the three end conditions.
N = 3 is solved directly from the 3×3 conditions (eqs. 16, 24); N > 3 is a linear program (the rows:
limit_rows.py; solved by exchange against the exact extrema: exchange.py) that minimises the peak |u''|
(the free inputs of eqs. 14-15, 23). `ShapingProblem` holds one e-stop's limits, solves one shaping time
and checks inputs exactly; the shortest feasible T is found by shortest_search.py.


Frozen oracle (tests/oracle/): cranebrake/feasibility.py before the shaping problem, the exchange and the search
moved to the C core (cb_problem.c, cb_exchange.c, cb_search.c); its building blocks (LP, rows, exact check,
bases, conditions) are the library's, each checked against its own oracle by tests/unit/test_core_*.py."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from . import shortest_search
from cranebrake.bases import Basis, Family
from cranebrake.conditions import condition_matrix, condition_rhs
from .exchange import Exchange, WarmStart
from cranebrake.limit_rows import LimitRows, limit_rows
from cranebrake.reachable import shortest_time_bound
from cranebrake.response import PlantState
from cranebrake.rig import Rig
from cranebrake.shaping import ACCEL_MARGIN, POSITION_TOL, Check, Shaping, rear_overshoot
from cranebrake.shaping import check as exact_check
from .shortest_search import SHAPING_TIME_TOL

__all__ = ["ACCEL_MARGIN", "POSITION_TOL", "SHAPING_TIME_TOL", "Check", "LimitRows", "Shaping", "ShapingProblem",
           "WarmStart", "rear_overshoot"]


class ShapingProblem:
    """The limits of one e-stop: rig, state at the start of shaping, safety limit X, family and N."""

    def __init__(self, rig: Rig, start: PlantState, limit: float, family: Family, n: int,
                 cycle: float | None = None, robust=None, time_tol: float = SHAPING_TIME_TOL,
                 monotone: bool = False, warm: WarmStart | None = None):
        self.rig, self.start, self.limit = rig, start, limit
        self.time_tol = time_tol  # s: `shortest` locates the feasibility boundary to this
        self.monotone = monotone  # feasible at T ⇒ feasible beyond (as for the continuous time-optimal stage: a
        # stop extended by rest is a stop): the scan may pass over grid points far from feasible
        self.family, self.n, self.cycle = family, n, cycle
        self.robust = robust  # a robust.RobustBand, or None
        self.warm = WarmStart() if warm is None else warm  # the warm start, from the planner
        self.margin_scale = 1.0 / rig.omega ** 2  # s²: metres of position limit per m/s² of margin (margin LP)
        self.a_eff = rig.a_max * (1.0 - ACCEL_MARGIN)  # m/s²: the peak |u''| feasibility allows
        self._exchange = Exchange(self)

    # -- one shaping time ---------------------------------------------------------------------------
    def solve(self, T: float, relaxed: bool = False, decide: bool = False, margin: bool = False) -> Shaping:
        """The inputs with the smallest peak |u''| that meet the end conditions and position limits at T.

        `relaxed` imposes the limits on the initial grid only: one LP, a necessary condition (used to skip
        shaping times quickly in the scan). `decide` stops the exchange as soon as feasibility is certain
        and the peak known well enough for the shortest-time search (exchange.py); the inputs then meet
        every limit but their peak may not be the smallest. `margin` solves the margin LP instead (exchange.py):
        its value g(T) (Shaping.margin) is continuous in T and ≤ a_max (1 - ACCEL_MARGIN) exactly where T is
        feasible, so the shortest-time search can use a root finder on it (shortest_search.py)."""
        basis = self.family.basis(T, self.n, self.cycle)
        A = condition_matrix(basis, self.rig)
        b = condition_rhs(self.start, self.rig)
        if self.n == 3 and self.robust is None:
            return self._direct(T, basis, A, b, margin)
        return self._exchange.solve(T, basis, A, b, rounds=1 if relaxed else 12, decide=decide, margin=margin)

    def _direct(self, T, basis, A, b, margin: bool = False) -> Shaping:
        """N = 3: the one p that meets the end conditions, checked; with `margin` also its margin (p being
        the only candidate, the margin LP's value over the exact limits)."""
        if abs(np.linalg.det(A)) < 1e-13 * np.prod(np.linalg.norm(A, axis=0)):
            return Shaping(T, basis, None, math.inf, False, f"the 3×3 end conditions are singular at T = {T:.6g} s")
        p = np.linalg.solve(A, b)
        check = self.check(basis, p)
        judged = self.judge(T, basis, p, check)
        return replace(judged, margin=self.margin(check, self.margin_scale, T)) if margin else judged

    # -- the exact check of inputs (public: optimal.py checks its own candidates with it) ----------------
    def check(self, basis: Basis, p, lift: float = 0.0) -> "Check":
        """The exact extrema of the shaping stage under inputs p, against the limits; `t_beyond` lists the
        local maxima beyond X + lift s² (the margin LP's moved limit): shaping.check, in the C core."""
        return exact_check(self, basis, p, lift)

    def judge(self, T, basis, p, check: "Check") -> Shaping:
        """The verdict on inputs p at T from their exact `check`: feasible, or the first limit broken."""
        a = self.rig.a_max
        if check.overshoot > POSITION_TOL:
            why = f"the payload or trolley passes the safety limit by {check.overshoot:.3g} m"
        elif check.rear_over > POSITION_TOL:
            why = (f"the payload or trolley passes the rear limit R = {self.rig.rear_limit:g} m by "
                   f"{check.rear_over:.3g} m")
        elif check.speed_over > 1e-12:
            why = f"the trolley speed exceeds v_max = {self.rig.v_max:g} m/s by {check.speed_over:.3g} m/s"
        elif check.band_ratio > 1.0:
            why = f"the residual swing over the length band is {check.band_ratio:.3g} × the allowed one"
        elif check.peak > a * (1.0 - ACCEL_MARGIN):
            why = f"peak acceleration {check.peak:.4g} m/s² exceeds a_max = {a:g} m/s²"
        else:
            why = ""
        return Shaping(T, basis, p, check.peak, not why, why)

    def margin(self, check: "Check", shift: float, T: float) -> float:
        """The margin LP's objective at the checked inputs: the smallest t with |u''| ≤ t, the candidate
        maxima within X + POSITION_TOL + shift (t - a_eff) (s/T)² and the rearmost point within
        -R - POSITION_TOL - shift (t - a_eff) (s/T)² (so that it changes sign where `judge` does);
        the peak when shift = 0. (Points at s < T/64, where x_p ≈ X whatever the inputs, do not count.)"""
        if not shift:
            return check.peak
        early = T / 64  # (x - X) / s² near s = 0 is rounding over almost nothing
        ratios = [(x - self.limit - POSITION_TOL) / (shift * (t / T) ** 2) for x, t in check.peaks if t > early]
        if self.rig.rear_limit is not None and check.t_rear > early:
            ratios.append((check.rear_over - POSITION_TOL) / (shift * (check.t_rear / T) ** 2))
        return max([check.peak] + [self.a_eff + r for r in ratios])

    def limit_rows(self, basis: Basis, pos_t, acc_t, band, shift: float = 0.0) -> list[LimitRows]:
        """The LP rows of every limit at these times (limit_rows.py)."""
        return limit_rows(self, basis, pos_t, acc_t, band, shift)

    # -- the shortest shaping time ------------------------------------------------------------------
    def lower_bound(self) -> float:
        """No T below max(|v_d|, L|z_d|)/a_max can meet the end conditions with |u''| ≤ a_max."""
        a = self.rig.a_max
        return max(abs(self.start.v) / a, self.rig.length * abs(self.start.z) / a, 1e-3 * self.rig.period)

    def shortest(self, t_max: float, progress=None) -> Shaping:
        """The shortest feasible T ≤ t_max (shortest_search.py: scan, then close the first bracket);
        `progress` is called with every shaping time tried."""
        return shortest_search.shortest(self, t_max, progress)

    def reachable_bound(self) -> float:
        """No T below this lets any |u''| ≤ a_max reach rest (reachable.py; no other limit considered)."""
        return shortest_time_bound(-self.start.v, -self.rig.length * self.start.z, self.rig.a_max, self.rig.omega)


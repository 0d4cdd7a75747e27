"""The shaping LP at one shaping time, solved by exchange (method.md §5): the limits are imposed on a grid,
the LP's inputs checked against the exact extrema, and the points that violate added until none does.
What one solve converged to starts the next (`WarmStart`: row times and optimal bases)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import extrema, lp
from .bases import Basis
from .limit_rows import limit_rows, match_rows, row_keys
from .shaping import ACCEL_MARGIN, POSITION_TOL, Check, Shaping

LP_PIECES = 128           # up to this many constant pieces, |u''| is imposed on every one from the start
ACC_INTERVALS = 64        # else |u''| starts on a uniform grid of this many intervals (the exchange adds more)
EXCHANGE_TOL = 1e-8       # relative: the exchange stops once the exact peak is this close to the LP's
POSITION_ROWS = ("payload", "trolley", "rear payload", "rear trolley")  # the rows the margin LP moves
HINT_LEVELS = 6           # warm start: levels of points kept around each extremum the exchange converged to
BINDING_FRACTION = 1e-3   # warm start: a position peak within this × a_max/w² of its limit counts as binding
WARM_BASES = 4            # optimal LP bases kept for warm starts (the nearest T's is tried first)
DENSE_MAX_INPUTS = 64     # the dense dual simplex for the tiny LPs; HiGHS for wider ones (whole-cycle plans)


@dataclass
class WarmStart:
    """What the LPs of one search pass on to the next shaping times: `hints`, the shaping-time fractions
    worth constraining (position and speed rows, |u''| rows), and `bases`, recent optimal bases by (margin
    LP?, T) as (limit names, time fractions) of their rows. The planner owns it (one per request)."""

    hints: tuple = (np.zeros(0), np.zeros(0))
    bases: dict = field(default_factory=dict)

    def clear(self) -> None:
        self.hints, self.bases = (np.zeros(0), np.zeros(0)), {}


class Exchange:
    """The exchange LPs of one `problem` (a feasibility.ShapingProblem: its limits, exact check and warm
    start), with what one solve leaves for the next: the last relaxed LP and the last optimal basis."""

    def __init__(self, problem):
        self.problem = problem
        self.relaxed = (None,)  # (T, p, peak, why) of the last relaxed LP, reused by a full solve at that T
        self.active = ()  # (limit names, keys) of the last optimal dense LP's basis rows

    def solve(self, T, basis, A, b, rounds: int, decide: bool = False, margin: bool = False) -> Shaping:
        """The smallest-peak inputs at T after up to `rounds` exchange rounds (feasibility.ShapingProblem.solve)."""
        problem = self.problem
        rig, warm = problem.rig, problem.warm
        grid_pos, grid_acc, exact_acc = self._initial_grids(T, basis)
        pos_t, acc_t = np.union1d(grid_pos, warm.hints[0] * T), grid_acc
        if not exact_acc:  # (exact rows, one per constant piece: more times would only repeat them)
            acc_t = np.union1d(acc_t, warm.hints[1] * T)
        spacing, pos_spacing = T / ACC_INTERVALS, rig.period / 48
        band = problem.robust.rows(basis) if problem.robust is not None else None
        relaxed, self.relaxed = self.relaxed, (None,)
        a_eff = rig.a_max * (1.0 - ACCEL_MARGIN)
        shift = problem.margin_scale if margin else 0.0
        for exchange_round in range(rounds):
            if exchange_round == 0 and relaxed[0] == T and not margin:  # the scan's relaxed LP at this T
                p, lp_peak, failure = relaxed[1:]
            else:
                p, lp_peak, failure = self._lp(basis, A, b, pos_t, acc_t, band, shift)
            if p is None:
                return Shaping(T, basis, None, math.inf, False, failure)
            if rounds == 1:
                self.relaxed = (T, p, lp_peak, failure)
                ok = lp_peak <= rig.a_max * (1.0 - ACCEL_MARGIN)
                # no position row active: moving those limits (the margin LP) leaves this optimum as it is
                moved = not self.active or any(name in POSITION_ROWS for name in self.active[0])
                return Shaping(T, basis, p, lp_peak, ok, "" if ok else f"peak acceleration {lp_peak:.4g} m/s² "
                               f"exceeds a_max = {rig.a_max:g} m/s² on the grid",
                               margin=math.inf if moved else lp_peak)
            lift = shift * (lp_peak - a_eff)  # the margin LP's limits are X + lift (s/T)², -R - lift (s/T)²
            check = problem.check(basis, p, lift / T ** 2)
            if decide and self._decided(T, basis, p, check, lp_peak, shift):
                break
            accel_ok = exact_acc or check.peak <= lp_peak * (1 + EXCHANGE_TOL) + 1e-13
            over, rear_over = (check.overshoot, check.rear_over) if not margin else \
                _moved_overshoots(check, problem.limit, lift / T ** 2)
            if accel_ok and over <= POSITION_TOL and check.speed_over <= 1e-12 and rear_over <= POSITION_TOL:
                break
            # exchange step: every local maximum of x_p or u beyond X, with the speed peak and the rearmost
            # point; for the dense solver's LPs, around the worst of them a local grid that shrinks 4x per
            # round (a smooth maximum otherwise slips aside by half its distance per round; the wide
            # whole-cycle LPs go to HiGHS, where every extra round costs seconds)
            spacing, pos_spacing = spacing / 4, pos_spacing / 4
            worst = [check.t_overshoot] + ([check.t_rear] if check.rear_over > POSITION_TOL else [])
            offsets = pos_spacing * np.arange(-2, 3) if basis.size <= DENSE_MAX_INPUTS else np.zeros(1)
            pos_t = np.union1d(pos_t, np.concatenate((check.t_beyond, [check.t_speed], np.clip(
                (np.array(worst)[:, None] + offsets).ravel(), 0.0, T))))
            # and every local extremum of u'', with a local grid that shrinks 4x per round
            near = check.t_accel_extrema[:, None] + spacing * np.arange(-2, 3)
            if not exact_acc:
                acc_t = np.union1d(acc_t, np.clip(near.ravel(), 0.0, T))
        # what the exchange converged to starts the LP at nearby shaping times (the warm start): the
        # times of the last LP's active rows (so that its basis is found again) and of the extrema
        active = [(name, key) for name, key in zip(*(self.active or ((), ()))) if name not in ("peak >= 0", "band")]
        accel_keys = [key for name, key in active if name.startswith("peak")]
        other_keys = [key for name, key in active if not name.startswith("peak")]
        warm.hints = (np.union1d(other_keys, self._binding_times(check) / T),
                      np.union1d(accel_keys, _cluster(check.t_accel_extrema, T / ACC_INTERVALS, T) / T))
        judged = problem.judge(T, basis, p, check)
        return replace(judged, margin=problem.margin(check, shift, T)) if margin else judged

    def _binding_times(self, check: Check) -> np.ndarray:
        """Times where a position or speed limit binds or is passed: candidate maxima within
        BINDING_FRACTION a_max/w² of X (or past it), and the rearmost point and the speed peak likewise."""
        rig = self.problem.rig
        length_tol = BINDING_FRACTION * rig.a_max / rig.omega ** 2
        times = [t for x, t in check.peaks if x >= self.problem.limit - length_tol]
        if rig.rear_limit is not None and check.rear_over >= -length_tol:
            times.append(check.t_rear)
        if rig.v_max is not None and check.speed_over >= -length_tol * rig.omega:
            times.append(check.t_speed)
        return np.array(times)

    def _initial_grids(self, T: float, basis: Basis):
        """Where the LP first imposes the limits: positions at 48 points per swing period (on every segment,
        or uniformly when segments are shorter than that, e.g. one per controller cycle); |u''| at every
        constant piece when there are at most LP_PIECES (exact), else at ACC_INTERVALS + 1 points, refined
        by the exchange.
        Returns (position times, acceleration times, whether the acceleration rows are exact)."""
        period, M = self.problem.rig.period, len(basis.breaks) - 1
        per_period = 48
        if M > per_period * T / period:
            pos_t = np.linspace(0.0, T, int(math.ceil(per_period * T / period)) + 1)[1:]
        else:
            pos_t = extrema.dense_times(basis.breaks, period, per_period)[1:]
        if basis.piecewise_constant and M <= LP_PIECES:
            return pos_t, basis.breaks[:-1], True
        return pos_t, np.linspace(0.0, T, ACC_INTERVALS + 1), False

    def _decided(self, T, basis, p, check: Check, lp_peak: float, shift: float = 0.0) -> bool:
        """Feasibility at T is certain and the LP's value (the peak; the margin with `shift`) known to 10 %
        of its distance from a_max: the LP's value (a lower bound of the exact one) exceeds a_max, or the
        exact check of p meets every limit."""
        problem = self.problem
        a_eff = problem.rig.a_max * (1.0 - ACCEL_MARGIN)
        exact = problem.margin(check, shift, T)
        gap = exact - lp_peak  # the exact value lies in [lp_peak, exact]
        if lp_peak > a_eff:
            return gap <= 0.1 * (lp_peak - a_eff)
        if shift and exact - lp_peak <= 2 * EXCHANGE_TOL * a_eff and exact - a_eff <= EXCHANGE_TOL * a_eff:
            return True  # a margin trial with both bounds within the exchange's tolerance of a_eff: p decides
        return problem.judge(T, basis, p, check).feasible and gap <= 0.1 * (a_eff - exact)

    def _lp(self, basis: Basis, A, b, pos_t, acc_t, band, shift: float = 0.0):
        """min t s.t. A p = b and the limit rows (limit_rows.py) → (p, t, why): the dense dual simplex,
        warm-started from the previous LP's basis (rows matched by limit and time fraction); HiGHS when it
        fails (lp.py). With `shift` > 0 this is the margin LP: the position limits move by shift (t - a_eff),
        so t is continuous in T, always finite without other limits, and ≤ a_eff exactly when the LP at
        a_eff is feasible."""
        n, self.active = basis.size, ()
        blocks = limit_rows(self.problem, basis, pos_t, acc_t, band, shift)
        G, h = np.vstack([blk.G for blk in blocks]), np.concatenate([blk.h for blk in blocks])
        cost = np.eye(1, n + 1, n)[0]
        A_eq = np.hstack((A, np.zeros((3, 1))))
        T = float(basis.breaks[-1])
        mode = bool(shift)  # warm start: the same kind of LP first (then the other), the nearest T first
        bases = self.problem.warm.bases
        recent = sorted(bases, key=lambda key: (key[0] != mode, abs(key[1] - T)))
        candidates = (rows for rows in (match_rows(blocks, bases[key]) for key in recent) if rows)
        sol = lp.solve(cost, G, h, A_eq, b, warm=candidates, dense=n <= DENSE_MAX_INPUTS, options=lp.TIGHT)
        if sol.status == lp.INFEASIBLE:
            return None, math.inf, self._unreachable(band)
        if sol.status != lp.OPTIMAL:
            return None, math.inf, f"linear program failed: {sol.message}"
        if sol.basis:
            keys = self.active = row_keys(blocks, sol.basis)
            if keys:
                bases[mode, T] = keys
                while len(bases) > WARM_BASES:
                    del bases[next(iter(bases))]  # the oldest
        p = sol.x[:n]
        p = _polish(A, b, p)
        return p, float(max(sol.x[-1], 0.0)), ""

    @staticmethod
    def _unreachable(band) -> str:
        return ("no inputs keep the trolley and payload within the safety limit"
                + (" and the residual swing within the length band" if band is not None else ""))


def _polish(A, b, p) -> np.ndarray:
    """p + Aᵀ (A Aᵀ)⁻¹ (b - A p): p moved to meet A p = b to rounding."""
    return p + A.T @ np.linalg.solve(A @ A.T, b - A @ p)


def _cluster(centres, spacing: float, T: float) -> np.ndarray:
    """Points around each centre at spacings that shrink 4× per level from spacing/4 (HINT_LEVELS levels,
    ±1, ±2 each), as the exchange adds them round by round, within [0, T]: an LP with these rows keeps a
    smooth extremum that moves a little (with T) within rounding of the limit, where one row at the
    extremum would let it slip aside."""
    offsets = (spacing * 4.0 ** -np.arange(1, HINT_LEVELS + 1))[:, None] * np.array([-2.0, -1.0, 1.0, 2.0])
    points = np.asarray(centres, float)[:, None] + np.append(0.0, offsets.ravel())[None, :]
    return np.unique(np.clip(points.ravel(), 0.0, T))


def _moved_overshoots(check: Check, limit: float, lift: float) -> tuple[float, float]:
    """How far the candidate maxima pass X + lift s², and the rearmost point -R - lift s² (the margin LP's
    limits; `Check.overshoot`, `Check.rear_over` for lift = 0)."""
    over = max([x - limit - lift * t * t for x, t in check.peaks], default=-math.inf)
    return over, check.rear_over - lift * check.t_rear ** 2

"""Limits and feasibility of the shaping stage (method.md §5).

For a fixed shaping time T every limit is linear in the family's inputs p:
  |u''| ≤ a_max,  u ≤ X,  x_p ≤ X,  |u'| ≤ v_max and u, x_p ≥ -R (when given), plus the three end conditions.
N = 3 is solved directly from the 3×3 conditions (eqs. 16, 24); N > 3 is a linear program (dense_lp.py; HiGHS as fallback)
that minimises the peak |u''| (the free inputs of eqs. 14-15, 23). Limits are imposed on a grid and the
solution is checked against the exact extrema; points that violate are added and the LP re-solved.
The shortest feasible T is found by scanning upward and closing the first infeasible → feasible bracket,
since the feasible set of T is not an interval (the singular times of eqs. 17, 25 cut it). The bracket is
closed by Brent's method on the margin LP's value g(T) - a_eff (`solve(margin=True)`): g is the smallest t
with |u''| ≤ t and the position limits moved to X + (t - a_eff)(s/T)²/w², so it is continuous in T also
where the safety limit binds (the smallest peak jumps there) and crosses a_eff exactly at the boundary.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq, linprog

from . import dense_lp, extrema
from .conditions import condition_matrix, condition_rhs
from .bases import Basis, Family, snap_to_grid
from .reachable import shortest_time_bound
from .response import PiecewiseInput, PlantState, unit_responses
from .rig import Rig

POSITION_TOL = 1e-10      # m: allowed overshoot of X by rounding
ACCEL_MARGIN = 1e-9       # relative: feasibility asks peak ≤ a_max (1 - margin)
SCAN_PER_PERIOD = 32      # shaping times tried per swing period in the scan
SKIP_FACTOR = 2.0         # a monotone scan passes over a grid point while the relaxed peak exceeds this × a_max
LP_PIECES = 128           # up to this many constant pieces, |u''| is imposed on every one from the start
ACC_INTERVALS = 64        # else |u''| starts on a uniform grid of this many intervals (the exchange adds more)
EXCHANGE_TOL = 1e-8       # relative: the exchange stops once the exact peak is this close to the LP's
SHAPING_TIME_TOL = 1e-10  # s: the shortest shaping time is located to this (by default)
POSITION_ROWS = ("payload", "trolley", "rear payload", "rear trolley")  # the rows the margin LP moves
HINT_LEVELS = 6           # warm start: levels of points kept around each extremum the exchange converged to
BINDING_FRACTION = 1e-3   # warm start: a position peak within this × a_max/w² of its limit counts as binding
WARM_BASES = 4            # optimal LP bases kept for warm starts (the nearest T's is tried first)
# the LPs are tiny (N + 1 columns, a few hundred rows): presolve costs more than it saves
DENSE_MAX_INPUTS = 64    # the dense dual simplex for the tiny LPs; HiGHS for wider ones (whole-cycle plans)
HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10, "presolve": False}


@dataclass(frozen=True)
class Check:
    """Exact extrema of one candidate: peak |u''|, overshoot of X (m), overshoot of v_max (m/s), and times."""

    peak: float
    t_peak: float
    overshoot: float
    t_overshoot: float
    speed_over: float
    t_speed: float
    band_ratio: float
    t_accel_extrema: np.ndarray
    t_beyond: np.ndarray  # times of every local maximum of x_p or u beyond X
    rear_over: float = 0.0   # m: how far trolley or payload pass the rear limit (≤ 0: held)
    t_rear: float = 0.0
    peaks: tuple = ()        # (x, t) of every candidate maximum of x_p and u (extrema.position_peaks)


@dataclass(frozen=True)
class LimitRows:
    """One block of the shaping LP's rows G [p, t] ≤ h, named by its limit; `keys` place each row (time
    fraction s/T, or index) so that a warm start can find the same row in the next LP."""

    name: str
    G: np.ndarray
    h: np.ndarray
    keys: np.ndarray


def _row_keys(blocks: list[LimitRows], rows) -> tuple:
    """(limit name of each row, key of each row) for row indices of the stacked blocks; () when a box row
    (negative index) is among them."""
    rows = np.asarray(rows, int)
    if rows.size == 0 or rows.min() < 0:
        return ()
    starts = np.cumsum([0] + [len(blk.h) for blk in blocks])
    which = np.searchsorted(starts, rows, side="right") - 1
    return [blocks[i].name for i in which.tolist()], np.concatenate([blk.keys for blk in blocks])[rows]


def _match_rows(blocks: list[LimitRows], saved) -> list[int] | None:
    """Row indices of the stacked blocks nearest to the (limit names, keys) of an earlier LP's rows (every
    block's keys are sorted)."""
    if not saved:
        return None
    names, keys = saved
    rows, start, wanted = np.empty(len(keys), int), 0, np.array(names)
    found = 0
    for blk in blocks:
        mine = np.nonzero(wanted == blk.name)[0]
        if len(mine):
            if len(blk.keys) == 0:
                return None
            q = keys[mine]
            i = np.searchsorted(blk.keys, q)
            lo, hi = np.maximum(i - 1, 0), np.minimum(i, len(blk.keys) - 1)
            rows[mine] = start + np.where(np.abs(q - blk.keys[lo]) <= np.abs(blk.keys[hi] - q), lo, hi)
            found += len(mine)
        start += len(blk.h)
    return rows.tolist() if found == len(keys) else None


@dataclass
class WarmStart:
    """What the LPs of one search pass on to the next shaping times: `hints`, the shaping-time fractions
    worth constraining (position and speed rows, |u''| rows), and `bases`, recent optimal bases by (margin
    LP?, T) as (limit names, time fractions) of their rows. The planner owns it (one per request)."""

    hints: tuple = (np.zeros(0), np.zeros(0))
    bases: dict = field(default_factory=dict)

    def clear(self) -> None:
        self.hints, self.bases = (np.zeros(0), np.zeros(0)), {}


@dataclass(frozen=True)
class Shaping:
    """Inputs p for one shaping time T, with the peak |u''| and whether every limit holds."""

    T: float
    basis: Basis | None
    p: np.ndarray | None
    peak: float
    feasible: bool
    reason: str = ""
    note: str = ""
    margin: float = math.inf  # the margin LP's exact value at p (`margin=True` solves); a relaxed solve's LP
    # value when no position row is active (then the margin LP's on the same rows); math.inf otherwise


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
        self._a_eff = rig.a_max * (1.0 - ACCEL_MARGIN)
        self._relaxed = (None,)  # (T, p, peak, why) of the last relaxed LP, reused by a full solve at that T
        self._active = ()  # (limit names, keys) of the last optimal dense LP's basis rows

    # -- one shaping time ---------------------------------------------------------------------------
    def solve(self, T: float, relaxed: bool = False, decide: bool = False, margin: bool = False) -> Shaping:
        """The inputs with the smallest peak |u''| that meet the end conditions and position limits at T.

        `relaxed` imposes the limits on the initial grid only: one LP, a necessary condition (used to skip
        shaping times quickly in the scan). `decide` stops the exchange as soon as feasibility is certain
        and the peak known well enough for the shortest-time search (`_decided`); the inputs then meet
        every limit but their peak may not be the smallest. `margin` solves the margin LP instead (`_lp`):
        its value g(T) (Shaping.margin) is continuous in T and ≤ a_max (1 - ACCEL_MARGIN) exactly where T is
        feasible, so the shortest-time search can use a root finder on it (`_bisect`)."""
        basis = self.family.basis(T, self.n, self.cycle)
        A = condition_matrix(basis, self.rig)
        b = condition_rhs(self.start, self.rig)
        if self.n == 3 and self.robust is None:
            return self._direct(T, basis, A, b, margin)
        return self._linear_program(T, basis, A, b, rounds=1 if relaxed else 12, decide=decide, margin=margin)

    def _direct(self, T, basis, A, b, margin: bool = False) -> Shaping:
        """N = 3: the one p that meets the end conditions, checked; with `margin` also its margin (p being
        the only candidate, the margin LP's value over the exact limits)."""
        if abs(np.linalg.det(A)) < 1e-13 * np.prod(np.linalg.norm(A, axis=0)):
            return Shaping(T, basis, None, math.inf, False, f"the 3×3 end conditions are singular at T = {T:.6g} s")
        p = np.linalg.solve(A, b)
        check = self._check(basis, p)
        judged = self._judge(T, basis, p, check)
        return replace(judged, margin=self._margin(check, self.margin_scale, T)) if margin else judged

    def _linear_program(self, T, basis, A, b, rounds: int, decide: bool = False, margin: bool = False) -> Shaping:
        grid_pos, grid_acc, exact_acc = self._initial_grids(T, basis)
        pos_t, acc_t = np.union1d(grid_pos, self.warm.hints[0] * T), grid_acc
        if not exact_acc:  # (exact rows, one per constant piece: more times would only repeat them)
            acc_t = np.union1d(acc_t, self.warm.hints[1] * T)
        spacing, pos_spacing = T / ACC_INTERVALS, self.rig.period / 48
        band = self.robust.rows(basis) if self.robust is not None else None
        relaxed, self._relaxed = self._relaxed, (None,)
        a_eff = self.rig.a_max * (1.0 - ACCEL_MARGIN)
        shift = self.margin_scale if margin else 0.0
        for exchange_round in range(rounds):
            if exchange_round == 0 and relaxed[0] == T and not margin:  # the scan's relaxed LP at this T
                p, lp_peak, failure = relaxed[1:]
            else:
                p, lp_peak, failure = self._lp(basis, A, b, pos_t, acc_t, band, shift)
            if p is None:
                return Shaping(T, basis, None, math.inf, False, failure)
            if rounds == 1:
                self._relaxed = (T, p, lp_peak, failure)
                ok = lp_peak <= self.rig.a_max * (1.0 - ACCEL_MARGIN)
                # no position row active: moving those limits (the margin LP) leaves this optimum as it is
                moved = not self._active or any(name in POSITION_ROWS for name in self._active[0])
                return Shaping(T, basis, p, lp_peak, ok, "" if ok else f"peak acceleration {lp_peak:.4g} m/s² "
                               f"exceeds a_max = {self.rig.a_max:g} m/s² on the grid",
                               margin=math.inf if moved else lp_peak)
            lift = shift * (lp_peak - a_eff)  # the margin LP's limits are X + lift (s/T)², -R - lift (s/T)²
            check = self._check(basis, p, lift / T ** 2)
            if decide and self._decided(T, basis, p, check, lp_peak, shift):
                break
            accel_ok = exact_acc or check.peak <= lp_peak * (1 + EXCHANGE_TOL) + 1e-13
            over, rear_over = (check.overshoot, check.rear_over) if not margin else \
                _moved_overshoots(check, self.limit, lift / T ** 2)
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
        active = [(name, key) for name, key in zip(*(self._active or ((), ()))) if name not in ("peak >= 0", "band")]
        accel_keys = [key for name, key in active if name.startswith("peak")]
        other_keys = [key for name, key in active if not name.startswith("peak")]
        self.warm.hints = (np.union1d(other_keys, self._binding_times(check) / T),
                       np.union1d(accel_keys, _cluster(check.t_accel_extrema, T / ACC_INTERVALS, T) / T))
        judged = self._judge(T, basis, p, check)
        return replace(judged, margin=self._margin(check, shift, T)) if margin else judged

    def _binding_times(self, check: "Check") -> np.ndarray:
        """Times where a position or speed limit binds or is passed: candidate maxima within
        BINDING_FRACTION a_max/w² of X (or past it), and the rearmost point and the speed peak likewise."""
        length_tol = BINDING_FRACTION * self.rig.a_max / self.rig.omega ** 2
        times = [t for x, t in check.peaks if x >= self.limit - length_tol]
        if self.rig.rear_limit is not None and check.rear_over >= -length_tol:
            times.append(check.t_rear)
        if self.rig.v_max is not None and check.speed_over >= -length_tol * self.rig.omega:
            times.append(check.t_speed)
        return np.array(times)

    def _initial_grids(self, T: float, basis: Basis):
        """Where the LP first imposes the limits: positions at 48 points per swing period (on every segment,
        or uniformly when segments are shorter than that, e.g. one per controller cycle); |u''| at every
        constant piece when there are at most LP_PIECES (exact), else at ACC_INTERVALS + 1 points, refined
        by the exchange.
        Returns (position times, acceleration times, whether the acceleration rows are exact)."""
        period, M = self.rig.period, len(basis.breaks) - 1
        per_period = 48
        if M > per_period * T / period:
            pos_t = np.linspace(0.0, T, int(math.ceil(per_period * T / period)) + 1)[1:]
        else:
            pos_t = extrema.dense_times(basis.breaks, period, per_period)[1:]
        if basis.piecewise_constant and M <= LP_PIECES:
            return pos_t, basis.breaks[:-1], True
        return pos_t, np.linspace(0.0, T, ACC_INTERVALS + 1), False

    def _decided(self, T, basis, p, check: "Check", lp_peak: float, shift: float = 0.0) -> bool:
        """Feasibility at T is certain and the LP's value (the peak; the margin with `shift`) known to 10 %
        of its distance from a_max: the LP's value (a lower bound of the exact one) exceeds a_max, or the
        exact check of p meets every limit."""
        a_eff = self.rig.a_max * (1.0 - ACCEL_MARGIN)
        exact = self._margin(check, shift, T)
        gap = exact - lp_peak  # the exact value lies in [lp_peak, exact]
        if lp_peak > a_eff:
            return gap <= 0.1 * (lp_peak - a_eff)
        if shift and exact - lp_peak <= 2 * EXCHANGE_TOL * a_eff and exact - a_eff <= EXCHANGE_TOL * a_eff:
            return True  # a margin trial with both bounds within the exchange's tolerance of a_eff: p decides
        return self._judge(T, basis, p, check).feasible and gap <= 0.1 * (a_eff - exact)

    def _margin(self, check: "Check", shift: float, T: float) -> float:
        """The margin LP's objective at the checked inputs: the smallest t with |u''| ≤ t, the candidate
        maxima within X + POSITION_TOL + shift (t - a_eff) (s/T)² and the rearmost point within
        -R - POSITION_TOL - shift (t - a_eff) (s/T)² (so that it changes sign where `_judge` does);
        the peak when shift = 0. (Points at s < T/64, where x_p ≈ X whatever the inputs, do not count.)"""
        if not shift:
            return check.peak
        early = T / 64  # (x - X) / s² near s = 0 is rounding over almost nothing
        ratios = [(x - self.limit - POSITION_TOL) / (shift * (t / T) ** 2) for x, t in check.peaks if t > early]
        if self.rig.rear_limit is not None and check.t_rear > early:
            ratios.append((check.rear_over - POSITION_TOL) / (shift * (check.t_rear / T) ** 2))
        return max([check.peak] + [self._a_eff + r for r in ratios])

    def _limit_rows(self, basis: Basis, pos_t, acc_t, band, shift: float = 0.0) -> list[LimitRows]:
        """Every limit of the shaping LP in the unknowns [p, t], as named blocks of rows G [p, t] ≤ h — the
        one place the LP's rows are assembled (a new limit is a new block): |u''(s_i)| ≤ t at `acc_t`,
        x_p(s_i) ≤ X and u(s_i) ≤ X at `pos_t`, the robust band, |u'(s_i)| ≤ v_max, and t ≥ 0.
        With `shift` > 0 (the margin LP) the position limits move with t: x ≤ X + shift (t - a_eff) (s/T)²,
        and -x ≤ R + shift (t - a_eff) (s/T)² for the rear limit: continuous in T and t, and no move at s = 0,
        where x_p = X whatever the inputs.
        Positions and speeds are the free response from the start state plus the basis functions' responses
        from rest (superposition, `unit_responses`)."""
        rig, n, T = self.rig, basis.size, float(basis.breaks[-1])
        start = self.start  # the free response: u = u_d + v_d s, z = e^{iws} z_d (response.py, no input)
        free_u, free_theta = start.u + start.v * pos_t, (np.exp(1j * rig.omega * pos_t) * start.z).imag / rig.omega
        columns = basis.columns.reshape(n, -1).T
        velocity, position, theta = (r.reshape(len(pos_t), -1) @ columns for r in
                                     unit_responses(basis.breaks, basis.columns.shape[2], rig.omega, rig.length, pos_t))
        acc = basis.values(acc_t)
        keys_acc, keys_pos = acc_t / T, pos_t / T

        def rows(G, last=0.0):  # [G, last]: the peak t enters the |u''| rows (and the shifted positions)
            return np.column_stack((G, np.full(len(G), last)))

        shift = shift * keys_pos ** 2  # per position row; the margin LP's rows: G p - shift t ≤ h + lift
        lift = -shift * self._a_eff
        blocks = [LimitRows("peak+", rows(acc, -1.0), np.zeros(len(acc_t)), keys_acc),
                  LimitRows("peak-", rows(-acc, -1.0), np.zeros(len(acc_t)), keys_acc),
                  LimitRows("payload", rows(position - rig.length * theta, -shift),
                            self.limit - (free_u - rig.length * free_theta) + lift, keys_pos),
                  LimitRows("trolley", rows(position, -shift), self.limit - free_u + lift, keys_pos)]
        if band is not None:  # robust rows: |residual| bounded over the length band
            blocks.append(LimitRows("band", rows(band[0]), band[1], np.arange(len(band[1]), dtype=float)))
        if rig.v_max is not None:
            blocks += [LimitRows("speed+", rows(velocity), np.full(len(pos_t), rig.v_max - start.v), keys_pos),
                       LimitRows("speed-", rows(-velocity), np.full(len(pos_t), rig.v_max + start.v), keys_pos)]
        if rig.rear_limit is not None:
            blocks += _rear_rows(rig.rear_limit, rows(position - rig.length * theta), free_u - rig.length * free_theta,
                                 rows(position), free_u, keys_pos, shift, lift)
        blocks.append(LimitRows("peak >= 0", -np.eye(1, n + 1, n), np.zeros(1), np.zeros(1)))
        return blocks

    def _lp(self, basis: Basis, A, b, pos_t, acc_t, band, shift: float = 0.0):
        """min t s.t. A p = b and the `_limit_rows` → (p, t, why): the dense dual simplex, warm-started from
        the previous LP's basis (rows matched by limit and time fraction); scipy's HiGHS when it fails.
        With `shift` > 0 this is the margin LP: the position limits move by shift (t - a_eff), so t is
        continuous in T, always finite without other limits, and ≤ a_eff exactly when the LP at a_eff is
        feasible."""
        n, self._active = basis.size, ()
        blocks = self._limit_rows(basis, pos_t, acc_t, band, shift)
        G, h = np.vstack([blk.G for blk in blocks]), np.concatenate([blk.h for blk in blocks])
        cost = np.eye(1, n + 1, n)[0]
        A_eq = np.hstack((A, np.zeros((3, 1))))
        T = float(basis.breaks[-1])
        mode = bool(shift)  # warm start: the same kind of LP first (then the other), the nearest T first
        bases = self.warm.bases
        recent = sorted(bases, key=lambda key: (key[0] != mode, abs(key[1] - T)))
        candidates = (rows for rows in (_match_rows(blocks, bases[key]) for key in recent) if rows)
        sol = dense_lp.solve(cost, G, h, A_eq, b, bases=candidates) if n <= DENSE_MAX_INPUTS else None
        if sol is not None and sol.status == dense_lp.OPTIMAL:
            keys = self._active = _row_keys(blocks, sol.basis)
            if keys:
                bases[mode, T] = keys
                while len(bases) > WARM_BASES:
                    del bases[next(iter(bases))]  # the oldest
            x = sol.x
        elif sol is not None and sol.status == dense_lp.INFEASIBLE:
            return None, math.inf, self._unreachable(band)
        else:
            res = linprog(cost, A_ub=G, b_ub=h, A_eq=A_eq, b_eq=b, bounds=[(None, None)] * (n + 1),
                          method="highs", options=HIGHS)
            if res.status != 0:
                return None, math.inf, (self._unreachable(band) if res.status == 2
                                        else f"linear program failed: {res.message}")
            x = res.x
        p = x[:n]
        p = p + A.T @ np.linalg.solve(A @ A.T, b - A @ p)  # polish A p = b to rounding
        return p, float(max(x[-1], 0.0)), ""

    @staticmethod
    def _unreachable(band) -> str:
        return ("no inputs keep the trolley and payload within the safety limit"
                + (" and the residual swing within the length band" if band is not None else ""))

    def _check(self, basis: Basis, p, lift: float = 0.0) -> "Check":
        """The exact extrema of the shaping stage under inputs p, against the limits; `t_beyond` lists the
        local maxima beyond X + lift s² (the margin LP's moved limit)."""
        response = PiecewiseInput(basis.breaks, basis.command(p), self.rig.omega, self.rig.length, self.start)
        peak, t_peak, t_extrema = extrema.peak_and_extrema_of_acceleration(response)
        (xp, t_xp), payload = extrema.position_peaks(response, self.rig.period, "payload")
        (xu, t_xu), trolley = extrema.position_peaks(response, self.rig.period, "trolley")
        over, t_over = (xp, t_xp) if xp >= xu else (xu, t_xu)
        beyond = np.array([t for x, t in payload + trolley if x > self.limit + lift * t * t + POSITION_TOL])
        speed_over, t_speed = 0.0, 0.0
        if self.rig.v_max is not None:
            speed, t_speed = extrema.peak_speed(response)
            speed_over = speed - self.rig.v_max
        band = self.robust.worst_ratio(basis, p) if self.robust is not None else 0.0
        rear_over, t_rear = rear_overshoot(self.rig, response)
        return Check(peak, t_peak, over - self.limit, t_over, speed_over, t_speed, band,
                     np.append(t_extrema, t_peak), beyond, rear_over, t_rear, tuple(payload + trolley))

    def _judge(self, T, basis, p, check: "Check") -> Shaping:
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

    # -- the shortest shaping time ------------------------------------------------------------------
    def lower_bound(self) -> float:
        """No T below max(|v_d|, L|z_d|)/a_max can meet the end conditions with |u''| ≤ a_max."""
        a = self.rig.a_max
        return max(abs(self.start.v) / a, self.rig.length * abs(self.start.z) / a, 1e-3 * self.rig.period)

    def shortest(self, t_max: float, progress=None) -> Shaping:
        """The shortest feasible T ≤ t_max (scan, then bisect in the first infeasible→feasible bracket).

        The scan's grid starts at `lower_bound`; grid points below the reachable-set bound (reachable.py)
        are infeasible for every family, so the scan starts at the last of them (the bracket's lower end
        when the next point is feasible). Only when no T is feasible are the skipped points tried too, so
        that the reason counts every shaping time of the grid."""
        unit = self.family.time_unit(self.n, self.cycle) if self.cycle else None
        step = self.rig.period / SCAN_PER_PERIOD
        if unit:
            step = max(unit, snap_to_grid(step, unit))
        T = self.lower_bound()
        T = unit * math.ceil(T / unit - 1e-9) if unit else T
        first, end = T, t_max * (1 + 1e-12)
        unreachable = self.reachable_bound() * (1.0 - 1e-9)
        while T + step < unreachable and T + step <= end:
            T += step
        found, counts = self._scan(T, end, step, unit, progress, skip=self.monotone)
        if found is None and self.monotone:  # count every grid point (and should monotony fail, find it)
            self.warm.clear()
            found, counts = self._scan(T, end, step, unit, progress)
        if found is not None:
            return found
        if T > first:  # count the skipped points as the full scan would have (from a fresh warm start)
            self.warm.clear()
            _, skipped = self._scan(first, T * (1 - 1e-12), step, unit, progress)
            counts = [x + y if i != 1 else min(x, y) for i, (x, y) in enumerate(zip(counts, skipped))]
        tried, min_peak, breaches = counts
        why = (f"no shaping time up to {t_max:.4g} s meets every limit ({self.family.name}, N = {self.n}): "
               f"the smallest peak acceleration found was {min_peak:.4g} m/s² against a_max = "
               f"{self.rig.a_max:g} m/s², and {breaches} of {tried} shaping times tried let the payload or "
               f"trolley pass the safety limit")
        return Shaping(math.nan, None, None, math.inf, False, why)

    def reachable_bound(self) -> float:
        """No T below this lets any |u''| ≤ a_max reach rest (reachable.py; no other limit considered)."""
        return shortest_time_bound(-self.start.v, -self.rig.length * self.start.z, self.rig.a_max, self.rig.omega)

    def _scan(self, T: float, end: float, step: float, unit, progress, skip: bool = False):
        """Scan T, T + step, ... while ≤ `end`: (the shortest feasible Shaping or None, [tried, min peak,
        breaches of the safety limit] over the infeasible points). With `skip` (a monotone problem) a grid
        point is passed over while the relaxed peak exceeds SKIP_FACTOR a_max, and tried after all when
        the next one is feasible, so the first feasible grid point is the same as without skipping."""
        previous, tried, min_peak, breaches = None, 0, math.inf, 0
        passed = None  # the grid point passed over since `previous`

        def infeasible(trial: Shaping) -> None:
            nonlocal previous, tried, min_peak, breaches
            previous, tried, min_peak = trial, tried + 1, min(min_peak, trial.peak)
            breaches += "safety limit" in trial.reason

        while T <= end:
            trial = self._scan_trial(T, progress)
            if trial.feasible and passed is not None:
                back = self._scan_trial(passed, progress)
                if back.feasible:
                    trial = back
                else:
                    infeasible(back)
            if trial.feasible:
                return (trial if previous is None else self._bisect(previous, trial, unit, progress)), None
            infeasible(trial)
            far = skip and trial.peak > SKIP_FACTOR * self.rig.a_max and T + 2 * step <= end
            passed = T + step if far else None
            T += 2 * step if far else step
        return None, [tried, min_peak, breaches]

    def _scan_trial(self, T: float, progress) -> Shaping:
        """One scan point: the relaxed LP, and where that passes, the exchange until feasibility is certain."""
        trial = self.solve(T, relaxed=True)
        if trial.feasible:
            trial = self.solve(T, decide=True)
        if progress:
            progress(T)
        return trial

    def _bisect(self, lo_trial: Shaping, hi_trial: Shaping, unit: float | None, progress=None) -> Shaping:
        """The feasibility boundary inside (lo, hi] (an infeasible and a feasible trial): integer bisection
        on a cycle grid, else Brent's method on the margin g(T) - a_eff (`solve(margin=True)`), which is
        continuous in T also where the safety limit binds and changes sign exactly at the boundary (the
        plain peak jumps there). The margin trial at the shortest feasible T found is returned: its inputs
        meet every limit (exact check), and near the boundary they are close to the smallest-peak ones.
        Should the margin trials not confirm the bracket's ends, Brent's method runs on the plain peak.
        `progress` (plan_stop's, the cancellation checkpoint) is called with every shaping time tried."""
        if unit:
            best, k_lo, k_hi = hi_trial, int(round(lo_trial.T / unit)), int(round(hi_trial.T / unit))
            while k_hi - k_lo > 1:
                mid = (k_lo + k_hi) // 2
                trial = self.solve(mid * unit, decide=True)
                if progress:
                    progress(mid * unit)
                k_lo, k_hi, best = (k_lo, mid, trial) if trial.feasible else (mid, k_hi, best)
            return best
        return (self._root(lo_trial, hi_trial, True, progress)
                or self._root(lo_trial, hi_trial, False, progress))

    def _root(self, lo_trial: Shaping, hi_trial: Shaping, margin: bool, progress=None) -> Shaping | None:
        """Brent's method on the margin (`margin`; as a_eff^-1/2 - g^-1/2, nearly linear in T) or on the plain
        peak - a_eff (a trial that breaks another limit counts as a_eff: too short) between the scan's
        trials; plain bisection when the plain peak
        shows no sign change at the ends; None when the margin trials do not confirm the ends. `progress` is
        called with every shaping time solved (Brent's `excess`, the bisection)."""
        a_eff = self._a_eff
        best, known = hi_trial, {}

        def scaled(g: float) -> float:  # a_eff^-1/2 - g^-1/2: about linear in T (a peak scales as 1/T²)
            return a_eff ** -0.5 - max(g, 1e-300) ** -0.5

        def value(trial: Shaping) -> float:  # its sign that of the exact verdict (≤ 0 ⟺ feasible)
            if margin:
                v = scaled(trial.margin)
                return min(v, -1e-300) if trial.feasible else max(v, 1e-300)
            if trial.feasible or trial.reason.startswith("peak acceleration"):
                return trial.peak - a_eff
            return a_eff

        def excess(T: float) -> float:
            nonlocal best
            if T not in known:
                trial = self.solve(T, decide=True, margin=margin)
                if progress:
                    progress(T)
                if trial.feasible and trial.T < best.T:
                    best = trial
                known[T] = value(trial)
            return known[T]

        lo, hi = lo_trial.T, hi_trial.T
        if not margin:  # the scan's trials decide both ends already (a relaxed peak is a lower bound)
            known[lo], known[hi] = value(lo_trial), value(hi_trial)
        elif math.isfinite(lo_trial.margin) and lo_trial.margin > a_eff and not lo_trial.feasible:
            known[lo] = scaled(lo_trial.margin)  # the scan's relaxed LP had no position row active: its value
            # is the margin LP's on the initial grid (a lower bound of g(lo), equal where the grid suffices)
        if excess(lo) > 0.0 >= excess(hi):
            brentq(excess, lo, hi, xtol=self.time_tol, rtol=1e-12, maxiter=200)
            return best
        if margin:
            return None
        hi = best.T  # no usable sign change (a warm-started re-solve moved an end): plain bisection
        while hi - lo > self.time_tol * max(1.0, hi):
            mid = 0.5 * (lo + hi)
            if excess(mid) <= 0.0:  # ⟺ feasible
                hi = mid
            else:
                lo = mid
        return best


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


def _rear_rows(rear: float, payload_rows, free_payload, trolley_rows, free_trolley, keys, shift=0.0,
               lift=0.0) -> list[LimitRows]:
    """LP rows of the rear limit: -x_p(s_i) ≤ R and -u(s_i) ≤ R on the position grid (`payload_rows`,
    `trolley_rows`: the [p, t] rows of x_p and u, t-column 0; `free_*`: their free responses); the margin
    LP's (shift > 0): -x - shift t ≤ R + lift."""
    moved = np.outer(np.broadcast_to(shift, len(keys)), np.eye(1, payload_rows.shape[1], payload_rows.shape[1] - 1))
    return [LimitRows("rear payload", -payload_rows - moved, rear + free_payload + lift, keys),
            LimitRows("rear trolley", -trolley_rows - moved, rear + free_trolley + lift, keys)]


def rear_overshoot(rig: Rig, response: PiecewiseInput) -> tuple[float, float]:
    """(how far the trolley or payload pass -R, time) over the shaping stage, exact; (0, 0) without R."""
    if rig.rear_limit is None:
        return 0.0, 0.0
    lows = [extrema.min_position(response, rig.period, which) for which in ("payload", "trolley")]
    low, t = min(lows)
    return -rig.rear_limit - low, t

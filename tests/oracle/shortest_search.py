"""The shortest feasible shaping time of a ShapingProblem (feasibility.py; method.md §5).

The feasible set of T is not an interval (the singular times of eqs. 17, 25 cut it), so T is scanned
upward and the first infeasible → feasible bracket closed: by integer bisection on a cycle grid, else by
Brent's method on the margin LP's value g(T) - a_eff (`solve(margin=True)`): g is the smallest t with
|u''| ≤ t and the position limits moved to X + (t - a_eff)(s/T)²/w², so it is continuous in T also where
the safety limit binds (the smallest peak jumps there) and crosses a_eff exactly at the boundary.


Frozen oracle (tests/oracle/): cranebrake/shortest_search.py before the shaping problem, the exchange and the search
moved to the C core (cb_problem.c, cb_exchange.c, cb_search.c); its building blocks (LP, rows, exact check,
bases, conditions) are the library's, each checked against its own oracle by tests/unit/test_core_*.py."""
from __future__ import annotations

import math

from scipy.optimize import brentq

from cranebrake.bases import snap_to_grid
from cranebrake.shaping import Shaping

SCAN_PER_PERIOD = 32      # shaping times tried per swing period in the scan
SKIP_FACTOR = 2.0         # a monotone scan passes over a grid point while the relaxed peak exceeds this × a_max
SHAPING_TIME_TOL = 1e-10  # s: the shortest shaping time is located to this (by default)


def shortest(problem, t_max: float, progress=None) -> Shaping:
    """The shortest feasible T ≤ t_max (scan, then bisect in the first infeasible→feasible bracket).

    The scan's grid starts at `lower_bound`; grid points below the reachable-set bound (reachable.py)
    are infeasible for every family, so the scan starts at the last of them (the bracket's lower end
    when the next point is feasible). Only when no T is feasible are the skipped points tried too, so
    that the reason counts every shaping time of the grid."""
    unit = problem.family.time_unit(problem.n, problem.cycle) if problem.cycle else None
    step = problem.rig.period / SCAN_PER_PERIOD
    if unit:
        step = max(unit, snap_to_grid(step, unit))
    T = problem.lower_bound()
    T = unit * math.ceil(T / unit - 1e-9) if unit else T
    first, end = T, t_max * (1 + 1e-12)
    unreachable = problem.reachable_bound() * (1.0 - 1e-9)
    while T + step < unreachable and T + step <= end:
        T += step
    found, counts = _scan(problem, T, end, step, unit, progress, skip=problem.monotone)
    if found is None and problem.monotone:  # count every grid point (and should monotony fail, find it)
        problem.warm.clear()
        found, counts = _scan(problem, T, end, step, unit, progress)
    if found is not None:
        return found
    if T > first:  # count the skipped points as the full scan would have (from a fresh warm start)
        problem.warm.clear()
        _, skipped = _scan(problem, first, T * (1 - 1e-12), step, unit, progress)
        counts = [x + y if i != 1 else min(x, y) for i, (x, y) in enumerate(zip(counts, skipped))]
    tried, min_peak, breaches = counts
    why = (f"no shaping time up to {t_max:.4g} s meets every limit ({problem.family.name}, N = {problem.n}): "
           f"the smallest peak acceleration found was {min_peak:.4g} m/s² against a_max = "
           f"{problem.rig.a_max:g} m/s², and {breaches} of {tried} shaping times tried let the payload or "
           f"trolley pass the safety limit")
    return Shaping(math.nan, None, None, math.inf, False, why)


def _scan(problem, T: float, end: float, step: float, unit, progress, skip: bool = False):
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
        trial = _scan_trial(problem, T, progress)
        if trial.feasible and passed is not None:
            back = _scan_trial(problem, passed, progress)
            if back.feasible:
                trial = back
            else:
                infeasible(back)
        if trial.feasible:
            return (trial if previous is None else bisect(problem, previous, trial, unit, progress)), None
        infeasible(trial)
        far = skip and trial.peak > SKIP_FACTOR * problem.rig.a_max and T + 2 * step <= end
        passed = T + step if far else None
        T += 2 * step if far else step
    return None, [tried, min_peak, breaches]


def _scan_trial(problem, T: float, progress) -> Shaping:
    """One scan point: the relaxed LP, and where that passes, the exchange until feasibility is certain."""
    trial = problem.solve(T, relaxed=True)
    if trial.feasible:
        trial = problem.solve(T, decide=True)
    if progress:
        progress(T)
    return trial


def bisect(problem, lo_trial: Shaping, hi_trial: Shaping, unit: float | None, progress=None) -> Shaping:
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
            trial = problem.solve(mid * unit, decide=True)
            if progress:
                progress(mid * unit)
            k_lo, k_hi, best = (k_lo, mid, trial) if trial.feasible else (mid, k_hi, best)
        return best
    return (_root(problem, lo_trial, hi_trial, True, progress)
            or _root(problem, lo_trial, hi_trial, False, progress))


def _root(problem, lo_trial: Shaping, hi_trial: Shaping, margin: bool, progress=None) -> Shaping | None:
    """Brent's method on the margin (`margin`; as a_eff^-1/2 - g^-1/2, nearly linear in T) or on the plain
    peak - a_eff (a trial that breaks another limit counts as a_eff: too short) between the scan's
    trials; plain bisection when the plain peak
    shows no sign change at the ends; None when the margin trials do not confirm the ends. `progress` is
    called with every shaping time solved (Brent's `excess`, the bisection)."""
    a_eff = problem.a_eff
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
            trial = problem.solve(T, decide=True, margin=margin)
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
        brentq(excess, lo, hi, xtol=problem.time_tol, rtol=1e-12, maxiter=200)
        return best
    if margin:
        return None
    hi = best.T  # no usable sign change (a warm-started re-solve moved an end): plain bisection
    while hi - lo > problem.time_tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        if excess(mid) <= 0.0:  # ⟺ feasible
            hi = mid
        else:
            lo = mid
    return best

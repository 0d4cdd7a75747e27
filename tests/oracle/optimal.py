"""Frozen copy of cranebrake/optimal.py before its solves moved to the C core (cranebrake/core/cb_bang_bang.c):
the differential oracle of tests/unit/test_core_optimal.py. The shaping problem, the LPs, the extrema and the
exact checks it calls are the library's (other layers, each with its own oracle and differential test); what is
frozen here is the time-optimal stage's own part: the switches from the fine-step guess, scipy's root ('hybr')
on the end conditions, the arcs with holds at v_max, the acceptance tests and the sampled variants.

The time-optimal shaping stage: the physical limit of this problem (method.md §7).

After the braking stage the state (v_d, z_d) and the limit X are fixed. The fastest way to rest with
|u''| ≤ a is bang-bang (Pontryagin): with three terminal conditions the switching function is
c1 + c2 cos(w s) + c3 sin(w s), so consecutive switches alternate two gaps g and P - g (P the swing
period). For a first-arc sign σ and k switches the unknowns (s1, g, T) — for k = 2 simply (s1, s2, T)
— solve the three end conditions of method.md §3. The starting guess comes from the shortest
fine-step LP (steps family, many inputs), so the root found is the optimum's, not a far one.
Where the speed limit binds the fine-step LP optimum holds u' = ±v_max (u'' = 0) on some arcs: its
sequence of ±a and hold arcs is kept and the arc durations solve the end conditions and u' = ±v_max at
the start of every hold (Newton). If neither is found (e.g. the bang-bang optimum would pass X: the
state constraint binds, boundary arcs) the fine-step LP plan is returned and the plan says it is within
one fine step of, not exactly, the optimum.

With a cycle time h the command is constant per cycle. Without robustness the M cycles follow the
continuous optimum's levels (the exact bang-bang or bang-bang with holds at v_max, else the fine-step
LP optimum), stretched to M h, with the cycles near each change of level free for a small LP under every
limit; the fewest such M is returned (within a few cycles of the continuous stop, tests/unit/test_limits.py).
Robust: the fewest cycles M for which the LP over M one-cycle steps is feasible (monotone in M: a stopped
crane stays stopped).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.optimize import root

from cranebrake import extrema, lp
from cranebrake.bases import STEPS, Basis
from cranebrake.conditions import condition_matrix, condition_rhs
from cranebrake.feasibility import ACCEL_MARGIN, POSITION_TOL, ShapingProblem, Shaping, rear_overshoot
from cranebrake.response import PiecewiseInput

GUESS_STEPS = 40      # inputs of the fine-step LP that seeds the bang-bang solve
GUESS_TIME_TOL = 1e-6  # s: the fine-step search's tolerance; Newton then finds the exact switches, and where
                       # a limit binds the fine-step plan is within one fine step (T/40) of the optimum anyway.
                       # Its scan may pass over grid points far from feasible (monotone: the time-optimal
                       # stage's feasible shaping times are [T*, ∞), a stop extended by rest being a stop)
MAX_EXTRA_CYCLES = 64  # sampled: cycles tried beyond the first count (floor of the reference's T / h)
FIXED_FIRST_ROUNDS = 8  # sampled: LP rounds of the free cycles (round 0 without the limit rows)


def switch_times(s1: float, gap: float, k: int, period: float) -> np.ndarray:
    """k switching times from s1 with alternating gaps `gap` and `period - gap`."""
    gaps = np.tile([gap, period - gap], k)[: max(k - 1, 0)]
    return s1 + np.concatenate(([0.0], np.cumsum(gaps)))[:k]


def _arcs(sigma: int, x, k: int, problem: ShapingProblem):
    T = x[-1]
    sw = np.sort(x[:2]) if k == 2 else switch_times(x[0], x[1], k, problem.rig.period)
    breaks = np.concatenate(([0.0], sw, [T]))
    return breaks, sigma * problem.rig.a_max * (-1.0) ** np.arange(k + 1)


def _residual(sigma, k, x, problem: ShapingProblem) -> np.ndarray:
    """End conditions (m/s) of the bang-bang command: ∫u'' e^{-iws} + L z_d and ∫u'' + v_d."""
    breaks, levels = _arcs(sigma, x, k, problem)
    w = problem.rig.omega
    e = np.exp(-1j * w * breaks)
    miss = np.sum(levels * (e[:-1] - e[1:])) / (1j * w) + problem.rig.length * problem.start.z
    return np.array([miss.real, miss.imag, np.sum(levels * np.diff(breaks)) + problem.start.v])


def _bang_bang_basis(breaks, levels) -> Basis:
    keep = np.diff(breaks) > 0
    b = np.concatenate(([0.0], breaks[1:][keep]))
    return Basis(b, levels[keep][None, :, None])


def _exact_from_guess(problem: ShapingProblem, guess: Shaping) -> Shaping | None:
    """Newton on the bang-bang end conditions from the switches of the fine-step LP solution."""
    levels = guess.p / np.abs(guess.p).max()  # (±1 on its bang-bang steps: the peak is a_max only at the boundary)
    dt = guess.T / len(levels)
    signs = np.sign(levels)
    sw = []
    for j in np.nonzero(signs[1:] != signs[:-1])[0]:
        sw.append((j + 1) * dt)
    for j in np.nonzero(np.abs(levels) < 1 - 1e-6)[0]:  # an intermediate step hides a switch inside it
        if 0 < j < len(levels) - 1 and signs[j - 1] != signs[j + 1]:
            sw = [s for s in sw if abs(s - j * dt) > 1e-12 and abs(s - (j + 1) * dt) > 1e-12]
            sw.append(j * dt + dt * (1 + signs[j - 1] * levels[j]) / 2)
    sw = sorted(sw)
    k, sigma = len(sw), int(signs[0]) or 1
    if k < 2:
        return None
    x0 = [sw[0], sw[1], guess.T] if k == 2 else [sw[0], sw[1] - sw[0], guess.T]
    sol = root(lambda x: _residual(sigma, k, x, problem), x0, method="hybr", options={"xtol": 1e-15})
    if np.max(np.abs(_residual(sigma, k, sol.x, problem))) > 1e-12:  # (hybr may flag xtol, not the root)
        return None
    breaks, lv = _arcs(sigma, sol.x, k, problem)
    if np.any(np.diff(breaks) < -1e-12) or abs(sol.x[-1] - guess.T) > 2 * dt:
        return None
    return _verified(problem, breaks, lv, float(sol.x[-1]))


def _verified(problem: ShapingProblem, breaks, levels, T: float, note: str = "") -> Shaping | None:
    """The command `levels` on `breaks` as a Shaping, or None unless its exact extrema hold X, v_max and
    the rear limit."""
    basis = _bang_bang_basis(breaks, levels)
    response = PiecewiseInput(basis.breaks, basis.columns[0], problem.rig.omega, problem.rig.length, problem.start)
    worst = max(extrema.max_position(response, problem.rig.period, w)[0] for w in ("payload", "trolley"))
    if worst > problem.limit + POSITION_TOL or rear_overshoot(problem.rig, response)[0] > POSITION_TOL:
        return None
    if problem.rig.v_max is not None and extrema.peak_speed(response)[0] > problem.rig.v_max + 1e-12:
        return None
    return Shaping(T, basis, np.array([1.0]), problem.rig.a_max, True, note=note)


def _arc_sequence(guess: Shaping):
    """The fine-step LP optimum as arcs: (sign of u'' per arc, -1, 0 or +1; its duration), each step taken
    to the nearest of -peak, 0, +peak (a step between two levels holds the switch between them)."""
    levels = guess.basis.command(guess.p)[:, 0]
    dt = guess.T / len(levels)
    signs = np.clip(np.round(levels / np.abs(levels).max()), -1, 1).astype(int)
    starts = np.concatenate(([0], np.nonzero(np.diff(signs))[0] + 1))
    return signs[starts], np.diff(np.append(starts, len(levels))) * dt


def _exact_with_holds(problem: ShapingProblem, guess: Shaping) -> Shaping | None:
    """Where the speed limit binds (docs/limits.md): the fine-step LP optimum's arcs, ±a_max and holds
    u'' = 0 at u' = ±v_max, with exact durations: Newton on the end conditions (method.md §3) and on
    u' = ±v_max at the start of every hold. None unless each 0-arc of the LP optimum holds ±v_max, the
    equations determine the durations, and the result is shorter than the LP's and meets every limit."""
    rig, v_max = problem.rig, problem.rig.v_max
    if v_max is None:
        return None
    signs, durations = _arc_sequence(guess)
    holds = np.nonzero(signs == 0)[0]
    if not len(holds) or holds[0] == 0 or len(holds) + 3 != len(signs):
        return None
    levels = guess.basis.command(guess.p)[:, 0]
    dt = guess.T / len(levels)
    speed_at = problem.start.v + np.concatenate(([0.0], np.cumsum(levels * dt)))
    ends = np.rint(np.concatenate(([0.0], np.cumsum(durations))) / dt).astype(int)
    held = []
    for j in holds:
        on_arc = speed_at[ends[j]: ends[j + 1] + 1]
        k = int(np.argmax(np.abs(on_arc)))
        if abs(on_arc[k]) < v_max * (1 - 1e-6):
            return None  # a 0-arc off the speed limit: not a hold at v_max
        held.append(math.copysign(v_max, on_arc[k]))
    u_dd = rig.a_max * signs.astype(float)

    def residual(d):
        breaks = np.concatenate(([0.0], np.cumsum(d)))
        e = np.exp(-1j * rig.omega * breaks)
        miss = np.sum(u_dd * (e[:-1] - e[1:])) / (1j * rig.omega) + rig.length * problem.start.z
        speed = problem.start.v + np.concatenate(([0.0], np.cumsum(u_dd * d)))
        return np.concatenate(([miss.real, miss.imag, speed[-1]], speed[holds] - held))

    sol = root(residual, durations, method="hybr", options={"xtol": 1e-15})
    if np.max(np.abs(residual(sol.x))) > 1e-12 or np.any(sol.x < -1e-12) or sol.x.sum() >= guess.T:
        return None
    d = np.maximum(sol.x, 0.0)
    return _verified(problem, np.concatenate(([0.0], np.cumsum(d))), u_dd, float(d.sum()),
                     note="the speed limit binds: bang-bang arcs and holds at v_max, the fine-step LP optimum's "
                     "sequence with exact switches")


def shortest_time_optimal(problem: ShapingProblem, t_max: float, progress=None) -> Shaping:
    """The time-optimal shaping stage of `problem` (continuous, or sampled when problem.cycle is set).
    `progress` (plan_stop's, the cancellation checkpoint) is called with every shaping time tried: the
    fine-step search's and each whole-cycle count's."""
    fine = ShapingProblem(problem.rig, problem.start, problem.limit, STEPS, GUESS_STEPS, None,
                          problem.robust, time_tol=GUESS_TIME_TOL, monotone=True)
    guess = fine.shortest(t_max, progress)
    if not guess.feasible:
        return Shaping(math.nan, None, None, math.inf, False,
                       guess.reason.replace(f"steps, N = {GUESS_STEPS}", "time-optimal"))
    exact = None if problem.robust else (_exact_from_guess(problem, guess)
                                         or _exact_with_holds(problem, guess))
    if problem.cycle:  # the sampled optimum is no shorter than the continuous one
        if exact is not None:
            return _sampled_near(problem, exact, t_max, progress=progress)
        if not problem.robust:  # a limit binds: follow the fine-step optimum
            sampled = _sampled_near(problem, guess, t_max, progress=progress)
            return replace(sampled, note="a limit binds: whole cycles following the fine-step LP optimum "
                           "(not proven the fewest)") if sampled.feasible else sampled
        return _sampled(problem, guess.T - 2 * guess.T / GUESS_STEPS, t_max, progress)
    if exact is not None:
        return exact
    note = ("robust end conditions: fine-step LP optimum" if problem.robust else
            "the safety limit binds (boundary arcs): fine-step LP optimum")
    return Shaping(guess.T, guess.basis, guess.p, guess.peak, True, "", note=note)


def _sampled_near(problem: ShapingProblem, reference: Shaping, t_max: float, free_near: int = 2,
                  progress=None) -> Shaping:
    """Sampled optimum from a continuous reference (the exact bang-bang, or the fine-step LP optimum when
    a limit binds): M cycles follow its levels (stretched to M h; ±a where it is bang-bang), the cycles
    within `free_near` of a change of level and the last ones are free; the free cycles are a small LP
    (`_fixed_first`: min peak under the end conditions and every limit); the fewest M from
    floor(T_ref / h) whose solution meets every limit, trying at most MAX_EXTRA_CYCLES more."""
    h, a = problem.cycle, problem.rig.a_max * (1.0 - ACCEL_MARGIN)
    breaks = reference.basis.breaks
    levels = reference.basis.command(reference.p)[:, 0]
    changes = np.nonzero(np.abs(np.diff(levels)) > 1e-9 * problem.rig.a_max)[0]
    switches, kept = breaks[1 + changes], levels[np.append(changes, len(levels) - 1)]
    fixed_levels = np.where(np.abs(kept) >= a, np.sign(kept) * a, kept)   # bang-bang arcs at ±a (1 - margin)
    first = max(1, math.floor(reference.T / h - 1e-9))
    last = min(first + MAX_EXTRA_CYCLES, int(t_max / h * (1 + 1e-12)))
    trial = None
    for M in range(first, last + 1):
        T = M * h
        mids = (np.arange(M) + 0.5) * h * reference.T / T
        pattern = fixed_levels[np.searchsorted(switches, mids)]
        near = np.zeros(M, bool)
        for s in np.append(switches * T / reference.T, T):
            j = int(min(M - 1, s // h))
            near[max(0, j - free_near): j + free_near + 1] = True
        free = np.nonzero(near)[0]
        columns = np.zeros((1 + len(free), M, 1))
        columns[0, ~near, 0] = pattern[~near]
        columns[1 + np.arange(len(free)), free, 0] = 1.0
        basis = Basis(np.arange(M + 1) * h, columns)
        trial = _fixed_first(problem, basis, T)
        if progress:
            progress(T)
        if trial.feasible:
            return trial
    return Shaping(math.nan, None, None, math.inf, False,
                   f"no whole number of {h:g} s cycles from {first * h:.4g} to {last * h:.4g} s meets every limit"
                   + (f" ({trial.reason})" if trial is not None else ""))


def _fixed_first(problem: ShapingProblem, basis: Basis, T: float) -> Shaping:
    """Column 0 of `basis` with weight 1, the other columns (one cycle each) free: min peak of the free
    cycles subject to the end conditions. When that breaks a position, speed, rear or band limit, the
    limits become rows too (`ShapingProblem.limit_rows`: positions 48 times per swing period, u' at the
    ends of the free cycles, where a change of sign of u'' can put its extrema, and both at the
    violations the exact check finds) and the LP is solved again (up to
    FIXED_FIRST_ROUNDS); a peak above a_max is final (more rows only raise it)."""
    A = condition_matrix(basis, problem.rig)
    b = condition_rhs(problem.start, problem.rig) - A[:, 0]
    n = basis.size - 1
    cost = np.eye(1, n + 1, n)[0]
    eye = np.eye(n)
    peak_rows = np.vstack((np.hstack((eye, -np.ones((n, 1)))), np.hstack((-eye, -np.ones((n, 1))))))
    A_eq = np.hstack((A[:, 1:], np.zeros((3, 1))))
    G, g = peak_rows, np.zeros(2 * n)
    pos_t = np.zeros(0)
    band = problem.robust.rows(basis) if problem.robust is not None else None
    for _ in range(FIXED_FIRST_ROUNDS):
        res = lp.solve(cost, G, g, A_eq, b, bounds=[(None, None)] * n + [(0.0, None)])
        if res.status != lp.OPTIMAL:
            why = "end conditions unreachable on the free cycles" + (" within the limits" if len(pos_t) else "")
            return Shaping(T, basis, None, math.inf, False, why)
        p = res.x[:n]
        p = p + A[:, 1:].T @ np.linalg.lstsq(A[:, 1:] @ A[:, 1:].T, b - A[:, 1:] @ p, rcond=None)[0]
        weights = np.concatenate(([1.0], p))
        check = problem.check(basis, weights)
        trial = problem.judge(T, basis, weights, check)
        if trial.feasible or check.peak > problem.rig.a_max * (1.0 - ACCEL_MARGIN):
            return trial
        if not len(pos_t):  # positions 48 per period; u' (piecewise linear) at the free cycles' ends
            free = np.nonzero(basis.columns[1:, :, 0].any(axis=0))[0]
            pos_t = np.union1d(np.linspace(0.0, T, int(math.ceil(48 * T / problem.rig.period)) + 1)[1:],
                               basis.breaks[np.union1d(free, free + 1)])
        pos_t = np.union1d(pos_t, np.clip(np.append(check.t_beyond, [check.t_overshoot, check.t_speed,
                                                                     check.t_rear]), 0.0, T))
        limits = [blk for blk in problem.limit_rows(basis, pos_t, np.zeros(0), band)
                  if not blk.name.startswith("peak")]
        G_all = np.vstack([blk.G for blk in limits])
        h_all = np.concatenate([blk.h for blk in limits])
        G = np.vstack((peak_rows, np.hstack((G_all[:, 1:n + 1], np.zeros((len(h_all), 1))))))
        g = np.concatenate((np.zeros(2 * n), h_all - G_all[:, 0]))
    return trial


def _sampled(problem: ShapingProblem, t_guess: float, t_max: float, progress=None) -> Shaping:
    """Fewest whole cycles M such that M one-cycle steps meet every limit."""
    h = problem.cycle
    first = max(1, math.floor(t_guess / h - 1e-9))
    last = min(first + MAX_EXTRA_CYCLES, int(t_max / h))
    trial = None
    for M in range(first, last + 1):
        cycles = ShapingProblem(problem.rig, problem.start, problem.limit, STEPS, M, None,
                                problem.robust)
        trial = cycles.solve(M * h)
        if progress:
            progress(M * h)
        if trial.feasible:
            return trial
    return Shaping(math.nan, None, None, math.inf, False,
                   f"no whole number of {h:g} s cycles up to {last * h:.4g} s meets every limit"
                   + (f" ({trial.reason})" if trial is not None else ""))

"""The time-optimal shaping stage: the physical limit of this problem (method.md §7).

After the braking stage the state (v_d, z_d) and the limit X are fixed. The fastest way to rest with
|u''| ≤ a is bang-bang (Pontryagin): with three terminal conditions the switching function is
c1 + c2 cos(w s) + c3 sin(w s), so consecutive switches alternate two gaps g and P - g (P the swing
period). For a first-arc sign σ and k switches the unknowns (s1, g, T) — for k = 2 simply (s1, s2, T)
— solve the three end conditions of method.md §3. The starting guess comes from the shortest
fine-step LP (steps family, many inputs), so the root found is the optimum's, not a far one.
Where the speed limit binds the fine-step LP optimum holds u' = ±v_max (u'' = 0) on some arcs: its
sequence of ±a and hold arcs is kept and the arc durations solve the end conditions and u' = ±v_max at
the start of every hold (Newton). Both solves are in the C core (cranebrake/core/cb_bang_bang.c: the
residual, its Jacobian, a damped Newton method); the exact check of their result is the problem's. If neither is found (e.g. the bang-bang optimum would pass X: the
state constraint binds, boundary arcs) the fine-step LP plan is returned and the plan says it is within
one fine step of, not exactly, the optimum.

With a cycle time h the command is constant per cycle. Without robustness the M cycles follow the
continuous optimum's levels (the exact bang-bang or bang-bang with holds at v_max, else the fine-step
LP optimum), stretched to M h, with the cycles near each change of level free for a small LP under every
limit; the fewest such M is returned (within a few cycles of the continuous stop, tests/unit/test_limits.py).
Robust: the fewest cycles M for which the LP over M one-cycle steps is feasible (monotone in M: a stopped
crane stays stopped), found by galloping and bisection.

The stage runs in the C core (cranebrake/core/cb_optimal.c: cb_time_optimal_stage): the fine-step search, the
exact solves and their check, the continuous result, and the robust grid's counts up to the dense core's 64
inputs. What it leaves pending runs here on its result: the whole cycles without a band (_sampled_near,
_fixed_first) and robust counts beyond 64 cycles (_sampled, on exchange.py / HiGHS); _python_stage is the whole
stage in Python, for a dense-LP failure in the core.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import replace

import numpy as np

from . import _core, extrema, feasibility, lp
from ._core import EFAIL, ENOSPACE, lib
from .bases import STEPS, Basis
from .conditions import condition_matrix, condition_rhs
from .feasibility import ACCEL_MARGIN, POSITION_TOL, ShapingProblem, Shaping, core_params, rear_overshoot
from .response import PiecewiseInput
from .robust import RobustBand
from .search_budget import silent_for

GUESS_STEPS = 40      # inputs of the fine-step LP that seeds the bang-bang solve
GUESS_TIME_TOL = 1e-6  # s: the fine-step search's tolerance; Newton then finds the exact switches, and where
                       # a limit binds the fine-step plan is within one fine step (T/40) of the optimum anyway.
                       # Its scan may pass over grid points far from feasible (monotone: the time-optimal
                       # stage's feasible shaping times are [T*, ∞), a stop extended by rest being a stop)
MAX_EXTRA_CYCLES = 64  # sampled: cycles tried beyond the first count (floor of the reference's T / h)
FIXED_FIRST_ROUNDS = 8  # sampled: LP rounds of the free cycles (round 0 without the limit rows)
PENDING_NEAR, PENDING_WIDE = 1, 2  # cb_optimal.h: what the core's stage leaves to this module


def _core_problem(problem: ShapingProblem) -> _core.BangBangProblem:
    rig, start = problem.rig, problem.start
    return _core.BangBangProblem(rig.omega, rig.period, rig.length, rig.a_max, start.v,
                                 (ctypes.c_double * 2)(start.z.real, start.z.imag))


def switch_times(s1: float, gap: float, k: int, period: float) -> np.ndarray:
    """k switching times from s1 with alternating gaps `gap` and `period - gap` (in the C core)."""
    out = np.zeros(max(k, 0))
    lib.cb_switch_times(s1, gap, k, period, out.ctypes.data)
    return out


def bang_bang_residual(sigma: int, k: int, x, problem: ShapingProblem) -> tuple[np.ndarray, np.ndarray]:
    """End conditions (m/s) of the bang-bang command with first-arc sign sigma and k switches at the unknowns
    x = (s1, s2, T) (k = 2) or (s1, g, T): ∫u'' e^{-iws} + L z_d and ∫u'' + v_d, and their 3×3 Jacobian
    (method.md §3 and §7, in the C core: cb_bang_bang_residual)."""
    x = np.ascontiguousarray(x, dtype=float)
    breaks, levels, r, J = np.zeros(k + 2), np.zeros(k + 1), np.zeros(3), np.zeros((3, 3))
    args = (ctypes.byref(_core_problem(problem)), sigma, k, x.ctypes.data, breaks.ctypes.data, levels.ctypes.data,
            r.ctypes.data, J.ctypes.data)
    _core.check(lib.cb_bang_bang_residual(*args, None, 0), "cb_bang_bang_residual",
                lambda buf, size: lib.cb_bang_bang_residual(*args, buf, size))
    return r, J


def _bang_bang_basis(breaks, levels) -> Basis:
    keep = np.diff(breaks) > 0
    b = np.concatenate(([0.0], breaks[1:][keep]))
    return Basis(b, levels[keep][None, :, None])


def _from_guess(name: str, problem: ShapingProblem, levels: np.ndarray, T: float, *head):
    """The core's solve `name` (cb_bang_bang_from_guess or cb_hold_arcs_from_guess) from the guess' step
    levels: (breaks, levels) of the command found, or None (the result's `why` says which test failed)."""
    n = len(levels)
    levels = np.ascontiguousarray(levels, dtype=float)
    work = np.zeros(lib.cb_bang_bang_work_size(n))
    breaks, lv, result = np.zeros(2 * n + 2), np.zeros(2 * n + 1), _core.BangBangResult()
    args = (ctypes.byref(_core_problem(problem)), *head, n, levels.ctypes.data, T, work.ctypes.data, len(work),
            breaks.ctypes.data, lv.ctypes.data, ctypes.byref(result))
    function = getattr(lib, name)
    _core.check(function(*args, None, 0), name, lambda buf, size: function(*args, buf, size))
    if not result.found:
        return None
    return breaks[:result.arcs + 1].copy(), lv[:result.arcs].copy(), result.T


def _exact_from_guess(problem: ShapingProblem, guess: Shaping) -> Shaping | None:
    """Newton on the bang-bang end conditions from the switches of the fine-step LP solution (in the C core:
    cb_bang_bang_from_guess, a damped Newton method where this was scipy's root 'hybr'), then the exact check."""
    found = _from_guess("cb_bang_bang_from_guess", problem, guess.p, guess.T)
    return None if found is None else _verified(problem, *found)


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


def _exact_with_holds(problem: ShapingProblem, guess: Shaping) -> Shaping | None:
    """Where the speed limit binds (docs/limits.md): the fine-step LP optimum's arcs, ±a_max and holds
    u'' = 0 at u' = ±v_max, with exact durations: Newton on the end conditions (method.md §3) and on
    u' = ±v_max at the start of every hold (in the C core: cb_hold_arcs_from_guess). None unless each 0-arc of
    the LP optimum holds ±v_max, the equations determine the durations, and the result is shorter than the LP's
    and meets every limit."""
    v_max = problem.rig.v_max
    if v_max is None:
        return None
    found = _from_guess("cb_hold_arcs_from_guess", problem, guess.basis.command(guess.p)[:, 0], guess.T, v_max)
    if found is None:
        return None
    return _verified(problem, *found, note="the speed limit binds: bang-bang arcs and holds at v_max, the "
                     "fine-step LP optimum's sequence with exact switches")


def shortest_time_optimal(problem: ShapingProblem, t_max: float, progress=None) -> Shaping:
    """The time-optimal shaping stage of `problem` (continuous, or sampled when problem.cycle is set).
    `progress` (plan_stop's, the cancellation checkpoint) is called with every shaping time tried: the
    fine-step search's and each whole-cycle count's. In the C core (cb_optimal.c: cb_time_optimal_stage) up to
    what it leaves pending (the whole-cycle stage without a band, _sampled_near; robust grids beyond the dense
    core's inputs, _sampled); in Python where the core's dense simplex fails on an LP (CB_EFAIL)."""
    if not isinstance(problem, feasibility.ShapingProblem) or (problem.robust is not None and
                                                              not isinstance(problem.robust, RobustBand)):
        return _python_stage(problem, t_max, progress)  # (another problem class or band: the tests' oracles)
    params, raised, reported = core_params(problem), [], []

    def report(context, T: float) -> int:  # (cb_progress: nonzero ends the stage)
        reported.append(T)
        try:
            progress(T)
        except BaseException as error:  # SearchEnded, a cancellation: raised again below
            raised.append(error)
            return 1
        return 0

    callback = _core.PROGRESS(report) if progress else ctypes.cast(None, _core.PROGRESS)
    out, cancelled, growth = _core.OptimalResult(), ctypes.c_int(), 1.0
    while True:
        size = lib.cb_time_optimal_workspace_size(ctypes.byref(params), float(t_max), growth)
        if not size:
            raise ValueError(f"cb_time_optimal_workspace_size: no workspace for t_max = {t_max!r} s")
        work = np.empty(size // 8 + 1)
        args = (ctypes.byref(params), float(t_max), growth, work.ctypes.data, size, callback, None,
                ctypes.byref(out), ctypes.byref(cancelled))
        status = lib.cb_time_optimal_stage(*args, None, 0)
        if status != ENOSPACE or growth >= 4.0 ** 8:
            break
        growth *= 4.0
    if cancelled.value:
        raise raised[0]
    if status == EFAIL:
        return _python_stage(problem, t_max, silent_for(progress, reported))
    _core.check(status, "cb_time_optimal_stage", lambda reason, size: lib.cb_time_optimal_stage(*args, reason, size))
    if out.pending == PENDING_WIDE:
        return _sampled(problem, out.t_guess, t_max, progress, first=out.first)
    if not out.feasible:
        return Shaping(math.nan, None, None, math.inf, False, out.reason.decode())
    m = out.pieces
    breaks = np.ctypeslib.as_array(out.breaks, (m + 1,)).copy()
    levels = np.ctypeslib.as_array(out.levels, (m,)).copy()
    found = Shaping(out.T, Basis(breaks, levels[None, :, None]), np.array([1.0]), out.peak, True, "",
                    note=out.note.decode())
    if out.pending != PENDING_NEAR:
        return found
    if out.exact:
        return _sampled_near(problem, found, t_max, progress=progress)
    sampled = _sampled_near(problem, found, t_max, progress=progress)
    return replace(sampled, note="a limit binds: whole cycles following the fine-step LP optimum "
                   "(not proven the fewest)") if sampled.feasible else sampled


def _python_stage(problem: ShapingProblem, t_max: float, progress=None) -> Shaping:
    """shortest_time_optimal in Python over the library's layers (exchange.py / HiGHS where the core's dense
    simplex failed on an LP, or for a band the core does not take)."""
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


def _sampled(problem: ShapingProblem, t_guess: float, t_max: float, progress=None,
             first: int | None = None) -> Shaping:
    """Fewest whole cycles M such that M one-cycle steps meet every limit. Feasibility is monotone in M (a
    stopped crane stays stopped: M feasible cycles and one at rest are M + 1), so the count is found by galloping
    from the first (first, first + 1, first + 3, first + 7, ...) to the first feasible one, then bisecting the
    last bracket: about 2 log2 of the linear scan's solves, the same M wherever feasibility is monotone.
    `first`: where to start when the core's stage found none feasible below it (the range's end is the same)."""
    h = problem.cycle
    start = max(1, math.floor(t_guess / h - 1e-9))
    last = min(start + MAX_EXTRA_CYCLES, int(t_max / h))
    first = start if first is None else first

    def trial_at(M: int) -> Shaping:
        cycles = ShapingProblem(problem.rig, problem.start, problem.limit, STEPS, M, None, problem.robust)
        trial = cycles.solve(M * h)
        if progress:
            progress(M * h)
        return trial

    found, trial = fewest_feasible(first, last, trial_at)
    if found is not None:
        return found
    return Shaping(math.nan, None, None, math.inf, False,
                   f"no whole number of {h:g} s cycles up to {last * h:.4g} s meets every limit"
                   + (f" ({trial.reason})" if trial is not None else ""))


def fewest_feasible(first: int, last: int, trial_at):
    """The trial of the fewest M in first..last where trial_at(M).feasible, for a feasibility monotone in M:
    gallop (first, first + 1, first + 3, ... clamped at last) to a feasible M, then bisect between it and the
    last infeasible one. Returns (that trial, None), or (None, the trial at last) when last is infeasible too
    (None, None when first > last)."""
    if first > last:
        return None, None
    infeasible, M, step = first - 1, first, 1
    while True:
        trial = trial_at(M)
        if trial.feasible:
            feasible, best = M, trial
            break
        if M == last:
            return None, trial
        infeasible, M, step = M, min(last, M + step), 2 * step
    while feasible - infeasible > 1:
        mid = (infeasible + feasible) // 2
        trial = trial_at(mid)
        if trial.feasible:
            feasible, best = mid, trial
        else:
            infeasible = mid
    return best, None

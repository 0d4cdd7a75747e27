"""Limits and feasibility of the shaping stage (method.md §5).

For a fixed shaping time T every limit is linear in the family's inputs p:
  |u''| ≤ a_max,  u ≤ X,  x_p ≤ X,  |u'| ≤ v_max and u, x_p ≥ -R (when given), plus the three end conditions.
N = 3 is solved directly from the 3×3 conditions (eqs. 16, 24); N > 3 is a linear program (the rows:
limit_rows.py; solved by exchange against the exact extrema) that minimises the peak |u''|
(the free inputs of eqs. 14-15, 23). `ShapingProblem` holds one e-stop's limits, solves one shaping time
and checks inputs exactly, and finds the shortest feasible T. All of it runs in the C core
(cranebrake/core/cb_problem.c: one shaping time, with the robust band of method.md §7 (cb_robust.c) when there
is one, cb_exchange.c: the exchange, cb_search.c: the search, through ctypes), the warm start held by the
core's problem. Only problems of more than DENSE_MAX_INPUTS inputs (optimal.py's robust steps-M on a grid) and
those where the core's dense simplex fails on an LP (CB_EFAIL) run in Python, with exchange.py (HiGHS) and
shortest_search.py.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import replace

import numpy as np

from . import _core, shortest_search
from ._core import EFAIL, ENOSPACE, lib
from .bases import Basis, Family
from .conditions import condition_matrix, condition_rhs
from .exchange import DENSE_MAX_INPUTS, WARM_BASES, Exchange, WarmStart
from .limit_rows import NAMES, LimitRows, limit_rows
from .reachable import shortest_time_bound
from .response import PlantState
from .robust import RobustBand
from .rig import Rig
from .search_budget import silent_for
from .shaping import ACCEL_MARGIN, POSITION_TOL, Check, Shaping, rear_overshoot
from .shaping import check as exact_check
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
        self.margin_scale = 1.0 / rig.omega ** 2  # s²: metres of position limit per m/s² of margin (margin LP)
        self.a_eff = rig.a_max * (1.0 - ACCEL_MARGIN)  # m/s²: the peak |u''| feasibility allows
        self._core = None  # the core's problem (_CoreProblem), made at the first solve
        # exchange.py and shortest_search.py: for more than DENSE_MAX_INPUTS inputs (exchange.py gives those LPs to
        # HiGHS; the core's dense simplex takes seconds to minutes on optimal.py's robust steps-M problems of
        # hundreds of cycles), for a band other than robust.RobustBand (the tests' pure-Python oracle band), and
        # after the core's dense simplex failed on one of this problem's LPs
        self._python = n > DENSE_MAX_INPUTS or (robust is not None and not isinstance(robust, RobustBand))
        self._reported = []  # shaping times the core's search reported before it failed (not reported again)
        # the warm start: the core's (its clear() clears the core's; `warm`, the planner's fresh object, is not
        # read: the signature stays)
        self.warm = _CoreWarmStart(self)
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
        if not self._python:
            try:
                return self._core_solve(T, relaxed, decide, margin)
            except _DenseFailed:
                self._fall_back()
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
        if not self._python:
            try:
                return self._core_shortest(t_max, progress)
            except _DenseFailed:
                self._fall_back()
        return shortest_search.shortest(self, t_max, silent_for(progress, self._reported))

    def _fall_back(self) -> None:
        """From now on exchange.py and shortest_search.py (the core's dense simplex failed on an LP, where
        exchange.py asks HiGHS), from the core's warm state (as the failed call found it)."""
        self._python, self.warm, self._exchange = True, WarmStart(), Exchange(self)
        core = self._core
        if core is None:
            return
        n, cap, W = self.n, core.capacity, WARM_BASES
        counts, ints = np.zeros(5, dtype=np.intc), np.zeros(2 * W + W * (n + 1) + (n + 1), dtype=np.intc)
        hints, doubles = np.zeros(cap.hint_pos + cap.hint_acc), np.zeros(W + W * (n + 1) + 2 + n + (n + 1))
        modes, sizes, kinds, active_kinds = ints[:W], ints[W:2 * W], ints[2 * W:2 * W + W * (n + 1)], ints[-(n + 1):]
        base_T, keys = doubles[:W], doubles[W:W + W * (n + 1)]
        relaxed, active_keys = doubles[W + W * (n + 1):W + W * (n + 1) + 2 + n], doubles[-(n + 1):]
        lib.cb_problem_warm_export(core.pointer, *(a.ctypes.data for a in (
            counts, hints[:cap.hint_pos], hints[cap.hint_pos:], modes, base_T, sizes, kinds, keys, relaxed,
            active_kinds, active_keys)))
        pos, acc, based, relaxed_valid, active = counts.tolist()
        self.warm.hints = (hints[:pos].copy(), hints[cap.hint_pos:cap.hint_pos + acc].copy())
        for i in range(based):
            rows = slice(i * (n + 1), i * (n + 1) + sizes[i])
            self.warm.bases[bool(modes[i]), float(base_T[i])] = ([NAMES[k] for k in kinds[rows].tolist()],
                                                                 keys[rows].copy())
        if relaxed_valid:
            self._exchange.relaxed = (float(relaxed[0]), relaxed[2:2 + n].copy(), float(relaxed[1]), "")
        if active:
            self._exchange.active = ([NAMES[k] for k in active_kinds[:active].tolist()], active_keys[:active].copy())

    def _core_shortest(self, t_max: float, progress) -> Shaping:
        """shortest() in the core (cb_search.c): `progress` through a C callback, its exception raised again."""
        raised, self._reported = [], []

        def report(context, T: float) -> int:  # (cb_progress: nonzero ends the search)
            self._reported.append(T)
            try:
                progress(T)
            except BaseException as error:  # SearchEnded, a cancellation: raised again below
                raised.append(error)
                return 1
            return 0

        callback = _core.PROGRESS(report) if progress else ctypes.cast(None, _core.PROGRESS)
        cancelled = ctypes.c_int()
        core = self._core_for(t_max * (1 + 1e-12))
        while True:
            args = (core.pointer, float(t_max), callback, None, ctypes.byref(core.trial), ctypes.byref(cancelled))
            status = lib.cb_search_shortest(*args, None, 0)
            if status != ENOSPACE:  # (else more room, the warm state as before the search, and again)
                break
            core = self._core_for(t_max * (1 + 1e-12), grow=True)
        if status == EFAIL and not cancelled.value:
            raise _DenseFailed()
        _core.check(status, "cb_search_shortest", lambda reason, size: lib.cb_search_shortest(*args, reason, size))
        if cancelled.value:
            raise raised[0]
        return self._shaping(core)

    # -- the core's problem ---------------------------------------------------------------------------
    def _core_for(self, T: float, grow: bool = False) -> "_CoreProblem":
        """The core's problem with room for shaping times up to T, made again (the warm state copied) when
        short of that, or with 4x the allowances when `grow` (the core ran out of room)."""
        old = self._core
        if old is None or not T <= old.t_cap or grow:
            t_cap = T if old is None else max(T, old.t_cap if grow else 1.5 * old.t_cap)
            self._core = _CoreProblem(self, t_cap, 1.0 if old is None else old.growth * (4.0 if grow else 1.0), old)
        return self._core

    def _core_solve(self, T: float, relaxed: bool, decide: bool, margin: bool) -> Shaping:
        core = self._core_for(max(T, 2.0 * self.rig.period))
        while True:
            args = (core.pointer, float(T), int(relaxed), int(decide), int(margin), ctypes.byref(core.trial))
            status = lib.cb_problem_solve(*args, None, 0)
            if status != ENOSPACE:
                break
            core = self._core_for(T, grow=True)
        if status == EFAIL:
            raise _DenseFailed()
        _core.check(status, "cb_problem_solve", lambda reason, size: lib.cb_problem_solve(*args, reason, size))
        return self._shaping(core)

    def _shaping(self, core: "_CoreProblem") -> Shaping:
        """The core's trial as a Shaping (its basis the family's at T)."""
        trial = core.trial
        T = trial.T
        if math.isnan(T):
            return Shaping(math.nan, None, None, math.inf, False, trial.reason.decode())
        p = np.ctypeslib.as_array(trial.p, (self.n,)).copy() if trial.has_p else None
        return Shaping(T, self.family.basis(T, self.n, self.cycle), p, trial.peak, bool(trial.feasible),
                       trial.reason.decode(), margin=trial.margin)

    def core_stats(self) -> dict:
        """The core's LP counters: LPs solved, dense LP failures (of which warm-started), the most pivots of
        one LP."""
        out = _core.ProblemStats()
        lib.cb_problem_stats(self._core.pointer if self._core is not None else None, ctypes.byref(out))
        return {"lp_solves": out.lp_solves, "lp_failures": out.lp_failures, "lp_warm_failures": out.lp_warm_failures,
                "max_pivots": out.max_pivots}

    def reachable_bound(self) -> float:
        """No T below this lets any |u''| ≤ a_max reach rest (reachable.py; no other limit considered)."""
        return shortest_time_bound(-self.start.v, -self.rig.length * self.start.z, self.rig.a_max, self.rig.omega)



def core_params(problem: ShapingProblem) -> _core.ProblemParams:
    """cb_problem.h's cb_problem_params of `problem` (its band's braking arrays stay with problem.robust)."""
    rig, start, z = problem.rig, problem.start, complex(problem.start.z)
    limits = _core.LimitProblem(rig.omega, rig.length, start.u, start.v, (ctypes.c_double * 2)(z.real, z.imag),
                                problem.limit, problem.a_eff, rig.v_max is not None, rig.rear_limit is not None,
                                0.0 if rig.v_max is None else rig.v_max,
                                0.0 if rig.rear_limit is None else rig.rear_limit)
    return _core.ProblemParams(limits, rig.a_max, rig.period, problem.family.code, problem.n, problem.cycle or 0.0,
                               problem.time_tol, int(problem.monotone), problem.robust is not None,
                               problem.robust._c[1] if problem.robust is not None else _core.RobustBand())


class _DenseFailed(Exception):
    """The core's dense simplex failed on an LP of the problem (CB_EFAIL): it is solved in Python instead."""


class _CoreWarmStart(WarmStart):
    """The warm start of a problem in the core: the core's problem holds it; clear() clears it there."""

    def __init__(self, problem: ShapingProblem):
        super().__init__()
        self._problem = problem

    def clear(self) -> None:
        super().clear()
        if self._problem._core is not None:
            lib.cb_problem_clear_warm(self._problem._core.pointer)


class _CoreProblem:
    """cb_problem.h's problem of one ShapingProblem (with its band) for shaping times up to t_cap, with allowances
    scaled by `growth`: its struct and workspace (numpy arrays owned here), the trial the core writes; made
    from `previous` (its warm start copied) when the capacity grows."""

    def __init__(self, problem: ShapingProblem, t_cap: float, growth: float, previous: "_CoreProblem | None" = None):
        self.params = core_params(problem)
        self.band = problem.robust  # (its braking arrays, read by cb_problem_capacity, kept alive)
        cap = self.capacity = _core.ProblemCapacity()
        args = (ctypes.byref(self.params), float(t_cap), float(growth), ctypes.byref(cap))
        _core.check(lib.cb_problem_capacity(*args, None, 0), "cb_problem_capacity",
                    lambda reason, size: lib.cb_problem_capacity(*args, reason, size))
        self.t_cap, self.growth = cap.t_cap, cap.growth
        stats = _core.ProblemStats()
        lib.cb_problem_stats(None, ctypes.byref(stats))
        self.struct = np.empty(stats.struct_size // 8 + 1)
        size = lib.cb_problem_workspace_size(ctypes.byref(cap))
        self.work = np.empty(size // 8 + 1)
        self.pointer = self.struct.ctypes.data
        self.trial = _core.Trial()
        args = (self.pointer, ctypes.byref(self.params), ctypes.byref(cap), self.work.ctypes.data, size)
        _core.check(lib.cb_problem_init(*args, None, 0), "cb_problem_init",
                    lambda reason, size: lib.cb_problem_init(*args, reason, size))
        if previous is not None:
            pair = (self.pointer, previous.pointer)
            _core.check(lib.cb_problem_copy_state(*pair, None, 0), "cb_problem_copy_state",
                        lambda reason, size: lib.cb_problem_copy_state(*pair, reason, size))

"""The library's one way to solve a linear program: min c·x subject to G x ≤ h, A x = b and bounds on x.

`solve` runs the C core's dense simplex: with free variables the one of dense_lp.py (cb_lp.c, warm-started
from earlier bases), with bounds the bounded dual simplex (cb_lp_bounded.c: bounds native, its multipliers);
scipy's HiGHS (`linprog`) when asked (`dense=False`: the shaping LPs wider than exchange.DENSE_MAX_INPUTS) or
when the core returns neither an optimum nor infeasibility. HiGHS is not warm-started: scipy's public API takes
no starting basis (only its private `_highspy` does), so the fallback is a cold `linprog`.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from . import dense_lp
from ._core import EINVAL, OK, REASON_SIZE, LpbProblem, LpbResult, lib

OPTIMAL, INFEASIBLE, FAILED = dense_lp.OPTIMAL, dense_lp.INFEASIBLE, dense_lp.FAILED
# tolerances of the shaping LPs' HiGHS fallback; they are tiny (a few columns, a few hundred rows), so
# presolve costs more than it saves
TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10, "presolve": False}


@dataclass(frozen=True)
class Result:
    """status (OPTIMAL, INFEASIBLE or FAILED); x and its cost `value` (when OPTIMAL); the dense solver's
    optimal basis as row indices of G (() from HiGHS, the bounded solver or with a box row); the multipliers
    of G x ≤ h and A x = b in linprog's sign (`ineq_duals` ≤ 0, `eq_duals`: the objective's derivatives by h
    and b; from HiGHS or the bounded solver, None from the free one); HiGHS's or the core's message."""

    status: int
    x: np.ndarray | None = None
    value: float = math.nan
    basis: tuple = ()
    ineq_duals: np.ndarray | None = None
    eq_duals: np.ndarray | None = None
    message: str = ""


def solve(c, G, h, A=None, b=None, *, bounds=None, warm=(), dense: bool = True, options=None) -> Result:
    """min c·x s.t. G x ≤ h, A x = b and `bounds` (linprog's; None: every x free).

    With `dense` and free variables the dense solver runs first, warm-started from the bases in `warm`
    (an iterable of row-index lists, tried in order); HiGHS (`options`: linprog's HiGHS options) solves
    what it does not."""
    if dense and bounds is None:
        sol = dense_lp.solve(c, G, h, A, b, bases=warm)
        if sol.status == OPTIMAL:
            return Result(OPTIMAL, sol.x, float(np.dot(c, sol.x)), sol.basis)
        if sol.status == INFEASIBLE:
            return Result(INFEASIBLE)
    elif dense:
        found = bounded(c, G, h, A, b, bounds)
        if found.status in (OPTIMAL, INFEASIBLE):
            return found
    kwargs = {} if options is None else {"options": options}
    res = linprog(c, A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=[(None, None)] * len(c) if bounds is None else bounds,
                  method="highs", **kwargs)
    status = OPTIMAL if res.status == 0 else INFEASIBLE if res.status == 2 else FAILED
    if status != OPTIMAL:
        return Result(status, message=res.message)
    return Result(OPTIMAL, res.x, float(res.fun), (), res.ineqlin.marginals,
                  res.eqlin.marginals if res.eqlin is not None else None, res.message)


def _bound_arrays(bounds, n: int):
    """linprog's `bounds` (one (lo, hi) pair for every column, or a pair per column; None: unbounded) as
    lower and upper arrays with ±inf."""
    pairs = [bounds] * n if len(bounds) == 2 and not isinstance(bounds[0], (tuple, list)) else list(bounds)
    if len(pairs) != n:
        raise ValueError(f"bounds has {len(pairs)} pairs for {n} columns")
    lower = np.array([-math.inf if lo is None else float(lo) for lo, _ in pairs])
    upper = np.array([math.inf if hi is None else float(hi) for _, hi in pairs])
    return lower, upper


def bounded(c, G, h, A=None, b=None, bounds=(None, None), max_iterations: int | None = None) -> Result:
    """min c·x s.t. G x ≤ h, A x = b, lower ≤ x ≤ upper by the C core's bounded dual simplex (cb_lp_bounded.c):
    OPTIMAL with x, its value and the multipliers (linprog's signs), INFEASIBLE, or FAILED (unbounded, the
    iteration limit, numerical trouble: `message` says which)."""
    c = np.ascontiguousarray(c, dtype=float)
    n = len(c)
    G = np.ascontiguousarray(np.zeros((0, n)) if G is None else G, dtype=float).reshape(-1, n)
    h = np.ascontiguousarray(np.zeros(0) if h is None else h, dtype=float)
    A = np.ascontiguousarray(np.zeros((0, n)) if A is None or len(A) == 0 else A, dtype=float).reshape(-1, n)
    b = np.ascontiguousarray(np.zeros(0) if b is None or len(A) == 0 else b, dtype=float)
    (m, k) = len(G), len(A)
    if len(h) != m or len(b) != k:
        raise ValueError(f"h has {len(h)} entries for {m} rows of G, b {len(b)} for {k} rows of A")
    lower, upper = _bound_arrays(bounds, n)
    size = lib.cb_lpb_workspace_size(m, n, k)
    if size == 0:
        raise ValueError(f"the LP's sizes are out of the core's range: G {m} x {n}, A {k} x {n}")
    work = np.empty(size // 8 + 1)
    x, lam, nu = np.zeros(n), np.zeros(max(m, 1)), np.zeros(max(k, 1))
    ptr = lambda a: a.ctypes.data  # noqa: E731
    problem = LpbProblem(m, n, k, ptr(c), ptr(G), ptr(h), ptr(A), ptr(b), ptr(lower), ptr(upper))
    result = LpbResult(0, 0, 0, math.nan, ptr(x), ptr(lam), ptr(nu), None)
    reason = ctypes.create_string_buffer(REASON_SIZE)
    status = lib.cb_lpb_solve(ctypes.byref(problem), -1 if max_iterations is None else max_iterations, ptr(work),
                              size, ctypes.byref(result), reason, REASON_SIZE)
    if status != OK:
        raise (ValueError if status == EINVAL else RuntimeError)(f"cb_lpb_solve: {reason.value.decode()}")
    if result.status == 2:  # CB_LPB_INFEASIBLE
        return Result(INFEASIBLE, message=reason.value.decode())
    if result.status != 0:
        return Result(FAILED, message=reason.value.decode())
    return Result(OPTIMAL, x, float(result.objective), (), -lam[:m], -nu[:k], "")

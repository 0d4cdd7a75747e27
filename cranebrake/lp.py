"""The library's one way to solve a linear program: min c·x subject to G x ≤ h, A x = b and bounds on x.

`solve` tries the dense dual simplex first (dense_lp.py: free variables, warm-started from earlier bases)
and, when it returns FAILED or is not asked (`dense=False`, or bounds given), scipy's HiGHS (`linprog`).
HiGHS is not warm-started: scipy's public API takes no starting basis (only its private `_highspy`
does), so the fallback is a cold `linprog`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from . import dense_lp

OPTIMAL, INFEASIBLE, FAILED = dense_lp.OPTIMAL, dense_lp.INFEASIBLE, dense_lp.FAILED
# tolerances of the shaping LPs' HiGHS fallback; they are tiny (a few columns, a few hundred rows), so
# presolve costs more than it saves
TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10, "presolve": False}


@dataclass(frozen=True)
class Result:
    """status (OPTIMAL, INFEASIBLE or FAILED); x and its cost `value` (when OPTIMAL); the dense solver's
    optimal basis as row indices of G (() from HiGHS or with a box row); HiGHS's multipliers of G x ≤ h
    and A x = b (`ineq_duals`, `eq_duals`; None from the dense solver); HiGHS's message."""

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
    kwargs = {} if options is None else {"options": options}
    res = linprog(c, A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=[(None, None)] * len(c) if bounds is None else bounds,
                  method="highs", **kwargs)
    status = OPTIMAL if res.status == 0 else INFEASIBLE if res.status == 2 else FAILED
    if status != OPTIMAL:
        return Result(status, message=res.message)
    return Result(OPTIMAL, res.x, float(res.fun), (), res.ineqlin.marginals,
                  res.eqlin.marginals if res.eqlin is not None else None, res.message)

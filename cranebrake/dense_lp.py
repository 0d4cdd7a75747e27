"""A dense simplex solver for the shaping stage's small linear programs (a few columns, a few hundred rows).

    min c·x  subject to  G x ≤ h,  A x = b

The equalities are eliminated first: x = x0 + Q y with Q an orthonormal basis of A's null space. The
inequality LP in y (d = dim y unknowns) is solved on a basis of d rows B: the vertex y_B = G_B⁻¹ h_B, the
multipliers λ = -G_B⁻ᵀ c. Optimal means primal feasible (G y ≤ h) and dual feasible (λ ≥ 0).

- The dual simplex keeps λ ≥ 0 and brings in the row the vertex violates most until none is violated.
  A cold start uses box rows ±y_k ≤ BIG, their signs chosen so that λ ≥ 0.
- A warm start uses the basis of a previous, similar LP (the shortest-T search solves many LPs that differ
  little). When its λ is not all positive any more, the cost is shifted so that it is (c' = -G_Bᵀ λ', the
  small, zero and negative multipliers raised to distinct small values), the dual simplex runs on c', and
  the primal simplex then returns to the true cost from that primal feasible vertex, each pivot leaving
  the row with the most negative multiplier. Near the old optimum both phases take a few pivots where a
  cold start takes about 2d. A cold start's zero multipliers (box rows where c has no component, dual
  degeneracy, where the dual simplex can cycle) are shifted the same way.

Rows are scaled to unit norm, so one absolute tolerance means one distance in y. The caller gets OPTIMAL
with x and the basis, INFEASIBLE with a Farkas certificate met by a margin above the tolerance, or FAILED
(singular or box-bound basis, unbounded, too many pivots): then it should use a general solver
(feasibility.py falls back to scipy's HiGHS).

The solver is the C core's (cranebrake/core/cb_lp.c, called through ctypes); the constants below are its
tolerances, for reference (the C core holds its own copy).
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from ._core import EINVAL, OK, REASON_SIZE, LpBases, LpProblem, LpResult, lib

OPTIMAL, INFEASIBLE, FAILED = 0, 2, 4
FEASIBILITY_TOL = 1e-10  # a row counts as met when G_r y - h_r ≤ this (rows scaled to unit norm) ...
ROUNDING = 1e-14         # ... + this × max |y|: the rounding of G_r y at a far vertex (a cold start's box corner)
DUAL_TOL = 1e-12         # relative: a multiplier counts as ≥ 0 above -this × max(1, max |λ|)
PIVOT_TOL = 1e-12        # entries of the pivot row below this do not count in the ratio test
COST_SHIFT = 1e-7        # relative: multipliers below this × max(1, max |λ|) are shifted up (`_shifted_cost`)
GOLDEN = 0.6180339887498949  # spreads the shifted multipliers (distinct, deterministic)
SHIFTED_PIVOTS = 50      # a shifted warm start gets this + 4 d pivots before a cold start takes over
BOX = 1e7                # the cold start's box, relative to the largest |h_r|
MAX_INVERSE = 1e10       # a basis whose inverse has a larger entry counts as singular
REFACTOR = 32            # pivots between fresh inversions of the basis


@dataclass(frozen=True)
class Solution:
    """status; x (None unless OPTIMAL); the final basis as row indices of G (−1 − k: box row k); whether the
    core's rescue (orthonormalised variables, after the path above failed) gave the verdict."""

    status: int
    x: np.ndarray | None
    basis: tuple[int, ...]
    pivots: int
    preconditioned: bool = False


def solve(c, G, h, A=None, b=None, bases=(), max_pivots: int | None = None) -> Solution:
    """min c·x s.t. G x ≤ h and A x = b (dense). The first nonsingular one of `bases` (each a list of rows
    of G) warm-starts the dual simplex, with a shifted cost where its multipliers are not all positive;
    else, or when that start stalls (SHIFTED_PIVOTS + 4 d pivots), it starts cold."""
    c = np.asarray(c, dtype=float)
    n = len(c)
    G, h = np.asarray(G, dtype=float).reshape(-1, n), np.asarray(h, dtype=float)
    m = len(G)
    if len(h) != m:
        raise ValueError(f"h has {len(h)} entries for the {m} rows of G")
    if A is None or len(A) == 0:
        A, b = np.zeros((0, n)), np.zeros(0)
    A, b = np.asarray(A, dtype=float).reshape(-1, n), np.asarray(b, dtype=float)
    k = len(A)
    if len(b) != k:
        raise ValueError(f"b has {len(b)} entries for the {k} rows of A")
    if max_pivots is not None and max_pivots < 0:
        raise ValueError(f"max_pivots must be ≥ 0 or None, got {max_pivots}")
    starts, rows = [0], []
    for candidate in bases:
        if candidate is not None:
            rows += [r if 0 <= r < m else -1 for r in candidate]  # (-1: rejected by the core)
            starts.append(len(rows))
    size = lib.cb_lp_workspace_size(m, n, k)
    if size == 0:
        raise ValueError(f"the LP's sizes are out of the core's range: G {m} x {n}, A {k} x {n}")
    # one block of doubles (c, G, h, A, b, x, then the workspace) and one of ints (starts, rows, basis):
    # two address look-ups instead of ten (each costs microseconds in numpy)
    at = [0, n, n + m * n, n + m * n + m, n + m * n + m + k * n, n + (m + k) * (n + 1), n + (m + k) * (n + 1) + n]
    doubles = np.empty(at[-1] + size // 8 + 1)
    doubles[:at[1]], doubles[at[1]:at[2]], doubles[at[2]:at[3]] = c, G.ravel(), h
    doubles[at[3]:at[4]], doubles[at[4]:at[5]] = A.ravel(), b
    ints = np.array(starts + rows + [0] * n, dtype=np.intc)
    dp, ip = doubles.ctypes.data, ints.ctypes.data
    d8, i4 = doubles.itemsize, ints.itemsize
    result = LpResult(0, 0, 0, dp + d8 * at[5], ip + i4 * (len(starts) + len(rows)))
    reason = ctypes.create_string_buffer(REASON_SIZE)
    status = lib.cb_lp_solve(LpProblem(m, n, k, dp, dp + d8 * at[1], dp + d8 * at[2], dp + d8 * at[3],
                                       dp + d8 * at[4]),
                             LpBases(len(starts) - 1, ip, ip + i4 * len(starts)),
                             -1 if max_pivots is None else max_pivots, dp + d8 * at[6], size,
                             ctypes.byref(result), reason, REASON_SIZE)
    if status != OK:
        raise (ValueError if status == EINVAL else RuntimeError)(f"cb_lp_solve: {reason.value.decode()}")
    x = doubles[at[5]:at[6]].copy() if result.status == OPTIMAL else None
    basis = ints[len(starts) + len(rows):][:result.basis_size]
    return Solution(result.status, x, tuple(basis.tolist()), result.pivots, bool(result.preconditioned))

"""A dense dual simplex for the shaping stage's small linear programs (a few columns, a few hundred rows).

    min c·x  subject to  G x ≤ h,  A x = b

The equalities are eliminated first: x = x0 + Q y with Q an orthonormal basis of A's null space. The
inequality LP in y (d = dim y unknowns) is solved by the dual simplex method on a basis of d rows: the
vertex y_B = G_B⁻¹ h_B and the multipliers λ = -G_B⁻ᵀ c stay dual feasible (λ ≥ 0) throughout, and each
pivot brings in the row the vertex violates most. A cold start uses box rows ±y_k ≤ BIG, their signs
chosen so that the start is dual feasible; a warm start uses the basis of a previous, similar LP when it
is still dual feasible (the shortest-T search solves many LPs that differ little). Rows are scaled to
unit norm, so one absolute tolerance means one distance in y.

The caller gets OPTIMAL with x and the basis, INFEASIBLE with a Farkas certificate met by a margin above
the tolerance, or FAILED (singular or box-bound basis, too many pivots): then it should use a general
solver (feasibility.py falls back to scipy's HiGHS).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OPTIMAL, INFEASIBLE, FAILED = 0, 2, 4
FEASIBILITY_TOL = 1e-10  # a row counts as met when G_r y - h_r ≤ this (rows scaled to unit norm)
PIVOT_TOL = 1e-12        # entries of the pivot row below this do not count in the ratio test
BOX = 1e7                # the cold start's box, relative to the largest |h_r|
MAX_INVERSE = 1e10       # a basis whose inverse has a larger entry counts as singular
REFACTOR = 32            # pivots between fresh inversions of the basis


@dataclass(frozen=True)
class Solution:
    """status; x (None unless OPTIMAL); the final basis as row indices of G (−1 − k: box row k)."""

    status: int
    x: np.ndarray | None
    basis: tuple[int, ...]
    pivots: int


def solve(c, G, h, A=None, b=None, bases=(), max_pivots: int | None = None) -> Solution:
    """min c·x s.t. G x ≤ h and A x = b (dense); the first of `bases` (each a list of rows of G) that is
    nonsingular and dual feasible warm-starts the dual simplex, else it starts cold."""
    c, G, h = np.asarray(c, float), np.asarray(G, float), np.asarray(h, float)
    m, n = G.shape
    reduced = _eliminate(c, G, h, A, b)
    if reduced is None:
        return Solution(FAILED, None, (), 0)
    x0, Q, cy, Gy, hy = reduced
    d = Q.shape[1]
    norms = np.sqrt(np.einsum("ij,ij->i", Gy, Gy))
    flat = norms <= 1e-14 * max(1.0, float(norms.max(initial=0.0)))
    if flat.any() and (hy[flat] < -FEASIBILITY_TOL).any():  # 0 ≤ h_r < 0: no x meets row r
        return Solution(INFEASIBLE, None, (), 0)
    scale = np.where(flat, 1.0, norms)
    Gs, hs = Gy / scale[:, None], np.where(flat, 1.0, hy / scale)  # flat rows can never be violated
    if d == 0:
        ok = np.all(hs >= -FEASIBILITY_TOL)
        return Solution(OPTIMAL if ok else INFEASIBLE, x0 if ok else None, (), 0)
    big = BOX * (1.0 + float(np.abs(hs).max(initial=0.0)))
    box_sign = np.where(cy > 0.0, -1.0, 1.0)  # row box_sign_k e_k: multiplier |c_k| ≥ 0

    def rows_of(B):
        GB, hB = np.empty((d, d)), np.empty(d)
        for i, r in enumerate(B):
            if r >= 0:
                GB[i], hB[i] = Gs[r], hs[r]
            else:
                GB[i], hB[i] = 0.0, big
                GB[i, -1 - r] = box_sign[-1 - r]
        return GB, hB

    B, inverse = None, None
    for candidate in bases:  # warm start
        B = _warm_basis(candidate, m, d, flat)
        if B is None:
            continue
        GB, hB = rows_of(B)
        inverse = _inverse(GB)
        lam = None if inverse is None else -(cy @ inverse)  # G_Bᵀ λ = -c
        if lam is not None and lam.min() >= -1e-12 * max(1.0, float(np.abs(lam).max())):
            break
        B = None  # singular, or no longer dual feasible
    if B is None:
        B = [-1 - k for k in range(d)]
        GB, hB = rows_of(B)
        inverse = _inverse(GB)
    limit = max_pivots if max_pivots is not None else 50 + 10 * (m + d)
    fresh = True  # `inverse` computed directly, not by updates
    for pivot in range(limit + 1):
        if pivot % REFACTOR == REFACTOR - 1:  # the rank-one updates below drift: start afresh now and then
            inverse, fresh = _inverse(GB), True
        if inverse is None:
            return Solution(FAILED, None, tuple(B), pivot)
        lam = -(cy @ inverse)
        y = inverse @ hB
        violation = Gs @ y - hs
        r = int(np.argmax(violation))
        if violation[r] <= FEASIBILITY_TOL:
            if not fresh:  # confirm the optimum with a fresh inverse
                inverse, fresh = _inverse(GB), True
                if inverse is None:
                    return Solution(FAILED, None, tuple(B), pivot)
                y = inverse @ hB
                violation = Gs @ y - hs
                r = int(np.argmax(violation))
                lam = -(cy @ inverse)
        if violation[r] <= FEASIBILITY_TOL:
            if min(B) < 0:  # a box row still binds: unbounded, or a face the rows do not pin down
                return Solution(FAILED, None, tuple(B), pivot)
            return Solution(OPTIMAL, x0 + Q @ y, tuple(B), pivot)
        alpha = Gs[r] @ inverse  # Gs[r] = Σ_i alpha_i GB_i
        candidates = np.nonzero(alpha > PIVOT_TOL)[0]
        if len(candidates) == 0:
            # Farkas: the ray (1 on r, -alpha on B) keeps G^T λ = -c, λ ≥ 0 and raises the dual objective
            # by the violation, without bound
            return Solution(INFEASIBLE, None, tuple(B), pivot)
        ratios = np.maximum(lam[candidates], 0.0) / alpha[candidates]
        best = ratios.min()
        ties = candidates[ratios <= best + 1e-14 * max(1.0, best)]
        leave = int(ties[np.argmax(alpha[ties])])  # among ties, the largest pivot (numerically safest)
        B[leave] = r
        GB[leave], hB[leave] = Gs[r], hs[r]
        # row `leave` of G_B replaced: Sherman-Morrison, (alpha - e_leave) = (new row - old row) G_B⁻¹
        change = alpha.copy()
        change[leave] -= 1.0
        inverse = inverse - np.outer(inverse[:, leave], change) / alpha[leave]
        fresh = False
        if not np.isfinite(inverse).all():
            inverse = _inverse(GB)
    return Solution(FAILED, None, tuple(B), limit)


def _inverse(GB):
    """G_B⁻¹, or None when G_B is singular or too ill-conditioned to trust (its rows have unit norm)."""
    try:
        inverse = np.linalg.inv(GB)
    except np.linalg.LinAlgError:
        return None
    return inverse if np.abs(inverse).max() <= MAX_INVERSE else None  # (False for NaN too)


def _eliminate(c, G, h, A, b):
    """x = x0 + Q y over {A x = b}: (x0, Q, Qᵀc, G Q, h - G x0), or None when A is rank deficient."""
    n = G.shape[1]
    if A is None or len(A) == 0:
        return np.zeros(n), np.eye(n), c, G, h
    A, b = np.asarray(A, float), np.asarray(b, float)
    k = A.shape[0]
    Qfull, R = np.linalg.qr(A.T, mode="complete")
    diag = np.abs(np.diag(R[:k, :k]))
    if diag.min() <= 1e-13 * max(1.0, diag.max()):
        return None
    x0 = Qfull[:, :k] @ np.linalg.solve(R[:k, :k].T, b)
    Q = Qfull[:, k:]
    return x0, Q, Q.T @ c, G @ Q, h - G @ x0


def _warm_basis(basis, m, d, flat):
    """The given basis when it names d distinct, non-flat rows of G (its conditioning and dual
    feasibility are checked at the first pivot)."""
    if basis is None or len(basis) != d:
        return None
    B = [int(r) for r in basis]
    if len(set(B)) != d or any(r >= m or r < 0 or flat[r] for r in B):
        return None
    return B

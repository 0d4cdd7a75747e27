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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    """status; x (None unless OPTIMAL); the final basis as row indices of G (−1 − k: box row k)."""

    status: int
    x: np.ndarray | None
    basis: tuple[int, ...]
    pivots: int


class _Vertex:
    """The basis rows B (−1 − k: box row k), G_B, h_B, G_B⁻¹, the vertex y and the multipliers λ of a cost."""

    def __init__(self, B, Gs, hs, box_sign, big):
        self.Gs, self.hs, self.box_sign, self.big = Gs, hs, box_sign, big
        self.B = list(B)
        rows = np.array(self.B)
        box = np.nonzero(rows < 0)[0]
        self.GB, self.hB = Gs[np.maximum(rows, 0)], hs[np.maximum(rows, 0)]
        self.GB[box] = 0.0
        self.GB[box, -1 - rows[box]] = box_sign[-1 - rows[box]]
        self.hB[box] = big
        self.in_basis = np.zeros(len(hs), bool)
        self.in_basis[rows[rows >= 0]] = True
        self.inverse, self.fresh, self.pivots = None, False, 0
        self.y = self.lam = None

    def refresh(self, cost) -> bool:
        """Invert G_B afresh and recompute y and λ; False when G_B is singular."""
        self.inverse, self.fresh = _inverse(self.GB), True
        if self.inverse is None:
            return False
        self.y, self.lam = self.inverse @ self.hB, -(cost @ self.inverse)
        return True

    def keep_fresh(self, cost) -> bool:
        """Refresh every REFACTOR pivots (the rank-one updates drift); False when G_B turned singular."""
        return self.fresh or self.pivots % REFACTOR != REFACTOR - 1 or self.refresh(cost)

    def replace(self, i: int, r: int, alpha: np.ndarray) -> None:
        """Row r of G enters at position i (alpha = G_r G_B⁻¹): G_B⁻¹ by Sherman-Morrison, λ exactly, y so
        that the new row holds with equality."""
        theta = self.lam[i] / alpha[i]
        column = self.inverse[:, i] / alpha[i]
        change = alpha.copy()
        change[i] -= 1.0
        self.inverse -= np.multiply.outer(column, change)
        self.lam -= theta * alpha
        self.lam[i] = theta
        self.y += (self.hs[r] - self.Gs[r] @ self.y) * column
        if self.B[i] >= 0:
            self.in_basis[self.B[i]] = False
        self.B[i], self.in_basis[r] = r, True
        self.GB[i], self.hB[i] = self.Gs[r], self.hs[r]  # (a box row never enters)
        self.fresh, self.pivots = False, self.pivots + 1
        if not np.isfinite(column).all():  # (then the caller fails over)
            self.inverse = None


def solve(c, G, h, A=None, b=None, bases=(), max_pivots: int | None = None) -> Solution:
    """min c·x s.t. G x ≤ h and A x = b (dense). The first nonsingular one of `bases` (each a list of rows
    of G) warm-starts the dual simplex, with a shifted cost where its multipliers are not all positive;
    else, or when that start stalls (SHIFTED_PIVOTS + 4 d pivots), it starts cold."""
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
    limit = max_pivots if max_pivots is not None else 50 + 10 * (m + d)

    status, spent = FAILED, 0
    warm = _warm_start(bases, Gs, hs, box_sign, big, cy, flat)
    for vertex in ([warm] if warm is not None else []) + [None]:
        if vertex is None:
            vertex, budget = _Vertex([-1 - k for k in range(d)], Gs, hs, box_sign, big), limit
            if not vertex.refresh(cy):
                return Solution(FAILED, None, tuple(vertex.B), spent)
        else:
            budget = min(limit, SHIFTED_PIVOTS + 4 * d)  # then a cold start is cheaper
        cost = _shifted_cost(vertex, cy)
        status = _dual_simplex(vertex, cost, budget)
        if status == OPTIMAL and cost is not cy:  # back to the true cost from the shifted one's optimum
            status = _primal_simplex(vertex, cy, budget)
            if status == OPTIMAL:  # (confirms primal feasibility with a fresh inverse)
                status = _dual_simplex(vertex, cy, budget)
        if status != FAILED:
            break
        spent, vertex.pivots = spent + vertex.pivots, 0
    if status == OPTIMAL and min(vertex.B) < 0:  # a box row still binds: unbounded, or an unpinned face
        status = FAILED
    return Solution(status, x0 + Q @ vertex.y if status == OPTIMAL else None, tuple(vertex.B),
                    spent + vertex.pivots)


def _warm_start(bases, Gs, hs, box_sign, big, cy, flat):
    """The vertex of the first nonsingular candidate basis, or None."""
    m, d = Gs.shape
    for candidate in bases:
        B = _warm_basis(candidate, m, d, flat)
        if B is None:
            continue
        vertex = _Vertex(B, Gs, hs, box_sign, big)
        if vertex.refresh(cy):
            return vertex
    return None


def _shifted_cost(vertex: _Vertex, cy):
    """cy when the start's multipliers are all above COST_SHIFT × max(1, max |λ|); else the cost c' =
    -G_Bᵀ λ' for which they are: the small, zero or negative ones raised to distinct values in (1, 2) ×
    that floor (dual degeneracy, where the dual simplex can cycle, and a warm basis that is no longer
    dual feasible). The primal simplex returns to cy from the shifted optimum."""
    lam = vertex.lam
    floor = _shift_floor(lam)
    if lam.min() > floor:
        return cy
    vertex.lam = np.where(lam > floor, lam, _spread(len(lam), floor))
    return -(vertex.lam @ vertex.GB)


def _shift_floor(lam) -> float:
    """Multipliers at or below this count as too small to start from (and a box row's as none)."""
    return COST_SHIFT * max(1.0, float(np.abs(lam).max()))


def _spread(k: int, floor: float) -> np.ndarray:
    """k distinct values in [1, 2) × floor (deterministic)."""
    return floor * (1.0 + (np.arange(k) * GOLDEN) % 1.0)


def _dual_feasible(lam) -> bool:
    return lam.min() >= -DUAL_TOL * max(1.0, float(np.abs(lam).max()))


def _dual_simplex(vertex: _Vertex, cost, limit: int) -> int:
    """Dual simplex pivots from a dual feasible basis until no row is violated (OPTIMAL), a violated row
    cannot enter (INFEASIBLE: the ray 1 on r, -alpha on B keeps Gᵀλ = -c, λ ≥ 0 and raises the dual
    objective without bound), or the basis turns singular or the pivots run out (FAILED)."""
    Gs, hs = vertex.Gs, vertex.hs
    while vertex.pivots <= limit:
        if not vertex.keep_fresh(cost):
            return FAILED
        violation = Gs @ vertex.y
        violation -= hs
        violation[vertex.in_basis] = -np.inf  # basis rows hold, to the rounding of G_B⁻¹
        r = int(violation.argmax())
        if violation[r] <= FEASIBILITY_TOL + ROUNDING * np.abs(vertex.y).max():
            if vertex.fresh:
                return OPTIMAL
            if not vertex.refresh(cost):  # confirm the optimum with a fresh inverse
                return FAILED
            continue
        alpha = Gs[r] @ vertex.inverse  # Gs[r] = Σ_i alpha_i GB_i
        candidates = np.flatnonzero(alpha > PIVOT_TOL)
        if len(candidates) == 0:
            return INFEASIBLE
        lam = np.maximum(vertex.lam[candidates], 0.0)
        leave = int(candidates[_harris(lam, alpha[candidates], DUAL_TOL * max(1.0, lam.max()))])
        vertex.lam[leave] = max(vertex.lam[leave], 0.0)
        vertex.replace(leave, r, alpha)
        if vertex.inverse is None:
            return FAILED
    return FAILED


def _primal_simplex(vertex: _Vertex, cost, limit: int) -> int:
    """Primal simplex pivots from a primal feasible vertex until λ ≥ 0 (OPTIMAL): the row with the most
    negative multiplier leaves along the edge y + θ w (G_B w = -e_i, which lowers c·y by -λ_i per unit θ),
    and the first row that the edge meets enters; then box rows with λ ≈ 0 leave likewise. FAILED when
    no row bounds the edge, the basis turns singular or the pivots run out."""
    Gs, hs = vertex.Gs, vertex.hs
    if not vertex.refresh(cost):
        return FAILED
    while vertex.pivots <= limit:
        if not vertex.keep_fresh(cost):
            return FAILED
        i = int(np.argmin(vertex.lam))
        if _dual_feasible(vertex.lam):
            # a box row (the cold start's) left with λ ≈ 0 is driven out along its edge, at no cost
            floor = _shift_floor(vertex.lam)
            boxed = [k for k, r in enumerate(vertex.B) if r < 0 and vertex.lam[k] <= floor]
            if not boxed:
                return OPTIMAL
            i = boxed[0]
        w = -vertex.inverse[:, i]
        rise = Gs @ w
        slack = np.maximum(hs - Gs @ vertex.y, 0.0)
        candidates = np.flatnonzero(rise > PIVOT_TOL * max(1.0, np.abs(w).max()))
        if len(candidates) == 0:
            return FAILED
        r = int(candidates[_harris(slack[candidates], rise[candidates], FEASIBILITY_TOL)])
        vertex.replace(i, r, Gs[r] @ vertex.inverse)
        if vertex.inverse is None:
            return FAILED
    return FAILED


def _harris(room, rate, tol: float) -> int:
    """Harris's ratio test: the index with the largest rate among those whose ratio room/rate is within the
    smallest ratio with `tol` more room (the largest pivot, so that no tiny one blows up the inverse)."""
    bound = ((room + tol) / rate).min()
    eligible = np.flatnonzero(room / rate <= bound)
    return int(eligible[rate[eligible].argmax()])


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
    """The given basis when it names d distinct, non-flat rows of G (the caller checks that it is
    nonsingular)."""
    if basis is None or len(basis) != d:
        return None
    B = [int(r) for r in basis]
    if len(set(B)) != d or any(r >= m or r < 0 or flat[r] for r in B):
        return None
    return B

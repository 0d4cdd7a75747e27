"""A proof that no shaping stage can meet the limits: an LP dual certificate checked on continuous inputs.

From the state at the end of the braking stage (travel frame: u_d, v_d, z_d = θ' + i w θ) every shaping
command u'' on [0, T] enters the limits linearly (docs/limits.md, the kernel K(s) = s - sin(w s)/w):

    u(s)   = u_d + v_d s + ∫ (s - τ)_+ u''(τ) dτ,      x_p(s) = x_free(s) + ∫ K((s - τ)_+) u''(τ) dτ,
    u'(s)  = v_d + ∫ 1[τ < s] u''(τ) dτ,               end: ∫ u'' = -v_d,  ∫ u'' e^{-iwτ} = -L z_d.

Keep only the rows -R ≤ u, x_p ≤ X (and |u'| ≤ v_max) at finitely many times s_r: a relaxation. For any
λ ≥ 0 and ν, every admissible u'' (|u''| ≤ a) that meets them has

    0 ≥ λ·(G u'' - c) + ν·(E u'' - e) ≥ -a ∫_0^T |F(τ)| dτ - λ·c - ν·e,    F = Σ_r λ_r k_r + Σ_i ν_i E_i,

so -λ·c - ν·e - a ∫|F| > 0 proves that no such u'' exists: no stop of any family, with any shaping time
up to T (a stop that ends sooner stays at rest, which meets the same rows and end conditions at T).
λ, ν are the multipliers of the phase-1 LP over piecewise-constant u'' (min the largest violation σ);
∫|F| is bounded from above exactly (F is smooth between the s_r, with a known Lipschitz constant), so
the proof holds for every continuous input, not just the LP's. Used by the controller's fallback chain
(controller.py) to skip the families' shortest-T searches when no shaped stop exists, and by plan_stop's
searches under a rear limit (search_budget.py) to end a search for a stop that does not exist.

Frozen original of cranebrake/impossible_stop.py (issue 20's oracle): its LP goes to scipy's HiGHS (lp.solve
with bounds)."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from cranebrake import lp
from cranebrake.rig import Rig

from .response import PlantState

CELLS_PER_PERIOD = 24  # LP cells (and row times) per swing period
SUBCELLS = 8           # the bound on ∫|F| splits every LP cell into this many pieces
MARGIN = 1e-9          # relative: the certificate must hold by this much of its scale


def certificate(rig: Rig, start: PlantState, limit: float, horizon: float) -> tuple[float, float]:
    """(proven value, phase-1 violation σ*): value > 0 proves that no |u''| ≤ a_max on [0, horizon] from
    `start` reaches rest (end conditions at `horizon`) with -R ≤ u, x_p ≤ X at the row times and
    |u'| ≤ v_max (when set). Without a rear limit the rows are u, x_p ≤ X only."""
    a, w, L = rig.a_max, rig.omega, rig.length
    cells = max(8, int(math.ceil(CELLS_PER_PERIOD * horizon / rig.period)))
    edges = np.linspace(0.0, horizon, cells + 1)
    s = edges[1:]                                               # row times
    G, c, kinds = _rows(rig, start, limit, edges, s)
    lo, hi = edges[:-1], edges[1:]
    E = np.vstack((hi - lo, (np.sin(w * hi) - np.sin(w * lo)) / w, (np.cos(w * hi) - np.cos(w * lo)) / w))
    e = np.array([-start.v, -L * start.z.real, -L * start.z.imag])
    n = cells
    res = lp.solve(np.eye(1, n + 1, n)[0], np.hstack((G, -np.ones((len(c), 1)))), c,
                   np.hstack((E, np.zeros((3, 1)))), e, bounds=[(-a, a)] * n + [(0.0, None)])
    if res.status != lp.OPTIMAL:
        return -math.inf, math.nan
    lam = np.maximum(-res.ineq_duals, 0.0)
    nu = -res.eq_duals
    bound = _abs_integral_bound(lam, nu, kinds, s, edges, w)
    value = -lam @ c - nu @ e - a * bound
    scale = abs(lam) @ abs(c) + abs(nu) @ abs(e) + a * bound
    return float(value - MARGIN * scale), res.value


def _rows(rig: Rig, start: PlantState, limit: float, edges, s):
    """G q ≤ c over piecewise-constant q on `edges` (exact cell integrals of the kernels), rows at times s;
    kinds[r] = (sign, payload?, speed?) of each row's kernel for the bound on ∫|F|."""
    w, L = rig.omega, rig.length
    lo, hi = edges[None, :-1], edges[None, 1:]
    x_hi, x_lo = np.clip(s[:, None] - lo, 0.0, None), np.clip(s[:, None] - hi, 0.0, None)  # s - τ over the cell
    trolley = (x_hi ** 2 - x_lo ** 2) / 2
    payload = trolley + (np.cos(w * x_hi) - np.cos(w * x_lo)) / w ** 2
    speed = x_hi - x_lo
    u_free = start.u + start.v * s
    x_free = u_free - L * (np.exp(1j * w * s) * start.z).imag / w
    blocks = [(trolley, limit - u_free, (1.0, 0.0, 0.0)), (payload, limit - x_free, (1.0, 1.0, 0.0))]
    if rig.rear_limit is not None:
        R = rig.rear_limit
        blocks += [(-trolley, R + u_free, (-1.0, 0.0, 0.0)), (-payload, R + x_free, (-1.0, 1.0, 0.0))]
    if rig.v_max is not None:
        blocks += [(speed, np.full(len(s), rig.v_max - start.v), (1.0, 0.0, 1.0)),
                   (-speed, np.full(len(s), rig.v_max + start.v), (-1.0, 0.0, 1.0))]
    G = np.vstack([b[0] for b in blocks])
    c = np.concatenate([b[1] for b in blocks])
    kinds = np.vstack([np.tile(b[2], (len(s), 1)) for b in blocks])
    return G, c, kinds


def _abs_integral_bound(lam, nu, kinds, s, edges, w) -> float:
    """An upper bound of ∫_0^T |F(τ)| dτ: on LP cell j only rows with s_r ≥ its right end act, and there
    F(τ) = A_s - A τ - Im(B e^{-iwτ})/w + C + ν_1 + ν_2 cos wτ - ν_3 sin wτ with |F'| ≤ |A| + |B| + w|ν_23|;
    on each piece of width d, ∫|F| ≤ d (max |F| at its ends + Λ d / 2)."""
    sign, is_payload, is_speed = kinds.T
    cells = len(edges) - 1
    index = np.tile(np.arange(cells), len(lam) // cells)     # row r sits at s[index[r]] = edges[index[r] + 1]
    weight = lam * sign
    position = weight * (1.0 - is_speed)

    def per_edge(values):
        out = np.zeros(cells, dtype=values.dtype)
        np.add.at(out, index, values)
        return np.cumsum(out[::-1])[::-1]                      # sums over rows at or after each cell's end

    A, As = per_edge(position), per_edge(position * s[index])
    B = per_edge(weight * is_payload * np.exp(1j * w * s[index]))
    C = per_edge(weight * is_speed)
    d = (edges[1] - edges[0]) / SUBCELLS
    tau = edges[:-1, None] + d * np.arange(SUBCELLS + 1)[None, :]   # piece ends inside each cell
    F = (As[:, None] - A[:, None] * tau - (B[:, None] * np.exp(-1j * w * tau)).imag / w + C[:, None]
         + nu[0] + nu[1] * np.cos(w * tau) - nu[2] * np.sin(w * tau))
    lipschitz = np.abs(A) + np.abs(B) + w * math.hypot(nu[1], nu[2])
    ends = np.maximum(np.abs(F[:, :-1]), np.abs(F[:, 1:]))
    return float(np.sum(d * (ends + lipschitz[:, None] * d / 2)))


@lru_cache(maxsize=16)   # plan_stop and the controller's fallback chain ask it of one e-stop
def no_shaped_stop(rig: Rig, start: PlantState, limit: float, horizon: float) -> str:
    """The reason no shaping stage of any family, up to `horizon`, meets the limits, if proven; else ''."""
    value, violation = certificate(rig, start, limit, horizon)
    if value <= 0.0:
        return ""
    held = (f", within R = {rig.rear_limit:g} m behind the e-stop point" if rig.rear_limit is not None else "") + \
        (f", with |u'| ≤ v_max = {rig.v_max:g} m/s" if rig.v_max is not None else "")
    return (f"no shaping stage of any family with |u''| ≤ a_max = {rig.a_max:g} m/s² and a shaping time up to "
            f"{horizon:.4g} s brings trolley and payload to rest within the safety limit X = {limit:.6g} m"
            f"{held} (proven by an LP dual certificate; the best piecewise-constant input still misses a "
            f"limit by {violation:.3g})")


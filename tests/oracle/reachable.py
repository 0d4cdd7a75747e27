"""A lower bound on the shaping time of every family: the reachable set of |u''| ≤ a (method.md §3, §7).

Any shaping-stage command with |u''| ≤ a that meets the end conditions on [0, T] reaches the target
τ = (-v_d, Re(-L z_d), Im(-L z_d)) = ∫_0^T u''(s) (1, cos ws, -sin ws) ds. For every direction μ,

    μ·τ = ∫_0^T u'' f_μ  ≤  a ∫_0^T |f_μ(s)| ds,    f_μ(s) = μ_1 + μ_2 cos ws - μ_3 sin ws,

and the right side grows with T, so T is at least the first time it reaches μ·τ. The largest such time
over a fixed set of directions is a rigorous lower bound of the time-optimal stage (without the safety
limit), hence of every family's shortest T. ∫|f_μ| is taken exactly on every cell of the period where
f_μ keeps its sign, and bounded from above on the (two per period) cells where it changes sign, so the
bound never exceeds the true first time.
"""
from __future__ import annotations

import math

import numpy as np

CELLS = 32   # cells per swing period
COARSE = (16, 9)  # phases φ of (μ_2, μ_3) × tilts β towards the velocity row, then two local refinements
REFINE = 5


def _unit(phi: np.ndarray, beta: np.ndarray) -> np.ndarray:
    return np.column_stack((np.sin(beta), np.cos(beta) * np.cos(phi), np.cos(beta) * np.sin(phi)))


def shortest_time_bound(v: float, swing: complex, a: float, omega: float) -> float:
    """A lower bound (s) on any T for which u'' with |u''| ≤ a on [0, T] has ∫u'' = v and
    ∫u'' e^{-iws} ds = swing (the end conditions' targets: v = -v_d, swing = -L z_d): the best of a
    coarse grid of directions, refined twice around the best one (any direction gives a valid bound)."""
    target = np.array([v, swing.real, swing.imag])
    phi, beta = np.meshgrid(np.linspace(0.0, 2 * math.pi, COARSE[0], endpoint=False),
                            np.linspace(-math.pi / 2, math.pi / 2, COARSE[1]))
    phi, beta = phi.ravel(), beta.ravel()
    step = np.array([2 * math.pi / COARSE[0], math.pi / (COARSE[1] - 1)])
    best = 0.0
    for _ in range(3):
        times = _first_times(_unit(phi, beta), target, a, omega)
        k = int(np.argmax(times))
        if times[k] > best:
            best, centre = float(times[k]), (phi[k], beta[k])
        elif best == 0.0:
            return 0.0
        step = step * 2 / (REFINE - 1)
        offsets = np.linspace(-1.0, 1.0, REFINE)
        dphi, dbeta = np.meshgrid(offsets * step[0], offsets * step[1])
        phi, beta = centre[0] + dphi.ravel(), np.clip(centre[1] + dbeta.ravel(), -math.pi / 2, math.pi / 2)
    return best


def _first_times(mu: np.ndarray, target: np.ndarray, a: float, omega: float) -> np.ndarray:
    """For each direction μ (rows), a lower bound on the first T with a ∫_0^T |f_μ| ≥ μ·τ (0 if μ·τ ≤ 0)."""
    need = mu @ target / a  # ∫_0^T |f_μ| must reach this
    out = np.zeros(len(mu))
    keep = need > 0.0
    mu, need = mu[keep], need[keep]
    if len(need) == 0:
        return out
    period = 2 * math.pi / omega
    ds = period / CELLS
    edges = np.arange(CELLS + 1) * ds
    c, s = np.cos(omega * edges), np.sin(omega * edges)
    m1, m2, m3 = mu[:, :1], mu[:, 1:2], mu[:, 2:3]
    f = m1 + m2 * c - m3 * s                                        # f_μ at the cell edges
    F = m1 * edges + (m2 * s + m3 * (c - 1.0)) / omega               # ∫_0^s f_μ
    rho = np.hypot(m2, m3)
    same_sign = f[:, :-1] * f[:, 1:] > 0.0
    # a sign change: |f| ≤ |f(edge)| + ρ w (distance to the edge) over the cell, so ∫|f| ≤ ds·(max|f| + ρ w ds/2)
    crossing = ds * (np.maximum(np.abs(f[:, :-1]), np.abs(f[:, 1:])) + rho * omega * ds / 2)
    cell = np.where(same_sign, np.abs(np.diff(F, axis=1)), crossing)
    upper = np.concatenate((np.zeros((len(mu), 1)), np.cumsum(cell, axis=1)), axis=1)  # ≥ ∫_0^{edge} |f|
    per_period = upper[:, -1]
    whole = np.floor(need / per_period)
    rest = need - whole * per_period
    i = np.clip(np.sum(upper[:, :-1] < rest[:, None], axis=1) - 1, 0, CELLS - 1)
    # inside cell i, ∫|f| grows at most by (|μ_1| + ρ) per second
    within = (rest - upper[np.arange(len(mu)), i]) / (np.abs(m1[:, 0]) + rho[:, 0])
    out[keep] = whole * period + edges[i] + np.clip(within, 0.0, ds)
    return out

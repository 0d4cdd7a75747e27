"""A lower bound on the shaping time of every family: the reachable set of |u''| ≤ a (method.md §3, §7).

Any shaping-stage command with |u''| ≤ a that meets the end conditions on [0, T] reaches the target
τ = (-v_d, Re(-L z_d), Im(-L z_d)) = ∫_0^T u''(s) (1, cos ws, -sin ws) ds. For every direction μ,

    μ·τ = ∫_0^T u'' f_μ  ≤  a ∫_0^T |f_μ(s)| ds,    f_μ(s) = μ_1 + μ_2 cos ws - μ_3 sin ws,

and the right side grows with T, so T is at least the first time it reaches μ·τ. The largest such time
over a fixed set of directions is a rigorous lower bound of the time-optimal stage (without the safety
limit), hence of every family's shortest T. ∫|f_μ| is taken exactly on every cell of the period where
f_μ keeps its sign, and bounded from above on the (two per period) cells where it changes sign, so the
bound never exceeds the true first time. Computed by the C core (cranebrake/core/cb_braking.c).
"""
from __future__ import annotations

import ctypes

from .braking import _call

CELLS = 32   # cells per swing period (cb_braking.h: CB_BOUND_CELLS)
COARSE = (16, 9)  # phases φ of (μ_2, μ_3) × tilts β towards the velocity row, then two local refinements
REFINE = 5   # (CB_BOUND_PHASES, CB_BOUND_TILTS, CB_BOUND_REFINE)


def shortest_time_bound(v: float, swing: complex, a: float, omega: float) -> float:
    """A lower bound (s) on any T for which u'' with |u''| ≤ a on [0, T] has ∫u'' = v and
    ∫u'' e^{-iws} ds = swing (the end conditions' targets: v = -v_d, swing = -L z_d): the best of a
    coarse grid of directions, refined twice around the best one (any direction gives a valid bound)."""
    swing, bound = complex(swing), ctypes.c_double()
    _call("cb_shortest_time_bound", float(v), (ctypes.c_double * 2)(swing.real, swing.imag), float(a), float(omega),
          ctypes.byref(bound))
    return bound.value

"""A candidate shaping stage and its exact check (method.md §5): what the shaping LPs (exchange.py), the
problem (feasibility.py) and the shortest-T search (shortest_search.py) pass between them. The check runs in
the C core (cranebrake/core/cb_shaping.c, through ctypes)."""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from . import _core
from ._core import ENOSPACE, lib
from .bases import Basis
from .response import PiecewiseInput
from .rig import Rig

POSITION_TOL = 1e-10      # m: allowed overshoot of X by rounding (cb_shaping.h: CB_POSITION_TOL)
ACCEL_MARGIN = 1e-9       # relative: feasibility asks peak ≤ a_max (1 - margin) (cb_shaping.h: CB_ACCEL_MARGIN)
PEAKS_CAPACITY = 32       # candidate maxima room of a first try (the core says how many when there are more)


@dataclass(frozen=True)
class Check:
    """Exact extrema of one candidate: peak |u''|, overshoot of X (m), overshoot of v_max (m/s), and times."""

    peak: float
    t_peak: float
    overshoot: float
    t_overshoot: float
    speed_over: float
    t_speed: float
    band_ratio: float
    t_accel_extrema: np.ndarray
    t_beyond: np.ndarray  # times of every local maximum of x_p or u beyond X
    rear_over: float = 0.0   # m: how far trolley or payload pass the rear limit (≤ 0: held)
    t_rear: float = 0.0
    peaks: tuple = ()        # (x, t) of every candidate maximum of x_p and u (extrema.position_peaks)


@dataclass(frozen=True)
class Shaping:
    """Inputs p for one shaping time T, with the peak |u''| and whether every limit holds."""

    T: float
    basis: Basis | None
    p: np.ndarray | None
    peak: float
    feasible: bool
    reason: str = ""
    note: str = ""
    margin: float = math.inf  # the margin LP's exact value at p (`margin=True` solves); a relaxed solve's LP
    # value when no position row is active (then the margin LP's on the same rows); math.inf otherwise


def rear_overshoot(rig: Rig, response: PiecewiseInput) -> tuple[float, float]:
    """(how far the trolley or payload pass -R, time) over the shaping stage, exact (method.md §5); (0, 0)
    without R."""
    if rig.rear_limit is None:
        return 0.0, 0.0
    c = response._c
    work, out = np.empty(c.segments * c.order + 4 * (c.segments + 1)), (ctypes.c_double * 2)()
    args = (response._ref, rig.period, float(rig.rear_limit), work.ctypes.data, len(work), out)
    _core.check(lib.cb_rear_overshoot(*args, None, 0), "cb_rear_overshoot",
                lambda reason, size: lib.cb_rear_overshoot(*args, reason, size))
    return out[0], out[1]


def check(problem, basis: Basis, p, lift: float = 0.0) -> Check:
    """The exact extrema of the shaping stage under inputs p (method.md §5) against the limits of `problem`
    (a feasibility.ShapingProblem: rig, start state, X, robust band); `t_beyond` lists the local maxima
    beyond X + lift s² (the margin LP's moved limit; lift in m/s²)."""
    rig, start, n = problem.rig, problem.start, basis.size
    p = np.ascontiguousarray(p, dtype=float)
    if p.shape != (n,):
        raise ValueError(f"{n} inputs needed, p has shape {p.shape}")
    z = complex(start.z)
    limits = _core.LimitProblem(rig.omega, rig.length, start.u, start.v, (ctypes.c_double * 2)(z.real, z.imag),
                                problem.limit, problem.a_eff, rig.v_max is not None, rig.rear_limit is not None,
                                0.0 if rig.v_max is None else rig.v_max,
                                0.0 if rig.rear_limit is None else rig.rear_limit)
    segments, order = len(basis.breaks) - 1, basis.columns.shape[2]
    work = np.empty(2 * (segments * order + 4 * (segments + 1)))
    t_extrema = np.empty(segments * max(order - 2, 0) + 1)
    out, capacity = _core.Check(), PEAKS_CAPACITY
    while True:
        peaks, t_beyond = np.empty(2 * capacity), np.empty(capacity)
        args = (ctypes.byref(limits), basis._c, p.ctypes.data, float(lift), rig.period, work.ctypes.data, len(work),
                capacity, peaks.ctypes.data, t_beyond.ctypes.data, t_extrema.ctypes.data, ctypes.byref(out))
        status = lib.cb_shaping_check(*args, None, 0)
        if status != ENOSPACE or out.peaks <= capacity:
            break
        capacity = out.peaks
    _core.check(status, "cb_shaping_check", lambda reason, size: lib.cb_shaping_check(*args, reason, size))
    pairs = peaks[:2 * out.peaks].tolist()
    band = problem.robust.worst_ratio(basis, p) if problem.robust is not None else 0.0
    return Check(out.peak, out.t_peak, out.overshoot, out.t_overshoot, out.speed_over, out.t_speed, band,
                 t_extrema[:out.extrema].copy(), t_beyond[:out.beyond].copy(), out.rear_over, out.t_rear,
                 tuple(zip(pairs[::2], pairs[1::2])))

"""A candidate shaping stage and its exact check: what the shaping LPs (exchange.py), the problem
(feasibility.py) and the shortest-T search (shortest_search.py) pass between them.

Frozen pure-Python original of cranebrake/shaping.py (issue 20's oracle), with the exact check that was
feasibility.ShapingProblem.check as `check(problem, basis, p, lift)`."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import extrema
from .bases import Basis
from .response import PiecewiseInput
from cranebrake.rig import Rig

POSITION_TOL = 1e-10      # m: allowed overshoot of X by rounding
ACCEL_MARGIN = 1e-9       # relative: feasibility asks peak ≤ a_max (1 - margin)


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
    """(how far the trolley or payload pass -R, time) over the shaping stage, exact; (0, 0) without R."""
    if rig.rear_limit is None:
        return 0.0, 0.0
    lows = [extrema.min_position(response, rig.period, which) for which in ("payload", "trolley")]
    low, t = min(lows)
    return -rig.rear_limit - low, t


def check(problem, basis: Basis, p, lift: float = 0.0) -> "Check":
    """The exact extrema of the shaping stage under inputs p, against the limits; `t_beyond` lists the
    local maxima beyond X + lift s² (the margin LP's moved limit)."""
    self = problem
    response = PiecewiseInput(basis.breaks, basis.command(p), self.rig.omega, self.rig.length, self.start)
    peak, t_peak, t_extrema = extrema.peak_and_extrema_of_acceleration(response)
    (xp, t_xp), payload = extrema.position_peaks(response, self.rig.period, "payload")
    (xu, t_xu), trolley = extrema.position_peaks(response, self.rig.period, "trolley")
    over, t_over = (xp, t_xp) if xp >= xu else (xu, t_xu)
    beyond = np.array([t for x, t in payload + trolley if x > self.limit + lift * t * t + POSITION_TOL])
    speed_over, t_speed = 0.0, 0.0
    if self.rig.v_max is not None:
        speed, t_speed = extrema.peak_speed(response)
        speed_over = speed - self.rig.v_max
    band = self.robust.worst_ratio(basis, p) if self.robust is not None else 0.0
    rear_over, t_rear = rear_overshoot(self.rig, response)
    return Check(peak, t_peak, over - self.limit, t_over, speed_over, t_speed, band,
                 np.append(t_extrema, t_peak), beyond, rear_over, t_rear, tuple(payload + trolley))

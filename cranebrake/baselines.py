"""Baselines the proposed stop is compared with (method.md §7), each as a `BrakingPlan`.

- TORB: u'' = -a for v/a, then nothing; the swing persists.
- ZV, ZVD, EI (5 % vibration tolerance): the TORB pulse convolved with the shaper's impulses, as the
  input-shaping literature (and Klipper's shaper_defs.py) defines them, for an undamped pendulum.
- Time-optimal zero-vibration stop: the fastest stop to rest with no swing and |u''| ≤ a, no distance
  limit. It is bang-bang and symmetric: -a, +a for δ, -a, with tf - 2δ = v/a and
    sin(w tf / 2) = 2 sin(w δ / 2)
  (the moment of the command about tf/2 vanishes); the smallest root tf ≥ v/a is taken.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .plan import BrakingPlan
from .rig import EStopState, Rig

EI_TOLERANCE = 0.05  # vibration tolerance of the EI shaper


def zv(w: float):
    """ZV: amplitudes ½, ½ at 0 and half a period."""
    return [0.5, 0.5], [0.0, math.pi / w]


def zvd(w: float):
    """ZVD: ¼, ½, ¼ at 0, half and one period."""
    return [0.25, 0.5, 0.25], [0.0, math.pi / w, 2 * math.pi / w]


def ei(w: float, v_tol: float = EI_TOLERANCE):
    """EI: (1+V)/4, (1-V)/2, (1+V)/4 at 0, half and one period (undamped)."""
    return [0.25 * (1 + v_tol), 0.5 * (1 - v_tol), 0.25 * (1 + v_tol)], [0.0, math.pi / w, 2 * math.pi / w]


SHAPERS = {"zv": zv, "zvd": zvd, "ei": ei}


def _pulses_to_plan(name: str, rig: Rig, state: EStopState, starts, levels, width: float) -> BrakingPlan:
    """Sum of rectangular deceleration pulses -a·A_i on [t_i, t_i + width) as one segment table."""
    edges = np.unique(np.concatenate([starts, np.asarray(starts) + width]))
    mids = 0.5 * (edges[:-1] + edges[1:])
    value = np.zeros(len(mids))
    for t0, level in zip(starts, levels):
        value += np.where((mids >= t0) & (mids < t0 + width), level, 0.0)
    direction = state.travel_direction(rig.length)
    return BrakingPlan(name, rig, state, direction, edges, -rig.a_max * value[:, None])


def torb(rig: Rig, state: EStopState) -> BrakingPlan:
    """Time-optimal rigid-body stop: full deceleration for |v|/a."""
    return _pulses_to_plan("torb", rig, state, [0.0], [1.0], abs(state.speed) / rig.a_max)


def shaped(name: str, rig: Rig, state: EStopState) -> BrakingPlan:
    """The TORB pulse convolved with the ZV/ZVD/EI impulses."""
    amplitudes, times = SHAPERS[name](rig.omega)
    return _pulses_to_plan(name, rig, state, times, amplitudes, abs(state.speed) / rig.a_max)


def time_optimal_zv(rig: Rig, state: EStopState) -> BrakingPlan:
    """Bang-bang -a / +a / -a stop with zero residual swing, the fastest without a distance limit."""
    w, rigid = rig.omega, abs(state.speed) / rig.a_max
    residual = lambda tf: math.sin(w * tf / 2) - 2 * math.sin(w * (tf - rigid) / 4)
    grid = rigid + np.linspace(0.0, 2 * rig.period, 2049)
    values = np.array([residual(t) for t in grid])
    if values[0] == 0.0:
        tf = rigid
    else:
        i = int(np.nonzero(np.sign(values[1:]) != np.sign(values[:-1]))[0][0])
        tf = brentq(residual, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
    delta = (tf - rigid) / 2
    t1 = (tf - delta) / 2
    edges = np.array([0.0, t1, t1 + delta, tf])
    levels = np.array([-1.0, 1.0, -1.0]) * rig.a_max
    keep = np.diff(edges) > 0
    edges = np.concatenate(([0.0], edges[1:][keep]))
    return BrakingPlan("time-optimal-zv", rig, state, state.travel_direction(rig.length), edges,
                       levels[keep][:, None])


def all_baselines(rig: Rig, state: EStopState) -> list[BrakingPlan]:
    """TORB, ZV, ZVD, EI and the time-optimal zero-vibration stop."""
    return [torb(rig, state)] + [shaped(n, rig, state) for n in SHAPERS] + [time_optimal_zv(rig, state)]

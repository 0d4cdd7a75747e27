"""The braking stage under a speed limit |u'| ≤ v_max and a rear limit u, x_p ≥ -R (issue 12; docs/limits.md).

Paper eq. 11 decelerates at full capacity until the payload's velocity is zero. With a speed limit the
trolley may not reverse faster than v_max, and with a rear limit neither trolley nor payload may pass R
behind the trolley's e-stop position. The braking of least payload excursion is then (travel frame,
u(0) = 0, u'(0) = v0 ≤ v_max):

- speed limit only: full deceleration until u' = -v_max, then hold u' = -v_max. Its velocity
  u'(τ) = max(v0 - aτ, -v_max) is the pointwise smallest of every admissible input, and
  x_p(t) = free(t) + ∫_0^t u'(τ) (1 - cos w(t - τ)) dτ has a non-negative kernel, so every admissible
  input has x_p(t) at least this profile's x_p(t) at every t: its farthest point X is a lower bound of
  the payload excursion of every stop (proof in docs/limits.md);
- with a rear limit: the same profile, arrested at full acceleration +a so that the trolley comes to
  rest exactly at -R (the last moment it can). Not proven least; tests compare it with an LP.

The switching times are closed form; t_d is the payload's farthest point under the profile (the first
zero of x_p' from cruise, a bracketed root of the closed-form response as in eq. 11). On a controller
cycle h the profile is sampled as one constant command per cycle whose velocity change over the cycle
equals the profile's (so |u'| ≤ v_max still holds), and the arrest aims at -R + a h² to leave room for
the sampling; X is then the sampled braking's own farthest point.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from cranebrake.rig import Rig

from .response import PiecewiseInput, PlantState

SEARCH_PER_PERIOD = 64  # grid points per swing period when bracketing the zeros of x_p'


def velocity_profile(rig: Rig, v0: float, rear: float | None) -> tuple[list[float], list[float]]:
    """Breaks and constant levels of u'' of the lowest-velocity braking from u' = v0 (travel frame,
    0 ≤ v0 ≤ v_max): -a until -v_max (then hold) or until the arrest at +a that stops the trolley at -rear.
    After the last break the command is 0 (hold -v_max, or stand at -rear)."""
    a, v_max = rig.a_max, rig.v_max
    if rear is None:
        return [0.0, (v0 + v_max) / a], [-a]
    # full deceleration then full acceleration to rest at -rear: peak reverse speed sqrt((v0² + 2 a R)/2)
    peak = math.sqrt(max(0.5 * (v0 * v0 + 2.0 * a * rear), 0.0))
    if v_max is None or peak <= v_max:
        t1 = (v0 + peak) / a
        return [0.0, t1, t1 + peak / a], [-a, a]
    t1 = (v0 + v_max) / a
    hold = max((0.5 * v0 * v0 / a + rear - v_max * v_max / a) / v_max, 0.0)
    return [0.0, t1, t1 + hold, t1 + hold + v_max / a], [-a, 0.0, a]


def sampled_profile(breaks, levels, v0: float, cycle: float, horizon: float):
    """The profile as one constant level per cycle of length `cycle` up to `horizon`: each level is the
    profile's velocity change over its cycle divided by the cycle (velocities agree at cycle ends)."""
    b = np.asarray(breaks, float)
    v_at = v0 + np.concatenate(([0.0], np.cumsum(np.asarray(levels) * np.diff(b))))
    cycles = max(1, int(math.ceil(horizon / cycle - 1e-9)))
    grid = np.arange(cycles + 1) * cycle
    v = np.interp(grid, b, v_at)  # constant after the last break: the command is 0 there
    return grid, np.diff(v) / cycle


def farthest_time(rig: Rig, response: PiecewiseInput, horizon: float) -> float:
    """Time of the largest max(u, x_p) among t = 0, the trolley's stop and the downward zeros of x_p'
    (the payload's local maxima) up to the first one after the trolley has stopped: from cruise that is
    the first zero of x_p', as in eq. 11. (Later maxima of a trolley arrested at -R are the free swing's,
    which the shaping stage is there to remove.)"""
    grid = np.linspace(0.0, horizon, int(math.ceil(horizon / rig.period * SEARCH_PER_PERIOD)) + 2)
    r = response.at(grid)
    candidates = [0.0]
    for i in np.nonzero((r.velocity[:-1] > 0.0) & (r.velocity[1:] <= 0.0))[0][:1]:
        candidates.append(_root(lambda t: response.at(t).velocity, grid[i], grid[i + 1], r.velocity[i + 1]))
    stopped = candidates[-1] if len(candidates) > 1 else 0.0
    for i in np.nonzero((r.payload_velocity[:-1] > 0.0) & (r.payload_velocity[1:] <= 0.0))[0]:
        candidates.append(_root(lambda t: response.at(t).payload_velocity, grid[i], grid[i + 1],
                                r.payload_velocity[i + 1]))
        if candidates[-1] >= stopped:
            break
    times = np.array(candidates)
    c = response.at(times)
    return float(times[int(np.argmax(np.maximum(c.position, c.payload_position)))])


def _root(f, lo: float, hi: float, f_hi: float) -> float:
    return hi if f_hi == 0.0 else brentq(f, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps)


def limited_braking(rig: Rig, start: PlantState, cycle: float | None):
    """The braking under the rig's v_max and rear limit from `start` (travel frame, u = 0).

    Returns (t_d, X, t_applied, breaks, levels): the farthest point's time and value, the applied braking
    duration (a whole number of cycles on a cycle grid, ≥ t_d) and the applied command on [0, t_applied]."""
    rear = rig.rear_limit
    if cycle and rear is not None:
        rear = rear - rig.a_max * cycle * cycle  # room for the sampling (see the module docstring)
    breaks, levels = velocity_profile(rig, start.v, rear)
    horizon = breaks[-1] + (abs(start.v) + rig.length * abs(start.z)) / rig.a_max + 2.0 * rig.period
    if cycle:
        breaks, levels = sampled_profile(breaks, levels, start.v, cycle, horizon)
    response = PiecewiseInput(breaks, np.asarray(levels, float)[:, None], rig.omega, rig.length, start)
    t_d = farthest_time(rig, response, horizon)
    at = response.at(t_d)
    limit = max(float(at.position), float(at.payload_position))
    t_applied = math.ceil(t_d / cycle - 1e-9) * cycle if cycle else t_d
    keep = [b for b in np.asarray(breaks, float).tolist() if b < t_applied]
    applied_levels = list(np.asarray(levels, float)[: len(keep)].tolist())
    applied_levels += [0.0] * (len(keep) - len(applied_levels))  # past the last break: the command is 0
    applied_breaks = keep + [t_applied]
    if t_applied == 0.0:
        applied_breaks, applied_levels = [0.0], []
    return t_d, limit, t_applied, applied_breaks, applied_levels

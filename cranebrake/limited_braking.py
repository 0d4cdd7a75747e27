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
the sampling; X is then the sampled braking's own farthest point. Computed by the C core
(cranebrake/core/cb_braking.c, through ctypes).
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from . import _core
from ._core import ENOSPACE, lib
from .braking import _call, c_rig, c_state, command_of
from .response import PiecewiseInput, PlantState
from .rig import Rig

SEARCH_PER_PERIOD = 64  # grid points per swing period when bracketing the zeros of x_p' (CB_SEARCH_PER_PERIOD)
_D, _I = ctypes.c_double, ctypes.c_int


def velocity_profile(rig: Rig, v0: float, rear: float | None) -> tuple[list[float], list[float]]:
    """Breaks and constant levels of u'' of the lowest-velocity braking from u' = v0 (travel frame,
    0 ≤ v0 ≤ v_max): -a until -v_max (then hold) or until the arrest at +a that stops the trolley at -rear.
    After the last break the command is 0 (hold -v_max, or stand at -rear)."""
    breaks, levels = (_D * 4)(), (_D * 3)()
    segments = lib.cb_velocity_profile(ctypes.byref(c_rig(rig)), float(v0), math.inf if rear is None else rear,
                                       breaks, levels)
    if segments == 0:
        raise ValueError("velocity_profile: the rig has neither v_max nor a rear limit (rear = None)")
    return breaks[:segments + 1], levels[:segments]


def sampled_profile(breaks, levels, v0: float, cycle: float, horizon: float):
    """The profile as one constant level per cycle of length `cycle` up to `horizon`: each level is the
    profile's velocity change over its cycle divided by the cycle (velocities agree at cycle ends)."""
    b, c, cycles = np.ascontiguousarray(breaks, dtype=float), np.ascontiguousarray(levels, dtype=float), _I()
    args = [len(c), b.ctypes.data, c.ctypes.data, float(v0), float(cycle), float(horizon), 0, None, None,
            ctypes.byref(cycles)]
    if lib.cb_sampled_profile(*args, None, 0) != ENOSPACE:  # (capacity 0 asks for the count of cycles)
        _call("cb_sampled_profile", *args)
    grid, sampled = np.empty(cycles.value + 1), np.empty(cycles.value)
    args[6:9] = cycles.value, grid.ctypes.data, sampled.ctypes.data
    _call("cb_sampled_profile", *args)
    return grid, sampled


def farthest_time(rig: Rig, response: PiecewiseInput, horizon: float) -> float:
    """Time of the largest max(u, x_p) among t = 0, the trolley's stop and the downward zeros of x_p'
    (the payload's local maxima) up to the first one after the trolley has stopped: from cruise that is
    the first zero of x_p', as in eq. 11. (Later maxima of a trolley arrested at -R are the free swing's,
    which the shaping stage is there to remove.)"""
    t = _D()
    _call("cb_farthest_time", response._ref, rig.period, float(horizon), ctypes.byref(t))
    return t.value


def limited_braking(rig: Rig, start: PlantState, cycle: float | None):
    """The braking under the rig's v_max and rear limit from `start` (travel frame, u = 0).

    Returns (t_d, X, t_applied, breaks, levels): the farthest point's time and value, the applied braking
    duration (a whole number of cycles on a cycle grid, ≥ t_d) and the applied command on [0, t_applied]."""
    r, s, h = c_rig(rig), c_state(start), float(cycle) if cycle else 0.0
    size = lib.cb_braking_work_size(ctypes.byref(r), ctypes.byref(s), h)
    work, stage = np.empty(max(size, 1)), _core.Stage()
    _call("cb_limited_braking", ctypes.byref(r), ctypes.byref(s), h, work.ctypes.data, size, ctypes.byref(stage))
    breaks, levels = command_of(stage, work)
    return stage.duration, stage.safety_limit, stage.duration_applied, breaks, levels

"""Extrema of a plan's exact response, found from the closed form (no re-simulation).

The payload position is sampled densely on every segment (at least 32 points per swing period) and every
local maximum is refined by safeguarded Newton on x_p' (x_p'' = g θ). The trolley position is exact at
the breaks and the roots of u'; accelerations and velocities are exact per polynomial segment (roots
in closed form up to degree 2, above that one bracketed root between consecutive roots of the derivative).
The searches run in the C core (cranebrake/core/cb_extrema.c, through ctypes).
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from . import _core
from ._core import ENOSPACE, lib
from .response import PiecewiseInput

POINTS_PER_PERIOD = 32  # (cb_extrema.h: CB_POINTS_PER_PERIOD)
PEAK_TOL = 1e-14  # m: a payload maximum is refined until it is exact to this (cb_extrema.h: CB_PEAK_TOL)
MAX_POLY = 33  # cb_extrema.h: CB_MAX_POLY, the most coefficients of a polynomial whose roots are searched
_WHICH = {"payload": 0, "trolley": 1}
_D, _I = ctypes.c_double, ctypes.c_int


def dense_times(breaks: np.ndarray, period: float, per_period: int = POINTS_PER_PERIOD) -> np.ndarray:
    """Every break plus uniformly spaced interior points, at least `per_period` per swing period."""
    b = np.ascontiguousarray(breaks, dtype=float)
    capacity = int((b[-1] - b[0]) * per_period / period) + len(b) + 1
    while True:
        times, count = np.empty(capacity), _I()
        args = (len(b) - 1, b.ctypes.data, float(period), per_period, capacity, times.ctypes.data,
                ctypes.addressof(count))
        status = lib.cb_dense_times(*args, None, 0)
        if status != ENOSPACE:
            break
        capacity = count.value
    _core.check(status, "cb_dense_times", lambda reason, size: lib.cb_dense_times(*args, reason, size))
    return times[:count.value]


def roots_inside(c, dur: float) -> list[float]:
    """Real roots in (0, dur) where Σ c_k τ^k changes sign: closed form up to degree 2; above, one
    bracketed root between consecutive roots of the derivative (where the polynomial is monotone)."""
    c = list(c)
    if len(c) > MAX_POLY:
        raise ValueError(f"roots_inside: {len(c)} coefficients, at most {MAX_POLY}")
    roots = (_D * max(1, len(c)))()
    return roots[:lib.cb_roots_inside((_D * max(1, len(c)))(*c), len(c), float(dur), roots)]


def max_position(response: PiecewiseInput, period: float, which: str) -> tuple[float, float]:
    """(max value, time) of the payload ('payload') or trolley ('trolley') position over the input.

    Trolley: exact, at the breaks and the real roots of u' inside each polynomial segment.
    Payload: on the dense grid, plus every bracket where x_p' turns from + to - refined by
    safeguarded Newton on x_p' (x_p'' = g θ)."""
    return position_peaks(response, period, which)[0]


def position_peaks(response: PiecewiseInput, period: float, which: str):
    """((max value, time), [(value, time) of every candidate maximum]) as `max_position` finds them: the
    trolley at its largest break and at every root of u'; the payload at its largest grid point and at every
    refined local maximum. The shaping LP's exchange adds every candidate beyond the limit at once."""
    capacity, best, count = 16, (_D * 2)(), _I()
    while True:
        candidates = (_D * (2 * capacity))()
        args = (response._ref, float(period), _WHICH[which], capacity, candidates, ctypes.addressof(count), best)
        status = lib.cb_position_peaks(*args, None, 0)
        if status != ENOSPACE:
            break
        capacity = count.value
    _core.check(status, "cb_position_peaks", lambda reason, size: lib.cb_position_peaks(*args, reason, size))
    values = candidates[:2 * count.value]
    return (best[0], best[1]), list(zip(values[::2], values[1::2]))


def peak_and_extrema_of_acceleration(response: PiecewiseInput) -> tuple[float, float, np.ndarray]:
    """(max |u''|, its time, the times of every local extremum of u'' inside segments), from one pass
    over the segments: the peak is at a break or at one of those extrema."""
    c = response._c
    best, inside, count = (_D * 2)(), (_D * max(1, c.segments * (c.order - 2)))(), _I()
    args = (response._ref, best, inside, ctypes.byref(count))
    _core.check(lib.cb_acceleration_extrema(*args, None, 0), "cb_acceleration_extrema",
                lambda reason, size: lib.cb_acceleration_extrema(*args, reason, size))
    return best[0], best[1], np.array(inside[:count.value])


def peak_acceleration(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u''|, time) over all segments, exact for polynomial segments (endpoints and critical points)."""
    return peak_and_extrema_of_acceleration(response)[:2]


def _velocity_extrema(response: PiecewiseInput):
    """(max |u'|, its time, min u', its time): at breaks and where u'' changes sign inside a segment."""
    out = (_D * 4)()
    _core.check(lib.cb_velocity_extrema(response._ref, out, None, 0), "cb_velocity_extrema",
                lambda reason, size: lib.cb_velocity_extrema(response._ref, out, reason, size))
    return out


def peak_speed(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'|, time) over the input: at breaks and where u'' changes sign inside a segment."""
    out = _velocity_extrema(response)
    return out[0], out[1]


def min_velocity(response: PiecewiseInput) -> tuple[float, float]:
    """(min u', time) over the input (the fastest reversal when negative)."""
    out = _velocity_extrema(response)
    return out[2], out[3]


def mirrored(response: PiecewiseInput) -> PiecewiseInput:
    """The same input and initial state with x mirrored: every position, velocity and swing negated."""
    s = response.initial
    return PiecewiseInput(response.breaks, -response.coefficients, response.omega, response.length,
                          type(s)(-s.u, -s.v, -s.z))


def min_position(response: PiecewiseInput, period: float, which: str) -> tuple[float, float]:
    """(min value, time) of the payload or trolley position over the input (max_position, mirrored)."""
    value, t = max_position(mirrored(response), period, which)
    return -value, t


def swing_low_after(response: PiecewiseInput) -> float:
    """Rearmost payload position of the free swing after the input ends (swing_peak_after, mirrored)."""
    return -swing_peak_after(mirrored(response))


def _polyval(c, tau: float) -> float:
    value = 0.0
    for coefficient in reversed(c):
        value = value * tau + coefficient
    return value


def _derivative(c):
    return [k * c[k] for k in range(1, len(c))]


def peak_jerk(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'''| inside segments (m/s³), max jump of u'' at a break (m/s²))."""
    C = response.coefficients
    b = response.breaks.tolist()
    polys = list(zip([e - s for s, e in zip(b[:-1], b[1:])], C.tolist()))
    ends = np.array([_polyval(c, dur) for dur, c in polys])
    starts = C[:, 0]
    jumps = np.abs(np.concatenate(([starts[0]], starts[1:] - ends[:-1], [ends[-1]])))
    inner = 0.0
    if C.shape[1] > 1:
        for dur, c in polys:
            d = _derivative(c)
            taus = [0.0, dur] + roots_inside(_derivative(d), dur)
            inner = max([inner] + [abs(_polyval(d, tau)) for tau in taus])
    return inner, float(np.max(jumps))


def residual_amplitude(response: PiecewiseInput) -> float:
    """Swing amplitude |z|/w (rad) left after the input ends."""
    return float(abs(response.z_at_breaks[-1]) / response.omega)


def swing_peak_after(response: PiecewiseInput) -> float:
    """Farthest payload position of the free swing after the input ends: u + L|z|/w (trolley at rest or
    drifting back); infinite when the trolley still moves forward."""
    end = response.end
    return float(end.u + response.length * abs(end.z) / response.omega) if end.v < 1e-9 else math.inf

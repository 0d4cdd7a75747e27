"""Extrema of a plan's exact response, found from the closed form (no re-simulation).

Positions are sampled densely on every segment (at least 32 points per swing period), every local
maximum is refined by Newton's method on its derivative (x_p'' = g θ, u'' is the command), and
accelerations and velocities are maximised exactly per polynomial segment.
"""
from __future__ import annotations

import math

import numpy as np

from .response import PiecewiseInput

POINTS_PER_PERIOD = 32


def dense_times(breaks: np.ndarray, period: float, per_period: int = POINTS_PER_PERIOD) -> np.ndarray:
    """Every break plus uniformly spaced interior points, at least `per_period` per swing period."""
    dur = np.diff(breaks)
    counts = np.maximum(1, np.ceil(dur / period * per_period).astype(int))
    seg = np.repeat(np.arange(len(dur)), counts)
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    frac = (np.arange(counts.sum()) - np.repeat(first, counts)) / np.repeat(counts, counts)
    return np.append(breaks[:-1][seg] + frac * dur[seg], breaks[-1])


def _refine(response: PiecewiseInput, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, which: str) -> np.ndarray:
    g = response.omega ** 2 * response.length
    for _ in range(6):
        r = response.at(t)
        if which == "payload":
            slope, curvature = r.payload_velocity, g * r.theta
        else:
            slope, curvature = r.velocity, r.acceleration
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(curvature < 0.0, slope / curvature, 0.0)
        t = np.clip(t - step, lo, hi)
    return t


def max_position(response: PiecewiseInput, period: float, which: str, extra=()) -> tuple[float, float]:
    """(max value, time) of the payload ('payload') or trolley ('trolley') position over the input.

    Trolley: exact, at the breaks and the real roots of u' inside each polynomial segment.
    Payload: on the dense grid, plus every bracket where x_p' turns from + to - (including a rising
    start or a falling end of the grid) refined by Newton's method on x_p' (x_p'' = g θ)."""
    if which == "trolley":
        times = np.concatenate((response.breaks, velocity_roots(response), np.asarray(extra, float)))
        x = response.at(times).position
        best = int(np.argmax(x))
        return float(x[best]), float(times[best])
    times = np.union1d(dense_times(response.breaks, period), np.asarray(extra, float))
    r = response.at(times)
    x, slope = r.payload_position, r.payload_velocity
    turn = np.nonzero((slope[:-1] > 0.0) & (slope[1:] <= 0.0))[0]
    refined = _refine(response, 0.5 * (times[turn] + times[turn + 1]), times[turn], times[turn + 1], which)
    x2 = response.at(refined).payload_position
    all_t = np.concatenate((times, refined))
    all_x = np.concatenate((x, x2))
    best = int(np.argmax(all_x))
    return float(all_x[best]), float(all_t[best])


def velocity_roots(response: PiecewiseInput) -> np.ndarray:
    """Times inside segments where the trolley velocity u' is zero (real roots of each segment's u')."""
    C = response.coefficients
    start, dur = response.breaks[:-1], np.diff(response.breaks)
    v0 = response.v_at_breaks[:-1]
    if C.shape[1] == 1:  # constant pieces: u' = v0 + c τ
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(C[:, 0] != 0.0, -v0 / C[:, 0], -1.0)
        inside = (tau > 0.0) & (tau < dur)
        return start[inside] + tau[inside]
    out = []
    for m in range(len(C)):
        k = np.arange(C.shape[1])
        poly = np.concatenate(((C[m] / (k + 1))[::-1], [v0[m]]))  # highest power first
        poly = np.trim_zeros(poly, "f")
        if len(poly) > 1:
            out += [start[m] + x.real for x in np.roots(poly) if abs(x.imag) < 1e-9 and 0.0 < x.real < dur[m]]
    return np.array(out)


def _segment_polys(response: PiecewiseInput):
    for m, coeffs in enumerate(response.coefficients):
        yield m, float(response.breaks[m + 1] - response.breaks[m]), np.trim_zeros(coeffs, "b")


def acceleration_extrema(response: PiecewiseInput) -> np.ndarray:
    """Times of every local extremum of u'' inside polynomial segments (roots of its derivative)."""
    times = []
    for m, dur, c in _segment_polys(response):
        if len(c) > 2:
            crit = np.roots(np.polyder(c[::-1]))
            times += [response.breaks[m] + x.real for x in crit if abs(x.imag) < 1e-12 and 0.0 < x.real < dur]
    return np.array(times)


def peak_acceleration(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u''|, time) over all segments, exact for polynomial segments (endpoints and critical points)."""
    C = response.coefficients
    if C.shape[1] == 1:
        m = int(np.argmax(np.abs(C[:, 0])))
        return float(abs(C[m, 0])), float(response.breaks[m])
    best = (0.0, float(response.breaks[0]))
    for m, dur, c in _segment_polys(response):
        if not len(c):
            continue
        taus = [0.0, dur]
        if len(c) > 2:
            crit = np.roots(np.polyder(c[::-1]))
            taus += [x.real for x in crit if abs(x.imag) < 1e-12 and 0.0 < x.real < dur]
        vals = np.abs(np.polyval(c[::-1], taus))
        i = int(np.argmax(vals))
        if vals[i] > best[0]:
            best = (float(vals[i]), float(response.breaks[m] + taus[i]))
    return best


def peak_speed(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'|, time) over the input: at breaks and where u'' changes sign inside a segment."""
    times = [response.breaks]
    for m, dur, c in _segment_polys(response):
        if len(c) > 1:
            roots = np.roots(c[::-1])
            inside = [x.real for x in roots if abs(x.imag) < 1e-12 and 0.0 < x.real < dur]
            times.append(response.breaks[m] + np.array(inside))
    times = np.concatenate(times)
    speed = np.abs(response.at(times).velocity)
    i = int(np.argmax(speed))
    return float(speed[i]), float(times[i])


def peak_jerk(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'''| inside segments (m/s³), max jump of u'' at a break (m/s²))."""
    C = response.coefficients
    ends = np.array([np.polyval(c[::-1], dur) for _, dur, c in _segment_polys(response)])
    starts = C[:, 0]
    jumps = np.abs(np.concatenate(([starts[0]], starts[1:] - ends[:-1], [ends[-1]])))
    inner = 0.0
    for _, dur, c in _segment_polys(response):
        if len(c) > 1:
            d = np.polyder(c[::-1])
            taus = [0.0, dur] + ([x.real for x in np.roots(np.polyder(d)) if abs(x.imag) < 1e-12
                                  and 0 < x.real < dur] if len(d) > 1 else [])
            inner = max(inner, float(np.max(np.abs(np.polyval(d, taus)))))
    return inner, float(np.max(jumps))


def residual_amplitude(response: PiecewiseInput) -> float:
    """Swing amplitude |z|/w (rad) left after the input ends."""
    return float(abs(response.z_at_breaks[-1]) / response.omega)


def swing_peak_after(response: PiecewiseInput) -> float:
    """Farthest payload position of the free swing after the input ends: u + L|z|/w (trolley at rest or
    drifting back); infinite when the trolley still moves forward."""
    end = response.end
    return float(end.u + response.length * abs(end.z) / response.omega) if end.v < 1e-9 else math.inf

"""Extrema of a plan's exact response, found from the closed form (no re-simulation).

The payload position is sampled densely on every segment (at least 32 points per swing period) and every
local maximum is refined by safeguarded Newton on x_p' (x_p'' = g θ). The trolley position is exact at
the breaks and the roots of u'; accelerations and velocities are exact per polynomial segment (roots
in closed form up to degree 2, above that one bracketed root between consecutive roots of the derivative).
"""
from __future__ import annotations

import math

import numpy as np

from .response import FEW_SEGMENTS, PiecewiseInput

POINTS_PER_PERIOD = 32
PEAK_TOL = 1e-14  # m: a payload maximum is refined until it is exact to this


def dense_times(breaks: np.ndarray, period: float, per_period: int = POINTS_PER_PERIOD) -> np.ndarray:
    """Every break plus uniformly spaced interior points, at least `per_period` per swing period."""
    dur = breaks[1:] - breaks[:-1]
    counts = np.maximum(1, np.ceil(dur * (per_period / period)).astype(int))
    if len(dur) <= FEW_SEGMENTS:  # few segments: plain Python is cheaper than the vectorised form below
        b, d = breaks.tolist(), dur.tolist()
        times = [b[m] + j * d[m] / n for m, n in enumerate(counts.tolist()) for j in range(n)]
        times.append(b[-1])
        return np.array(times)
    seg = np.repeat(np.arange(len(dur)), counts)
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    frac = (np.arange(counts.sum()) - np.repeat(first, counts)) / np.repeat(counts, counts)
    return np.append(breaks[:-1][seg] + frac * dur[seg], breaks[-1])


def _bracketed_root(f_and_slope, lo: float, hi: float, f_lo: float, f_hi: float, good_enough=None) -> float:
    """The root of f in [lo, hi], given f(lo) = `f_lo` and f(hi) = `f_hi` of opposite signs: safeguarded
    Newton from the secant point, bisecting whenever a step leaves the bracket, until the step is below
    rounding or `good_enough(f, slope)` says so."""
    t = lo + (hi - lo) * f_lo / (f_lo - f_hi) if f_lo != f_hi else 0.5 * (lo + hi)
    if not lo < t < hi:
        t = 0.5 * (lo + hi)
    for _ in range(100):
        f, slope = f_and_slope(t)
        if f == 0.0 or (good_enough is not None and good_enough(f, slope)):
            break
        if (f > 0.0) == (f_lo > 0.0):
            lo = t
        else:
            hi = t
        new = t - f / slope if slope != 0.0 else math.nan
        tol = 1e-15 * max(1.0, abs(t))
        if abs(new - t) <= tol and lo <= new <= hi:  # converged: the last Newton step is below rounding
            return new
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        t = new
        if hi - lo <= tol:
            break
    return t


def _payload_peak(response: PiecewiseInput, lo: float, hi: float, slope_lo: float, slope_hi: float):
    """(x_p, t) at the payload maximum inside [lo, hi], where x_p' falls from `slope_lo` > 0 to
    `slope_hi` ≤ 0: the root of x_p' (x_p'' = g θ), refined until a further Newton step would raise x_p by
    less than PEAK_TOL (near a multiple root, e.g. the payload coming to rest, t converges only linearly
    while x_p is already exact)."""
    g = response.omega ** 2 * response.length

    def slope_and_curvature(t):
        r = response.at(t)
        return r.payload_velocity, g * r.theta

    def good_enough(slope, curvature):  # the gain of one more step, ≈ slope² / (2 |x_p''|)
        return slope * slope <= 2.0 * PEAK_TOL * abs(curvature)

    t = _bracketed_root(slope_and_curvature, lo, hi, slope_lo, slope_hi, good_enough)
    return response.at(t).payload_position, t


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
    if which == "trolley":
        best = int(np.argmax(response.u_at_breaks))
        x, t = float(response.u_at_breaks[best]), float(response.breaks[best])
        candidates = [(x, t)]
        for root in velocity_roots(response).tolist():
            value = response.at(root).position
            candidates.append((value, root))
            if value > x:
                x, t = value, root
        return (x, t), candidates
    times = dense_times(response.breaks, period)
    r = response.at(times)
    best = int(np.argmax(r.payload_position))
    x, t = float(r.payload_position[best]), float(times[best])
    candidates = [(x, t)]
    slope = r.payload_velocity
    for i in np.nonzero((slope[:-1] > 0.0) & (slope[1:] <= 0.0))[0]:
        xi, ti = _payload_peak(response, *times[i:i + 2].tolist(), *slope[i:i + 2].tolist())
        candidates.append((xi, ti))
        if xi > x:
            x, t = xi, ti
    return (x, t), candidates


def _roots_inside(c, dur: float) -> list[float]:
    """Real roots in (0, dur) where Σ c_k τ^k changes sign: closed form up to degree 2; above, one
    bracketed root between consecutive roots of the derivative (where the polynomial is monotone)."""
    c = list(c)
    while c and c[-1] == 0.0:
        c.pop()
    if len(c) <= 1:
        return []
    if len(c) == 2:
        roots = [-c[0] / c[1]]
    elif len(c) == 3:
        disc = c[1] * c[1] - 4.0 * c[2] * c[0]
        if disc < 0.0:
            return []
        q = -0.5 * (c[1] + math.copysign(math.sqrt(disc), c[1]))  # no cancellation
        roots = sorted([q / c[2]] + ([c[0] / q] if q != 0.0 else []))
    else:
        d = _derivative(c)
        knots = [0.0] + _roots_inside(d, dur) + [dur]
        roots = []
        for lo, hi in zip(knots[:-1], knots[1:]):
            f_lo, f_hi = _polyval(c, lo), _polyval(c, hi)
            if f_lo * f_hi < 0.0:
                roots.append(_bracketed_root(lambda t: (_polyval(c, t), _polyval(d, t)), lo, hi, f_lo, f_hi))
            elif f_hi == 0.0 and hi < dur:
                roots.append(hi)
    return [x for x in roots if 0.0 < x < dur]


def _derivative(c):
    return [k * c[k] for k in range(1, len(c))]


def velocity_roots(response: PiecewiseInput) -> np.ndarray:
    """Times inside segments where the trolley velocity u' is zero (real roots of each segment's u')."""
    C = response.coefficients
    start, dur = response.breaks[:-1], response.breaks[1:] - response.breaks[:-1]
    v0 = response.v_at_breaks[:-1]
    if C.shape[1] == 1:  # constant pieces: u' = v0 + c τ
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(C[:, 0] != 0.0, -v0 / C[:, 0], -1.0)
        inside = (tau > 0.0) & (tau < dur)
        return start[inside] + tau[inside]
    out = []
    for m, (s, d, v, c) in enumerate(zip(start.tolist(), dur.tolist(), v0.tolist(), C.tolist())):
        out += [s + x for x in _roots_inside([v] + [ck / (k + 1) for k, ck in enumerate(c)], d)]
    return np.array(out)


def _segment_polys(response: PiecewiseInput):
    """(start, duration, coefficients low→high) of every segment, as Python floats."""
    b = response.breaks.tolist()
    return zip(b[:-1], [e - s for s, e in zip(b[:-1], b[1:])], response.coefficients.tolist())


def peak_and_extrema_of_acceleration(response: PiecewiseInput) -> tuple[float, float, np.ndarray]:
    """(max |u''|, its time, the times of every local extremum of u'' inside segments), from one pass
    over the segments: the peak is at a break or at one of those extrema."""
    C = response.coefficients
    if C.shape[1] == 1:
        m = int(np.argmax(np.abs(C[:, 0])))
        return float(abs(C[m, 0])), float(response.breaks[m]), np.zeros(0)
    best, inside = (0.0, float(response.breaks[0])), []
    for s, dur, c in _segment_polys(response):
        roots = _roots_inside(_derivative(c), dur) if len(c) > 2 else []
        inside += [s + x for x in roots]
        for tau in [0.0, dur] + roots:
            value = abs(_polyval(c, tau))
            if value > best[0]:
                best = (value, s + tau)
    return best[0], best[1], np.array(inside)


def _polyval(c, tau: float) -> float:
    value = 0.0
    for coefficient in reversed(c):
        value = value * tau + coefficient
    return value


def peak_acceleration(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u''|, time) over all segments, exact for polynomial segments (endpoints and critical points)."""
    return peak_and_extrema_of_acceleration(response)[:2]


def _velocity_extremum_times(response: PiecewiseInput) -> np.ndarray:
    """Where u' can have an extremum: the breaks and where u'' changes sign inside a segment."""
    times = response.breaks
    if response.coefficients.shape[1] > 1:
        inside = [s + x for s, dur, c in _segment_polys(response) for x in _roots_inside(c, dur)]
        times = np.concatenate((times, inside))
    return times


def peak_speed(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'|, time) over the input: at breaks and where u'' changes sign inside a segment."""
    times = _velocity_extremum_times(response)
    speed = np.abs(response.at(times).velocity)
    i = int(np.argmax(speed))
    return float(speed[i]), float(times[i])


def min_velocity(response: PiecewiseInput) -> tuple[float, float]:
    """(min u', time) over the input (the fastest reversal when negative)."""
    times = _velocity_extremum_times(response)
    velocity = response.at(times).velocity
    i = int(np.argmin(velocity))
    return float(velocity[i]), float(times[i])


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


def peak_jerk(response: PiecewiseInput) -> tuple[float, float]:
    """(max |u'''| inside segments (m/s³), max jump of u'' at a break (m/s²))."""
    C = response.coefficients
    ends = np.array([_polyval(c, dur) for _, dur, c in _segment_polys(response)])
    starts = C[:, 0]
    jumps = np.abs(np.concatenate(([starts[0]], starts[1:] - ends[:-1], [ends[-1]])))
    inner = 0.0
    if C.shape[1] > 1:
        for _, dur, c in _segment_polys(response):
            d = _derivative(c)
            taus = [0.0, dur] + _roots_inside(_derivative(d), dur)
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

"""Independent verification: integrate the plant ODE (method.md §1) under a plan's command.

Shares no formula with the planner: the command is read only from the plan's segment table
(`start`, `end`, `coefficients` with u''(t) = Σ c_k (t - start)^k), and the plant is integrated with
scipy's `solve_ivp` (DOP853), segment by segment so that no step straddles a discontinuity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class Trajectory:
    """ODE solution on a time grid: t, trolley u, u', swing θ, θ', payload x_p (m), all SI."""

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    x_payload: np.ndarray
    acceleration: np.ndarray

    def swing_amplitude(self, length: float, gravity: float) -> float:
        """Amplitude (rad) of the free swing left at the last sample."""
        w = math.sqrt(gravity / length)
        return float(math.hypot(self.theta[-1], self.dtheta[-1] / w))


def _rhs(length: float, gravity: float, nonlinear: bool, accel):
    def linear(t, y):
        a = accel(t)
        return [y[1], a, y[3], a / length - gravity / length * y[2]]

    def exact(t, y):
        a = accel(t)
        return [y[1], a, y[3], (a * math.cos(y[2]) - gravity * math.sin(y[2])) / length]

    return exact if nonlinear else linear


def simulate(segments, length: float, gravity: float = 9.81, speed: float = 0.0, angle: float = 0.0,
             rate: float = 0.0, t_end: float | None = None, dt: float = 1e-4, nonlinear: bool = False,
             rtol: float = 1e-12, atol: float = 1e-13) -> Trajectory:
    """Integrate the plant from (u=0, u'=speed, θ=angle, θ'=rate) under `segments`, sampled every `dt`.

    `segments` is a sequence of dicts or objects with start, end, coefficients. After the last segment
    the command is zero until `t_end` (default: the end of the last segment).
    """
    segs = [(float(_get(s, "start")), float(_get(s, "end")), np.asarray(_get(s, "coefficients"), float))
            for s in segments]
    last = segs[-1][1] if segs else 0.0
    t_end = last if t_end is None else max(float(t_end), 0.0)
    if t_end > last:
        segs.append((last, t_end, np.zeros(1)))
    y = np.array([0.0, speed, angle, rate])
    grid = np.arange(0.0, t_end, dt)
    grid = np.append(grid[grid < t_end - 1e-12], t_end)
    out = np.empty((len(grid), 4))
    acc = np.zeros(len(grid))
    filled = 0
    for start, end, coeffs in segs:
        if end <= start:
            continue
        poly = coeffs[::-1]
        accel = (lambda t, p=poly, s0=start: float(np.polyval(p, t - s0)))
        sel = (grid >= start) & ((grid < end) | ((end == t_end) & (grid <= end)))
        points = grid[sel]
        t_eval = np.append(points[points < end], end)
        sol = solve_ivp(_rhs(length, gravity, nonlinear, accel), (start, end), y, method="DOP853",
                        t_eval=t_eval, rtol=rtol, atol=atol)
        states = sol.y.T
        if len(points):
            out[filled:filled + len(points)] = states[: len(points)] if points[-1] < end else states
            acc[filled:filled + len(points)] = np.polyval(poly, points - start)
            filled += len(points)
        y = states[-1]
    out = out[:filled]
    grid = grid[:filled]
    theta = out[:, 2]
    lever = np.sin(theta) if nonlinear else theta
    return Trajectory(grid, out[:, 0], out[:, 1], theta, out[:, 3], out[:, 0] - length * lever, acc[:filled])


def final_state(segments, length: float, gravity: float = 9.81, speed: float = 0.0, angle: float = 0.0,
                rate: float = 0.0, nonlinear: bool = False) -> np.ndarray:
    """(u, u', θ, θ') at the end of the last segment, integrated with tight tolerances."""
    y = np.array([0.0, speed, angle, rate])
    for s in segments:
        start, end = float(_get(s, "start")), float(_get(s, "end"))
        if end <= start:
            continue
        poly = np.asarray(_get(s, "coefficients"), float)[::-1]
        accel = (lambda t, p=poly, s0=start: float(np.polyval(p, t - s0)))
        sol = solve_ivp(_rhs(length, gravity, nonlinear, accel), (start, end), y, method="DOP853",
                        rtol=1e-13, atol=1e-15)
        y = sol.y[:, -1]
    return y


def _get(segment, key):
    return segment[key] if isinstance(segment, dict) else getattr(segment, key)

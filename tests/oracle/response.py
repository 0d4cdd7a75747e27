"""Exact response of the linear plant (eq. 1) to a piecewise-polynomial trolley acceleration.

The input is given by break times b_0 < ... < b_M and, on [b_m, b_{m+1}),
u''(t) = Σ_k C[m, k] (t - b_m)^k. With the complex swing state z = θ' + i w θ (method.md §1):

    v(τ) = v + Σ_k C_k τ^{k+1}/(k+1)
    u(τ) = u + v τ + Σ_k C_k τ^{k+2}/((k+1)(k+2))
    z(τ) = e^{iwτ} (z + (1/L) Σ_k C_k I_k(τ)),   I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ

Everything is linear in C and in the initial state, and vectorised over segments and query times.
After the last break the input is zero (free motion). A single query time (a float) is evaluated
with the same formulas in plain Python arithmetic, which is ~20x cheaper than numpy for one point
(root refinement calls it in a loop).
"""
from __future__ import annotations

import bisect
import cmath
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


def swing_moments(order: int, omega: float, tau: np.ndarray) -> np.ndarray:
    """I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ for k = 0..order-1; shape (broadcast of omega, tau).shape + (order,)."""
    tau = np.asarray(tau, dtype=float)
    x = omega * tau
    sin_x = np.sin(x)
    # I_0 = (1 - e^{-ix})/(iw), written without cancellation: 1 - e^{-ix} = 2 sin²(x/2) + i sin x
    half = np.sin(0.5 * x)
    first = (sin_x - 2j * half * half) / omega
    if order == 1:
        return first[..., None]
    out = np.empty(x.shape + (order,), dtype=complex)
    out[..., 0] = first
    rot = np.cos(x) - 1j * sin_x
    power = tau
    for k in range(1, order):
        out[..., k] = (k * out[..., k - 1] - power * rot) * (-1j / omega)
        power = power * tau
    return out


FEW_SEGMENTS = 16  # up to this many segments the break states are propagated in plain Python


@dataclass(frozen=True)
class PlantState:
    """Trolley position u (m), velocity v (m/s) and complex swing state z = θ' + i w θ (rad/s)."""

    u: float = 0.0
    v: float = 0.0
    z: complex = 0j

    @classmethod
    def at_estop(cls, state, omega: float) -> "PlantState":
        """The plant state of an e-stop state (:class:`cranebrake.rig.EStopState`: speed, swing angle θ,
        rate θ') with the trolley at u = 0: v = speed, z = θ' + i ω θ. The one conversion between them."""
        return cls(0.0, state.speed, complex(state.rate, omega * state.angle))


@dataclass(frozen=True)
class Response:
    """Sampled response: acceleration, trolley velocity/position, swing angle/rate, payload position/velocity."""

    acceleration: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    payload_position: np.ndarray
    payload_velocity: np.ndarray


class PiecewiseInput:
    """A piecewise-polynomial u'' with its exact linear-plant response from a given initial state."""

    def __init__(self, breaks, coefficients, omega: float, length: float, initial: PlantState = PlantState()):
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.atleast_2d(np.asarray(coefficients, dtype=float))
        if self.coefficients.shape[0] != len(self.breaks) - 1:
            raise ValueError("need one coefficient row per segment")
        self.omega = float(omega)
        self.length = float(length)
        self.initial = initial
        order = self.coefficients.shape[1]
        k = np.arange(order)
        self._velocity_weights = 1.0 / (k + 1)           # τ^{k+1}/(k+1) = τ · τ^k · weight
        self._position_weights = 1.0 / ((k + 1) * (k + 2))
        # one zero row for the free motion after the last break
        self._padded = np.concatenate((self.coefficients, np.zeros((1, order))))
        self._propagate()

    def _powers(self, tau: np.ndarray) -> np.ndarray:
        """τ^k for k = 0..K-1: shape tau.shape + (K,)."""
        return tau[..., None] ** np.arange(self.coefficients.shape[1])

    def _propagate(self) -> None:
        """States at every break: segment by segment (`evolve`) for a few segments, else by cumulative
        sums in the frame rotating with e^{iwt} (numpy)."""
        w, L, C = self.omega, self.length, self.coefficients
        if len(C) <= FEW_SEGMENTS:
            u, v, z = [self.initial.u], [self.initial.v], [complex(self.initial.z)]
            b = self.breaks.tolist()
            for m, c in enumerate(C.tolist()):
                _, v_end, u_end, z_end = evolve(w, L, u[-1], v[-1], z[-1], c, b[m + 1] - b[m])
                u.append(u_end), v.append(v_end), z.append(z_end)
            self.u_at_breaks, self.v_at_breaks, self.z_at_breaks = np.array(u), np.array(v), np.array(z)
            return
        start = self.breaks[:-1]
        dur = self.breaks[1:] - start
        weighted = C * self._powers(dur)
        dv = dur * (weighted @ self._velocity_weights)
        v = np.empty(len(self.breaks))
        v[0] = self.initial.v
        np.cumsum(dv, out=v[1:])
        v[1:] += self.initial.v
        du = v[:-1] * dur + dur * dur * (weighted @ self._position_weights)
        u = np.empty(len(self.breaks))
        u[0] = self.initial.u
        np.cumsum(du, out=u[1:])
        u[1:] += self.initial.u
        # ζ = z e^{-iwt} only changes by the input's moment over each segment
        moments = (C * swing_moments(C.shape[1], w, dur)).sum(axis=1) * np.exp(-1j * w * start) / L
        zeta = np.empty(len(self.breaks), dtype=complex)
        zeta[0] = self.initial.z * np.exp(-1j * w * self.breaks[0])
        np.cumsum(moments, out=zeta[1:])
        zeta[1:] += zeta[0]
        self.u_at_breaks, self.v_at_breaks = u, v
        self.z_at_breaks = zeta * np.exp(1j * w * self.breaks)

    @property
    def end(self) -> PlantState:
        return PlantState(float(self.u_at_breaks[-1]), float(self.v_at_breaks[-1]), complex(self.z_at_breaks[-1]))

    def input_moment(self) -> complex:
        """∫ u''(t) e^{-iw(t - b_0)} dt over the whole input (the left side of method.md §3)."""
        return (self.z_at_breaks[-1] * np.exp(-1j * self.omega * (self.breaks[-1] - self.breaks[0]))
                - self.initial.z) * self.length

    def at(self, times) -> Response:
        """The exact response at `times` (s, absolute); times before b_0 are clamped to b_0.

        A float gives a Response of floats; anything else a Response of arrays of its shape."""
        if isinstance(times, (float, int)):
            return self._at_scalar(float(times))
        w, L, b = self.omega, self.length, self.breaks
        t = np.maximum(np.asarray(times, dtype=float), b[0])
        # segment index (t ≥ b_0, so 0 ≤ m ≤ M); index M is the free motion after the last break
        m = b.searchsorted(t, side="right") - 1
        tau = t - b[m]
        coeff = self._padded[m]
        v0 = self.v_at_breaks[m]
        if coeff.shape[-1] == 1:  # constant pieces
            acc = coeff[..., 0]
            vel = v0 + acc * tau
            pos = self.u_at_breaks[m] + (v0 + 0.5 * acc * tau) * tau
            moment = acc * swing_moments(1, w, tau)[..., 0]
        else:
            weighted = coeff * self._powers(tau)
            acc = weighted.sum(axis=-1)
            vel = v0 + tau * (weighted @ self._velocity_weights)
            pos = self.u_at_breaks[m] + (v0 + tau * (weighted @ self._position_weights)) * tau
            moment = (coeff * swing_moments(coeff.shape[-1], w, tau)).sum(axis=-1)
        z = np.exp(1j * w * tau) * (self.z_at_breaks[m] + moment / L)
        theta = z.imag / w
        dtheta = z.real
        return Response(acc, vel, pos, theta, dtheta, pos - L * theta, vel - L * dtheta)

    def acceleration_at(self, t: float) -> float:
        """u''(t) at one time (Horner on plain floats; 0 after the last break): a controller's replay."""
        breaks, coefficients = self._tables[:2]
        t = max(t, breaks[0])
        m = bisect.bisect_right(breaks, t) - 1
        tau = t - breaks[m]
        value = 0.0
        for c in reversed(coefficients[m]):
            value = value * tau + c
        return value

    @cached_property
    def _tables(self):
        """Breaks, padded coefficients and break states as Python lists, for the one-time queries."""
        return (self.breaks.tolist(), self._padded.tolist(), self.u_at_breaks.tolist(),
                self.v_at_breaks.tolist(), self.z_at_breaks.tolist())

    def _at_scalar(self, t: float) -> Response:
        """`at` for one time, in plain floats (the same closed form as the array path)."""
        w, L = self.omega, self.length
        breaks, coefficients, u, v, z = self._tables
        t = max(t, breaks[0])
        m = bisect.bisect_right(breaks, t) - 1
        acc, vel, pos, zt = evolve(w, L, u[m], v[m], z[m], coefficients[m], t - breaks[m])
        theta = zt.imag / w
        return Response(acc, vel, pos, theta, zt.real, pos - L * theta, vel - L * zt.real)


def evolve(w: float, L: float, u: float, v: float, z: complex, c, tau: float):
    """(u'', u', u, z) after τ on one segment with u'' = Σ_k c_k σ^k, from (u, u', z) — the module's
    closed form for one time, in plain Python floats."""
    x = w * tau
    sin_x, half = math.sin(x), math.sin(0.5 * x)
    moment_k = (sin_x - 2j * half * half) / w  # I_0
    rot = complex(math.cos(x), -sin_x)          # e^{-ix}
    acc = vel = pos = 0.0
    moment = 0j
    power = 1.0                                 # τ^k
    for k, ck in enumerate(c):
        if k:
            moment_k = (k * moment_k - power * rot) * (-1j / w)
        acc += ck * power
        vel += ck * power * tau / (k + 1)
        pos += ck * power * tau * tau / ((k + 1) * (k + 2))
        moment += ck * moment_k
        power *= tau
    return acc, v + vel, u + v * tau + pos, cmath.exp(1j * x) * (z + moment / L)


def unit_responses(breaks: np.ndarray, order: int, omega: float, length: float, times: np.ndarray):
    """(u', u, θ) at `times` from rest under each unit coefficient C[m, k] = 1 alone: three arrays of
    shape (len(times), M, order). The response to any C from rest is their contraction with C
    (superposition), so a basis's limit rows need no PiecewiseInput per basis function. With
    τ = clip(t - b_m, 0, b_{m+1} - b_m): u' = τ^{k+1}/(k+1), u = τ^{k+2}/((k+1)(k+2)) + u'(t - b_m - τ),
    z = e^{iw(t - b_m)} I_k(τ)/L (the module's closed form, free motion after the segment)."""
    t = np.asarray(times, float)[:, None]
    start, dur = breaks[:-1][None, :], (breaks[1:] - breaks[:-1])[None, :]
    since = np.maximum(t - start, 0.0)
    tau = np.minimum(since, dur)
    k = np.arange(order)
    power = tau[..., None] ** (k + 1)
    velocity = power / (k + 1)
    position = power * tau[..., None] / ((k + 1) * (k + 2)) + velocity * (since - tau)[..., None]
    z = np.exp(1j * omega * since)[..., None] * swing_moments(order, omega, tau) / length
    return velocity, position, z.imag / omega

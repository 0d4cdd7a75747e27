"""Exact response of the linear plant (eq. 1) to a piecewise-polynomial trolley acceleration.

The input is given by break times b_0 < ... < b_M and, on [b_m, b_{m+1}),
u''(t) = Σ_k C[m, k] (t - b_m)^k. With the complex swing state z = θ' + i w θ (method.md §1):

    v(τ) = v + Σ_k C_k τ^{k+1}/(k+1)
    u(τ) = u + v τ + Σ_k C_k τ^{k+2}/((k+1)(k+2))
    z(τ) = e^{iwτ} (z + (1/L) Σ_k C_k I_k(τ)),   I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ

After the last break the input is zero (free motion). The states at the breaks are propagated segment by
segment. The closed form is evaluated by the C core (cranebrake/core/cb_response.c, through ctypes).
"""
from __future__ import annotations

import bisect
import ctypes
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _core
from ._core import lib

_D = ctypes.c_double
_DOUBLE = 8  # bytes


def swing_moments(order: int, omega, tau) -> np.ndarray:
    """I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ for k = 0..order-1; shape (broadcast of omega, tau).shape + (order,)."""
    w, t = np.broadcast_arrays(np.asarray(omega, dtype=float), np.asarray(tau, dtype=float))
    out = np.empty(w.shape + (order,), dtype=complex)
    w, t = np.ascontiguousarray(w), np.ascontiguousarray(t)
    args = (order, w.size, w.ctypes.data, t.ctypes.data, out.ctypes.data)
    _core.check(lib.cb_swing_moments(*args, None, 0), "cb_swing_moments",
                lambda reason, size: lib.cb_swing_moments(*args, reason, size))
    return out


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
        breaks = np.asarray(breaks, dtype=float)
        coefficients = np.atleast_2d(np.asarray(coefficients, dtype=float))
        if coefficients.shape[0] != len(breaks) - 1:
            raise ValueError("need one coefficient row per segment")
        self.omega = float(omega)
        self.length = float(length)
        self.initial = initial
        segments, order = coefficients.shape
        n = segments + 1
        at = n + segments * order  # one block: breaks, coefficients, then u, v, z (re, im) at the breaks
        block = np.empty(at + 4 * n)
        block[:n], block[n:at] = breaks, coefficients.ravel()
        block[at], block[at + n], block[at + 2 * n], block[at + 2 * n + 1] = (
            initial.u, initial.v, complex(initial.z).real, complex(initial.z).imag)
        self.breaks, self.coefficients = block[:n], block[n:at].reshape(segments, order)
        self.u_at_breaks, self.v_at_breaks = block[at:at + n], block[at + n:at + 2 * n]
        self.z_at_breaks = block[at + 2 * n:].view(complex)
        self._block = block
        base = block.ctypes.data
        self._c = _core.Response(segments, order, self.omega, self.length, base, base + _DOUBLE * n,
                                 base + _DOUBLE * at, base + _DOUBLE * (at + n), base + _DOUBLE * (at + 2 * n))
        self._ref = ctypes.byref(self._c)
        _core.check(lib.cb_response_propagate(self._ref, None, 0), "cb_response_propagate",
                    lambda reason, size: lib.cb_response_propagate(self._ref, reason, size))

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
            out = (_D * _core.RESPONSE_FIELDS)()
            lib.cb_response_at_one(self._ref, float(times), out)
            return Response(*out)
        t = np.ascontiguousarray(times, dtype=float)
        out = np.empty((_core.RESPONSE_FIELDS,) + t.shape)
        args = (self._ref, t.size, t.ctypes.data, out.ctypes.data)
        _core.check(lib.cb_response_at(*args, None, 0), "cb_response_at",
                    lambda reason, size: lib.cb_response_at(*args, reason, size))
        return Response(*out)

    def acceleration_at(self, t: float) -> float:
        """u''(t) at one time (Horner on plain floats; 0 after the last break): a controller's replay."""
        breaks, coefficients = self._tables
        t = max(t, breaks[0])
        m = bisect.bisect_right(breaks, t) - 1
        if m >= len(coefficients):
            return 0.0
        tau = t - breaks[m]
        value = 0.0
        for c in reversed(coefficients[m]):
            value = value * tau + c
        return value

    @cached_property
    def _tables(self):
        """Breaks and coefficients as Python lists, for the one-time queries."""
        return self.breaks.tolist(), self.coefficients.tolist()


def evolve(w: float, L: float, u: float, v: float, z: complex, c, tau: float):
    """(u'', u', u, z) after τ on one segment with u'' = Σ_k c_k σ^k, from (u, u', z): the module's closed
    form for one time."""
    c = list(c)
    out = (_D * 5)()
    z = complex(z)
    lib.cb_evolve(w, L, u, v, (_D * 2)(z.real, z.imag), (_D * max(1, len(c)))(*c), len(c), tau, out)
    return out[0], out[1], out[2], complex(out[3], out[4])


def unit_responses(breaks: np.ndarray, order: int, omega: float, length: float, times: np.ndarray):
    """(u', u, θ) at `times` from rest under each unit coefficient C[m, k] = 1 alone: three arrays of
    shape (len(times), M, order). The response to any C from rest is their contraction with C
    (superposition), so a basis's limit rows need no PiecewiseInput per basis function. With
    τ = clip(t - b_m, 0, b_{m+1} - b_m): u' = τ^{k+1}/(k+1), u = τ^{k+2}/((k+1)(k+2)) + u'(t - b_m - τ),
    z = e^{iw(t - b_m)} I_k(τ)/L (the module's closed form, free motion after the segment)."""
    b, t = np.ascontiguousarray(breaks, dtype=float), np.ascontiguousarray(times, dtype=float).ravel()
    out = np.empty((3, len(t), len(b) - 1, order))
    base, size = out.ctypes.data, out[0].nbytes
    args = (len(b) - 1, order, b.ctypes.data, float(omega), float(length), len(t), t.ctypes.data, base,
            base + size, base + 2 * size)
    _core.check(lib.cb_unit_responses(*args, None, 0), "cb_unit_responses",
                lambda reason, size: lib.cb_unit_responses(*args, reason, size))
    return out[0], out[1], out[2]

"""Exact response of the linear plant (eq. 1) to a piecewise-polynomial trolley acceleration.

The input is given by break times b_0 < ... < b_M and, on [b_m, b_{m+1}),
u''(t) = Σ_k C[m, k] (t - b_m)^k. With the complex swing state z = θ' + i w θ (method.md §1):

    v(τ) = v + Σ_k C_k τ^{k+1}/(k+1)
    u(τ) = u + v τ + Σ_k C_k τ^{k+2}/((k+1)(k+2))
    z(τ) = e^{iwτ} (z + (1/L) Σ_k C_k I_k(τ)),   I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ

Everything is linear in C and in the initial state, and vectorised over segments and query times.
After the last break the input is zero (free motion).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def swing_moments(order: int, omega: float, tau: np.ndarray) -> np.ndarray:
    """I_k(τ) = ∫_0^τ σ^k e^{-iwσ} dσ for k = 0..order-1; shape tau.shape + (order,)."""
    tau = np.asarray(tau, dtype=float)
    x = omega * tau
    rot = np.exp(-1j * x)
    out = np.empty(tau.shape + (order,), dtype=complex)
    # I_0 = (1 - e^{-ix})/(iw), written without cancellation: 1 - e^{-ix} = 2 sin²(x/2) + i sin x
    out[..., 0] = (2.0 * np.sin(0.5 * x) ** 2 + 1j * np.sin(x)) / (1j * omega)
    power = np.ones_like(tau)
    for k in range(1, order):
        power = power * tau
        out[..., k] = (k * out[..., k - 1] - power * rot) / (1j * omega)
    return out


def _powers_integrals(order: int, tau: np.ndarray):
    """Σ-weights for velocity and position: τ^{k+1}/(k+1) and τ^{k+2}/((k+1)(k+2))."""
    k = np.arange(order)
    tau = np.asarray(tau, dtype=float)[..., None]
    vel = tau ** (k + 1) / (k + 1)
    pos = tau ** (k + 2) / ((k + 1) * (k + 2))
    return vel, pos


@dataclass(frozen=True)
class PlantState:
    """Trolley position u (m), velocity v (m/s) and complex swing state z = θ' + i w θ (rad/s)."""

    u: float = 0.0
    v: float = 0.0
    z: complex = 0j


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
        self._propagate()

    def _propagate(self) -> None:
        """States at every break, by cumulative sums in the frame rotating with e^{iwt}."""
        w, L, C = self.omega, self.length, self.coefficients
        start = self.breaks[:-1]
        dur = np.diff(self.breaks)
        order = C.shape[1]
        vel_w, pos_w = _powers_integrals(order, dur)
        dv = np.sum(C * vel_w, axis=1)
        v = self.initial.v + np.concatenate(([0.0], np.cumsum(dv)))
        du = v[:-1] * dur + np.sum(C * pos_w, axis=1)
        u = self.initial.u + np.concatenate(([0.0], np.cumsum(du)))
        # ζ = z e^{-iwt} only changes by the input's moment over each segment
        moments = np.sum(C * swing_moments(order, w, dur), axis=1) * np.exp(-1j * w * start) / L
        t0 = self.breaks[0]
        zeta = self.initial.z * np.exp(-1j * w * t0) + np.concatenate(([0j], np.cumsum(moments)))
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
        """The exact response at `times` (s, absolute); times before b_0 are clamped to b_0."""
        w, L, C, b = self.omega, self.length, self.coefficients, self.breaks
        t = np.clip(np.asarray(times, dtype=float), b[0], None)
        # segment index; index M is the free motion after the last break (zero input)
        m = np.clip(np.searchsorted(b, t, side="right") - 1, 0, len(b) - 1)
        tau = t - b[m]
        coeff = np.vstack((C, np.zeros((1, C.shape[1]))))[m]
        order = C.shape[1]
        k = np.arange(order)
        vel_w, pos_w = _powers_integrals(order, tau)
        acc = np.sum(coeff * np.where(k == 0, 1.0, tau[..., None] ** k), axis=-1)
        vel = self.v_at_breaks[m] + np.sum(coeff * vel_w, axis=-1)
        pos = self.u_at_breaks[m] + self.v_at_breaks[m] * tau + np.sum(coeff * pos_w, axis=-1)
        moment = np.sum(coeff * swing_moments(order, w, tau), axis=-1)
        z = np.exp(1j * w * tau) * (self.z_at_breaks[m] + moment / L)
        theta = z.imag / w
        dtheta = z.real
        return Response(acc, vel, pos, theta, dtheta, pos - L * theta, vel - L * dtheta)

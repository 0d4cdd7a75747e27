"""Overhead-crane plant (trolley + pendulum payload) for simulation and FMU export.

Pure numpy/scipy: this module has no FMI imports; ``fmu_src/CranePlant.py``
wraps it as an FMI 2.0 co-simulation FMU.

Conventions (SI units, x forward in the direction of travel):

* The trolley is kinematically driven by its acceleration ``a`` (m/s^2),
  held constant over each step (zero-order hold)::

      x' = v,  v' = a

* Linear pendulum (small angles), ``w = sqrt(g/L)``, ``c = damping`` (1/s)::

      theta'' = -(g/L) theta - c theta' + a/L
      x_payload = x - L theta,   v_payload = v - L theta'

* Nonlinear pendulum::

      theta'' = -(g/L) sin(theta) - c theta' + (a/L) cos(theta)
      x_payload = x - L sin(theta),   v_payload = v - L theta' cos(theta)

``theta`` is the rope angle from the vertical, positive when the payload
lags behind the trolley (a positive trolley acceleration from rest gives a
positive theta).  ``damping`` is a plain viscous coefficient on the angular
rate (default 0); it is *not* a damping ratio (the ratio would be c/(2w)).

The linear plant is advanced exactly for any step ``h`` with the matrix
exponential of the augmented 5x5 system ``z = [x, v, theta, theta', a]``,
``z' = M z`` (``a' = 0``), cached per distinct ``h``.  The nonlinear plant is
integrated with ``solve_ivp`` (DOP853, rtol 1e-12, atol 1e-14).
"""
from __future__ import annotations

import math
from typing import Dict

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from .rig import require_finite

__all__ = ["CranePlantModel", "OUTPUT_NAMES", "linear_system_matrix"]

#: Output names, in the order returned by :meth:`CranePlantModel.output_vector`.
OUTPUT_NAMES = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")

_RTOL = 1e-12
_ATOL = 1e-14
_MAX_CACHE = 64


def linear_system_matrix(L: float, g: float, damping: float = 0.0) -> np.ndarray:
    """Augmented 5x5 matrix ``M`` with ``z' = M z``, ``z = [x, v, theta, theta', a]``."""
    M = np.zeros((5, 5))
    M[0, 1] = 1.0
    M[1, 4] = 1.0
    M[2, 3] = 1.0
    M[3, 2] = -g / L
    M[3, 3] = -damping
    M[3, 4] = 1.0 / L
    return M


class CranePlantModel:
    """Trolley + pendulum state ``(x, v, theta, theta')`` advanced in ZOH steps.

    Parameters are validated on construction (``ValueError`` naming the
    offending value): all must be finite, ``L > 0``, ``g > 0``,
    ``damping >= 0``.
    """

    def __init__(
        self,
        L: float = 0.5,
        g: float = 9.81,
        x0: float = 0.0,
        v0: float = 0.0,
        theta0: float = 0.0,
        dtheta0: float = 0.0,
        nonlinear: bool = False,
        damping: float = 0.0,
    ):
        self.L = require_finite("L", L)
        self.g = require_finite("g", g)
        self.damping = require_finite("damping", damping)
        if self.L <= 0.0:
            raise ValueError(f"L must be > 0 (rope length in m), got {self.L!r}")
        if self.g <= 0.0:
            raise ValueError(f"g must be > 0 (gravity in m/s2), got {self.g!r}")
        if self.damping < 0.0:
            raise ValueError(f"damping must be >= 0 (1/s), got {self.damping!r}")
        self.nonlinear = bool(nonlinear)
        state = [
            require_finite(n, v)
            for n, v in (("x0", x0), ("v0", v0), ("theta0", theta0), ("dtheta0", dtheta0))
        ]
        self._state = np.array(state, dtype=float)
        self.time = 0.0
        self._M = linear_system_matrix(self.L, self.g, self.damping)
        self._phi_cache: Dict[float, np.ndarray] = {}

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> np.ndarray:
        """Copy of ``[x, v, theta, theta']``."""
        return self._state.copy()

    @property
    def omega(self) -> float:
        """Undamped natural frequency ``sqrt(g/L)`` in rad/s."""
        return math.sqrt(self.g / self.L)

    @property
    def x_trolley(self) -> float:
        return float(self._state[0])

    @property
    def v_trolley(self) -> float:
        return float(self._state[1])

    @property
    def theta(self) -> float:
        return float(self._state[2])

    @property
    def dtheta(self) -> float:
        return float(self._state[3])

    @property
    def x_payload(self) -> float:
        x, _, th, _ = self._state
        return float(x - self.L * (math.sin(th) if self.nonlinear else th))

    @property
    def v_payload(self) -> float:
        _, v, th, om = self._state
        return float(v - self.L * om * (math.cos(th) if self.nonlinear else 1.0))

    def outputs(self) -> Dict[str, float]:
        """All outputs as a dict keyed by :data:`OUTPUT_NAMES`."""
        return {name: getattr(self, name) for name in OUTPUT_NAMES}

    def output_vector(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in OUTPUT_NAMES])

    # ---------------------------------------------------------------- dynamics
    def transition_matrix(self, h: float) -> np.ndarray:
        """Cached ``expm(M h)`` (5x5) of the augmented linear system."""
        phi = self._phi_cache.get(h)
        if phi is None:
            if len(self._phi_cache) >= _MAX_CACHE:
                self._phi_cache.clear()
            phi = expm(self._M * h)
            self._phi_cache[h] = phi
        return phi

    def _rhs(self, _t, s, a):
        _, v, th, om = s
        g_l = self.g / self.L
        return [
            v,
            a,
            om,
            -g_l * math.sin(th) - self.damping * om + (a / self.L) * math.cos(th),
        ]

    def step(self, a_trolley: float, h: float) -> np.ndarray:
        """Advance by ``h`` seconds with the trolley acceleration held at ``a_trolley``.

        Returns the new state ``[x, v, theta, theta']`` (a copy).  On invalid
        input (non-finite acceleration, ``h <= 0`` or non-finite) a
        ``ValueError`` is raised and the state is left unchanged.
        """
        a = require_finite("a_trolley", a_trolley)
        h = require_finite("h", h)
        if h <= 0.0:
            raise ValueError(f"h must be > 0 (step size in s), got {h!r}")
        if self.nonlinear:
            sol = solve_ivp(
                self._rhs,
                (0.0, h),
                self._state,
                method="DOP853",
                rtol=_RTOL,
                atol=_ATOL,
                args=(a,),
            )
            if not sol.success:
                raise RuntimeError(f"nonlinear plant integration failed: {sol.message}")
            new = sol.y[:, -1]
        else:
            z = np.empty(5)
            z[:4] = self._state
            z[4] = a
            new = (self.transition_matrix(h) @ z)[:4]
        if not np.all(np.isfinite(new)):
            raise RuntimeError(f"plant state became non-finite: {new!r}")
        self._state = np.asarray(new, dtype=float).copy()
        self.time += h
        return self._state.copy()

    def __repr__(self) -> str:
        kind = "nonlinear" if self.nonlinear else "linear"
        return (
            f"CranePlantModel({kind}, L={self.L}, g={self.g}, damping={self.damping}, "
            f"state={self._state.tolist()})"
        )

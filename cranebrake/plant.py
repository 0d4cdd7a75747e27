"""Overhead-crane plant (trolley + pendulum payload) for simulation and FMU export.

This module has no FMI imports; ``fmu_src/CranePlant.py`` wraps it as an FMI
2.0 co-simulation FMU.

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

The plant runs in the package's C core (cranebrake/core/cb_plant.c, through
cranebrake/_core.py): the linear plant is advanced exactly for any step ``h``
with the matrix exponential of the augmented 5x5 system
``z = [x, v, theta, theta', a]``, ``z' = M z`` (``a' = 0``; Higham 2005's Padé
approximant; beyond ``||M h||_1 = 5.37`` balanced by powers of two, scaled and
squared), its rows cached for the last ``h``; the nonlinear plant is integrated by DOP853 (rtol 1e-12,
atol 1e-14, scipy's ``solve_ivp`` step control). This module keeps the
parameters' schema checks (the messages name the FMU variables L, g, ...),
the ``cb_plant`` struct and the outputs of the last step.
"""
from __future__ import annotations

import ctypes
import math
from typing import Dict

import numpy as np

from . import _core
from .schema import check, require_finite

__all__ = ["CranePlantModel", "OUTPUT_NAMES", "linear_system_matrix", "matrix_exponential"]

#: Output names, in the order returned by :meth:`CranePlantModel.output_vector`.
OUTPUT_NAMES = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")

_lib = _core.lib
_init, _advance, _expm = _lib.cb_plant_init, _lib.cb_plant_advance, _lib.cb_expm


def matrix_exponential(A) -> np.ndarray:
    """``exp(A)`` of a square matrix (the core's cb_expm: Higham 2005's Padé approximant of degree
    3/5/7/9/13 chosen from the 1-norm; beyond ``||A||_1 = 5.37`` balanced by powers of two, scaled and
    squared); ValueError for a non-square or non-finite ``A``."""
    A = np.ascontiguousarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square matrix, got shape {A.shape}")
    n = A.shape[0]
    out = np.empty((n, n))
    if n == 0:
        return out
    work = np.empty(6 * n * n + n)  # cb_linalg.h: CB_EXPM_WORK(n)

    def call(reason, size):
        return _expm(A.ctypes.data, n, work.ctypes.data, work.size, out.ctypes.data, reason, size)

    _core.check(call(None, 0), "matrix_exponential", call)
    return out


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

    Parameters are validated on construction through the schema
    (cranebrake/schema.py; ``ValueError`` naming the offending value): L and g
    in [1e-3, 1e3], damping >= 0, theta0 within ±π/2, all finite.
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
        self.L = check("length", L, "L")            # ranges: cranebrake/schema.py
        self.g = check("gravity", g, "g")
        self.damping = check("damping", damping)
        self.nonlinear = bool(nonlinear)
        state = [check(n, v) for n, v in (("x0", x0), ("v0", v0), ("theta0", theta0), ("dtheta0", dtheta0))]
        self._plant = _core.Plant()
        self._ref = ctypes.byref(self._plant)
        arguments = (self._ref, self.L, self.g, self.damping, int(self.nonlinear), *state)
        _core.check(_init(*arguments, None, 0), "CranePlantModel", lambda reason, size: _init(*arguments, reason, size))
        self._out = self._plant.outputs   # a view of the struct's outputs, which the core keeps
        self._values = tuple(self._out[:])

    def __getstate__(self) -> dict:
        """Picklable (and deep-copyable): the struct as bytes, without the ctypes views of it."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_ref", "_out")}
        state["_plant"] = bytes(self._plant)
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        self._plant = _core.Plant.from_buffer_copy(state.pop("_plant"))
        self.__dict__.update(state)
        self._ref = ctypes.byref(self._plant)
        self._out = self._plant.outputs

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> np.ndarray:
        """Copy of ``[x, v, theta, theta']``."""
        return np.array(self._values[:4])

    @property
    def time(self) -> float:
        """Time advanced since construction (s)."""
        return self._plant.time

    @property
    def omega(self) -> float:
        """Undamped natural frequency ``sqrt(g/L)`` in rad/s."""
        return math.sqrt(self.g / self.L)

    @property
    def x_trolley(self) -> float:
        return self._values[0]

    @property
    def v_trolley(self) -> float:
        return self._values[1]

    @property
    def theta(self) -> float:
        return self._values[2]

    @property
    def dtheta(self) -> float:
        return self._values[3]

    @property
    def x_payload(self) -> float:
        return self._values[4]

    @property
    def v_payload(self) -> float:
        return self._values[5]

    def output_values(self) -> tuple:
        """All outputs as a tuple in the order of :data:`OUTPUT_NAMES`."""
        return self._values

    def outputs(self) -> Dict[str, float]:
        """All outputs as a dict keyed by :data:`OUTPUT_NAMES`."""
        return dict(zip(OUTPUT_NAMES, self.output_values()))

    def output_vector(self) -> np.ndarray:
        return np.array(self.output_values())

    # ---------------------------------------------------------------- dynamics
    def transition_matrix(self, h: float) -> np.ndarray:
        """``expm(M h)`` (5x5) of the augmented linear system."""
        return matrix_exponential(linear_system_matrix(self.L, self.g, self.damping) * h)

    def advance(self, a_trolley: float, h: float) -> None:
        """Advance by ``h`` seconds with the trolley acceleration held at ``a_trolley``
        (what :meth:`step` does, without returning the state).

        On invalid input (non-finite acceleration, ``h <= 0`` or non-finite) a
        ``ValueError`` is raised, on a failed integration or a non-finite state a
        ``RuntimeError``; either way the state is left unchanged.
        """
        a, h = a_trolley, h
        if a.__class__ is not float:
            a = require_finite("a_trolley", a)
        if h.__class__ is not float:
            h = require_finite("h", h)
        status = _advance(self._ref, a, h, None, 0)
        if status:  # the failed step changed nothing: the call again gets its reason
            _core.check(status, "CranePlantModel.advance", lambda reason, size: _advance(self._ref, a, h, reason, size))
        self._values = tuple(self._out[:])

    def step(self, a_trolley: float, h: float) -> np.ndarray:
        """Advance by ``h`` seconds with the trolley acceleration held at ``a_trolley``.

        Returns the new state ``[x, v, theta, theta']`` (a copy).  On invalid
        input (non-finite acceleration, ``h <= 0`` or non-finite) a
        ``ValueError`` is raised and the state is left unchanged.
        """
        self.advance(a_trolley, h)
        return self.state

    def __repr__(self) -> str:
        kind = "nonlinear" if self.nonlinear else "linear"
        return (
            f"CranePlantModel({kind}, L={self.L}, g={self.g}, damping={self.damping}, "
            f"state={list(self._values[:4])})"
        )

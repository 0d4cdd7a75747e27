"""End conditions of the shaping stage (method.md §3, replacing the right-hand sides of eqs. 12 and 22).

With the state at the start of the shaping stage (trolley speed v_d, swing state z_d = θ' + i w θ),
the system is at rest at the end of the stage exactly when

    ∫_0^T u''(t_d + s) e^{-i w s} ds = -L z_d      (no residual swing: two real rows)
    ∫_0^T u''(t_d + s) ds            = -v_d        (trolley stopped: one real row)

From cruise z_d and v_d follow from eq. 11, and the first line is a(e^{iα} - 1)/(i w) e^{...}: the
corrected eqs. 12a/b and 22a/b. The rows are linear in the family's inputs p. The moments are computed by
the C core (cranebrake/core/cb_conditions.c, through ctypes).
"""
from __future__ import annotations

import ctypes

import numpy as np

from . import _core
from ._core import lib
from .bases import Basis
from .response import PlantState
from .rig import Rig

_D = ctypes.c_double


def complex_times_real(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for complex a (1-D or 2-D) and real b (1-D or 2-D), as two real products."""
    a, b = np.asarray(a), np.asarray(b, dtype=float)
    if a.ndim not in (1, 2) or b.ndim not in (1, 2) or a.shape[-1] != b.shape[0]:
        raise ValueError(f"complex_times_real: shapes {a.shape} and {b.shape} do not multiply")
    left = np.ascontiguousarray(np.atleast_2d(a), dtype=complex)
    right = np.ascontiguousarray(b.reshape(b.shape[0], -1))
    out = np.empty((left.shape[0], right.shape[1]), dtype=complex)
    args = (left.shape[0], left.shape[1], right.shape[1], left.ctypes.data, right.ctypes.data, out.ctypes.data)
    _core.check(lib.cb_complex_times_real(*args, None, 0), "cb_complex_times_real",
                lambda reason, size: lib.cb_complex_times_real(*args, reason, size))
    return out.reshape(a.shape[:-1] + b.shape[1:])


def swing_moments_of(basis: Basis, omegas) -> np.ndarray:
    """∫_0^T b_j(s) e^{-i w s} ds for every basis function and every w in `omegas`: shape (len, N)."""
    w = np.ascontiguousarray(np.atleast_1d(np.asarray(omegas, dtype=float)).ravel())
    out = np.empty((len(w), basis.size), dtype=complex)
    args = (basis._c, len(w), w.ctypes.data, out.ctypes.data)
    _core.check(lib.cb_swing_moments_of(*args, None, 0), "cb_swing_moments_of",
                lambda reason, size: lib.cb_swing_moments_of(*args, reason, size))
    return out


def velocity_moments_of(basis: Basis) -> np.ndarray:
    """∫_0^T b_j(s) ds for every basis function: shape (N,)."""
    out = np.empty(basis.size)
    _core.check(lib.cb_velocity_moments_of(basis._c, out.ctypes.data, None, 0), "cb_velocity_moments_of",
                lambda reason, size: lib.cb_velocity_moments_of(basis._c, out.ctypes.data, reason, size))
    return out


def condition_matrix(basis: Basis, rig: Rig) -> np.ndarray:
    """3 × N matrix: Re and Im of ∫ b_j e^{-iws} ds, and ∫ b_j ds, for every basis function b_j."""
    out = np.empty((3, basis.size))
    args = (basis._c, rig.omega, out.ctypes.data)
    _core.check(lib.cb_condition_matrix(*args, None, 0), "cb_condition_matrix",
                lambda reason, size: lib.cb_condition_matrix(*args, reason, size))
    return out


def condition_rhs(start: PlantState, rig: Rig) -> np.ndarray:
    """Right-hand side [Re(-L z_d), Im(-L z_d), -v_d] for the state at the start of shaping."""
    out, z = np.empty(3), complex(start.z)
    lib.cb_condition_rhs(rig.length, start.v, (_D * 2)(z.real, z.imag), out.ctypes.data)
    return out


def singular_measure(basis: Basis, rig: Rig) -> float:
    """det of the (square, N = 3) condition matrix, scaled by T³ so it stays O(1) (eqs. 17, 25)."""
    T = basis.breaks[-1]
    return float(np.linalg.det(condition_matrix(basis, rig)) / T ** 3)

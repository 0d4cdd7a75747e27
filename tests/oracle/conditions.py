"""End conditions of the shaping stage (method.md §3, replacing the right-hand sides of eqs. 12 and 22).

With the state at the start of the shaping stage (trolley speed v_d, swing state z_d = θ' + i w θ),
the system is at rest at the end of the stage exactly when

    ∫_0^T u''(t_d + s) e^{-i w s} ds = -L z_d      (no residual swing: two real rows)
    ∫_0^T u''(t_d + s) ds            = -v_d        (trolley stopped: one real row)

From cruise z_d and v_d follow from eq. 11, and the first line is a(e^{iα} - 1)/(i w) e^{...}: the
corrected eqs. 12a/b and 22a/b. The rows are linear in the family's inputs p.
"""
from __future__ import annotations

import numpy as np

from cranebrake.rig import Rig

from .bases import Basis
from .response import PlantState, swing_moments


def complex_times_real(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for complex a and real b, as two real products: numpy's mixed complex @ real matmul takes a
    non-BLAS path, ~300x slower (8 ms vs 22 us for a sampled basis of 2558 cycles)."""
    return a.real @ b + 1j * (a.imag @ b)


def swing_moments_of(basis: Basis, omegas) -> np.ndarray:
    """∫_0^T b_j(s) e^{-i w s} ds for every basis function and every w in `omegas`: shape (len, N)."""
    omegas = np.atleast_1d(np.asarray(omegas, float))[:, None]
    start, dur = basis.breaks[:-1], basis.breaks[1:] - basis.breaks[:-1]
    n, segments, order = basis.columns.shape
    I = (swing_moments(order, omegas, dur[None, :]) * np.exp(-1j * omegas * start)[:, :, None]).reshape(len(omegas), -1)
    return complex_times_real(I, basis.columns.reshape(n, -1).T)


def velocity_moments_of(basis: Basis) -> np.ndarray:
    """∫_0^T b_j(s) ds for every basis function: shape (N,)."""
    dur = basis.breaks[1:] - basis.breaks[:-1]
    n, segments, order = basis.columns.shape
    k = np.arange(order)
    return basis.columns.reshape(n, -1) @ (dur[:, None] ** (k + 1) / (k + 1)).ravel()


def condition_matrix(basis: Basis, rig: Rig) -> np.ndarray:
    """3 × N matrix: Re and Im of ∫ b_j e^{-iws} ds, and ∫ b_j ds, for every basis function b_j."""
    moment = swing_moments_of(basis, rig.omega)[0]
    return np.vstack((moment.real, moment.imag, velocity_moments_of(basis)))


def condition_rhs(start: PlantState, rig: Rig) -> np.ndarray:
    """Right-hand side [Re(-L z_d), Im(-L z_d), -v_d] for the state at the start of shaping."""
    target = -rig.length * start.z
    return np.array([target.real, target.imag, -start.v])


def singular_measure(basis: Basis, rig: Rig) -> float:
    """det of the (square, N = 3) condition matrix, scaled by T³ so it stays O(1) (eqs. 17, 25)."""
    T = basis.breaks[-1]
    return float(np.linalg.det(condition_matrix(basis, rig)) / T ** 3)

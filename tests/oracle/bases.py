"""The shaping bases of the linear families (paper eqs. 3 and 18; method.md §4) and the `Family` record.

Each linear family maps (shaping time T, number of inputs N, optional cycle time h) to a `Basis`: N basis
functions on [0, T], each piecewise polynomial on common breaks. The shaping-stage command is
u''(t_d + s) = Σ_j p_j b_j(s); every condition and limit is linear in p. The solvers (feasibility.py,
optimal.py) build on this module; the family table (families.py) sits above them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Basis:
    """Breaks 0 = s_0 < ... < s_M = T and columns[j, m, k]: coefficient of (s - s_m)^k in b_j on segment m."""

    breaks: np.ndarray
    columns: np.ndarray

    @property
    def size(self) -> int:
        return self.columns.shape[0]

    @property
    def piecewise_constant(self) -> bool:
        return self.columns.shape[2] == 1

    def values(self, s: np.ndarray) -> np.ndarray:
        """b_j(s) for every j: shape (len(s), N); s = T takes the last segment's end value."""
        s = np.asarray(s, float)
        m = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, len(self.breaks) - 2)
        tau = s - self.breaks[m]
        powers = tau[:, None] ** np.arange(self.columns.shape[2])
        return np.einsum("jik,ik->ij", self.columns[:, m, :], powers)

    def command(self, p: np.ndarray) -> np.ndarray:
        """Segment coefficients (M, K) of Σ_j p_j b_j."""
        n, segments, order = self.columns.shape
        return (np.asarray(p, float) @ self.columns.reshape(n, -1)).reshape(segments, order)


def equal_steps(T: float, n: int, cycle: float | None = None) -> Basis:
    """Eq. 3: N steps of equal length T/N; b_j = 1 on the j-th step. On a cycle grid T/N is a whole
    number of cycles already, so the sampled family is the same."""
    breaks = np.linspace(0.0, T, n + 1)
    return Basis(breaks, np.eye(n)[:, :, None])


def polynomial(T: float, n: int, cycle: float | None = None) -> Basis:
    """Eq. 18: u'' = Σ_k c_k s^{k-1}, s = t - t_d, degree N-1. Internally b_j = (s/T)^j so that every
    p_j is an acceleration (m/s²); `inputs_from` turns p into the c_k of eq. 18. With a cycle time h
    the command is held at its value at each cycle start: one constant segment per cycle."""
    if cycle is None:
        columns = np.zeros((n, 1, n))
        for j in range(n):
            columns[j, 0, j] = T ** -j
        return Basis(np.array([0.0, T]), columns)
    cycles = int(round(T / cycle))
    breaks = np.arange(cycles + 1) * cycle
    sigma = breaks[:-1] / T
    return Basis(breaks, (sigma[None, :] ** np.arange(n)[:, None])[:, :, None])


@dataclass(frozen=True)
class Family:
    """A shaping family: its name and FMU code, its basis, the grid its shaping time lives on, and how inputs
    are reported. A family that is not linear in its inputs brings its own solver instead of a basis."""

    name: str
    code: int                # the planner FMU's `shaper` code (a contract: never reuse or renumber one)
    summary: str
    basis: Callable[[float, int, float | None], Basis] | None
    time_unit: Callable[[int, float], float]
    inputs_from: Callable[[np.ndarray, float], list[float]]
    solver: Callable | None = None

    @property
    def uses_inputs(self) -> bool:
        return self.solver is None


STEPS = Family("steps", 1, "N equal acceleration steps (eqs. 3-17)", equal_steps,
               time_unit=lambda n, h: n * h,
               inputs_from=lambda p, T: [float(x) for x in p])
POLY = Family("poly", 2, "polynomial of degree N-1 in s = t - t_d (eqs. 18-25)", polynomial,
              time_unit=lambda n, h: h,
              inputs_from=lambda p, T: [float(x) * T ** -j for j, x in enumerate(p)])


def snap_to_grid(T: float, unit: float) -> float:
    """The multiple of `unit` nearest to T (at least one unit)."""
    return max(1, int(round(T / unit))) * unit

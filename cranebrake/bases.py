"""The shaping bases of the linear families (paper eqs. 3 and 18; method.md §4) and the `Family` record.

Each linear family maps (shaping time T, number of inputs N, optional cycle time h) to a `Basis`: N basis
functions on [0, T], each piecewise polynomial on common breaks. The shaping-stage command is
u''(t_d + s) = Σ_j p_j b_j(s); every condition and limit is linear in p. The solvers (feasibility.py,
optimal.py) build on this module; the family table (families.py) sits above them. The bases are made and
evaluated by the C core (cranebrake/core/cb_bases.c, through ctypes).
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import _core
from ._core import lib

STEPS_CODE, POLY_CODE = 1, 2  # cb_bases.h: CB_STEPS, CB_POLY (the families' FMU codes)
MAX_ORDER = 64  # cb_bases.h: CB_BASIS_MAX_ORDER, the most coefficients per segment


@dataclass(frozen=True)
class Basis:
    """Breaks 0 = s_0 < ... < s_M = T and columns[j, m, k]: coefficient of (s - s_m)^k in b_j on segment m."""

    breaks: np.ndarray
    columns: np.ndarray

    def __post_init__(self) -> None:
        breaks = np.ascontiguousarray(self.breaks, dtype=float)
        columns = np.ascontiguousarray(self.columns, dtype=float)
        if columns.ndim != 3 or breaks.shape != (columns.shape[1] + 1,):
            raise ValueError(f"a basis needs columns of shape (N, M, K) and M + 1 breaks: columns {columns.shape}, "
                             f"breaks {breaks.shape}")
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "columns", columns)
        n, segments, order = columns.shape
        object.__setattr__(self, "_c", ctypes.byref(_core.Basis(n, segments, order, breaks.ctypes.data,
                                                                columns.ctypes.data)))

    def __reduce__(self):  # (pickle and copy: the core's view of the arrays is made again)
        return Basis, (self.breaks, self.columns)

    @property
    def size(self) -> int:
        return self.columns.shape[0]

    @property
    def piecewise_constant(self) -> bool:
        return self.columns.shape[2] == 1

    def values(self, s: np.ndarray) -> np.ndarray:
        """b_j(s) for every j: shape (len(s), N); s = T takes the last segment's end value."""
        s = np.ascontiguousarray(s, dtype=float).ravel()
        out = np.empty((len(s), self.size))
        args = (self._c, len(s), s.ctypes.data, out.ctypes.data)
        _core.check(lib.cb_basis_values(*args, None, 0), "cb_basis_values",
                    lambda reason, size: lib.cb_basis_values(*args, reason, size))
        return out

    def command(self, p: np.ndarray) -> np.ndarray:
        """Segment coefficients (M, K) of Σ_j p_j b_j."""
        p = np.ascontiguousarray(p, dtype=float)
        if p.shape != (self.size,):
            raise ValueError(f"{self.size} inputs needed, p has shape {p.shape}")
        out = np.empty(self.columns.shape[1:])
        args = (self._c, p.ctypes.data, out.ctypes.data)
        _core.check(lib.cb_basis_command(*args, None, 0), "cb_basis_command",
                    lambda reason, size: lib.cb_basis_command(*args, reason, size))
        return out


def _core_basis(code: int, T: float, n: int, cycle: float | None) -> Basis:
    """The basis of family `code` from the core (cb_basis_shape, cb_basis_fill)."""
    segments, order = ctypes.c_int(), ctypes.c_int()
    args = (code, float(T), int(n), 0.0 if cycle is None else float(cycle))
    shape = (ctypes.addressof(segments), ctypes.addressof(order))
    _core.check(lib.cb_basis_shape(*args, *shape, None, 0), "cb_basis_shape",
                lambda reason, size: lib.cb_basis_shape(*args, *shape, reason, size))
    breaks, columns = np.empty(segments.value + 1), np.empty((n, segments.value, order.value))
    _core.check(lib.cb_basis_fill(*args, breaks.ctypes.data, columns.ctypes.data, None, 0), "cb_basis_fill",
                lambda reason, size: lib.cb_basis_fill(*args, breaks.ctypes.data, columns.ctypes.data, reason, size))
    return Basis(breaks, columns)


def equal_steps(T: float, n: int, cycle: float | None = None) -> Basis:
    """Eq. 3: N steps of equal length T/N; b_j = 1 on the j-th step. On a cycle grid T/N is a whole
    number of cycles already, so the sampled family is the same."""
    return _core_basis(STEPS_CODE, T, n, cycle)


def polynomial(T: float, n: int, cycle: float | None = None) -> Basis:
    """Eq. 18: u'' = Σ_k c_k s^{k-1}, s = t - t_d, degree N-1. Internally b_j = (s/T)^j so that every
    p_j is an acceleration (m/s²); `inputs_from` turns p into the c_k of eq. 18. With a cycle time h
    the command is held at its value at each cycle start: one constant segment per cycle."""
    return _core_basis(POLY_CODE, T, n, cycle)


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


STEPS = Family("steps", STEPS_CODE, "N equal acceleration steps (eqs. 3-17)", equal_steps,
               time_unit=lambda n, h: n * h,
               inputs_from=lambda p, T: [float(x) for x in p])
POLY = Family("poly", POLY_CODE, "polynomial of degree N-1 in s = t - t_d (eqs. 18-25)", polynomial,
              time_unit=lambda n, h: h,
              inputs_from=lambda p, T: [float(x) * T ** -j for j, x in enumerate(p)])


def snap_to_grid(T: float, unit: float) -> float:
    """The multiple of `unit` nearest to T (at least one unit), both in s (method.md §6)."""
    if not (np.isfinite(T) and unit > 0.0 and np.isfinite(unit)):
        raise ValueError(f"snap_to_grid: T = {T:g} s must be finite and unit = {unit:g} s positive and finite")
    return lib.cb_snap_to_grid(float(T), float(unit))

"""The rows of the shaping LP: every limit, linear in the unknowns [p, t] (p the family's inputs, t the
peak |u''|), as named blocks G [p, t] ≤ h — the one place they are assembled (a new limit is a new
block) — and the matching of rows between LPs that a warm start needs (method.md §5). The rows are built
and matched by the C core (cranebrake/core/cb_limit_rows.c, through ctypes)."""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from . import _core
from ._core import lib
from .bases import Basis

# the blocks in the core's order (cb_limit_rows.h: cb_rows_kind)
NAMES = ("peak+", "peak-", "payload", "trolley", "band", "speed+", "speed-", "rear payload", "rear trolley",
         "peak >= 0")
KINDS = {name: kind for kind, name in enumerate(NAMES)}
_I = ctypes.c_int


@dataclass(frozen=True)
class LimitRows:
    """One block of the shaping LP's rows G [p, t] ≤ h, named by its limit; `keys` place each row (time
    fraction s/T, or index) so that a warm start can find the same row in the next LP."""

    name: str
    G: np.ndarray
    h: np.ndarray
    keys: np.ndarray


def limit_rows(problem, basis: Basis, pos_t, acc_t, band, shift: float = 0.0) -> list[LimitRows]:
    """Every limit of `problem`'s shaping LP (a feasibility.ShapingProblem) in the unknowns [p, t]:
    |u''(s_i)| ≤ t at `acc_t`, x_p(s_i) ≤ X and u(s_i) ≤ X at `pos_t`, the robust band (`band`: its rows,
    or None), |u'(s_i)| ≤ v_max, -R ≤ x_p, u, and t ≥ 0.
    With `shift` > 0 (the margin LP) the position limits move with t: x ≤ X + shift (t - a_eff) (s/T)²,
    and -x ≤ R + shift (t - a_eff) (s/T)² for the rear limit: continuous in T and t, and no move at s = 0,
    where x_p = X whatever the inputs.
    Positions and speeds are the free response from the start state plus the basis functions' responses
    from rest (superposition)."""
    rig, start, n = problem.rig, problem.start, basis.size
    z = complex(start.z)
    c = _core.LimitProblem(rig.omega, rig.length, start.u, start.v, (ctypes.c_double * 2)(z.real, z.imag),
                           problem.limit, problem.a_eff, rig.v_max is not None, rig.rear_limit is not None,
                           0.0 if rig.v_max is None else rig.v_max, 0.0 if rig.rear_limit is None else rig.rear_limit)
    ref = ctypes.byref(c)
    pos_t, acc_t = np.ascontiguousarray(pos_t, dtype=float), np.ascontiguousarray(acc_t, dtype=float)
    if band is None:
        band_G, band_h, band_rows = np.zeros((0, n)), np.zeros(0), -1
    else:
        band_G, band_h = np.ascontiguousarray(band[0], dtype=float), np.ascontiguousarray(band[1], dtype=float)
        band_rows = len(band_h)
        if band_G.shape != (band_rows, n):
            raise ValueError(f"the band's rows have shape {band_G.shape}, need ({band_rows}, {n})")
    kinds, starts = (_I * len(NAMES))(), (_I * (len(NAMES) + 1))()
    count = lib.cb_limit_rows_layout(ref, len(pos_t), len(acc_t), band_rows, kinds, starts)
    rows = starts[count]
    G, h, keys = np.empty((rows, n + 1)), np.empty(rows), np.empty(rows)
    work = np.empty(3 * (len(basis.breaks) - 1) * basis.columns.shape[2] + 3 * n)
    args = (ref, basis._c, len(pos_t), pos_t.ctypes.data, len(acc_t), acc_t.ctypes.data, band_rows,
            band_G.ctypes.data, band_h.ctypes.data, float(shift), work.ctypes.data, len(work), G.ctypes.data,
            h.ctypes.data, keys.ctypes.data)
    _core.check(lib.cb_limit_rows(*args, None, 0), "cb_limit_rows",
                lambda reason, size: lib.cb_limit_rows(*args, reason, size))
    return [LimitRows(NAMES[kinds[i]], G[starts[i]:starts[i + 1]], h[starts[i]:starts[i + 1]],
                      keys[starts[i]:starts[i + 1]]) for i in range(count)]


def _layout(blocks: list[LimitRows]):
    """The stacked blocks as the core's arrays: kinds, starts (row offsets, then the total), every key."""
    kinds = np.array([KINDS.get(blk.name, -1) for blk in blocks], dtype=np.intc)
    starts = np.cumsum([0] + [len(blk.h) for blk in blocks]).astype(np.intc)
    keys = np.ascontiguousarray(np.concatenate([blk.keys for blk in blocks]) if blocks else np.zeros(0), dtype=float)
    return kinds, starts, keys


def row_keys(blocks: list[LimitRows], rows) -> tuple:
    """(limit name of each row, key of each row) for row indices of the stacked blocks; () when a box row
    (negative index) is among them."""
    rows = np.ascontiguousarray(rows, dtype=np.intc).ravel()
    if rows.size == 0:
        return ()
    kinds, starts, keys = _layout(blocks)
    row_kinds, found, ok = np.empty(len(rows), dtype=np.intc), np.empty(len(rows)), _I()
    args = (len(blocks), kinds.ctypes.data, starts.ctypes.data, keys.ctypes.data, len(rows), rows.ctypes.data,
            row_kinds.ctypes.data, found.ctypes.data, ctypes.addressof(ok))
    _core.check(lib.cb_row_keys(*args, None, 0), "cb_row_keys", lambda reason, size: lib.cb_row_keys(*args, reason, size))
    return ([NAMES[k] for k in row_kinds.tolist()], found) if ok.value else ()


def match_rows(blocks: list[LimitRows], saved) -> list[int] | None:
    """Row indices of the stacked blocks nearest to the (limit names, keys) of an earlier LP's rows (every
    block's keys are sorted)."""
    if not saved:
        return None
    names, saved_keys = saved
    saved_kinds = np.array([KINDS.get(name, -1) for name in names], dtype=np.intc)
    saved_keys = np.ascontiguousarray(saved_keys, dtype=float)
    kinds, starts, keys = _layout(blocks)
    rows, found = np.empty(len(saved_kinds), dtype=np.intc), _I()
    args = (len(blocks), kinds.ctypes.data, starts.ctypes.data, keys.ctypes.data, len(saved_kinds),
            saved_kinds.ctypes.data, saved_keys.ctypes.data, rows.ctypes.data, ctypes.addressof(found))
    _core.check(lib.cb_match_rows(*args, None, 0), "cb_match_rows",
                lambda reason, size: lib.cb_match_rows(*args, reason, size))
    return rows.tolist() if found.value else None

"""A proof that no shaping stage can meet the limits: an LP dual certificate checked on continuous inputs.

From the state at the end of the braking stage (travel frame: u_d, v_d, z_d = θ' + i w θ) every shaping
command u'' on [0, T] enters the limits linearly (docs/limits.md, the kernel K(s) = s - sin(w s)/w):

    u(s)   = u_d + v_d s + ∫ (s - τ)_+ u''(τ) dτ,      x_p(s) = x_free(s) + ∫ K((s - τ)_+) u''(τ) dτ,
    u'(s)  = v_d + ∫ 1[τ < s] u''(τ) dτ,               end: ∫ u'' = -v_d,  ∫ u'' e^{-iwτ} = -L z_d.

Keep only the rows -R ≤ u, x_p ≤ X (and |u'| ≤ v_max) at finitely many times s_r: a relaxation. For any
λ ≥ 0 and ν, every admissible u'' (|u''| ≤ a) that meets them has

    0 ≥ λ·(G u'' - c) + ν·(E u'' - e) ≥ -a ∫_0^T |F(τ)| dτ - λ·c - ν·e,    F = Σ_r λ_r k_r + Σ_i ν_i E_i,

so -λ·c - ν·e - a ∫|F| > 0 proves that no such u'' exists: no stop of any family, with any shaping time
up to T (a stop that ends sooner stays at rest, which meets the same rows and end conditions at T).
λ, ν are the multipliers of the phase-1 LP over piecewise-constant u'' (min the largest violation σ);
∫|F| is bounded from above exactly (F is smooth between the s_r, with a known Lipschitz constant), so
the proof holds for every continuous input, not just the LP's. Used by the controller's fallback chain
(controller.py) to skip the families' shortest-T searches when no shaped stop exists, and by plan_stop's
searches under a rear limit (search_budget.py) to end a search for a stop that does not exist.
The whole certificate is the C core's (cranebrake/core/cb_proof.c, through ctypes): the LP solved by the core's
bounded dual simplex (cb_lp_bounded.c), 0.1-1.5 s at 20 periods where HiGHS takes 1.3-2.7 s
(benchmarks/results/proof_lp.json), with the oracle's verdicts and texts on the recorded proofs; the LP is
degenerate, so its multipliers, and the proven value, may differ from HiGHS's (both valid bounds).
"""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from . import _core
from ._core import lib
from .braking import c_rig, c_state
from .response import PlantState
from .rig import Rig

CELLS_PER_PERIOD = 24  # LP cells (and row times) per swing period (cb_proof.h)
SUBCELLS = 8           # the bound on ∫|F| splits every LP cell into this many pieces
MARGIN = 1e-9          # relative: the certificate must hold by this much of its scale


def certificate(rig: Rig, start: PlantState, limit: float, horizon: float) -> tuple[float, float]:
    """(proven value, phase-1 violation σ*): value > 0 proves that no |u''| ≤ a_max on [0, horizon] from
    `start` reaches rest (end conditions at `horizon`) with -R ≤ u, x_p ≤ X at the row times and
    |u'| ≤ v_max (when set). Without a rear limit the rows are u, x_p ≤ X only. (-inf, nan) when the LP is
    not solved to optimality. Entirely in the C core (cb_proof_certificate)."""
    r, s = c_rig(rig), c_state(start)
    size = lib.cb_proof_work_size(ctypes.byref(r), float(horizon))
    if size == 0:
        raise ValueError(f"impossible_stop: horizon {horizon!r} not positive and finite, or too long")
    work, out = np.empty((size + 7) // 8), np.empty(2)
    args = (ctypes.byref(r), ctypes.byref(s), float(limit), float(horizon), work.ctypes.data, work.nbytes,
            out.ctypes.data)
    _core.check(lib.cb_proof_certificate(*args, None, 0), "cb_proof_certificate",
                lambda reason, size: lib.cb_proof_certificate(*args, reason, size))
    return float(out[0]), float(out[1])


def _rows(rig: Rig, start: PlantState, limit: float, edges, s):
    """G q ≤ c over piecewise-constant q on `edges` (exact cell integrals of the kernels), rows at times s;
    kinds[r] = (sign, payload?, speed?) of each row's kernel for the bound on ∫|F|."""
    edges, s = np.ascontiguousarray(edges, dtype=float), np.ascontiguousarray(s, dtype=float)
    cells = len(edges) - 1
    if s.shape != (cells,):
        raise ValueError(f"{cells} row times needed, s has shape {s.shape}")
    r, st = c_rig(rig), c_state(start)
    rows = lib.cb_proof_rows_count(ctypes.byref(r), cells)
    G, c, kinds = np.empty((rows, cells)), np.empty(rows), np.empty((rows, 3))
    args = (ctypes.byref(r), ctypes.byref(st), float(limit), cells, edges.ctypes.data, s.ctypes.data, G.ctypes.data,
            c.ctypes.data, kinds.ctypes.data)
    _core.check(lib.cb_proof_rows(*args, None, 0), "cb_proof_rows",
                lambda reason, size: lib.cb_proof_rows(*args, reason, size))
    return G, c, kinds


def _abs_integral_bound(lam, nu, kinds, s, edges, w) -> float:
    """An upper bound of ∫_0^T |F(τ)| dτ: on LP cell j only rows with s_r ≥ its right end act, and there
    F(τ) = A_s - A τ - Im(B e^{-iwτ})/w + C + ν_1 + ν_2 cos wτ - ν_3 sin wτ with |F'| ≤ |A| + |B| + w|ν_23|;
    on each piece of width d, ∫|F| ≤ d (max |F| at its ends + Λ d / 2)."""
    lam, nu = np.ascontiguousarray(lam, dtype=float), np.ascontiguousarray(nu, dtype=float)
    kinds, s = np.ascontiguousarray(kinds, dtype=float), np.ascontiguousarray(s, dtype=float)
    edges = np.ascontiguousarray(edges, dtype=float)
    cells = len(edges) - 1
    if nu.shape != (3,) or kinds.shape != (len(lam), 3) or s.shape != (cells,):
        raise ValueError(f"shapes: lam {lam.shape}, nu {nu.shape}, kinds {kinds.shape}, s {s.shape}, "
                         f"edges {edges.shape}")
    work, out = np.empty((5 + SUBCELLS) * cells), ctypes.c_double()
    args = (len(lam), lam.ctypes.data, nu.ctypes.data, kinds.ctypes.data, cells, s.ctypes.data, edges.ctypes.data,
            float(w), work.ctypes.data, len(work), ctypes.byref(out))
    _core.check(lib.cb_proof_abs_integral_bound(*args, None, 0), "cb_proof_abs_integral_bound",
                lambda reason, size: lib.cb_proof_abs_integral_bound(*args, reason, size))
    return out.value


def reason(rig: Rig, limit: float, horizon: float, violation: float) -> str:
    """The text of a proof (cb_proof_reason: Python's :g, :.4g, :.6g and :.3g formats in C)."""
    text = ctypes.create_string_buffer(_core.PROOF_TEXT_SIZE)
    if lib.cb_proof_reason(ctypes.byref(c_rig(rig)), float(limit), float(horizon), float(violation), text,
                           len(text)) != _core.OK:
        raise RuntimeError("cb_proof_reason: the text does not fit")
    return text.value.decode("utf-8")


@lru_cache(maxsize=16)   # plan_stop and the controller's fallback chain ask it of one e-stop
def no_shaped_stop(rig: Rig, start: PlantState, limit: float, horizon: float) -> str:
    """The reason no shaping stage of any family, up to `horizon`, meets the limits, if proven; else ''."""
    value, violation = certificate(rig, start, limit, horizon)
    return reason(rig, limit, horizon, violation) if value > 0.0 else ""

"""The rows of the shaping LP: every limit, linear in the unknowns [p, t] (p the family's inputs, t the
peak |u''|), as named blocks G [p, t] ≤ h — the one place they are assembled (a new limit is a new
block) — and the matching of rows between LPs that a warm start needs."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bases import Basis
from .response import unit_responses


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
    from rest (superposition, `unit_responses`)."""
    rig, n, T = problem.rig, basis.size, float(basis.breaks[-1])
    start = problem.start  # the free response: u = u_d + v_d s, z = e^{iws} z_d (response.py, no input)
    free_u, free_theta = start.u + start.v * pos_t, (np.exp(1j * rig.omega * pos_t) * start.z).imag / rig.omega
    columns = basis.columns.reshape(n, -1).T
    velocity, position, theta = (r.reshape(len(pos_t), -1) @ columns for r in
                                 unit_responses(basis.breaks, basis.columns.shape[2], rig.omega, rig.length, pos_t))
    acc = basis.values(acc_t)
    keys_acc, keys_pos = acc_t / T, pos_t / T

    def rows(G, last=0.0):  # [G, last]: the peak t enters the |u''| rows (and the shifted positions)
        return np.column_stack((G, np.full(len(G), last)))

    shift = shift * keys_pos ** 2  # per position row; the margin LP's rows: G p - shift t ≤ h + lift
    lift = -shift * problem.a_eff
    blocks = [LimitRows("peak+", rows(acc, -1.0), np.zeros(len(acc_t)), keys_acc),
              LimitRows("peak-", rows(-acc, -1.0), np.zeros(len(acc_t)), keys_acc),
              LimitRows("payload", rows(position - rig.length * theta, -shift),
                        problem.limit - (free_u - rig.length * free_theta) + lift, keys_pos),
              LimitRows("trolley", rows(position, -shift), problem.limit - free_u + lift, keys_pos)]
    if band is not None:  # robust rows: |residual| bounded over the length band
        blocks.append(LimitRows("band", rows(band[0]), band[1], np.arange(len(band[1]), dtype=float)))
    if rig.v_max is not None:
        blocks += [LimitRows("speed+", rows(velocity), np.full(len(pos_t), rig.v_max - start.v), keys_pos),
                   LimitRows("speed-", rows(-velocity), np.full(len(pos_t), rig.v_max + start.v), keys_pos)]
    if rig.rear_limit is not None:
        blocks += _rear_rows(rig.rear_limit, rows(position - rig.length * theta), free_u - rig.length * free_theta,
                             rows(position), free_u, keys_pos, shift, lift)
    blocks.append(LimitRows("peak >= 0", -np.eye(1, n + 1, n), np.zeros(1), np.zeros(1)))
    return blocks


def _rear_rows(rear: float, payload_rows, free_payload, trolley_rows, free_trolley, keys, shift=0.0,
               lift=0.0) -> list[LimitRows]:
    """LP rows of the rear limit: -x_p(s_i) ≤ R and -u(s_i) ≤ R on the position grid (`payload_rows`,
    `trolley_rows`: the [p, t] rows of x_p and u, t-column 0; `free_*`: their free responses); the margin
    LP's (shift > 0): -x - shift t ≤ R + lift."""
    moved = np.outer(np.broadcast_to(shift, len(keys)), np.eye(1, payload_rows.shape[1], payload_rows.shape[1] - 1))
    return [LimitRows("rear payload", -payload_rows - moved, rear + free_payload + lift, keys),
            LimitRows("rear trolley", -trolley_rows - moved, rear + free_trolley + lift, keys)]


def row_keys(blocks: list[LimitRows], rows) -> tuple:
    """(limit name of each row, key of each row) for row indices of the stacked blocks; () when a box row
    (negative index) is among them."""
    rows = np.asarray(rows, int)
    if rows.size == 0 or rows.min() < 0:
        return ()
    starts = np.cumsum([0] + [len(blk.h) for blk in blocks])
    which = np.searchsorted(starts, rows, side="right") - 1
    return [blocks[i].name for i in which.tolist()], np.concatenate([blk.keys for blk in blocks])[rows]


def match_rows(blocks: list[LimitRows], saved) -> list[int] | None:
    """Row indices of the stacked blocks nearest to the (limit names, keys) of an earlier LP's rows (every
    block's keys are sorted)."""
    if not saved:
        return None
    names, keys = saved
    rows, start, wanted = np.empty(len(keys), int), 0, np.array(names)
    found = 0
    for blk in blocks:
        mine = np.nonzero(wanted == blk.name)[0]
        if len(mine):
            if len(blk.keys) == 0:
                return None
            q = keys[mine]
            i = np.searchsorted(blk.keys, q)
            lo, hi = np.maximum(i - 1, 0), np.minimum(i, len(blk.keys) - 1)
            rows[mine] = start + np.where(np.abs(q - blk.keys[lo]) <= np.abs(blk.keys[hi] - q), lo, hi)
            found += len(mine)
        start += len(blk.h)
    return rows.tolist() if found == len(keys) else None

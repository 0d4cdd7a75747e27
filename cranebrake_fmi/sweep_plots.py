"""Figures of a sweep table (`cranebrake sweep --plot DIR`).

* ``vs_length.png`` / ``vs_speed.png`` — payload excursion (with the safety limit X, dashed) and stop
  time against cable length / speed, one panel column per family (shaper-N), one line per value of
  the other axis;
* ``residual_swing_heatmap.png`` — residual swing amplitude over length × speed, one panel per family;
* ``safety_envelope.png`` — the safety-zone envelope: the largest payload excursion over the whole
  sweep at each cable length (and per family), with the largest safety limit X for reference.

Where the sweep varies other keys too (accel, inputs within a family, ...), each point is the worst
case (maximum) over them. Error rows are left out.
"""
from __future__ import annotations

import math
import os
from collections import defaultdict

from cranebrake.plots import SWING_PER_RAD, SWING_UNIT


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _family(row) -> str:
    return f"{row['shaper']}-{row['inputs']}"


def _num(v):
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def _worst(rows, keys, metric):
    """{key tuple: max metric} over the rows (None metrics skipped)."""
    out = {}
    for r in rows:
        v = _num(r.get(metric))
        if v is None:
            continue
        k = tuple(r[key] for key in keys)
        out[k] = v if k not in out else max(out[k], v)
    return out


def _families(rows):
    return sorted({_family(r) for r in rows})


def _versus(plt, rows, x, other, path, units):
    fams = _families(rows)
    fig, axes = plt.subplots(2, len(fams), figsize=(4.2 * len(fams) + 0.8, 7), squeeze=False, sharex=True)
    others = sorted({r[other] for r in rows})
    cmap = plt.get_cmap("viridis")
    for j, fam in enumerate(fams):
        sub = [r for r in rows if _family(r) == fam]
        exc = _worst(sub, (other, x), "payload_max_excursion")
        lim = _worst(sub, (other, x), "safety_limit")
        stop = _worst(sub, (other, x), "stop_time")
        for k, o in enumerate(others):
            colour = cmap(k / max(1, len(others) - 1))
            label = f"{other} = {o:g} {units[other]}"
            xs = sorted(v for (oo, v) in exc if oo == o)
            if xs:
                axes[0, j].plot(xs, [exc[(o, v)] for v in xs], "o-", color=colour, label=label)
            xl = sorted(v for (oo, v) in lim if oo == o)
            if xl:
                axes[0, j].plot(xl, [lim[(o, v)] for v in xl], "--", color=colour, lw=1)
            xt = sorted(v for (oo, v) in stop if oo == o)
            if xt:
                axes[1, j].plot(xt, [stop[(o, v)] for v in xt], "o-", color=colour, label=label)
        axes[0, j].set_title(fam)
        axes[1, j].set_xlabel(f"{x} [{units[x]}]")
        for a in axes[:, j]:
            a.grid(alpha=0.3)
    axes[0, 0].set_ylabel("payload max excursion [m]\n(dashed: safety limit X)")
    axes[1, 0].set_ylabel("stop time [s]")
    axes[0, -1].legend(fontsize=8, loc="best")
    fig.suptitle(f"excursion and stop time vs {x}, per family")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _heatmap(plt, rows, path):
    import numpy as np
    from matplotlib.colors import LogNorm

    fams = _families(rows)
    lengths = sorted({r["length"] for r in rows})
    speeds = sorted({r["speed"] for r in rows})
    fig, axes = plt.subplots(1, len(fams), figsize=(4.2 * len(fams) + 1.2, 4.2), squeeze=False)
    grids = []
    for fam in fams:
        worst = _worst([r for r in rows if _family(r) == fam], ("speed", "length"), "residual_swing_amplitude")
        g = np.full((len(speeds), len(lengths)), np.nan)
        for (s, L), v in worst.items():
            g[speeds.index(s), lengths.index(L)] = v * SWING_PER_RAD
        grids.append(g)
    finite = np.concatenate([g[np.isfinite(g)] for g in grids]) if grids else np.array([])
    floor = 1e-20  # exact zeros would have no place on a log scale
    hi = max(float(finite.max()) if finite.size else 1.0, floor * 10)
    norm = LogNorm(vmin=max(floor, float(finite[finite > 0].min()) if (finite > 0).any() else floor), vmax=hi)
    image = None
    for a, fam, g in zip(axes[0], fams, grids):
        image = a.imshow(np.maximum(g, floor), origin="lower", aspect="auto", norm=norm, cmap="magma")
        a.set_xticks(range(len(lengths)), [f"{v:g}" for v in lengths], rotation=45)
        a.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        a.set_xlabel("cable length [m]")
        a.set_title(fam)
    axes[0, 0].set_ylabel("speed at e-stop [m/s]")
    if image is not None:
        fig.colorbar(image, ax=list(axes[0]), label=f"residual swing amplitude [{SWING_UNIT}]")
    fig.suptitle("residual swing (worst case per cell)")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _envelope(plt, rows, path):
    lengths = sorted({r["length"] for r in rows})
    overall = _worst(rows, ("length",), "payload_max_excursion")
    limit = _worst(rows, ("length",), "safety_limit")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    xs = [L for L in lengths if (L,) in overall]
    ys = [overall[(L,)] for L in xs]
    ax.fill_between(xs, 0, ys, color="tab:red", alpha=0.15, label="safety zone (all scenarios)")
    ax.plot(xs, ys, "o-", color="tab:red", lw=2, label="max payload excursion over the sweep")
    for fam in _families(rows):
        f = _worst([r for r in rows if _family(r) == fam], ("length",), "payload_max_excursion")
        fx = sorted(k[0] for k in f)
        ax.plot(fx, [f[(L,)] for L in fx], ".-", lw=0.8, alpha=0.8, label=fam)
    lx = [L for L in lengths if (L,) in limit]
    ax.plot(lx, [limit[(L,)] for L in lx], "k--", lw=1, label="max safety limit X")
    ax.set_xlabel("cable length [m]")
    ax.set_ylabel("distance past the e-stop point [m]")
    ax.set_title("safety-zone envelope vs cable length")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sweep(rows, folder, swept=()) -> list[str]:
    """Write the four figures of the ok rows into `folder`; returns their paths."""
    ok = [r for r in rows if r.get("status") == "ok"]
    os.makedirs(folder, exist_ok=True)
    if not ok:
        return []
    plt = _pyplot()
    units = defaultdict(str, length="m", speed="m/s")
    paths = [os.path.join(folder, name) for name in
             ("vs_length.png", "vs_speed.png", "residual_swing_heatmap.png", "safety_envelope.png")]
    _versus(plt, ok, "length", "speed", paths[0], units)
    _versus(plt, ok, "speed", "length", paths[1], units)
    _heatmap(plt, ok, paths[2])
    _envelope(plt, ok, paths[3])
    return paths

"""Figures of a sweep table (`cranebrake sweep --plot DIR`).

* ``vs_length.png`` / ``vs_speed.png`` — payload excursion (with the safety limit X, black dashed) and stop
  time against cable length / speed, one panel column per family (family-N), one line per value of
  the other axis; each row of panels shares its y axis;
* ``residual_swing_heatmap.png`` — residual swing amplitude over length × speed, one panel per family:
  cells at rest (≤ the planner's AT_REST_TOL) in one colour, a log colour scale only above it;
* ``safety_envelope.png`` — the safety-zone envelope: the largest payload excursion over the whole
  sweep at each cable length (and per family, hollow markers that stay visible where they coincide),
  with the largest safety limit X for reference.

Where the sweep varies other keys too (a_max, inputs within a family, ...), each point is the worst
case (maximum) over them. Error rows are left out. :func:`sweep_figures` builds the Figures,
:func:`plot_sweep` writes them; every legend sits outside the axes.
"""
from __future__ import annotations

import math
import os
from collections import defaultdict

from cranebrake.plan import AT_REST_TOL
from cranebrake.plots import OUTSIDE_RIGHT, SWING_PER_RAD, SWING_UNIT, pyplot, save_figure

FIGURES = ("vs_length.png", "vs_speed.png", "residual_swing_heatmap.png", "safety_envelope.png")
REST_COLOUR = "#a6d96a"
#: mrad: residual swing at or below which a cell is drawn "at rest" (the planner's AT_REST_TOL).
REST_TOL = AT_REST_TOL * SWING_PER_RAD
MARKERS = "osD^vP*X"


def _family(row) -> str:
    return f"{row['family']}-{row['inputs']}"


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


def _versus(plt, rows, x, other, units):
    fams = _families(rows)
    fig, axes = plt.subplots(2, len(fams), figsize=(4.2 * len(fams) + 2.5, 7), squeeze=False, sharex=True,
                             sharey="row", layout="constrained")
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
                axes[0, j].plot(xl, [lim[(o, v)] for v in xl], "--", color="k", lw=1, zorder=3,
                                label="safety limit X")
            xt = sorted(v for (oo, v) in stop if oo == o)
            if xt:
                axes[1, j].plot(xt, [stop[(o, v)] for v in xt], "o-", color=colour, label=label)
        axes[0, j].set_title(fam)
        axes[1, j].set_xlabel(f"{x} [{units[x]}]")
        for a in axes[:, j]:
            a.grid(alpha=0.3)
    axes[0, 0].set_ylabel("payload max excursion [m]")
    axes[1, 0].set_ylabel("stop time [s]")
    handles = {}
    for a in axes.ravel():
        for line in a.get_lines():
            handles.setdefault(line.get_label(), line)
    handles["safety limit X"] = handles.pop("safety limit X", None)  # last in the legend
    handles = {k: v for k, v in handles.items() if v is not None}
    fig.legend(handles.values(), handles.keys(), loc="outside right upper", fontsize=8)
    fig.suptitle(f"excursion and stop time vs {x}, per family (worst case per point)")
    return fig


def _swing_norm(swinging):
    """Colour scale of the residual swings above the at-rest tolerance: logarithmic when they span two
    decades or more, else linear from 0 (so colour differences stay proportional); None without any."""
    from matplotlib.colors import LogNorm, Normalize

    if not swinging.size:
        return None
    lo, hi = float(swinging.min()), float(swinging.max())
    return LogNorm(vmin=lo, vmax=hi) if hi >= 100.0 * lo else Normalize(vmin=0.0, vmax=hi)


def _heatmap(plt, rows):
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fams = _families(rows)
    lengths = sorted({r["length"] for r in rows})
    speeds = sorted({r["speed"] for r in rows})
    fig, axes = plt.subplots(1, len(fams), figsize=(4.2 * len(fams) + 1.5, 4.8), squeeze=False,
                             layout="constrained")
    grids = []
    for fam in fams:
        worst = _worst([r for r in rows if _family(r) == fam], ("speed", "length"), "residual_swing_amplitude")
        g = np.full((len(speeds), len(lengths)), np.nan)
        for (s, L), v in worst.items():
            g[speeds.index(s), lengths.index(L)] = v * SWING_PER_RAD
        grids.append(g)
    values = np.concatenate([g.ravel() for g in grids])
    swinging = values[values > REST_TOL]
    norm = _swing_norm(swinging)
    image = None
    for a, fam, g in zip(axes[0], fams, grids):
        with np.errstate(invalid="ignore"):
            rest, moving = g <= REST_TOL, g > REST_TOL
        a.imshow(np.where(rest, 1.0, np.nan), origin="lower", aspect="auto", cmap=ListedColormap([REST_COLOUR]),
                 vmin=0.0, vmax=1.0)
        if norm is not None and moving.any():
            image = a.imshow(np.where(moving, g, np.nan), origin="lower", aspect="auto", norm=norm, cmap="magma")
            for i, j in zip(*np.nonzero(moving)):
                shade = norm(g[i, j])
                a.text(j, i, f"{g[i, j]:.2g}", ha="center", va="center", fontsize=7,
                       color="k" if shade > 0.6 else "w")
        a.set_xticks(range(len(lengths)), [f"{v:g}" for v in lengths], rotation=45)
        a.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        a.set_xlabel("cable length [m]")
        a.set_title(fam)
    axes[0, 0].set_ylabel("speed at e-stop [m/s]")
    if image is not None:
        fig.colorbar(image, ax=list(axes[0]), label=f"residual swing amplitude [{SWING_UNIT}]\n"
                                                     f"(above the at-rest tolerance {REST_TOL:g} {SWING_UNIT})")
    handles = []
    if (values <= REST_TOL).any():
        handles.append(Patch(color=REST_COLOUR, label=f"at rest: ≤ {REST_TOL:g} {SWING_UNIT} "
                                                      f"(the planner's AT_REST_TOL = {AT_REST_TOL:g} rad)"))
    if np.isnan(values).any():
        handles.append(Patch(facecolor="white", edgecolor="0.5", label="no ok run"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncol=len(handles))
    fig.suptitle("residual swing (worst case per cell)")
    return fig


def _envelope(plt, rows):
    lengths = sorted({r["length"] for r in rows})
    overall = _worst(rows, ("length",), "payload_max_excursion")
    limit = _worst(rows, ("length",), "safety_limit")
    fig, ax = plt.subplots(figsize=(9, 4.5), layout="constrained")
    xs = [L for L in lengths if (L,) in overall]
    ys = [overall[(L,)] for L in xs]
    ax.fill_between(xs, 0, ys, color="tab:red", alpha=0.12, lw=0, label="safety zone (all scenarios)")
    ax.plot(xs, ys, "-", color="tab:red", lw=6, alpha=0.35, zorder=2, label="max payload excursion over the sweep")
    fams = _families(rows)
    for k, fam in enumerate(fams):  # hollow markers, largest first, so families that coincide stay visible
        f = _worst([r for r in rows if _family(r) == fam], ("length",), "payload_max_excursion")
        fx = sorted(k[0] for k in f)
        ax.plot(fx, [f[(L,)] for L in fx], "-", marker=MARKERS[k % len(MARKERS)], mfc="none", lw=0.8, zorder=3,
                ms=max(4.0, 12.0 - 2.0 * k), label=fam)
    lx = [L for L in lengths if (L,) in limit]
    ax.plot(lx, [limit[(L,)] for L in lx], "k--", lw=1, zorder=4, label="max safety limit X")
    ax.set_xlabel("cable length [m]")
    ax.set_ylabel("distance past the e-stop point [m]")
    ax.set_title("safety-zone envelope vs cable length")
    ax.grid(alpha=0.3)
    ax.legend(**OUTSIDE_RIGHT)
    return fig


def sweep_figures(rows) -> dict:
    """{file name: Figure} of the ok rows (empty without any)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    if not ok:
        return {}
    plt = pyplot()
    units = defaultdict(str, length="m", speed="m/s")
    return dict(zip(FIGURES, (_versus(plt, ok, "length", "speed", units), _versus(plt, ok, "speed", "length", units),
                              _heatmap(plt, ok), _envelope(plt, ok))))


def plot_sweep(rows, folder, swept=()) -> list[str]:
    """Write the four figures of the ok rows into `folder`; returns their paths."""
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name, fig in sweep_figures(rows).items():
        paths.append(os.path.join(folder, name))
        save_figure(fig, paths[-1], dpi=120)
    return paths

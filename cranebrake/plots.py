"""Figures a control engineer looks at first: command, trolley velocity, swing, positions with the limit.

`plan_figure` / `compare_figure` build the matplotlib Figure (so tests can read its artists);
`plot_plan` / `plot_compare` write it to a PNG. Every legend sits outside its axes.
"""
from __future__ import annotations

import os

import numpy as np

#: The one unit of the swing angle in every figure (plan, compare, cosim, sweep); JSON and CSV stay in rad.
SWING_UNIT, SWING_PER_RAD = "mrad", 1e3
#: m: rounding allowed before a compared stop's payload counts as beyond X (as cranebrake_fmi.excursion).
BEYOND_X_TOL = 1e-9
FASTEST_LABEL = "fastest stop within X"
#: Where an axes' legend goes: right of the axes, top aligned (it never covers data).
OUTSIDE_RIGHT = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 130) -> None:
    """Write `fig` to `path` (folders created) and close it."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)


def plan_figure(plan, tail: float = 1.0):
    """Four stacked panels over the plan and `tail` s after it: trolley acceleration u'', velocity u',
    swing θ, and positions u, x_p with the safety limit X (travel frame, relative to the trolley at the e-stop)."""
    plt = pyplot()
    t = np.linspace(0.0, plan.duration + tail, 4000)
    s = plan.at_time(t)
    rig = plan.rig
    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(10, 9), layout="constrained")
    fig.suptitle(f"{plan.name}: L = {rig.length:g} m, v = {plan.state.speed:g} m/s, a_max = {rig.a_max:g} m/s²")
    ax[0].plot(t, s.acceleration, drawstyle="steps-post", label="command u''")
    ax[0].axhline(rig.a_max, color="r", ls=":", lw=1, label=f"±a_max = ±{rig.a_max:g} m/s²")
    ax[0].axhline(-rig.a_max, color="r", ls=":", lw=1)
    ax[0].set_ylabel("trolley acceleration\nu'' [m/s²]")
    ax[1].plot(t, s.velocity, label="trolley u'")
    if rig.v_max is not None:
        ax[1].axhline(rig.v_max, color="r", ls=":", lw=1, label=f"±v_max = ±{rig.v_max:g} m/s")
        ax[1].axhline(-rig.v_max, color="r", ls=":", lw=1)
    ax[1].set_ylabel("trolley velocity\nu' [m/s]")
    ax[2].plot(t, SWING_PER_RAD * s.theta, label=f"θ (residual {SWING_PER_RAD * plan.residual_swing_amplitude:.1e}"
                                                  f" {SWING_UNIT})")
    ax[2].set_ylabel(f"swing angle\nθ [{SWING_UNIT}]")
    ax[3].plot(t, s.position, label="trolley u")
    ax[3].plot(t, s.payload_position, label="payload x_p")
    if plan.safety_limit is not None:
        ax[3].axhline(plan.safety_limit, color="r", ls="--", lw=1, label=f"safety limit X = {plan.safety_limit:.4f} m")
    if rig.rear_limit is not None:
        ax[3].axhline(-rig.rear_limit, color="m", ls="--", lw=1, label=f"rear limit -R = {-rig.rear_limit:.4f} m")
    ax[3].set_ylabel("position past the\ne-stop point [m]")
    ax[3].set_xlabel("time since e-stop [s]")
    for a in ax:
        a.grid(alpha=0.3)
        if plan.stage is not None:
            a.axvline(plan.stage.duration_applied, color="0.6", lw=0.8,
                      label=f"end of braking stage t_d = {plan.stage.duration_applied:.3f} s")
        a.legend(**OUTSIDE_RIGHT)
    return fig


def plot_plan(plan, path: str, tail: float = 1.0) -> None:
    """Write :func:`plan_figure` to `path` (PNG)."""
    save_figure(plan_figure(plan, tail), path)


def _group(name: str) -> str:
    return "proposed" if name.startswith("proposed") else "fastest" if name == "time-optimal" else "baseline"


GROUPS = {"proposed": ("tab:blue", "proposed method"),
          "fastest": ("tab:green", f"time-optimal ({FASTEST_LABEL})"),
          "baseline": ("tab:gray", "classic baselines")}


def compare_figure(plans):
    """The paper's Fig. 7 made readable: stop time, payload excursion, residual swing, peak acceleration;
    bars of stops whose payload goes beyond X hatched; one legend below the panels."""
    from matplotlib.patches import Patch

    from .plan import AT_REST_TOL

    plt = pyplot()
    names = [p.name for p in plans]
    limit = next((p.safety_limit for p in plans if p.safety_limit is not None), None)
    beyond = [limit is not None and p.payload_max_excursion > limit + BEYOND_X_TOL * max(1.0, abs(limit))
              for p in plans]
    residual = [SWING_PER_RAD * p.residual_swing_amplitude for p in plans]
    metrics = [("stop time [s]", [p.duration if p.at_rest else np.nan for p in plans]),
               ("payload max excursion [m]", [p.payload_max_excursion for p in plans]),
               (f"residual swing [{SWING_UNIT}]", residual),
               ("peak acceleration [m/s²]", [p.peak_acceleration for p in plans])]
    fig, ax = plt.subplots(2, 2, figsize=(12, 8), layout="constrained")
    colors = [GROUPS[_group(n)][0] for n in names]
    hatches = ["///" if b else "" for b in beyond]
    for a, (label, values) in zip(ax.ravel(), metrics):
        a.barh(names, np.nan_to_num(values), color=colors, hatch=hatches, edgecolor="white")
        a.set_xlabel(label)
        a.invert_yaxis()
        a.grid(axis="x", alpha=0.3)
    for i, v in enumerate(metrics[0][1]):
        if not np.isfinite(v):
            ax[0, 0].text(0.0, i, " never at rest", va="center", fontsize=8, color="0.3")
    for i, v in enumerate(residual):
        if v <= SWING_PER_RAD * AT_REST_TOL:
            ax[1, 0].text(0.0, i, " at rest", va="center", fontsize=8, color="0.3")
    handles = [Patch(color=c, label=text) for c, text in GROUPS.values()]
    if any(beyond):
        handles.append(Patch(facecolor="tab:gray", hatch="///", edgecolor="white", label="payload beyond X"))
    fastest = next((p for p in plans if p.name == "time-optimal"), None)
    if fastest is not None:
        handles.append(ax[0, 0].axvline(fastest.duration, color="k", ls="--", lw=1,
                                        label=f"{FASTEST_LABEL} = {fastest.duration:.3f} s"))
    if limit is not None:
        handles.append(ax[0, 1].axvline(limit, color="r", ls="--", lw=1, label=f"safety limit X = {limit:.4f} m"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=9)
    r = plans[0].rig
    fig.suptitle(f"Emergency stop compared: L = {r.length:g} m, v = {plans[0].state.speed:g} m/s, a_max = {r.a_max:g} m/s²")
    return fig


def plot_compare(plans, path: str) -> None:
    """Write :func:`compare_figure` to `path` (PNG)."""
    save_figure(compare_figure(plans), path)

"""Figures a control engineer looks at first: command, trolley velocity, swing, positions with the limit."""
from __future__ import annotations

import os

import numpy as np

#: The one unit of the swing angle in every figure (plan, compare, cosim, sweep); JSON and CSV stay in rad.
SWING_UNIT, SWING_PER_RAD = "mrad", 1e3


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fig.savefig(path, dpi=130)


def plot_plan(plan, path: str, tail: float = 1.0) -> None:
    """Four stacked panels over the plan and `tail` s after it: u'', u', θ, and u, x_p with X."""
    plt = _pyplot()
    t = np.linspace(0.0, plan.duration + tail, 4000)
    s = plan.at_time(t)
    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(8, 9))
    title = f"{plan.name}: L = {plan.rig.length:g} m, v = {plan.state.speed:g} m/s, a_max = {plan.rig.a_max:g} m/s²"
    fig.suptitle(title)
    ax[0].plot(t, s.acceleration, drawstyle="steps-post")
    ax[0].axhline(plan.rig.a_max, color="r", ls=":", lw=1)
    ax[0].axhline(-plan.rig.a_max, color="r", ls=":", lw=1, label="±a_max")
    ax[0].set_ylabel("u'' [m/s²]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, s.velocity)
    ax[1].set_ylabel("u' [m/s]")
    ax[2].plot(t, SWING_PER_RAD * s.theta)
    ax[2].set_ylabel(f"θ [{SWING_UNIT}]")
    ax[3].plot(t, s.position, label="trolley u")
    ax[3].plot(t, s.payload_position, label="payload x_p")
    if plan.safety_limit is not None:
        ax[3].axhline(plan.safety_limit, color="r", ls="--", lw=1, label=f"safety limit X = {plan.safety_limit:.4f} m")
    if plan.rig.rear_limit is not None:
        ax[3].axhline(-plan.rig.rear_limit, color="m", ls="--", lw=1, label=f"rear limit -R = {-plan.rig.rear_limit:.4f} m")
    if plan.rig.v_max is not None:
        for sign in (1, -1):
            ax[1].axhline(sign * plan.rig.v_max, color="r", ls=":", lw=1, label="±v_max" if sign > 0 else None)
        ax[1].legend(loc="upper right")
    ax[3].set_ylabel("position [m]")
    ax[3].set_xlabel("time since e-stop [s]")
    ax[3].legend(loc="lower right")
    for a in ax:
        a.grid(alpha=0.3)
        if plan.stage is not None:
            a.axvline(plan.stage.duration_applied, color="0.6", lw=0.8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_compare(plans, path: str) -> None:
    """The paper's Fig. 7 made readable: stop time, payload excursion, residual swing, peak acceleration."""
    plt = _pyplot()
    names = [p.name for p in plans]
    metrics = [("stop time [s] (none: never at rest)", [p.duration if p.at_rest else np.nan for p in plans]),
               ("payload max excursion [m]", [p.payload_max_excursion for p in plans]),
               (f"residual swing [{SWING_UNIT}]", [SWING_PER_RAD * p.residual_swing_amplitude for p in plans]),
               ("peak acceleration [m/s²]", [p.peak_acceleration for p in plans])]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    colors = ["tab:blue" if n.startswith("proposed") else "tab:green" if n == "time-optimal" else "tab:gray"
              for n in names]
    for a, (label, values) in zip(ax.ravel(), metrics):
        a.barh(names, values, color=colors)
        for i, v in enumerate(values):
            if not np.isfinite(v):
                a.text(0.0, i, " never at rest", va="center", fontsize=8, color="0.3")
        a.set_xlabel(label)
        a.invert_yaxis()
        a.grid(axis="x", alpha=0.3)
    fastest = next((p for p in plans if p.name == "time-optimal"), None)
    if fastest is not None:
        ax[0, 0].axvline(fastest.duration, color="k", ls="--", lw=1, label="physical limit (time-optimal)")
        ax[0, 0].legend(loc="lower right")
    limit = next((p.safety_limit for p in plans if p.safety_limit is not None), None)
    if limit is not None:
        ax[0, 1].axvline(limit, color="r", ls="--", lw=1, label="safety limit X")
        ax[0, 1].legend(loc="lower right")
    r = plans[0].rig
    fig.suptitle(f"Emergency stop compared: L = {r.length:g} m, v = {plans[0].state.speed:g} m/s, a_max = {r.a_max:g} m/s²")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)

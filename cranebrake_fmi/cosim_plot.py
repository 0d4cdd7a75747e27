"""The figure of one co-simulation (`cranebrake cosim --plot`): command, positions with the safety limit X,
swing; positions are measured from the trolley at the plan start in the direction of travel, the point
the planner's X is measured from, so the X line sits at y = X."""
from __future__ import annotations

from cranebrake.plots import OUTSIDE_RIGHT, SWING_PER_RAD, SWING_UNIT, pyplot


def cosim_figure(result):
    """The Figure of a :class:`~cranebrake_fmi.results.CosimResult` (matplotlib Agg)."""
    plt = pyplot()
    s, m = result.scenario, result.metrics()
    d, k0 = result.direction, result.plan_start_index
    origin = result.x_trolley[k0]
    t_e = result.t[result.estop_index]
    rest = result.rest_index
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(10, 8), layout="constrained")
    fig.suptitle(f"co-simulation ({result.engine}): L = {s.length:g} m, v = {s.speed:g} m/s, "
                 f"a_max = {s.a_max:g} m/s², {s.family} N = {s.inputs}, h = {s.step * 1e3:g} ms")
    ax[0].plot(result.t, result.a_cmd, drawstyle="steps-post", label="a_cmd")
    ax[0].axhline(s.a_max, color="r", ls=":", lw=1, label=f"±a_max = ±{s.a_max:g} m/s²")
    ax[0].axhline(-s.a_max, color="r", ls=":", lw=1)
    ax[0].set_ylabel("trolley acceleration\ncommand [m/s²]")
    ax[1].plot(result.t, d * (result.x_trolley - origin), label="trolley")
    ax[1].plot(result.t, d * (result.x_payload - origin), label="payload")
    ax[1].axhline(m["safety_limit"], color="r", ls="--", lw=1, label=f"safety limit X = {m['safety_limit']:.4f} m")
    if s.rear_limit is not None:
        ax[1].axhline(-s.rear_limit, color="m", ls="--", lw=1, label=f"rear limit -R = {-s.rear_limit:g} m")
    ax[1].set_ylabel(f"position past the trolley\nat the plan start (t = {result.t[k0]:g} s) [m]")
    residual = SWING_PER_RAD * m["residual_swing_amplitude"]
    ax[2].plot(result.t, SWING_PER_RAD * result.theta, label=f"θ (residual {residual:.1e} {SWING_UNIT})")
    ax[2].set_ylabel(f"swing θ [{SWING_UNIT}]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.axvline(t_e, color="0.5", lw=0.8, label=f"e-stop requested, t = {t_e:g} s")
        if rest is not None:
            a.axvline(result.t[rest], color="0.5", lw=0.8, ls="--",
                      label=f"at rest, t = {result.t[rest]:g} s (stop {m['stop_time']:.4g} s)")
        a.legend(**OUTSIDE_RIGHT)
    return fig

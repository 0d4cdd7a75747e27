"""Regenerate the speed-limit / rear-limit table of docs/results.md (issue 12).

For L = 0.5, 1, 2, 5, 10 m and v = 0.27, 1.0 m/s (a_max = 0.9 m/s², steps N = 4, the CLI's default
family and search; where that is infeasible also time-optimal), four settings: the paper's default (no limits), v_max = the travel speed, and rear
limits R = 0 and 0.1 m. Every feasible plan is integrated by the independent ODE (cranebrake.verify,
DOP853, sampled every 0.1 ms) and checked: residual swing, trolley stopped, x_p and u ≤ X, |u''| ≤ a_max,
|u'| ≤ v_max, u and x_p ≥ -R. The table reports what the ODE measured. The section between the markers
in docs/results.md is replaced (docs/scripts/limit_and_robust.py keeps it when it rewrites the page).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from cranebrake import EStopState, Rig, plan_stop, verify

ROOT = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- limits-table: begin -->", "<!-- limits-table: end -->"
LENGTHS, SPEEDS, A_MAX, FAMILY, N = (0.5, 1.0, 2.0, 5.0, 10.0), (0.27, 1.0), 0.9, "steps", 4
TOL = 1e-9  # m, m/s: rounding allowed on the 0.1 ms grid


SECOND_PERIODS = 3  # the time-optimal second try searches shaping times up to this many swing periods


def settings(speed: float):
    """(name, v_max, R) of the four settings."""
    return [("paper default", None, None), (f"v_max = {speed:g} m/s", speed, None),
            ("R = 0 m", None, 0.0), ("R = 0.1 m", None, 0.1)]


def plans(rig: Rig, speed: float):
    """The steps-N plan, and when it is infeasible the time-optimal one (the physical limit), searched up to
    SECOND_PERIODS swing periods (its full 20-period search of an infeasible rig takes minutes here)."""
    first = plan_stop(rig, EStopState(speed), FAMILY, N)
    yield first
    if not first.feasible:
        yield plan_stop(rig, EStopState(speed), "time-optimal", max_shaping_time=SECOND_PERIODS * rig.period)


def verified(plan) -> dict:
    """The plan's trajectory by the ODE, every limit checked (AssertionError names the one broken)."""
    rig, s = plan.rig, plan.state.in_travel_frame(plan.direction)
    segs = [seg.as_dict() for seg in plan.segments]
    traj = verify.simulate(segs, rig.length, rig.gravity, s.speed, s.angle, s.rate, t_end=plan.duration, dt=1e-4)
    final = verify.final_state(segs, rig.length, rig.gravity, s.speed, s.angle, s.rate)
    residual = math.hypot(final[2], final[3] / rig.omega)
    assert residual <= 1e-8 and abs(final[1]) <= 1e-9, "not at rest"
    assert max(traj.x_payload.max(), traj.u.max()) <= plan.safety_limit + TOL, "passes X"
    assert np.abs(traj.acceleration).max() <= rig.a_max * (1 + 1e-12), "exceeds a_max"
    if rig.v_max is not None:
        assert np.abs(traj.v).max() <= rig.v_max + TOL, "exceeds v_max"
    rear = -min(traj.u.min(), traj.x_payload.min())
    if rig.rear_limit is not None:
        assert rear <= rig.rear_limit + TOL, "passes the rear limit"
    return dict(X=max(traj.x_payload.max(), traj.u.max()), reverse=max(0.0, -traj.v.min()), rear=max(rear, 0.0) + 0.0,
                trolley_end=final[0], residual=residual)


def table() -> list[str]:
    lines = ["| L [m] | v [m/s] | setting | plan | X [m] | stop time [s] | peak reverse speed [m/s] "
             "| rear travel [m] | trolley ends [m] | ODE residual [rad] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for L in LENGTHS:
        for v in SPEEDS:
            for name, v_max, rear in settings(v):
                t0 = time.perf_counter()
                for plan in plans(Rig(L, A_MAX, v_max=v_max, rear_limit=rear), v):
                    row = f"| {L:g} | {v:g} | {name} | {plan.name} |"
                    if plan.feasible:
                        m = verified(plan)
                        lines.append(f"{row} {m['X']:.4f} | {plan.duration:.4f} | {m['reverse']:.4f} | "
                                     f"{m['rear']:.4f} | {m['trolley_end']:+.4f} | {m['residual']:.1e} |")
                    else:
                        lines.append(f"{row} {plan.safety_limit:.4f} | infeasible: {plan.reason} | | | | |")
                    print(f"L {L:g} v {v:g} {name} {plan.name}: {'ok' if plan.feasible else 'infeasible'} "
                          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
                    t0 = time.perf_counter()
    return lines


def section() -> str:
    return "\n".join([
        BEGIN,
        "## Speed limit and rear limit (issue 12)",
        "",
        "Regenerate with `.venv/bin/python docs/scripts/limits_table.py`. a_max = 0.9 m/s², "
        f"{FAMILY} N = {N}, shortest shaping time (the CLI's default). `v_max` binds in both stages (the braking "
        "holds -v_max, docs/limits.md); `R` keeps trolley and payload within R behind the trolley's e-stop "
        "position. Every number is measured by the independent ODE (DOP853, 0.1 ms grid) on the plan's command, "
        "which also checked every limit: at rest, within X, |u''| ≤ a_max, |u'| ≤ v_max, u, x_p ≥ -R. "
        "X is the farthest point reached; rear travel = how far behind the e-stop point the trolley or payload "
        "gets (max of -u, -x_p, 0); trolley ends = its final position. An infeasible row gives the planner's "
        "reason and the braking stage's X. Where steps N = 4 is infeasible the time-optimal family (the physical "
        f"limit) is tried too, with shaping times up to {SECOND_PERIODS} swing periods.",
        "",
        *table(),
        END,
    ])


def main() -> int:
    path = ROOT / "docs" / "results.md"
    text = path.read_text()
    new = section()
    if BEGIN in text:
        head, rest = text.split(BEGIN, 1)
        text = head + new + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + new + "\n"
    path.write_text(text)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A plan as a table a PLC or drive can replay: `cranebrake plan --csv FILE [--cycle-time DT]`.

Columns (the contract, SI units, time from the e-stop, positions from the trolley at the e-stop, x in the
command line's axis, i.e. the sign of the speed given):
`time, acceleration, velocity, position, theta, dtheta, payload_position`.

With a cycle time h the plan is made on the h grid (method.md §6), so its command is constant over
every cycle; row k is the cycle point t_k = k·h, `acceleration` is the command held over [t_k, t_k+1)
and the other columns are the exact linear-plant state at t_k. Replaying the accelerations as a
zero-order hold reproduces the other columns and ends at rest. The last row is the end of the stop
(acceleration 0 from then on).

Without a cycle time the rows are a 1 ms sampling of the continuous plan (u'' at each sample).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

COLUMNS = ("time", "acceleration", "velocity", "position", "theta", "dtheta", "payload_position")
SAMPLING = 1e-3   # s, without a cycle time


def held_commands(plan, cycle: float) -> np.ndarray:
    """The command of each cycle [k·h, (k+1)·h) of a plan made on the h grid (travel frame).
    Raises ValueError if the command is not constant over a cycle (a plan not on that grid)."""
    n = int(round(plan.duration / cycle))
    if abs(n * cycle - plan.duration) > 1e-9 * max(1.0, plan.duration):
        raise ValueError(f"the plan's duration {plan.duration!r} s is not a whole number of cycles of {cycle!r} s")
    held = np.empty(n)
    for k in range(n):
        t0, t1 = k * cycle, (k + 1) * cycle
        first, mid, last = (plan.command_at(t) for t in (t0 + 0.01 * cycle, t0 + 0.5 * cycle, t1 - 0.01 * cycle))
        scale = max(1.0, abs(mid)) * 1e-9
        if abs(first - mid) > scale or abs(last - mid) > scale:
            raise ValueError(f"the command is not constant over the cycle [{t0:.6g}, {t1:.6g}) s: "
                             "plan with the same cycle time")
        held[k] = mid
    return held


def plan_table(plan, cycle_time: float | None = None) -> dict[str, np.ndarray]:
    """The columns of :data:`COLUMNS` for a feasible plan (see the module docstring)."""
    if not plan.feasible:
        raise ValueError(f"no feasible plan to export: {plan.reason}")
    if cycle_time:
        held = held_commands(plan, cycle_time)
        t = np.arange(len(held) + 1) * cycle_time
        acceleration = np.append(held, 0.0)
    else:
        t = np.arange(int(math.ceil(plan.duration / SAMPLING - 1e-9)) + 1) * SAMPLING
        acceleration = None
    s = plan.at_time(t)
    if acceleration is None:
        acceleration = np.asarray(s.acceleration, float)
    d = plan.direction   # travel frame -> the caller's x axis
    return {"time": t, "acceleration": d * acceleration, "velocity": d * s.velocity, "position": d * s.position,
            "theta": d * s.theta, "dtheta": d * s.dtheta, "payload_position": d * s.payload_position}


def write_plan_csv(plan, path, cycle_time: float | None = None) -> int:
    """Write :func:`plan_table` to `path` (full precision); returns the number of rows."""
    table = plan_table(plan, cycle_time)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        for row in zip(*(table[c] for c in COLUMNS)):
            writer.writerow([repr(float(v)) for v in row])
    return len(table["time"])

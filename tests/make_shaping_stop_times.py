#!/usr/bin/env python3
"""Regenerates tests/data/shaping_stop_times.json: the stop times plan_stop gives over a few rigs x {steps,
poly} x N in {3, 4, 5, 8, 12} x {no limit, v_max, rear limit, 5 ms grid}, computed by the planner at the
revision the shaping stage's building blocks (bases, conditions, limit rows) were ported to C (84984ca, with
those three modules in pure Python: tests/oracle/bases.py, conditions.py, limit_rows.py); the whole planner
cannot run on the frozen oracle modules at test time, so tests/unit/test_core_shaping_parts.py compares the
ported planner with these.

  .venv/bin/python tests/make_shaping_stop_times.py

It records whatever `cranebrake` it imports: to regenerate the reference, run it on 84984ca's package, e.g.
`git archive 84984ca cranebrake | tar -x -C /tmp/ref`, build its core there
(`gcc -std=c99 -O2 -ffp-contract=off -fPIC -shared -o cranebrake/_cbcore$(python3-config --extension-suffix)
cranebrake/core/*.c -lm`) and run this script from outside the checkout with
`PYTHONPATH=/tmp/ref:<the venv's site-packages> .venv/bin/python -S`.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "data" / "shaping_stop_times.json"
RIGS = [(0.3, 0.5, 1.5), (2.5, 1.1, 0.8), (12.0, 1.6, 0.4)]  # (L m, v m/s, a_max m/s²)
FAMILIES = ("steps", "poly")
INPUTS = (3, 4, 5, 8, 12)
LIMITS = ("none", "v_max", "rear", "grid")


def cases():
    """(rig kwargs, speed, family, N, limit, cycle time) of every case."""
    for length, speed, a_max in RIGS:
        for limit in LIMITS:
            rig = {"length": length, "a_max": a_max}
            if limit == "v_max":
                rig["v_max"] = 1.05 * speed
            if limit == "rear":
                rig["rear_limit"] = 0.05
            for family in FAMILIES:
                for n in INPUTS:
                    yield rig, speed, family, n, limit, 0.005 if limit == "grid" else None


def plan(rig, speed, family, n, cycle):
    from cranebrake import EStopState, Rig, plan_stop
    return plan_stop(Rig(**rig), EStopState(speed), family, n, cycle_time=cycle)


def main() -> None:
    sys.path.insert(0, str(HERE))
    rows = []
    for rig, speed, family, n, limit, cycle in cases():
        p = plan(rig, speed, family, n, cycle)
        rows.append({"rig": rig, "speed": speed, "family": family, "inputs": n, "limit": limit, "cycle_time": cycle,
                     "feasible": p.feasible, "shaping_time": p.shaping_time, "stop_time": p.stop_time,
                     "reason": p.reason})
        print(family, n, limit, rig, p.feasible, p.stop_time, flush=True)
    OUT.write_text(json.dumps({"cases": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()

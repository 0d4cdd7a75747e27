#!/usr/bin/env python3
"""Regenerates tests/data/robust_stop_times.json: the stop times plan_stop gives for robust requests (E in
{0.05, 0.1, 0.2}) over two rigs x {steps, poly} x N in 3..8 x {continuous, 5 ms grid} x {no limit, v_max, rear
limit}, searched up to MAX_PERIODS swing periods (a robust search that finds nothing scans every shaping time
up to there: 20 periods on a 5 ms grid take minutes in Python), recorded from the planner at the revision where a robust band still took the Python exchange and
search (exchange.py, shortest_search.py: 4457e05). tests/unit/test_core_search.py compares the core's robust
search (cb_problem.c's band) with these and with the frozen originals (tests/oracle/feasibility.py).

  .venv/bin/python tests/make_robust_stop_times.py

It records whatever `cranebrake` it imports: to regenerate the reference, run it on 4457e05's package (see
tests/make_shaping_stop_times.py for how to build an old revision's core outside the checkout).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "data" / "robust_stop_times.json"
RIGS = [(0.5, 0.27, 0.9), (2.5, 1.1, 0.8)]  # (L m, v m/s, a_max m/s²)
FAMILIES = ("steps", "poly")
INPUTS = (3, 4, 5, 6, 7, 8)
TOLERANCES = (0.05, 0.1, 0.2)
LIMITS = ("none", "v_max", "rear")
CYCLES = (None, 0.005)
MAX_PERIODS = 6


def cases():
    """(rig kwargs, speed, family, N, limit, cycle time, E) of every case: E cycles through TOLERANCES,
    shifted by one per run of N."""
    k = 0
    for length, speed, a_max in RIGS:
        for limit in LIMITS:
            rig = {"length": length, "a_max": a_max}
            if limit == "v_max":
                rig["v_max"] = 1.05 * speed
            if limit == "rear":
                rig["rear_limit"] = 0.05
            for cycle in CYCLES:
                for family in FAMILIES:
                    for n in INPUTS:
                        yield rig, speed, family, n, limit, cycle, TOLERANCES[(k + k // len(INPUTS)) % len(TOLERANCES)]
                        k += 1


def plan(rig, speed, family, n, cycle, robust):
    from cranebrake import EStopState, Rig, plan_stop
    rig = Rig(**rig)
    return plan_stop(rig, EStopState(speed), family, n, cycle_time=cycle, robust=robust,
                     max_shaping_time=MAX_PERIODS * rig.period)


def main() -> None:
    sys.path.insert(0, str(HERE))
    rows = []
    for rig, speed, family, n, limit, cycle, E in cases():
        started = time.perf_counter()
        p = plan(rig, speed, family, n, cycle, E)
        rows.append({"rig": rig, "speed": speed, "family": family, "inputs": n, "limit": limit, "cycle_time": cycle,
                     "robust": E, "feasible": p.feasible, "shaping_time": p.shaping_time, "stop_time": p.stop_time,
                     "reason": p.reason})
        print(family, n, limit, cycle, E, rig, p.feasible, p.stop_time, f"{time.perf_counter() - started:.2f} s",
              flush=True)
    OUT.write_text(json.dumps({"cases": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()

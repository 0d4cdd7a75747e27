#!/usr/bin/env python3
"""Wall time of robust shortest-T plans (`plan_stop(..., robust=E)`): the C core's problem with the band
(cb_problem.c) against the library's Python path (exchange.py, shortest_search.py: what a robust request ran
before, and what the core hands over to when its dense simplex fails), in the same run, on the same rigs.

Families: steps-4 and poly-5, E = 0.1, continuous and on the 5 ms grid. Rigs (seeded numpy RNG, as
plan_latency.py): L ~ U[0.2, 5] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise state, searched up to
--max-periods swing periods (default 6, as tests/data/robust_stop_times.json: most robust steps-4/poly-5 searches
find nothing and scan the whole range, and a poly-5 scan of 20 periods on the 5 ms grid takes 2-3 min in either
path, its time in cb_limit_rows' rows over thousands of cycles). Each call is timed with time.perf_counter around plan_stop; the two paths
alternate per rig (which one first alternating too). The JSON holds per family p50, p99 and max of both, the
ratios (core / Python), the count of equal verdicts and the largest stop-time difference; and, with
--time-optimal, one time-optimal robust plan on the 5 ms grid (optimal.py's `_sampled`: one steps-M problem per
cycle count M) timed once per path.

  .venv/bin/python benchmarks/robust_core.py [--rigs 15] [--max-periods 6] [--time-optimal]
                                             [--out benchmarks/results/robust_core.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from cranebrake import EStopState, Rig, plan as plan_module, plan_stop
from cranebrake import feasibility, optimal

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = {"steps-4": ("steps", 4), "poly-5": ("poly", 5)}
CYCLES = {"continuous": None, "5ms": 0.005}
TOLERANCE = 0.1
SEED = 20


class PythonPathProblem(feasibility.ShapingProblem):
    """The library's ShapingProblem on its Python path from the start (exchange.py, shortest_search.py)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._fall_back()


@contextmanager
def python_path():
    saved = plan_module.ShapingProblem, optimal.ShapingProblem
    plan_module.ShapingProblem = optimal.ShapingProblem = PythonPathProblem
    try:
        yield
    finally:
        plan_module.ShapingProblem, optimal.ShapingProblem = saved


def make_rigs(count: int, seed: int = SEED):
    rng = np.random.default_rng(seed)
    return [(float(rng.uniform(0.2, 5.0)), float(rng.uniform(0.05, 1.5)), float(rng.uniform(0.2, 2.0)))
            for _ in range(count)]


def timed(call):
    started = time.perf_counter()
    result = call()
    return time.perf_counter() - started, result


def stats(times):
    t = np.asarray(times)
    return {"p50_s": float(np.percentile(t, 50)), "p99_s": float(np.percentile(t, 99)), "max_s": float(t.max()),
            "count": len(t)}


def run_family(family, n, cycle, rigs, periods):
    core_t, python_t, same, worst = [], [], 0, 0.0
    for k, (length, speed, a_max) in enumerate(rigs):
        def call():
            rig = Rig(length, a_max)
            return plan_stop(rig, EStopState(speed), family, n, cycle_time=cycle, robust=TOLERANCE,
                             max_shaping_time=periods * rig.period)
        order = ("core", "python") if k % 2 == 0 else ("python", "core")
        out = {}
        for which in order:
            if which == "core":
                out[which] = timed(call)
            else:
                with python_path():
                    out[which] = timed(call)
        (tc, mine), (tp, theirs) = out["core"], out["python"]
        core_t.append(tc)
        python_t.append(tp)
        if (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason):
            same += 1
            if mine.feasible:
                worst = max(worst, abs(mine.stop_time - theirs.stop_time))
        print(f"{family}-{n} {cycle} L={length:.3f} v={speed:.3f} a={a_max:.3f}: core {tc:.4f} s, python {tp:.4f} s,"
              f" {mine.feasible}", flush=True)
    core, python = stats(core_t), stats(python_t)
    return {"core": core, "python": python,
            "ratios": {key: core[key] / python[key] for key in ("p50_s", "p99_s", "max_s")},
            "same_verdict_and_reason": same, "max_stop_time_change_s": worst}


def time_optimal_case():
    """L = 1.58 m, v = 1.10 m/s, a_max = 0.24 m/s², 5 ms grid, robust 0.1, time-optimal: once per path."""
    def call():
        return plan_stop(Rig(1.58, 0.24), EStopState(1.10), "time-optimal", cycle_time=0.005, robust=TOLERANCE)
    tc, mine = timed(call)
    with python_path():
        tp, theirs = timed(call)
    return {"rig": {"length": 1.58, "a_max": 0.24}, "speed": 1.10, "cycle_time": 0.005, "robust": TOLERANCE,
            "core_s": tc, "python_s": tp, "ratio": tc / tp,
            "core": {"feasible": mine.feasible, "stop_time": mine.stop_time, "reason": mine.reason},
            "python": {"feasible": theirs.feasible, "stop_time": theirs.stop_time, "reason": theirs.reason}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rigs", type=int, default=15)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "robust_core.json")
    parser.add_argument("--max-periods", type=float, default=6.0)
    parser.add_argument("--time-optimal", action="store_true")
    args = parser.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "cranebrake"], cwd=ROOT, capture_output=True,
                           text=True).stdout.split("\n")
    rigs = make_rigs(args.rigs)
    load_before = os.getloadavg()
    results = {}
    for name, (family, n) in FAMILIES.items():
        for grid, cycle in CYCLES.items():
            results[f"{name}:{grid}"] = run_family(family, n, cycle, rigs, args.max_periods)
    summary = {"date": _dt.datetime.now().isoformat(timespec="seconds"), "commit": commit,
               "uncommitted": [line[3:] for line in dirty if line], "robust": TOLERANCE, "seed": SEED,
               "max_periods": args.max_periods,
               "rigs": rigs, "load_before": load_before, "families": results}
    summary["load_after"] = os.getloadavg()
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    if args.time_optimal:  # (minutes: written again when done)
        summary["time_optimal_5ms"] = time_optimal_case()
        args.out.write_text(json.dumps(summary, indent=1) + "\n")
    for name, r in results.items():
        print(f"{name}: core p50 {r['core']['p50_s'] * 1e3:.2f} ms p99 {r['core']['p99_s'] * 1e3:.2f} ms; python p50 "
              f"{r['python']['p50_s'] * 1e3:.2f} ms p99 {r['python']['p99_s'] * 1e3:.2f} ms; ratios {r['ratios']}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Latency of the time-optimal plan (`plan_stop(..., "time-optimal")`) with the library's stage (the C core's
cb_time_optimal_stage, optimal.py's galloping search beyond the dense core) against the frozen oracle's stage
(tests/oracle/optimal.py: the Python stage, linear scans over whole cycles), on the same rigs in the same
process, the two calls of each rig back to back (the order alternating per rig). The layers below the stage
(the braking, the fine-step shortest-T search, exchange.py for wide LPs) are the library's in both.

Settings: continuous, 1 ms, 5 ms, robust 0.1 continuous, robust 0.1 on 1 ms (the slowest; fewer rigs).
Rigs: benchmarks/plan_latency.py's make_rigs (L ~ U[0.2, 5] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s²).
Per call: wall (time.perf_counter) and process CPU (time.process_time); per setting p50, p99, max of each and the
ratios core / oracle; verdicts and cycle counts compared.

  .venv/bin/python benchmarks/optimal_stage_latency.py [--rigs 40] [--robust-grid-rigs 4]
                                                       [--settings continuous,1 ms,...]
                                                       [--out benchmarks/results/optimal_stage_latency.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from cranebrake import EStopState, Rig, families, plan_stop  # noqa: E402
from oracle import optimal as oracle_optimal  # noqa: E402
from plan_latency import make_rigs  # noqa: E402

SETTINGS = {"continuous": {}, "1 ms": {"cycle_time": 0.001}, "5 ms": {"cycle_time": 0.005},
            "robust 0.1": {"robust": 0.1}, "robust 0.1, 1 ms": {"cycle_time": 0.001, "robust": 0.1}}


def timed(solver, rig, state, kwargs):
    old = families.FAMILIES["time-optimal"]
    families.FAMILIES["time-optimal"] = dataclasses.replace(old, solver=solver)
    try:
        w0, c0 = time.perf_counter(), time.process_time()
        plan = plan_stop(rig, state, "time-optimal", **kwargs)
        return time.perf_counter() - w0, time.process_time() - c0, plan
    finally:
        families.FAMILIES["time-optimal"] = old


def stats(values):
    v = np.asarray(values)
    return {"p50_s": float(np.percentile(v, 50)), "p99_s": float(np.percentile(v, 99)), "max_s": float(v.max())}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rigs", type=int, default=40)
    p.add_argument("--robust-grid-rigs", type=int, default=4)
    p.add_argument("--seed", type=int, default=20250101)
    p.add_argument("--settings", default=",".join(SETTINGS), help="comma list of " + ", ".join(SETTINGS))
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "optimal_stage_latency.json")
    args = p.parse_args(argv)
    library = families.FAMILIES["time-optimal"].solver
    rigs = make_rigs(args.rigs, args.seed)
    timed(library, Rig(1.0, 1.0), EStopState(0.5), {})  # warm-up
    timed(oracle_optimal.shortest_time_optimal, Rig(1.0, 1.0), EStopState(0.5), {})
    doc = {"commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                    text=True).stdout.strip(),
           "dirty": subprocess.run(["git", "status", "--porcelain", "cranebrake"], cwd=ROOT, capture_output=True,
                                   text=True).stdout.split("\n")[:-1],
           "load_before": os.getloadavg(), "seed": args.seed, "settings": {}}
    for name in args.settings.split(","):
        kwargs = SETTINGS[name]
        chosen = rigs[:args.robust_grid_rigs] if name == "robust 0.1, 1 ms" else rigs
        rows = {"core": {"wall": [], "cpu": []}, "oracle": {"wall": [], "cpu": []}}
        same, diff, slowest = 0, [], []
        for i, (L, v, a) in enumerate(chosen):
            rig, state = Rig(L, a), EStopState(v)
            order = [("core", library), ("oracle", oracle_optimal.shortest_time_optimal)]
            plans = {}
            for who, solver in (order if i % 2 == 0 else order[::-1]):
                wall, cpu, plan = timed(solver, rig, state, kwargs)
                rows[who]["wall"].append(wall)
                rows[who]["cpu"].append(cpu)
                plans[who] = plan
            a_, b_ = plans["core"], plans["oracle"]
            h = kwargs.get("cycle_time")
            key = (lambda q: (q.feasible, round(q.shaping_time / h) if q.feasible else None)) if h else \
                (lambda q: (q.feasible,))
            same += key(a_) == key(b_)
            if a_.feasible and b_.feasible and not h:
                diff.append(abs(a_.shaping_time - b_.shaping_time))
            slowest.append((rows["oracle"]["cpu"][-1], [L, v, a], rows["core"]["cpu"][-1]))
            print(name, i, key(a_), key(b_), f"{rows['core']['cpu'][-1]:.3f} {rows['oracle']['cpu'][-1]:.3f}",
                  flush=True)
        entry = {who: {kind: stats(vals) for kind, vals in r.items()} for who, r in rows.items()}
        entry["ratios_core_over_oracle"] = {kind: {s: entry["core"][kind][s] / entry["oracle"][kind][s]
                                                   for s in ("p50_s", "p99_s", "max_s")} for kind in ("wall", "cpu")}
        entry["rigs"] = len(chosen)
        entry["same_verdict_and_count"] = same
        entry["max_stop_time_difference_s"] = max(diff) if diff else None
        entry["slowest_oracle_cpu"] = [{"oracle_cpu_s": o, "rig_L_v_a": r, "core_cpu_s": c}
                                       for o, r, c in sorted(slowest, reverse=True)[:3]]
        doc["settings"][name] = entry
    doc["load_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: {w: v[w] for w in ("ratios_core_over_oracle", "same_verdict_and_count")}
                      for k, v in doc["settings"].items()}, indent=1))


if __name__ == "__main__":
    main()

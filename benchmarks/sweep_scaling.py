#!/usr/bin/env python3
"""Speed-up of `cranebrake sweep` from 1 to 2 Dask workers on the same co-simulated scenarios.

For each worker count a LocalCluster(n_workers=n, threads_per_worker=1, processes=True) is started,
every worker loads the FMUs and runs one warm-up scenario (`client.run`), then the same scenario list
is timed through `cranebrake_fmi.sweep.run_sweep` (the code path of the CLI: bounded submission
window, collected as they complete). Cluster start-up and FMU loading are not timed; the sweep's own scheduling,
serialisation and result collection are. Speed-up = wall(1 worker) / wall(2 workers); target ≥ 1.8.

Scenarios: cable length × speed, steps-4, 1 ms steps; each co-simulates the full stop (the planner
FMU plans at the e-stop, then ~3000-4000 communication steps), about a second of work each.

  .venv/bin/python benchmarks/sweep_scaling.py [--repeats 2] [--out benchmarks/results/sweep_scaling.json]

Each worker count is timed `--repeats` times, alternating 1, 2, 1, 2, ...; the best (smallest) wall
time per count is used, which is the least disturbed by other load on the machine. The load average
is recorded with every run: with 2 logical CPUs, a load above ~2 from other processes leaves the
second worker no core of its own and the speed-up says nothing about the sweep.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import logging
import os
import platform
import sys
import time
from pathlib import Path

from fmu_build import build_fmus

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FIXED = dict(a_max=0.9, inputs=4, family="steps", estop_time=0.2, step=0.001, sim_end=4.0)
LENGTHS = [0.3, 0.5, 0.8, 1.2]
SPEEDS = [0.2, 0.4, 0.6, 0.8]
TARGET = 1.8


def scenarios():
    return [dict(FIXED, length=L, speed=v) for L in LENGTHS for v in SPEEDS]


def time_sweep(n: int, todo, build_dir: str) -> dict:
    from distributed import Client, LocalCluster

    from cranebrake_fmi import sweep, sweep_run

    import warnings
    warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(sweep_run._warm, build_dir, "fmpy")
        client.run(sweep_run.run_scenario, todo[0], build_dir)  # one scenario per worker: imports, caches
        cpu0 = client.run(time.process_time)
        t0 = time.perf_counter()
        result = sweep.run_sweep(todo, client=client, build_dir=build_dir, progress=False)
        wall = time.perf_counter() - t0
        cpu1 = client.run(time.process_time)
    busy = sum(r["wall_time_s"] for r in result.rows)
    bad = [r for r in result.rows if r["status"] != "ok"]
    if bad or len(result.rows) != len(todo):
        raise RuntimeError(f"sweep with {n} worker(s) failed: {bad[:1]}")
    return {"workers": n, "wall_time_s": wall, "scenarios": len(todo), "load_average_1min": os.getloadavg()[0],
            "scenario_time_sum_s": busy,
            # busy / (workers x wall): how well the sweep keeps its workers busy (1 = no idle time)
            "scheduling_efficiency": busy / (n * wall),
            # CPU seconds the worker processes got / wall: < workers when other load takes the cores
            "worker_cpu_s": sum(cpu1[w] - cpu0[w] for w in cpu1),
            "cores_obtained": sum(cpu1[w] - cpu0[w] for w in cpu1) / wall,
            "scenarios_per_s": len(todo) / wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="timed sweeps per worker count (default 2)")
    ap.add_argument("--build-dir", type=Path, default=None,
                    help="FMUs to use (default: build fresh ones into a temporary folder)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "sweep_scaling.json")
    args = ap.parse_args(argv)
    import tempfile

    todo = scenarios()
    with tempfile.TemporaryDirectory(prefix="cranebrake_bench_") as tmp:
        build_dir = args.build_dir or Path(tmp)
        if args.build_dir is None:
            build_fmus(build_dir)
        load_before = os.getloadavg()
        runs = []
        for _ in range(args.repeats):
            for n in (1, 2):
                r = time_sweep(n, todo, str(build_dir))
                runs.append(r)
                print(f"{n} worker(s): {r['wall_time_s']:.2f} s, {r['scenarios_per_s']:.2f} scenarios/s, "
                      f"cores obtained {r['cores_obtained']:.2f}, scheduling efficiency "
                      f"{r['scheduling_efficiency']:.3f}, load {r['load_average_1min']:.1f}", file=sys.stderr)
        load_after = os.getloadavg()
    best = {n: min(r["wall_time_s"] for r in runs if r["workers"] == n) for n in (1, 2)}
    speedup = best[1] / best[2]
    best_runs = {n: min((r for r in runs if r["workers"] == n), key=lambda r: r["wall_time_s"]) for n in (1, 2)}
    doc = {
        "sweep_speedup_2_workers": speedup,
        "target": TARGET,
        "meets_target": speedup >= TARGET,
        "best_wall_time_s": {str(n): t for n, t in best.items()},
        "cores_obtained_in_best_run": {str(n): r["cores_obtained"] for n, r in best_runs.items()},
        "scheduling_efficiency_in_best_run": {str(n): r["scheduling_efficiency"] for n, r in best_runs.items()},
        "runs": runs,
        "scenarios": {"count": len(todo), "fixed": FIXED, "length": LENGTHS, "speed": SPEEDS},
        "machine": {"platform": platform.platform(), "logical_cpus": os.cpu_count(),
                    "python": sys.version.split()[0]},
        "load_average_before": list(load_before),
        "load_average_after": list(load_after),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"sweep speed-up 1 -> 2 workers: {speedup:.2f} (target {TARGET}): "
          f"{'meets' if speedup >= TARGET else 'MISSES'}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Wall time of the ported response and extrema functions: cranebrake.response / cranebrake.extrema (the C core
through ctypes) against the frozen pure-Python oracle (tests/oracle/response.py, extrema.py), in the same run,
on the responses of the planner's shortest-T plans (--rigs random rigs x 6 families, plan_latency.py's ranges).

Each function is called --repeats times on each response by each implementation, alternating, and its time is
the median of its repeats; the JSON holds per function the p50, p99 and max over the responses for both, and
their ratios (oracle / C: the speed-up), with the load averages before and after and the git commit.

  .venv/bin/python benchmarks/response_core.py [--rigs 30] [--repeats 5] [--out benchmarks/results/response_core.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracle import extrema as oracle_extrema  # noqa: E402
from oracle import response as oracle_response  # noqa: E402

from cranebrake import EStopState, Rig, extrema, plan_stop, response  # noqa: E402

FAMILIES = [("steps", 3), ("steps", 4), ("steps", 5), ("poly", 4), ("poly", 5), ("time-optimal", 0)]
RANGES = {"length": (0.2, 5.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}  # plan_latency.py's


def calls(resp, ext, r, period):
    """name -> a call of the function on the response data (r: that module's PiecewiseInput)."""
    times = np.linspace(r.breaks[0], r.breaks[-1], 200)
    K = r.coefficients.shape[1]
    return {
        "PiecewiseInput": lambda: resp.PiecewiseInput(r.breaks, r.coefficients, r.omega, r.length, r.initial),
        "at(float)": lambda: r.at(float(times[77])),
        "at(200 times)": lambda: r.at(times),
        "unit_responses(200 times)": lambda: resp.unit_responses(r.breaks, K, r.omega, r.length, times),
        "position_peaks(payload)": lambda: ext.position_peaks(r, period, "payload"),
        "position_peaks(trolley)": lambda: ext.position_peaks(r, period, "trolley"),
        "min_position(payload)": lambda: ext.min_position(r, period, "payload"),
        "peak_and_extrema_of_acceleration": lambda: ext.peak_and_extrema_of_acceleration(r),
        "peak_speed": lambda: ext.peak_speed(r),
    }


def stats(times) -> dict:
    times = np.asarray(times)
    return {"p50_s": float(np.percentile(times, 50)), "p99_s": float(np.percentile(times, 99)),
            "max_s": float(times.max()), "mean_s": float(times.mean())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rigs", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=20)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "response_core.json")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    load_before = os.getloadavg()
    per: dict = {}
    responses = 0
    for _ in range(args.rigs):
        length, speed, a_max = (rng.uniform(*RANGES[k]) for k in ("length", "speed", "a_max"))
        rig = Rig(length, a_max)
        for family, n in FAMILIES:
            c = plan_stop(rig, EStopState(speed), family, n).response
            o = oracle_response.PiecewiseInput(c.breaks, c.coefficients, c.omega, c.length, c.initial)
            responses += 1
            ours, theirs = calls(response, extrema, c, rig.period), calls(oracle_response, oracle_extrema, o, rig.period)
            for name in ours:
                runs = {"c": [], "oracle": []}
                for _ in range(args.repeats):
                    for key, f in (("c", ours[name]), ("oracle", theirs[name])):
                        t0 = time.perf_counter()
                        f()
                        runs[key].append(time.perf_counter() - t0)
                entry = per.setdefault(name, {"c": [], "oracle": []})
                for key in runs:
                    entry[key].append(float(np.median(runs[key])))
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "load_after": os.getloadavg(), "repeats": args.repeats,
              "rigs": args.rigs, "responses": responses, "functions": {}}
    for name, entry in per.items():
        item = {"c": stats(entry["c"]), "oracle": stats(entry["oracle"])}
        item["speedup"] = {k: item["oracle"][k] / item["c"][k] for k in ("p50_s", "p99_s", "max_s", "mean_s")}
        result["functions"][name] = item
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, item in result["functions"].items():
        print(f"{name:34s} C p50 {item['c']['p50_s'] * 1e6:8.1f} µs  oracle p50 {item['oracle']['p50_s'] * 1e6:8.1f} µs"
              f"  speed-up p50 {item['speedup']['p50_s']:5.1f}x p99 {item['speedup']['p99_s']:5.1f}x")


if __name__ == "__main__":
    main()

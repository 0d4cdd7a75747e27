#!/usr/bin/env python3
"""Wall time of apply_braking (the braking stage as applied, method.md §2, docs/limits.md): cranebrake.braking
(the C core, cranebrake/core/cb_braking.c, through ctypes) against the same Python before the port (the frozen
tests/oracle/braking.py and limited_braking.py on the library's C response and extrema: what the library ran
before) and the fully pure-Python oracle (tests/oracle: its own response and extrema), in the same run.

Cases are drawn over rigs (L 0.1-20 m, v 0.05-2 m/s, a_max 0.1-3 m/s²), from cruise or swinging, with no
limit, v_max or a rear limit, continuous or on a 1, 5 or 10 ms grid. Each implementation is called --repeats
times per case, alternating, and its time is the median of its repeats; the JSON holds per kind of case the
p50, p99 and max for each and their ratios (before / C, oracle / C), the load averages and the git commit.

  .venv/bin/python benchmarks/braking_core.py [--cases 80] [--repeats 5] [--out benchmarks/results/braking_core.json]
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
import types
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracle import braking as oracle_braking  # noqa: E402

from cranebrake import EStopState, Rig, braking  # noqa: E402


def before_port():
    """The oracle's braking.py and limited_braking.py with the library's response and extrema (the C core):
    apply_braking as the library ran it before the port."""
    limited = types.ModuleType("before_limited_braking")
    source = (ROOT / "tests" / "oracle" / "limited_braking.py").read_text()
    exec(compile(source.replace("from .response import", "from cranebrake.response import"), "before_limited", "exec"),
         limited.__dict__)
    module = types.ModuleType("before_braking")
    sys.modules["before_limited_braking"], sys.modules["before_braking"] = limited, module
    source = (ROOT / "tests" / "oracle" / "braking.py").read_text()
    source = (source.replace("from . import extrema", "from cranebrake import extrema")
              .replace("from .limited_braking import", "from before_limited_braking import")
              .replace("from .response import", "from cranebrake.response import"))
    exec(compile(source, "before_braking", "exec"), module.__dict__)
    return module


def draw_case(rng, kind: str):
    length, speed, a_max = rng.uniform(0.1, 20.0), rng.uniform(0.05, 2.0), rng.uniform(0.1, 3.0)
    limits = {"none": {}, "v_max": {"v_max": speed * rng.uniform(1.0, 1.3)},
              "rear": {"rear_limit": rng.uniform(0.0, 0.2)}}[kind.split()[0]]
    swinging = rng.random() >= 0.5
    state = EStopState(speed, rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5)) if swinging else EStopState(speed)
    cycle = {"continuous": None, "1ms": 0.001, "5ms": 0.005, "10ms": 0.01}[kind.split()[1]]
    return Rig(length, a_max, **limits), state, cycle


def stats(times) -> dict:
    times = np.asarray(times)
    return {"p50_s": float(np.percentile(times, 50)), "p99_s": float(np.percentile(times, 99)),
            "max_s": float(times.max()), "mean_s": float(times.mean())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=80, help="cases per kind")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=20)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "braking_core.json")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    before = before_port()
    kinds = ["none continuous", "none 5ms", "v_max continuous", "v_max 1ms", "v_max 10ms", "rear continuous",
             "rear 5ms"]
    load_before = os.getloadavg()
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "repeats": args.repeats, "cases_per_kind": args.cases, "kinds": {}}
    for kind in kinds:
        runs = {"c": [], "before": [], "oracle": []}
        limited = 0
        for _ in range(args.cases):
            rig, state, cycle = draw_case(rng, kind)
            limited += bool(braking.apply_braking(rig, state, cycle).levels)
            times = {key: [] for key in runs}
            for _ in range(args.repeats):
                for key, module in (("c", braking), ("before", before), ("oracle", oracle_braking)):
                    t0 = time.perf_counter()
                    module.apply_braking(rig, state, cycle)
                    times[key].append(time.perf_counter() - t0)
            for key in runs:
                runs[key].append(float(np.median(times[key])))
        item = {key: stats(value) for key, value in runs.items()}
        item["limited_cases"] = limited
        item["speedup_before"] = {k: item["before"][k] / item["c"][k] for k in ("p50_s", "p99_s", "max_s")}
        item["speedup_oracle"] = {k: item["oracle"][k] / item["c"][k] for k in ("p50_s", "p99_s", "max_s")}
        result["kinds"][kind] = item
        print(f"{kind:18s} ({limited:3d} limited) C p50 {item['c']['p50_s'] * 1e6:9.1f} µs p99 "
              f"{item['c']['p99_s'] * 1e6:9.1f} µs | before p50 {item['before']['p50_s'] * 1e6:9.1f} µs p99 "
              f"{item['before']['p99_s'] * 1e6:9.1f} µs | oracle p50 {item['oracle']['p50_s'] * 1e6:9.1f} µs | "
              f"before/C p50 {item['speedup_before']['p50_s']:6.1f}x p99 {item['speedup_before']['p99_s']:6.1f}x",
              flush=True)
    result["load_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()

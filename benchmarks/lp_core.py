#!/usr/bin/env python3
"""Wall time of one dense LP solve: cranebrake.dense_lp.solve (the C core through ctypes) against the frozen
pure-Python oracle (tests/oracle/dense_lp.py), in the same run, on the captured LPs of tests/data/lp_corpus.npz.

Each LP is solved --repeats times by each solver, alternating, and its time is the median of its repeats;
the JSON holds per family (and over all LPs) the p50, p99 and max of those times for both, and their ratios
(oracle / C: the speed-up), with the machine's load averages before and after and the git commit.

  .venv/bin/python benchmarks/lp_core.py [--repeats 5] [--out benchmarks/results/lp_core.json]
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

from oracle import dense_lp as oracle  # noqa: E402
from test_core_lp import corpus  # noqa: E402

from cranebrake import dense_lp  # noqa: E402


def stats(times) -> dict:
    times = np.asarray(times)
    return {"p50_s": float(np.percentile(times, 50)), "p99_s": float(np.percentile(times, 99)),
            "max_s": float(times.max()), "mean_s": float(times.mean())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "lp_core.json")
    args = parser.parse_args(argv)
    data = np.load(ROOT / "tests" / "data" / "lp_corpus.npz")
    families, names = data["family"], [str(f) for f in data["families"]]
    load_before = os.getloadavg()
    per = {"c": [], "oracle": []}
    for c, G, h, A, b, bases, *_ in corpus():
        runs = {"c": [], "oracle": []}
        for _ in range(args.repeats):
            for key, solve in (("c", dense_lp.solve), ("oracle", oracle.solve)):
                t0 = time.perf_counter()
                solve(c, G, h, A, b, bases=bases)
                runs[key].append(time.perf_counter() - t0)
        for key in per:
            per[key].append(float(np.median(runs[key])))
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "load_after": os.getloadavg(), "repeats": args.repeats,
              "lps": len(per["c"]), "families": {}}
    groups = {"all": np.ones(len(families), bool)} | {names[f]: families == f for f in np.unique(families)}
    for name, mask in groups.items():
        c_times, o_times = np.array(per["c"])[mask], np.array(per["oracle"])[mask]
        entry = {"lps": int(mask.sum()), "c": stats(c_times), "oracle": stats(o_times)}
        entry["speedup"] = {k: entry["oracle"][k] / entry["c"][k] for k in ("p50_s", "p99_s", "max_s", "mean_s")}
        result["families"][name] = entry
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, entry in result["families"].items():
        print(f"{name:16s} {entry['lps']:4d} LPs  C p50 {entry['c']['p50_s'] * 1e6:8.1f} µs  oracle p50 "
              f"{entry['oracle']['p50_s'] * 1e6:8.1f} µs  speed-up p50 {entry['speedup']['p50_s']:.1f}x "
              f"p99 {entry['speedup']['p99_s']:.1f}x")


if __name__ == "__main__":
    main()

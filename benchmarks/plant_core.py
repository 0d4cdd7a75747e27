#!/usr/bin/env python3
"""Per-step wall time of the crane plant: cranebrake.plant.CranePlantModel (the C core through ctypes) against
the frozen pure-Python oracle (tests/oracle/plant.py), in the same run, as the Python plant FMU steps it: one
`advance(a, h)` and one `output_values()` per communication step.

For each plant (linear, nonlinear) and step h (1 ms, 10 ms), each implementation runs --repeats blocks of
--steps steps, the two alternating, on the default rig (L 0.5 m, v0 0.27 m/s) under a braking command; its
time per step is the median block time over the steps. The JSON holds both, their ratio (oracle / C: the
speed-up), the load averages before and after and the git commit.

  .venv/bin/python benchmarks/plant_core.py [--steps 2000] [--repeats 7] [--out benchmarks/results/plant_core.json]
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

from oracle import plant as oracle_plant  # noqa: E402

from cranebrake import plant  # noqa: E402


def block(model, steps: int, h: float) -> float:
    """Seconds per step over `steps` FMU-like steps (advance, then read the outputs)."""
    advance, outputs = model.advance, model.output_values
    t0 = time.perf_counter()
    for k in range(steps):
        advance(-0.9 if k % 400 < 200 else 0.4, h)
        outputs()
    return (time.perf_counter() - t0) / steps


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "plant_core.json")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    cases = {}
    for nonlinear in (False, True):
        for h in (1e-3, 1e-2):
            steps = args.steps if not nonlinear else max(1, args.steps // 20)   # the oracle's solve_ivp is slow
            models = {"c": plant.CranePlantModel(L=0.5, v0=0.27, nonlinear=nonlinear),
                      "oracle": oracle_plant.CranePlantModel(L=0.5, v0=0.27, nonlinear=nonlinear)}
            runs = {"c": [], "oracle": []}
            for _ in range(args.repeats):
                for key, model in models.items():
                    runs[key].append(block(model, steps, h))
            c, o = float(np.median(runs["c"])), float(np.median(runs["oracle"]))
            cases[f"{'nonlinear' if nonlinear else 'linear'}, h = {h:g} s"] = {
                "steps": steps, "c_s_per_step": c, "oracle_s_per_step": o, "speedup": o / c}
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "load_after": os.getloadavg(), "repeats": args.repeats, "cases": cases}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, item in cases.items():
        print(f"{name:24s} C {item['c_s_per_step'] * 1e6:8.2f} µs  oracle {item['oracle_s_per_step'] * 1e6:8.2f} µs"
              f"  speed-up {item['speedup']:6.2f}x")
    print(f"load {load_before[0]:.2f} -> {result['load_after'][0]:.2f}")


if __name__ == "__main__":
    main()

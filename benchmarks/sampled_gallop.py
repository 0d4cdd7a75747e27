#!/usr/bin/env python3
"""The robust time-optimal stage on a cycle grid (optimal.py's _sampled): the fewest M one-cycle steps, by
galloping + bisection (the library) against the linear scan (the frozen oracle, tests/oracle/optimal.py), on
the same requests in the same process: the M found, the counts tried, the CPU time of each (time.process_time
around plan_stop).

  .venv/bin/python benchmarks/sampled_gallop.py [--cases slowest|corpus] [--out benchmarks/results/sampled_gallop.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from cranebrake import EStopState, Rig, families, optimal, plan_stop  # noqa: E402
from oracle import optimal as oracle_optimal  # noqa: E402

SLOWEST = [dict(length=0.60, speed=1.93, a_max=0.42, cycle_time=0.001, robust=0.1)]
MODERATE = [  # robust grids whose linear scan ends within minutes
    dict(length=0.1, speed=0.05, a_max=1.0, cycle_time=0.005, robust=0.1),
    dict(length=0.3, speed=0.3, a_max=2.0, cycle_time=0.01, robust=0.1),
    dict(length=0.1, speed=0.1, a_max=2.0, cycle_time=0.001, robust=0.1),
    dict(length=0.15, speed=0.1, a_max=3.0, cycle_time=0.001, robust=0.1),
]


def corpus_cases(limit: int):
    data = json.loads((ROOT / "tests" / "data" / "core_corpus.json").read_text())
    out = []
    for c in data["cases"]:
        r = c["request"]
        if c["kind"] == "time-optimal" and c["limit"] == "robust" and r["cycle_time"]:
            out.append(dict(length=r["length"], speed=r["speed"], a_max=r["a_max"], cycle_time=r["cycle_time"],
                            robust=r["robust"], index=c["index"]))
    return out[:limit]


def run(case, solver):
    tried = []
    original = optimal.ShapingProblem.solve
    families.FAMILIES["time-optimal"] = dataclasses.replace(families.FAMILIES["time-optimal"], solver=solver)
    rig = Rig(length=case["length"], a_max=case["a_max"])
    state = EStopState(speed=case["speed"])

    def spy(self, T, *a, **k):
        if self.n == round(T / case["cycle_time"]) and self.cycle is None:
            tried.append(self.n)
        return original(self, T, *a, **k)
    optimal.ShapingProblem.solve = spy
    try:
        t0 = time.process_time()
        plan = plan_stop(rig, state, "time-optimal", cycle_time=case["cycle_time"], robust=case["robust"])
        cpu = time.process_time() - t0
    finally:
        optimal.ShapingProblem.solve = original
    cycles = round(plan.shaping_time / case["cycle_time"]) if plan.feasible else None
    return {"feasible": plan.feasible, "cycles": cycles, "cpu_s": round(cpu, 3), "tried": tried,
            "reason": plan.reason}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", default="slowest", help="slowest (the 208 s case), moderate (MODERATE) or corpus:K (the first K robust "
                                                       "time-optimal grid cases of tests/data/core_corpus.json)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "sampled_gallop.json")
    args = p.parse_args(argv)
    cases = SLOWEST if args.cases == "slowest" else MODERATE if args.cases == "moderate" else \
        corpus_cases(int(args.cases.split(":")[1]))
    library = families.FAMILIES["time-optimal"].solver
    rows = []
    for case in cases:
        gallop = run(case, library)
        linear = run(case, oracle_optimal.shortest_time_optimal)
        row = {"case": case, "gallop": gallop, "linear": linear,
               "same": (gallop["feasible"], gallop["cycles"]) == (linear["feasible"], linear["cycles"])}
        rows.append(row)
        print(json.dumps(row), flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    summary = {"commit": commit, "cases": len(rows), "same": sum(r["same"] for r in rows),
               "cpu_gallop_s": round(sum(r["gallop"]["cpu_s"] for r in rows), 2),
               "cpu_linear_s": round(sum(r["linear"]["cpu_s"] for r in rows), 2), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""plan_stop's CPU time over the cases of tests/make_shaping_stop_times.py (3 rigs x {steps, poly} x
N in {3, 4, 5, 8, 12} x {no limit, v_max, rear limit, 5 ms grid}): the best of `--repeat` runs per case,
summed by family and limit. Prints JSON; `--out` writes it too.

  .venv/bin/python benchmarks/shaping_parts.py [--repeat 3] [--out FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from make_shaping_stop_times import cases, plan  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    totals, count = defaultdict(float), defaultdict(int)
    for rig, speed, family, n, limit, cycle in cases():
        best = min(_timed(rig, speed, family, n, cycle) for _ in range(args.repeat))
        totals[f"{family}/{limit}"] += best
        count[f"{family}/{limit}"] += 1
    result = {"cases": sum(count.values()), "repeat": args.repeat,
              "cpu_s_by_family_and_limit": {k: round(v, 4) for k, v in sorted(totals.items())},
              "cpu_s_total": round(sum(totals.values()), 4)}
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


def _timed(rig, speed, family, n, cycle) -> float:
    start = time.process_time()
    plan(rig, speed, family, n, cycle)
    return time.process_time() - start


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Regenerates tests/data/failed_lp_corpus.json: the shaping LPs of the 120 recorded requests
(tests/data/shaping_stop_times.json) on which the dense simplex's main path (cranebrake/core/cb_lp.c before its
rescue, i.e. the frozen oracle tests/oracle/dense_lp.py, whose pivots the core repeats) returns FAILED, with
HiGHS's optima (scipy's linprog, lp.py's TIGHT options), and the counts of the run.

  .venv/bin/python tests/make_failed_lp_corpus.py [--out tests/data/failed_lp_corpus.json]

Every LP the library's lp.solve receives is solved by the oracle as well; those it fails on are stored with the
warm-start candidates they came with. The counts: LPs seen, the oracle's failures, the core's failures (status
FAILED from cranebrake.dense_lp, which is the C core), LPs lp.solve handed to HiGHS, and problems that fell
back to the Python exchange (feasibility.ShapingProblem._fall_back) -- with the rescue in cb_lp.c the last
three are 0.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from oracle import dense_lp as oracle_lp  # noqa: E402

from cranebrake import EStopState, Rig, dense_lp, feasibility, lp, plan_stop  # noqa: E402

CASES = HERE / "data" / "shaping_stop_times.json"
OUT = HERE / "data" / "failed_lp_corpus.json"


def capture():
    """(failed LPs, counts) over the recorded requests."""
    failed, counts = [], dict(lps=0, oracle_failed=0, core_failed=0, highs_calls=0, python_fallbacks=0)
    solve, linprog_call, fall_back = dense_lp.solve, lp.linprog, feasibility.ShapingProblem._fall_back
    tag = {}

    def recording(c, G, h, A=None, b=None, bases=(), max_pivots=None):
        bases = [list(map(int, rows)) for rows in bases if rows is not None]
        counts["lps"] += 1
        mine = solve(c, G, h, A, b, bases=bases, max_pivots=max_pivots)
        ref = oracle_lp.solve(c, G, h, A, b, bases=bases, max_pivots=max_pivots)
        counts["core_failed"] += mine.status == dense_lp.FAILED
        if ref.status == oracle_lp.FAILED:
            counts["oracle_failed"] += 1
            failed.append(dict(case=tag["case"], c=np.asarray(c, float).tolist(), G=np.asarray(G, float).tolist(),
                               h=np.asarray(h, float).tolist(), A=np.asarray(A, float).tolist(),
                               b=np.asarray(b, float).tolist(), bases=bases))
        return mine

    def counted_linprog(*args, **kwargs):
        counts["highs_calls"] += 1
        return linprog_call(*args, **kwargs)

    def counted_fall_back(self):
        counts["python_fallbacks"] += 1
        return fall_back(self)

    dense_lp.solve, lp.linprog, feasibility.ShapingProblem._fall_back = recording, counted_linprog, counted_fall_back
    try:
        for i, case in enumerate(json.loads(CASES.read_text())["cases"]):
            tag["case"] = i
            plan_stop(Rig(**case["rig"]), EStopState(case["speed"]), case["family"], case["inputs"],
                      cycle_time=case["cycle_time"])
    finally:
        dense_lp.solve, lp.linprog, feasibility.ShapingProblem._fall_back = solve, linprog_call, fall_back
    return failed, counts


def highs(entry):
    """HiGHS's answer to one LP: status (linprog's), objective, x."""
    c, G, h, A, b = (np.array(entry[key], float) for key in ("c", "G", "h", "A", "b"))
    res = linprog(c, A_ub=G, b_ub=h, A_eq=A if len(A) else None, b_eq=b if len(b) else None,
                  bounds=[(None, None)] * len(c), method="highs", options=lp.TIGHT)
    return int(res.status), float(res.fun) if res.status == 0 else None, res.x.tolist() if res.status == 0 else None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    failed, counts = capture()
    for entry in failed:
        entry["highs_status"], entry["highs_objective"], entry["highs_x"] = highs(entry)
    args.out.write_text(json.dumps({"counts": counts, "lps": failed}) + "\n")
    print(json.dumps(counts))


if __name__ == "__main__":
    main()

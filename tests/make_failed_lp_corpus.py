#!/usr/bin/env python3
"""Regenerates tests/data/failed_lp_corpus.json and .txt: the shaping LPs of the 120 recorded requests
(tests/data/shaping_stop_times.json) on which the dense simplex's main path (cranebrake/core/cb_lp.c before its
rescue, i.e. the frozen oracle tests/oracle/dense_lp.py, whose pivots the core repeats) returns FAILED, with
HiGHS's optima (scipy's linprog, lp.py's TIGHT options), and the counts of the run.

  .venv/bin/python tests/make_failed_lp_corpus.py [--out tests/data/failed_lp_corpus.json]

The JSON holds the counts and, per failed LP, its request, size, HiGHS's status and objective, the core's
objective and the exact optimum of the core's final basis (rational arithmetic: the vertex [G_B; A] x = [h_B; b],
its multipliers, the largest row violation) -- HiGHS's own optima of these LPs violate rows by up to 7e-4, so the
reference is the certificate. The text file (tests/core/test_lp.c's corpus format, with the exact optimum in
place of x) holds the smallest rescued LP of every request and those HiGHS reports numerical trouble on.

Every LP the library's lp.solve receives is solved by the oracle as well; those it fails on are stored with the
warm-start candidates they came with. The counts: LPs seen, the oracle's failures, the core's failures (status
FAILED from cranebrake.dense_lp, which is the C core), LPs lp.solve handed to HiGHS, and problems that fell
back to the Python exchange (feasibility.ShapingProblem._fall_back) -- with the rescue in cb_lp.c the last
three are 0. The LPs are captured with every problem on the Python exchange (which repeats the core's bit for
bit, tests/unit/test_core_search.py), the hand-offs counted on the core's.
"""
from __future__ import annotations

import argparse
import json
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from oracle import dense_lp as oracle_lp  # noqa: E402

from cranebrake import EStopState, Rig, dense_lp, feasibility, lp, plan_stop  # noqa: E402

CASES = HERE / "data" / "shaping_stop_times.json"
OUT = HERE / "data" / "failed_lp_corpus.json"


def capture(python: bool):
    """(failed LPs, counts) over the recorded requests; with `python` every problem on the Python exchange
    (exchange.py through lp.solve and dense_lp.solve: the core's LP, each call seen here), else on the core's
    (cb_exchange.c: only a hand-off to Python is seen)."""
    failed, counts = [], dict(lps=0, oracle_failed=0, core_failed=0, highs_calls=0, python_fallbacks=0)
    solve, linprog_call, fall_back = dense_lp.solve, lp.linprog, feasibility.ShapingProblem._fall_back
    init = feasibility.ShapingProblem.__init__
    tag = {}

    def on_python(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._python = True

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
    if python:
        feasibility.ShapingProblem.__init__ = on_python
    try:
        for i, case in enumerate(json.loads(CASES.read_text())["cases"]):
            tag["case"] = i
            plan_stop(Rig(**case["rig"]), EStopState(case["speed"]), case["family"], case["inputs"],
                      cycle_time=case["cycle_time"])
    finally:
        dense_lp.solve, lp.linprog, feasibility.ShapingProblem._fall_back = solve, linprog_call, fall_back
        feasibility.ShapingProblem.__init__ = init
    return failed, counts


def highs(entry):
    """HiGHS's answer to one LP: status (linprog's), objective, x."""
    c, G, h, A, b = (np.array(entry[key], float) for key in ("c", "G", "h", "A", "b"))
    res = linprog(c, A_ub=G, b_ub=h, A_eq=A if len(A) else None, b_eq=b if len(b) else None,
                  bounds=[(None, None)] * len(c), method="highs", options=lp.TIGHT)
    return int(res.status), float(res.fun) if res.status == 0 else None, res.x.tolist() if res.status == 0 else None


def _exact(M, rhs):
    """M z = rhs in rationals (Gauss-Jordan, largest pivot); None when singular."""
    n = len(M)
    a = [[Fraction(v) for v in row] + [Fraction(r)] for row, r in zip(M, rhs)]
    for col in range(n):
        p = max(range(col, n), key=lambda i: abs(a[i][col]))
        if a[p][col] == 0:
            return None
        a[col], a[p] = a[p], a[col]
        for i in range(n):
            if i != col and a[i][col] != 0:
                f = a[i][col] / a[col][col]
                a[i] = [x - f * y for x, y in zip(a[i], a[col])]
    return [a[i][n] / a[i][i] for i in range(n)]


def certificate(c, G, h, A, b, basis):
    """(objective, smallest multiplier relative to the largest, largest scaled row violation) of the exact
    vertex of `basis` (rows of G) with A x = b."""
    M = np.vstack([G[list(basis)], A])
    x = _exact(M.tolist(), np.concatenate([h[list(basis)], b]).tolist())
    mu = _exact(M.T.tolist(), (-c).tolist())
    lam = np.array([float(v) for v in mu[:len(basis)]])
    norms = np.linalg.norm(G, axis=1)
    live = norms > 1e-14 * norms.max()
    xf = np.array([float(v) for v in x], dtype=np.longdouble)
    violation = float(((G.astype(np.longdouble) @ xf - h)[live] / norms[live]).max())
    return float(sum(Fraction(ci) * xi for ci, xi in zip(c.tolist(), x))), lam.min() / max(1.0, abs(lam).max()), \
        violation


def write_text(lps, path: Path):
    """tests/core/test_lp.c's corpus format (make_lp_corpus.write_text) with status OPTIMAL, pivots -1, no basis
    and the exact optimum's objective in place of x (then n - 1 zeros)."""
    def line(values):
        return " ".join(repr(float(v)) for v in np.ravel(values)) + "\n"

    with open(path, "w") as out:
        out.write(f"{len(lps)}\n")
        for lp_ in lps:
            m, n, k = len(lp_["h"]), len(lp_["c"]), len(lp_["b"])
            out.write(f"{m} {n} {k} {len(lp_['bases'])} -1\n")
            for key in ("c", "G", "h", "A", "b"):
                out.write(line(lp_[key]))
            for cand in lp_["bases"]:
                out.write(" ".join(map(str, [len(cand)] + cand)) + "\n")
            out.write("0 -1 0\n")
            out.write(line([lp_["exact_objective"]] + [0.0] * (n - 1)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    failed, counts = capture(python=True)
    counts = {"python_exchange": counts, "core_exchange": capture(python=False)[1]}
    summary = []
    for entry in failed:
        entry["highs_status"], entry["highs_objective"], _ = highs(entry)
        c, G, h, A, b = (np.array(entry[key], float) for key in ("c", "G", "h", "A", "b"))
        sol = dense_lp.solve(c, G, h, A, b, bases=entry["bases"])
        entry["core_status"], entry["preconditioned"] = sol.status, sol.preconditioned
        entry["core_objective"] = float(c @ sol.x) if sol.status == dense_lp.OPTIMAL else None
        entry["exact_objective"] = entry["lambda_min"] = entry["violation"] = None
        if sol.status == dense_lp.OPTIMAL:
            entry["exact_objective"], entry["lambda_min"], entry["violation"] = certificate(c, G, h, A, b, sol.basis)
        summary.append({key: entry[key] for key in ("case", "highs_status", "highs_objective", "core_status",
                                                    "preconditioned", "core_objective", "exact_objective",
                                                    "lambda_min", "violation")} | {"m": len(entry["h"])})
    args.out.write_text(json.dumps({"counts": counts, "lps": summary}, indent=0) + "\n")
    chosen = {}
    for entry in failed:
        if entry["core_status"] != dense_lp.OPTIMAL or not entry["preconditioned"]:
            continue  # (the oracle's path failed, the core's did not: rounding)
        key = ("highs", len(chosen)) if entry["highs_status"] != 0 else entry["case"]
        if key not in chosen or len(entry["h"]) < len(chosen[key]["h"]):
            chosen[key] = entry
    write_text(list(chosen.values()), args.out.with_suffix(".txt"))
    print(json.dumps(counts))


if __name__ == "__main__":
    main()

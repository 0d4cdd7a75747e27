#!/usr/bin/env python3
"""CPU time of the LP fallbacks against the dense solver, in the same run, on the captured LPs of
tests/data/lp_corpus.npz: dense_lp.solve (the C core, warm-started from each LP's stored bases), lp.py's
fallback (scipy's linprog, HiGHS cold), and HiGHS through highspy cold and warm-started from the LP's first
stored basis (its rows at their upper bounds, every column basic). highspy is not a dependency of the
project: `pip install highspy` first, or its two rows are left out.

  .venv/bin/python benchmarks/lp_fallback.py [--repeats 3] [--out benchmarks/results/lp_fallback.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csc_matrix

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "unit"))
sys.path.insert(0, str(ROOT / "tests"))

from test_core_lp import corpus  # noqa: E402

from cranebrake import dense_lp  # noqa: E402


def highs_solve(highspy, c, G, h, A, b, warm=None) -> int:
    """HiGHS (no presolve, lp.py's tolerances) on min c·x, G x ≤ h, A x = b, x free, optionally from the basis
    whose active rows are `warm`; returns the simplex iteration count."""
    inf = highspy.kHighsInf
    (m, n), k = G.shape, A.shape[0]
    model = highspy.HighsLp()
    model.num_col_, model.num_row_ = n, m + k
    model.col_cost_, model.col_lower_, model.col_upper_ = c, np.full(n, -inf), np.full(n, inf)
    model.row_lower_ = np.concatenate([np.full(m, -inf), b])
    model.row_upper_ = np.concatenate([h, b])
    matrix = csc_matrix(np.vstack([G, A]))
    model.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    model.a_matrix_.start_, model.a_matrix_.index_, model.a_matrix_.value_ = matrix.indptr, matrix.indices, matrix.data
    solver = highspy.Highs()
    for option, value in (("output_flag", False), ("presolve", "off"), ("primal_feasibility_tolerance", 1e-10),
                          ("dual_feasibility_tolerance", 1e-10)):
        solver.setOptionValue(option, value)
    solver.passModel(model)
    if warm is not None and len(warm) == n - k:
        basis = highspy.HighsBasis()
        basis.col_status = [highspy.HighsBasisStatus.kBasic] * n
        rows = [highspy.HighsBasisStatus.kBasic] * m + [highspy.HighsBasisStatus.kLower] * k
        for r in warm:
            rows[r] = highspy.HighsBasisStatus.kUpper
        basis.row_status, basis.valid = rows, True
        solver.setBasis(basis)
    solver.run()
    return solver.getInfo().simplex_iteration_count


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "lp_fallback.json")
    args = parser.parse_args(argv)
    try:
        import highspy
    except ImportError:
        highspy = None
    cases = [(c, G, h, A, b, bases) for c, G, h, A, b, bases, *_ in corpus()]
    solvers = {
        "dense": lambda c, G, h, A, b, bases: dense_lp.solve(c, G, h, A, b, bases=bases),
        "linprog": lambda c, G, h, A, b, bases: linprog(c, A_ub=G, b_ub=h, A_eq=A if len(A) else None,
                                                        b_eq=b if len(b) else None, bounds=[(None, None)] * len(c),
                                                        method="highs"),
    }
    if highspy is not None:
        solvers["highspy_cold"] = lambda c, G, h, A, b, bases: highs_solve(highspy, c, G, h, A, b)
        solvers["highspy_warm"] = lambda c, G, h, A, b, bases: highs_solve(highspy, c, G, h, A, b,
                                                                           bases[0] if bases else None)
    load_before = os.getloadavg()
    totals = {name: [] for name in solvers}
    for _ in range(args.repeats):
        for name, solve in solvers.items():   # alternating, so that load changes hit every solver alike
            t0 = time.process_time()
            for case in cases:
                solve(*case)
            totals[name].append(time.process_time() - t0)
    best = {name: min(t) for name, t in totals.items()}
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg(),
              "repeats": args.repeats, "lps": len(cases),
              "highspy": None if highspy is None else highspy.Highs().version(),
              "cpu_s_best_of_repeats": best,
              "ratio_to_dense": {name: t / best["dense"] for name, t in best.items()}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, t in best.items():
        print(f"{name:14s} {t:8.3f} s CPU for {len(cases)} LPs  ({t / best['dense']:.1f}x dense)")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The core's LPs against scipy's HiGHS in one run (wall time per LP, perf_counter, one solve each, the machine
shared):

  shaping  the LPs dense_lp.py's path fails on (tests/data/failed_lp_corpus.txt: the smallest of every recorded
           request and those HiGHS reports numerical trouble on), solved by cb_lp.c with its rescue
           (dense_lp.solve, warm candidates as captured) and by linprog (lp.TIGHT); objectives against the
           exact optimum of the core's certified basis (tests/make_failed_lp_corpus.py)
  proof    the impossible-stop proofs' phase-1 LPs (tests/data/proof_lp_corpus.json, rebuilt as
           benchmarks/proof_lp.py does) by the bounded dual simplex (lp.bounded: cb_lp_bounded.c) and by linprog;
           the objective's relative difference and the smallest multiplier lambda of G x <= h

  .venv/bin/python benchmarks/lp_robust.py   -> benchmarks/results/lp_robust.json
"""
from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from cranebrake import dense_lp, lp  # noqa: E402
from make_proof_lp_corpus import OUT as PROOFS, case_args  # noqa: E402
from proof_lp import lp_of  # noqa: E402

SHAPING = ROOT / "tests" / "data" / "failed_lp_corpus.txt"
RESULTS = ROOT / "benchmarks" / "results" / "lp_robust.json"


def read_text_corpus(path: Path):
    """tests/core/test_lp.c's corpus format: (c, G, h, A, b, bases, exact objective) per LP."""
    tokens = iter(path.read_text().split())
    nxt = lambda: next(tokens)  # noqa: E731
    out = []
    for _ in range(int(nxt())):
        m, n, k, count, _ = (int(nxt()) for _ in range(5))
        take = lambda size: np.array([float(nxt()) for _ in range(size)])  # noqa: E731
        c, G, h, A, b = take(n), take(m * n).reshape(m, n), take(m), take(k * n).reshape(k, n), take(k)
        bases = []
        for _ in range(count):
            bases.append([int(nxt()) for _ in range(int(nxt()))])
        int(nxt()), int(nxt()), int(nxt())
        out.append((c, G, h, A, b, bases, take(n)[0]))
    return out


def timed(f):
    started = time.perf_counter()
    out = f()
    return out, time.perf_counter() - started


def stats(values):
    return {"count": len(values), "p50_s": float(np.median(values)), "max_s": float(np.max(values))}


def main():
    shaping = []
    for c, G, h, A, b, bases, exact in read_text_corpus(SHAPING):
        sol, t_core = timed(lambda: dense_lp.solve(c, G, h, A, b, bases=bases))
        res, t_highs = timed(lambda: linprog(c, A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=[(None, None)] * len(c),
                                             method="highs", options=lp.TIGHT))
        norms = np.linalg.norm(G, axis=1)
        live = norms > 1e-14 * norms.max()
        shaping.append(dict(rows=len(h), core_s=t_core, highs_s=t_highs, core_status=sol.status,
                            preconditioned=sol.preconditioned, highs_status=int(res.status),
                            core_vs_exact=abs(c @ sol.x - exact) / abs(exact) if sol.status == 0 else None,
                            highs_vs_exact=abs(res.fun - exact) / abs(exact) if res.status == 0 else None,
                            highs_row_violation=float(((G @ res.x - h)[live] / norms[live]).max())
                            if res.status == 0 else None))
    proof = []
    for case in json.loads(PROOFS.read_text())["cases"]:
        c, G, h, E, e, bounds = lp_of(*case_args(case))
        mine, t_core = timed(lambda: lp.bounded(c, G, h, E, e, bounds))
        res, t_highs = timed(lambda: linprog(c, A_ub=G, b_ub=h, A_eq=E, b_eq=e, bounds=bounds, method="highs"))
        row = dict(periods=case["periods"], rows=len(h), core_s=t_core, highs_s=t_highs, core_status=mine.status,
                   highs_status=int(res.status))
        if mine.status == lp.OPTIMAL and res.status == 0:
            row["objective_rel"] = abs(mine.value - res.fun) / max(abs(res.fun), 1e-300)
            row["objective_abs"] = abs(mine.value - res.fun)
            row["lambda_min"] = float((-mine.ineq_duals).min())
        proof.append(row)
    summary = {
        "shaping": {"core": stats([r["core_s"] for r in shaping]), "highs": stats([r["highs_s"] for r in shaping]),
                    "solved_by_core": sum(r["core_status"] == 0 for r in shaping),
                    "rescued": sum(r["preconditioned"] for r in shaping),
                    "worst_core_vs_exact": max(r["core_vs_exact"] for r in shaping if r["core_vs_exact"] is not None),
                    "worst_highs_vs_exact": max(r["highs_vs_exact"] for r in shaping if r["highs_vs_exact"] is not None),
                    "worst_highs_row_violation": max(r["highs_row_violation"] for r in shaping
                                                     if r["highs_row_violation"] is not None)},
        "proof": {"core": stats([r["core_s"] for r in proof]), "highs": stats([r["highs_s"] for r in proof]),
                  "same_status": sum((r["core_status"] == 0) == (r["highs_status"] == 0) for r in proof),
                  "worst_objective_rel": max(r.get("objective_rel", 0.0) for r in proof),
                  "worst_objective_abs": max(r.get("objective_abs", 0.0) for r in proof),
                  "lambda_min": min(r.get("lambda_min", 0.0) for r in proof)},
    }
    out = {"machine": platform.platform(), "python": platform.python_version(), "summary": summary,
           "shaping": shaping, "proof": proof}
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()

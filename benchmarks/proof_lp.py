#!/usr/bin/env python3
"""The impossible-stop proof's LP (impossible_stop.py; docs/limits.md "no shaped stop") on the recorded proofs of
tests/data/proof_lp_corpus.json (tests/make_proof_lp_corpus.py: the LPs tests/unit/test_core_proof.py,
test_search_budget.py and test_limits.py create), three ways in one run:

  core    the whole certificate in C (cb_proof_certificate: the bounded dual simplex, cb_lp_bounded.c)
  highs   the LP alone with scipy's linprog (HiGHS), as the oracle (tests/oracle/impossible_stop.py) calls it
  old     the LP alone with the core's dense solver, the bounds as rows (cb_lp.c, the former C path),
          only on the first --old-count (3) LPs at the planner's horizons (>= 4 periods: 18-40 s each, some
          minutes), on all with --old-all, on none with --no-old

Wall time per LP (perf_counter, one solve each, the machine shared); p50 and max per horizon class; the
verdicts (value > 0) and reason texts of the core against the oracle's stored ones.

  .venv/bin/python benchmarks/proof_lp.py [--no-old | --old-all]   -> benchmarks/results/proof_lp.json
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from cranebrake import dense_lp, impossible_stop  # noqa: E402
from make_proof_lp_corpus import OUT as CORPUS, case_args  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "proof_lp.json"


def lp_of(rig, start, limit, horizon):
    """The proof's phase-1 LP as impossible_stop.py builds it: c, G, h, E, e and the bounds."""
    w, L, a = rig.omega, rig.length, rig.a_max
    cells = max(8, int(math.ceil(impossible_stop.CELLS_PER_PERIOD * horizon / rig.period)))
    edges = np.linspace(0.0, horizon, cells + 1)
    s = edges[1:]
    G, c, _ = impossible_stop._rows(rig, start, limit, edges, s)
    lo, hi = edges[:-1], edges[1:]
    E = np.vstack((hi - lo, (np.sin(w * hi) - np.sin(w * lo)) / w, (np.cos(w * hi) - np.cos(w * lo)) / w))
    e = np.array([-start.v, -L * start.z.real, -L * start.z.imag])
    n = cells
    return (np.eye(1, n + 1, n)[0], np.hstack((G, -np.ones((len(c), 1)))), c, np.hstack((E, np.zeros((3, 1)))), e,
            [(-a, a)] * n + [(0.0, None)])


def timed(f):
    started = time.perf_counter()
    out = f()
    return out, time.perf_counter() - started


def stats(values):
    return {"count": len(values), "p50_s": float(np.median(values)) if values else None,
            "max_s": float(np.max(values)) if values else None}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--no-old", action="store_true")
    group.add_argument("--old-all", action="store_true")
    parser.add_argument("--old-count", type=int, default=3)
    args = parser.parse_args(argv)
    cases = json.loads(CORPUS.read_text())["cases"]
    rows, mismatches = [], []
    for i, case in enumerate(cases):
        rig, start, limit, horizon = case_args(case)
        c, G, h, E, e, bounds = lp_of(rig, start, limit, horizon)
        (value, sigma), t_core = timed(lambda: impossible_stop.certificate(rig, start, limit, horizon))
        res, t_highs = timed(lambda: linprog(c, A_ub=G, b_ub=h, A_eq=E, b_eq=e, bounds=bounds, method="highs"))
        row = dict(index=i, periods=case["periods"], cells=len(c) - 1, rows=len(h), core_s=t_core, highs_s=t_highs,
                   core_value=value, core_sigma=sigma, oracle_value=case["oracle_value"],
                   oracle_sigma=case["oracle_sigma"], highs_sigma=float(res.fun) if res.status == 0 else None)
        old_done = sum("old_s" in r for r in rows)
        if not args.no_old and (args.old_all or (case["periods"] >= 4 - 1e-9 and old_done < args.old_count)):
            n = len(c) - 1
            box = np.vstack([np.hstack([np.eye(n), np.zeros((n, 1))]), np.hstack([-np.eye(n), np.zeros((n, 1))]),
                             -np.eye(1, n + 1, n)])
            hb = np.concatenate([np.full(2 * n, rig.a_max), [0.0]])
            sol, row["old_s"] = timed(lambda: dense_lp.solve(c, np.vstack([G, box]), np.concatenate([h, hb]), E, e))
            row["old_sigma"] = float(sol.x[-1]) if sol.status == dense_lp.OPTIMAL else None
        text = impossible_stop.reason(rig, limit, horizon, sigma) if value > 0 else ""
        expected_proven = case["oracle_value"] is not None and case["oracle_value"] > 0
        row["same_verdict"] = (value > 0) == expected_proven
        row["same_text"] = text == case["oracle_text"]
        if not (row["same_verdict"] and row["same_text"]):
            mismatches.append(i)
        rows.append(row)
        print(f"{i:3d} {case['periods']:6.2f} periods {len(h):5d} rows: core {t_core:7.3f} s  highs {t_highs:7.3f} s"
              + (f"  old {row['old_s']:7.2f} s" if "old_s" in row else "")
              + f"  sigma {sigma:.9g} / {case['oracle_sigma']}  value {value:.3g} / {case['oracle_value']}"
              + ("" if row["same_verdict"] and row["same_text"] else "  MISMATCH"), flush=True)
    classes = {"all": lambda r: True, "short (< 4 periods)": lambda r: r["periods"] < 4 - 1e-9,
               "4 periods": lambda r: abs(r["periods"] - 4) < 1e-6, "20 periods": lambda r: abs(r["periods"] - 20) < 1e-6}
    summary = {}
    for name, keep in classes.items():
        chosen = [r for r in rows if keep(r)]
        summary[name] = {"core": stats([r["core_s"] for r in chosen]), "highs": stats([r["highs_s"] for r in chosen]),
                         "old": stats([r["old_s"] for r in chosen if "old_s" in r])}
    out = {"machine": platform.platform(), "python": platform.python_version(), "lps": len(rows),
           "verdict_or_text_mismatches": mismatches, "summary": summary, "rows": rows}
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    for name, s in summary.items():
        print(f"{name:22s} " + "  ".join(f"{k} p50 {v['p50_s'] if v['p50_s'] is not None else float('nan'):.4f} s "
                                          f"max {v['max_s'] if v['max_s'] is not None else float('nan'):.4f} s"
                                          for k, v in s.items()))
    print(f"mismatches: {mismatches}")


if __name__ == "__main__":
    main()

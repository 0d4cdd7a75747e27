#!/usr/bin/env python3
"""Regenerates tests/data/bounded_lp_corpus.txt, tests/core/test_lp_bounded.c's corpus: random bounded LPs
(tests/unit/test_core_lp_bounded.py's random_lp: feasible and infeasible, with and without equality rows, free,
one-sided and boxed columns) with scipy's HiGHS answers (status 0 optimal / 2 infeasible, the objective).

  .venv/bin/python tests/make_bounded_lp_corpus.py

Format: the count, then per LP `m n k`, c, G (row-major), h, A, b, lower, upper (inf for none), `status
objective`.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "unit"))

from test_core_lp_bounded import random_lp  # noqa: E402

OUT = HERE / "data" / "bounded_lp_corpus.txt"
KINDS = ["free", "lower", "upper", "box"]


def main():
    rng = np.random.default_rng(2027)
    lines = []
    count = 0
    for i in range(40):
        n = int(rng.integers(1, 8))
        m, k = int(rng.integers(0, 9)), int(rng.integers(0, min(n, 3) + 1))
        kinds = [KINDS[j] for j in rng.integers(0, 4, n)]
        c, G, h, A, b, bounds = random_lp(1000 + i, m, n, k, i % 4 != 3, kinds)
        res = linprog(c, A_ub=G, b_ub=h, A_eq=A if k else None, b_eq=b if k else None, bounds=bounds, method="highs")
        assert res.status in (0, 2)
        lower = [-np.inf if lo is None else lo for lo, _ in bounds]
        upper = [np.inf if hi is None else hi for _, hi in bounds]
        lines.append(f"{len(h)} {n} {k}")
        for values in (c, G, h, A, b, lower, upper):
            lines.append(" ".join(repr(float(v)) for v in np.ravel(values)))
        lines.append(f"{res.status} {repr(float(res.fun)) if res.status == 0 else 'nan'}")
        count += 1
    OUT.write_text(f"{count}\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()

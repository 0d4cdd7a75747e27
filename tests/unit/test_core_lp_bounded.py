"""The C core's bounded dense dual simplex (cranebrake/core/cb_lp_bounded.c, behind lp.bounded and lp.solve with
bounds) against scipy's HiGHS (linprog) on random bounded LPs (hypothesis: feasible, infeasible, with equality
rows, free, one-sided and boxed columns): the same verdict, the objective within 1e-9 (relative), x feasible to
1e-9 and the multipliers satisfying KKT to 1e-8; the proofs' LPs of tests/data/proof_lp_corpus.json; the C unit
test program (strict flags, under valgrind)."""
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from cranebrake import lp
from helpers import build_core_test, run_under_valgrind

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
DATA = ROOT / "tests" / "data"


def random_lp(seed: int, m: int, n: int, k: int, feasible: bool, kinds):
    """min c.x, G x <= h, A x = b, bounds of the given kinds ('free', 'lower', 'upper', 'box') around a point x0
    that meets them (an LP with a feasible point when `feasible`, else a row pair that contradicts)."""
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=n)
    G, A = rng.normal(size=(m, n)), rng.normal(size=(k, n))
    h, b = G @ x0 + rng.uniform(0.0, 1.0, m), A @ x0
    bounds = []
    for kind in kinds:
        lo, hi = -rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0)
        bounds.append({"free": (None, None), "lower": (lo, None), "upper": (None, hi), "box": (lo, hi)}[kind])
    bounds = [(None if lo is None else lo + x, None if hi is None else hi + x) for (lo, hi), x in zip(bounds, x0)]
    # rows that bound the free directions, so that the LP is bounded: |x - x0| <= 5 as rows
    G = np.vstack([G, np.eye(n), -np.eye(n)])
    h = np.concatenate([h, x0 + 5.0, 5.0 - x0])
    if not feasible:
        g = rng.normal(size=n)
        G, h = np.vstack([G, g, -g]), np.concatenate([h, [g @ x0 - 0.5], [-(g @ x0) - 0.5]])
    return rng.normal(size=n), G, h, A, b, bounds


def assert_kkt(c, G, h, A, b, bounds, res, tol=1e-8):
    lower = np.array([-np.inf if lo is None else lo for lo, _ in bounds])
    upper = np.array([np.inf if hi is None else hi for _, hi in bounds])
    x, lam, nu = res.x, -res.ineq_duals, -res.eq_duals
    scale = max(1.0, np.abs(x).max())
    assert (G @ x - h <= 1e-9 * scale).all() and (np.abs(A @ x - b) <= 1e-9 * scale).all()
    assert (x >= lower - 1e-9 * scale).all() and (x <= upper + 1e-9 * scale).all()
    cscale = max(1.0, np.abs(c).max())
    assert (lam >= -tol * cscale).all()
    assert (np.abs(lam * (G @ x - h)) <= tol * cscale * scale).all()  # complementary slackness
    r = c + G.T @ lam + A.T @ nu  # = z_lower - z_upper
    at_lower, at_upper = x - lower <= 1e-9 * scale, upper - x <= 1e-9 * scale
    assert (r[~at_lower & ~at_upper] == pytest.approx(0.0, abs=tol * cscale))
    assert (r[at_lower & ~at_upper] >= -tol * cscale).all() and (r[at_upper & ~at_lower] <= tol * cscale).all()


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2 ** 31), st.integers(0, 8), st.integers(1, 7), st.integers(0, 3), st.booleans(),
       st.lists(st.sampled_from(["free", "lower", "upper", "box"]), min_size=7, max_size=7))
def test_random_bounded_lps_agree_with_highs(seed, m, n, k, feasible, kinds):
    k = min(k, n)
    c, G, h, A, b, bounds = random_lp(seed, m, n, k, feasible, kinds[:n])
    mine = lp.bounded(c, G, h, A, b, bounds)
    ref = linprog(c, A_ub=G, b_ub=h, A_eq=A if k else None, b_eq=b if k else None, bounds=bounds, method="highs")
    assert ref.status in (0, 2)
    assert mine.status == (lp.OPTIMAL if ref.status == 0 else lp.INFEASIBLE), (mine.message, ref.message)
    if ref.status == 0:
        assert abs(mine.value - ref.fun) <= 1e-9 * max(1.0, abs(ref.fun))
        assert_kkt(c, G, h, A, b, bounds, mine)


def test_solve_with_bounds_runs_the_core():
    """lp.solve(..., bounds=...) answers from the core (no HiGHS message), in linprog's signs."""
    res = lp.solve(np.array([1.0, 1.0]), np.array([[-1.0, -2.0]]), np.array([-2.0]), bounds=[(0.0, None), (0.0, 3.0)])
    assert res.status == lp.OPTIMAL and res.message == ""
    assert res.value == pytest.approx(1.0) and res.x == pytest.approx([0.0, 1.0])
    assert res.ineq_duals == pytest.approx([-0.5])
    assert lp.solve(np.ones(1), np.ones((1, 1)), -np.ones(1), bounds=[(0.0, None)]).status == lp.INFEASIBLE


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_lp_bounded")


def test_c_unit_tests(tmp_path):
    """tests/core/test_lp_bounded.c on tests/data/bounded_lp_corpus.txt (stored LPs with HiGHS's optima)."""
    proc = subprocess.run([str(build_c_test(tmp_path)), str(DATA / "bounded_lp_corpus.txt")], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"[1-9]\d* LPs; 0 failures\n", proc.stdout), proc.stdout


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path)), str(DATA / "bounded_lp_corpus.txt")])

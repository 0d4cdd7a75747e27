"""The C core's dense LP (cranebrake/core/cb_lp.c, behind cranebrake.dense_lp) against the frozen pure-Python
oracle (tests/oracle/dense_lp.py): the LPs captured from shortest-T searches (tests/data/lp_corpus.npz, written
by tests/make_lp_corpus.py with the oracle's answers), random LPs, the C unit test program (strict flags, and
under valgrind), the planner's shortest shaping times, and the loader and argument errors."""
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cranebrake import EStopState, Rig, _core, dense_lp, plan_stop
from cranebrake.feasibility import SHAPING_TIME_TOL

from helpers import build_core_test, check_plan_by_ode, run_under_valgrind
from make_lp_corpus import FAMILIES
from oracle import dense_lp as oracle
from test_dense_lp import peak_lp

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
DATA = ROOT / "tests" / "data"
EPS = np.finfo(float).eps


def corpus():
    """The stored LPs as (c, G, h, A, b, bases, oracle status, oracle basis, oracle x, oracle pivots)."""
    d = np.load(DATA / "lp_corpus.npz")
    cases, at_x, at_base = [], 0, 0
    for i, (m, n, k) in enumerate(d["sizes"]):
        part = lambda key: d[key][d[key + "_at"][i]:d[key + "_at"][i + 1]]  # noqa: E731
        lens = d["bases_len"][at_base:at_base + d["bases_count"][i]]
        at_base += d["bases_count"][i]
        bases = [rows.tolist() for rows in np.split(part("bases"), np.cumsum(lens)[:-1])] if len(lens) else []
        cases.append((part("c"), part("G").reshape(m, n), part("h"), part("A").reshape(k, n), part("b"), bases,
                      int(d["status"][i]), tuple(part("basis").tolist()), d["x"][at_x:at_x + n], int(d["pivots"][i])))
        at_x += n
    return cases


def assert_same(sol, ref, c, G, h, A, b, degenerate_ok=False) -> bool:
    """The oracle's status and basis; x within 1e-9 of max(1, |x|), widened by 10 ε cond(M) for a basis whose
    vertex system M = [G_B; A] is ill-conditioned (both solvers' x are that far from the exact vertex);
    the objective within 1e-12; x on its basis rows and A x = b to rounding. With `degenerate_ok` another
    basis of the same vertex passes (every row in one basis and not the other tight at the oracle's x: a
    tie at the rounding level); returns whether the basis was another one."""
    assert sol.status == ref.status
    other = sol.basis != ref.basis
    if other:
        assert degenerate_ok and ref.status == dense_lp.OPTIMAL, (sol.basis, ref.basis)
        changed = [r for r in set(sol.basis) ^ set(ref.basis)]
        assert min(changed) >= 0
        assert (np.abs(G[changed] @ ref.x - h[changed]) <= 1e-12 * np.abs(G[changed]).sum(axis=1)
                * max(1.0, np.abs(ref.x).max())).all()
        ref = oracle.Solution(ref.status, ref.x, sol.basis, ref.pivots)  # (its rows hold at the oracle's x)
    if ref.status != dense_lp.OPTIMAL:
        assert sol.x is None
        return False
    rows = [r for r in ref.basis if r >= 0]
    M, rhs = np.vstack([G[rows], A]), np.concatenate([h[rows], b])
    scale = max(1.0, np.abs(ref.x).max())
    assert np.abs(sol.x - ref.x).max() <= (1e-9 + 10 * EPS * np.linalg.cond(M)) * scale
    assert abs(c @ sol.x - c @ ref.x) <= 1e-12 * max(1.0, abs(c @ ref.x))
    row_scale = np.abs(M).sum(axis=1) * scale
    assert (np.abs(M @ sol.x - rhs) <= 1e-12 * row_scale).all()
    return other


def test_the_core_has_the_constants_of_dense_lp():
    source = (CORE / "cb_lp.c").read_text() + (CORE / "cb_lp.h").read_text() + (CORE / "cb_status.h").read_text()
    defines = dict(re.findall(r"#define (\w+) (\S+)", source))
    for name in ("FEASIBILITY_TOL", "ROUNDING", "DUAL_TOL", "PIVOT_TOL", "COST_SHIFT", "GOLDEN", "SHIFTED_PIVOTS",
                 "BOX", "MAX_INVERSE", "REFACTOR"):
        assert float(defines[name]) == getattr(dense_lp, name) == getattr(oracle, name), name
    for name in ("OPTIMAL", "INFEASIBLE", "FAILED"):
        assert int(defines["CB_LP_" + name]) == getattr(dense_lp, name) == getattr(oracle, name)
    assert int(defines["CB_REASON_SIZE"]) == _core.REASON_SIZE


def test_captured_lps_give_the_oracles_answers():
    """Every stored LP of the shortest-T searches: status, basis and pivot count as the oracle's."""
    cases, same_pivots = corpus(), 0
    statuses = {case[6] for case in cases}
    assert len(cases) >= 300 and {dense_lp.OPTIMAL, dense_lp.INFEASIBLE} <= statuses
    assert any(case[5] for case in cases)  # warm starts are in it
    for c, G, h, A, b, bases, status, basis, x, pivots in cases:
        sol = dense_lp.solve(c, G, h, A, b, bases=bases)
        assert_same(sol, oracle.Solution(status, x if status == dense_lp.OPTIMAL else None, basis, pivots),
                    c, G, h, A, b)
        same_pivots += sol.pivots == pivots
    assert same_pivots == len(cases)


def test_random_lps_give_the_oracles_answers():
    """Cold and warm solves of random shaping-like LPs, and general objectives with and without equalities.
    Where the optimal vertex is degenerate the two may end on different bases of it (a rounding-level tie)."""
    rng = np.random.default_rng(21)
    outcomes, others = set(), 0
    for _ in range(150):
        c, G, h, A, b = peak_lp(rng, int(rng.integers(4, 14)), int(rng.integers(4, 70)), int(rng.integers(0, 40)))
        h[len(h) - 1 - int(rng.integers(0, 5)):-1] += 4.0
        first = oracle.solve(c, G, h, A, b)
        others += assert_same(dense_lp.solve(c, G, h, A, b), first, c, G, h, A, b, degenerate_ok=True)
        outcomes.add(first.status)
        G2 = G + 1e-3 * rng.normal(size=G.shape) * (G != 0)
        bases = [first.basis, list(rng.permutation(len(h))[:len(c) - 3])]
        others += assert_same(dense_lp.solve(c, G2, h, A, b, bases=bases), oracle.solve(c, G2, h, A, b, bases=bases),
                              c, G2, h, A, b, degenerate_ok=True)
    for _ in range(150):
        n = int(rng.integers(2, 8))
        G = np.vstack([rng.normal(size=(int(rng.integers(1, 30)), n)), np.eye(n), -np.eye(n)])
        h = np.concatenate([rng.uniform(-1.0, 2.0, len(G) - 2 * n), rng.uniform(0.5, 3.0, 2 * n)])
        c, A = rng.normal(size=n), rng.normal(size=(int(rng.integers(0, n)), n))
        b = A @ rng.uniform(-0.3, 0.3, n)
        ref = oracle.solve(c, G, h, A if len(A) else None, b if len(A) else None)
        others += assert_same(dense_lp.solve(c, G, h, A if len(A) else None, b if len(A) else None), ref,
                              c, G, h, A, b, degenerate_ok=True)
        outcomes.add(ref.status)
    assert outcomes == {dense_lp.OPTIMAL, dense_lp.INFEASIBLE, dense_lp.FAILED}
    assert others <= 5  # of 450 solves (2 at this seed: optimum t = 0, many rows tight at once)


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_lp")


def test_c_unit_tests(tmp_path):
    """tests/core/test_lp.c, compiled with the core's strict flags, on the corpus's text subset."""
    proc = subprocess.run([str(build_c_test(tmp_path)), str(DATA / "lp_corpus.txt"), str(DATA / "failed_lp_corpus.txt")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) corpus LPs, \1 with the oracle's pivot count, [1-9]\d* rescued; 0 failures\n",
                        proc.stdout), proc.stdout


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path)), str(DATA / "lp_corpus.txt"), str(DATA / "failed_lp_corpus.txt")])


def shortest_times(rigs):
    d = np.load(DATA / "lp_corpus.npz")
    for i in rigs:
        length, speed, a_max = d["rigs"][i]
        for f, (family, n) in enumerate(FAMILIES):
            yield plan_stop(Rig(length, a_max), EStopState(speed), family, n), d["shaping_times"][i, f]


def test_shortest_shaping_times_are_the_oracles():
    """The planner's shortest T with the C LP as with the oracle's (stored), on the first 25 rigs; the root
    search locates T to SHAPING_TIME_TOL, and rounding-level changes in the LPs' x move it within that
    (a 1e-15 relative perturbation of the oracle's x does the same), so two tolerances apart at most. Every
    plan is verified by the ODE."""
    for plan, reference in shortest_times(range(25)):
        assert plan.feasible == np.isfinite(reference)
        if plan.feasible:
            assert abs(plan.shaping_time - reference) <= 2 * SHAPING_TIME_TOL
            check_plan_by_ode(plan)


@pytest.mark.long
def test_shortest_shaping_times_are_the_oracles_on_every_stored_rig():
    for plan, reference in shortest_times(range(100)):
        assert plan.feasible == np.isfinite(reference)
        assert not plan.feasible or abs(plan.shaping_time - reference) <= 2 * SHAPING_TIME_TOL


def test_a_missing_core_is_a_clear_error(tmp_path):
    with pytest.raises(RuntimeError, match="C core .* is not built in"):
        _core.library_path(tmp_path)
    assert _core.library_path().name.startswith("_cbcore")


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="h has 2 entries for the 1 rows"):
        dense_lp.solve([1.0], [[1.0]], [1.0, 2.0])
    with pytest.raises(ValueError, match="max_pivots must be ≥ 0 or None, got -3"):
        dense_lp.solve([1.0], [[1.0]], [1.0], max_pivots=-3)
    with pytest.raises(ValueError, match="b has 1 entries for the 2 rows of A"):
        dense_lp.solve([1.0, 1.0], [[1.0, 0.0]], [1.0], A=[[1.0, 0.0], [0.0, 1.0]], b=[0.0])

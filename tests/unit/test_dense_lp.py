"""The dense dual simplex (cranebrake.dense_lp) against scipy's HiGHS, the LP rows' superposition against the
exact response, and the reachable-set bound of the shortest-T scan against the plans it bounds."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from cranebrake import dense_lp, feasibility, lp, optimal
from cranebrake.families import FAMILIES, equal_steps, polynomial
from cranebrake.braking import apply_braking
from cranebrake.plan import plan_stop
from cranebrake.reachable import shortest_time_bound
from cranebrake.response import PiecewiseInput, unit_responses
from cranebrake.rig import EStopState, Rig

from helpers import check_plan_by_ode, plan_in_python


def peak_lp(rng, n, m_acc, m_pos):
    """A random LP shaped like the shaping stage's: min t s.t. |B p| ≤ t, P p ≤ h, A p = b (3 rows), t ≥ 0."""
    B, P = rng.normal(size=(m_acc, n)), rng.normal(size=(m_pos, n))
    ones = np.ones((m_acc, 1))
    G = np.vstack([np.hstack([B, -ones]), np.hstack([-B, -ones]), np.hstack([P, np.zeros((m_pos, 1))]),
                   np.eye(1, n + 1, n) * -1.0])
    h = np.concatenate([np.zeros(2 * m_acc), rng.uniform(0.0, 3.0, m_pos), [0.0]])
    A = np.hstack([rng.normal(size=(3, n)), np.zeros((3, 1))])
    return np.eye(1, n + 1, n)[0], G, h, A, rng.normal(size=3)


def highs(c, G, h, A, b):
    return linprog(c, A_ub=G, b_ub=h, A_eq=A, b_eq=b, bounds=[(None, None)] * len(c), method="highs")


def agrees(sol, ref, c, G, h, A, b):
    """Same status; when optimal, the same objective (1e-8) and x meets every row (1e-8)."""
    if sol.status == dense_lp.INFEASIBLE:
        return ref.status == 2
    assert sol.status == dense_lp.OPTIMAL, sol
    return (ref.status == 0 and abs(c @ sol.x - ref.fun) <= 1e-8 * (1 + abs(ref.fun))
            and np.max(G @ sol.x - h) <= 1e-8 and np.max(np.abs(A @ sol.x - b), initial=0.0) <= 1e-9)


def test_cold_solves_agree_with_highs_on_random_lps():
    rng = np.random.default_rng(11)
    counts = {dense_lp.OPTIMAL: 0, dense_lp.INFEASIBLE: 0}
    for _ in range(300):
        lp = peak_lp(rng, int(rng.integers(4, 14)), int(rng.integers(4, 70)), int(rng.integers(0, 40)))
        sol = dense_lp.solve(*lp)
        assert agrees(sol, highs(*lp), *lp)
        counts[sol.status] += 1
    assert min(counts.values()) >= 30  # both outcomes were exercised


def test_warm_starts_agree_with_highs_on_perturbed_lps():
    """The shortest-T search re-solves nearly the same LP: warm from the previous basis, same optimum."""
    rng = np.random.default_rng(12)
    warm_pivots, cold_pivots = 0, 0
    for _ in range(100):
        c, G, h, A, b = peak_lp(rng, int(rng.integers(4, 10)), 40, 10)
        h[-11:-1] += 5.0  # loose position rows: mostly feasible
        first = dense_lp.solve(c, G, h, A, b)
        if first.status != dense_lp.OPTIMAL:
            continue
        G2, b2 = G + 1e-3 * rng.normal(size=G.shape) * (G != 0), b + 1e-3 * rng.normal(size=3)
        warm = dense_lp.solve(c, G2, h, A, b2, bases=[first.basis])
        cold = dense_lp.solve(c, G2, h, A, b2)
        assert agrees(warm, highs(c, G2, h, A, b2), c, G2, h, A, b2)
        warm_pivots, cold_pivots = warm_pivots + warm.pivots, cold_pivots + cold.pivots
    assert warm_pivots < 0.5 * cold_pivots


def test_general_objective_and_unbounded():
    rng = np.random.default_rng(13)
    for _ in range(200):
        n = int(rng.integers(2, 8))
        G = np.vstack([rng.normal(size=(int(rng.integers(1, 30)), n)), np.eye(n), -np.eye(n)])
        h = np.concatenate([rng.uniform(-1.0, 2.0, len(G) - 2 * n), rng.uniform(0.5, 3.0, 2 * n)])
        c = rng.normal(size=n)
        A = rng.normal(size=(int(rng.integers(0, n)), n))
        b = A @ rng.uniform(-0.3, 0.3, n) if len(A) else np.zeros(0)
        sol = dense_lp.solve(c, G, h, A if len(A) else None, b if len(A) else None)
        ref = linprog(c, A_ub=G, b_ub=h, A_eq=A if len(A) else None, b_eq=b if len(A) else None,
                      bounds=[(None, None)] * n, method="highs")
        assert agrees(sol, ref, c, G, h, A if len(A) else np.zeros((0, n)), b)
    # min -x over x ≤ 1 alone is bounded; min x is not: the solver must not call that optimal
    assert dense_lp.solve([-1.0], [[1.0]], [1.0]).x == pytest.approx([1.0])
    assert dense_lp.solve([1.0], [[1.0]], [1.0]).status == dense_lp.FAILED


def test_shaping_falls_back_to_highs_when_the_dense_solver_fails(monkeypatch):
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    expected = plan_stop(rig, state, "poly", 4, shaping_time=2.0)
    monkeypatch.setattr(dense_lp, "solve", lambda *a, **k: dense_lp.Solution(dense_lp.FAILED, None, (), 0))
    fallback = plan_stop(rig, state, "poly", 4, shaping_time=2.0)
    assert fallback.feasible == expected.feasible
    assert fallback.inputs == pytest.approx(expected.inputs, rel=1e-6, abs=1e-9)


# (family, N, L, v, a_max) of benchmarks/plan_latency.py rigs: 352, where a cold start's zero multipliers
# made the dual simplex cycle (1961 pivots, then HiGHS); 336, where two nearly parallel rows of the point
# clusters let a basis row re-enter forever; 31, where every trial near the root re-ran 5-6 exchange rounds
SEARCH_CASES = [("time-optimal", 0, 0.6462904171784325, 1.3695486606067178, 0.8497251852432672, 60),
                ("poly", 5, 0.3190710797933621, 0.9465198559306889, 1.4905566983684522, 30),
                ("poly", 5, 3.3889814678592223, 0.15402321852428233, 1.5720441919368562, 30)]


@pytest.mark.parametrize("family, n, length, speed, a_max, most_lps", SEARCH_CASES, ids=["cycling", "re-entry", "rounds"])
def test_shortest_searches_stay_in_the_dense_solver(monkeypatch, family, n, length, speed, a_max, most_lps):
    """The whole shortest-T search: no dense LP fails (the core's counters: feasibility.ShapingProblem.core_stats;
    the LPs are the C core's since cb_exchange.c) or takes more than 300 pivots (a cold start takes about 2-3 d,
    d = 38 here at most), the LP count stays small (warm starts with the last active rows and the extrema
    clusters), and the stop is verified by ODE."""
    made, init = [], feasibility.ShapingProblem.__init__

    def recorded(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(feasibility.ShapingProblem, "__init__", recorded)
    plan_in_python(monkeypatch)  # (the core's plan assembly makes its problem in C: counted through Python's)
    if family == "time-optimal":  # (so does the core's time-optimal stage, cb_optimal.c: its Python twin here)
        monkeypatch.setitem(FAMILIES, "time-optimal", dataclasses.replace(FAMILIES["time-optimal"],
                                                                          solver=optimal._python_stage))
    plan = plan_stop(Rig(length, a_max), EStopState(speed), family, n)
    assert plan.feasible
    stats = [problem.core_stats() for problem in made if problem._core is not None]
    assert stats and not any(problem._python for problem in made)
    assert sum(s["lp_solves"] for s in stats) <= most_lps, stats
    assert all(s["lp_failures"] == 0 and s["lp_warm_failures"] == 0 and s["max_pivots"] <= 300 for s in stats), stats
    check_plan_by_ode(plan)


def test_time_optimal_seed_found_loosely_still_gives_the_exact_bang_bang():
    """The fine-step seed is located to optimal.GUESS_TIME_TOL only: its steps then sit just under a_max, and
    the switches are read relative to its own peak (rig 401, where reading them against a_max lost the
    exact bang-bang and fell back to the 1.4 ms longer fine-step plan)."""
    plan = plan_stop(Rig(1.6796282313515578, 0.9805757330170759), EStopState(1.3993436052110713), "time-optimal", 0)
    assert plan.feasible and plan.note == ""
    assert plan.shaping_time == pytest.approx(1.7407405501722706, abs=1e-9)
    check_plan_by_ode(plan)


@pytest.mark.parametrize("basis", [equal_steps(2.3, 5), polynomial(1.7, 5), polynomial(1.7, 4, cycle=0.01)])
def test_unit_responses_superpose_to_the_exact_response(basis):
    """Each basis function's response from rest, built from unit_responses, equals PiecewiseInput's."""
    omega, length = 3.1, 1.02
    times = np.linspace(0.0, basis.breaks[-1], 37)
    velocity, position, theta = (r.reshape(len(times), -1) @ basis.columns.reshape(basis.size, -1).T
                                 for r in unit_responses(basis.breaks, basis.columns.shape[2], omega, length, times))
    for j in range(basis.size):
        exact = PiecewiseInput(basis.breaks, basis.columns[j], omega, length).at(times)
        assert np.allclose(velocity[:, j], exact.velocity, rtol=1e-12, atol=1e-13)
        assert np.allclose(position[:, j], exact.position, rtol=1e-12, atol=1e-13)
        assert np.allclose(theta[:, j], exact.theta, rtol=1e-11, atol=1e-13)


def test_reachable_bound_is_below_every_shortest_stop():
    """No family, the time-optimal stage included, stops in less than the reachable-set bound; the bound is
    tighter than the old max(|v_d|, L|z_d|)/a_max start of the scan."""
    rng = np.random.default_rng(14)
    for _ in range(12):
        rig = Rig(float(rng.uniform(0.2, 5.0)), float(rng.uniform(0.2, 2.0)))
        state = EStopState(float(rng.uniform(0.05, 1.5)), float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.2, 0.2)))
        stage = apply_braking(rig, state.in_travel_frame(state.travel_direction(rig.length)), None)
        problem = feasibility.ShapingProblem(rig, stage.end, stage.safety_limit, FAMILIES["steps"], 4)
        bound = problem.reachable_bound()
        assert bound >= problem.lower_bound() - 1e-12
        for family, n in [("time-optimal", 0), ("steps", 4), ("poly", 5)]:
            plan = plan_stop(rig, state, family, n)
            if plan.feasible:
                assert plan.shaping_time >= bound


def test_reachable_bound_of_simple_targets():
    """Nothing to do: 0. Only a speed to remove: at least |v|/a (the velocity row alone), and no more than
    the time of a command known to reach the target."""
    assert shortest_time_bound(0.0, 0j, 0.9, 2.0) == 0.0
    bound = shortest_time_bound(-0.6, 0j, 0.9, 2.0)
    assert bound >= 0.6 / 0.9 * (1 - 1e-12)
    # -a on [0, τ], τ = a whole swing period: ∫u'' = -a P and ∫u'' e^{-iws} = 0, so T = P reaches v = -a P
    period = 2 * math.pi / 2.0
    assert shortest_time_bound(-0.9 * period, 0j, 0.9, 2.0) <= period * (1 + 1e-12)


@pytest.mark.parametrize("dense", [True, False])
def test_the_lp_module_solves_and_reports_infeasibility_either_way(dense):
    """lp.solve: min x s.t. x ≥ 2 (as -x ≤ -2) is x = 2 with the row's multiplier -1 (HiGHS: d value / d h);
    x ≤ 1 with x ≥ 2 is INFEASIBLE, from the dense solver and from HiGHS alike; bounds go to HiGHS."""
    sol = lp.solve([1.0], [[-1.0]], [-2.0], dense=dense)
    assert sol.status == lp.OPTIMAL and sol.x == pytest.approx([2.0]) and sol.value == pytest.approx(2.0)
    assert bool(sol.basis) == dense and (sol.ineq_duals is None) == dense
    if not dense:
        assert sol.ineq_duals == pytest.approx([-1.0])
    assert lp.solve([1.0], [[1.0], [-1.0]], [1.0, -2.0], dense=dense).status == lp.INFEASIBLE
    bounded = lp.solve([1.0, 1.0], [[-1.0, -1.0]], [-1.0], bounds=[(0.0, 0.25), (0.0, None)])
    assert bounded.status == lp.OPTIMAL and bounded.value == pytest.approx(1.0) and bounded.ineq_duals is not None

"""The C core's shaping problem, exchange and shortest-T search (cranebrake/core/cb_problem.c, cb_exchange.c,
cb_search.c, behind feasibility.ShapingProblem.solve and .shortest, with and without a robust band) against the
frozen Python originals (tests/oracle/feasibility.py, exchange.py, shortest_search.py, on the library's
building blocks, each checked against its own oracle by tests/unit/test_core_*.py): every recorded request of
tests/data/shaping_stop_times.json, random single shaping times (hypothesis), the reasons' text, the progress
callback and its cancellation; every feasible plan ODE-verified; the C unit test program under valgrind.

Tolerances. The core performs the originals' operations in the same order (numpy's union1d and linspace as
cb_grid.c, scipy's brentq iteration, Python's max/min tie rules, the :.3g/:.4g/:g formats as C's %.3g/%.4g/%g)
except one: the polish p + Aᵀ (A Aᵀ)⁻¹ (b - A p) is sequential sums and cb_lu_solve in the core, BLAS and LAPACK
in numpy (and N = 3's 3 x 3 solve and |det|: cb_lu_solve there, LAPACK in numpy). With the originals' polish
and N = 3's solve replaced by the core's arithmetic (`core_polish`) every trial and every
recorded request's plan is equal bit for bit; with numpy's, the verdicts and reasons are equal and the stop times
within POLISH_TOL (measured: 2.05e-9 s, poly-8 at L = 2.5 m and 12 m, where the basis (s/T)^j is ill-conditioned;
78 of 120 bit-equal). Where dense_lp.py's path fails (poly-8/12: 52 of 2231 LPs of the corpus) the core's rescue
(cb_lp.c, orthonormalised variables) solves the LP, for the core and the originals alike (both call cb_lp); no
problem hands off to the Python exchange."""
import json
import math
import re
import subprocess
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, exchange, feasibility, plan as plan_module, plan_stop
from cranebrake.braking import apply_braking
from cranebrake.families import get_family
from cranebrake.robust import robust_band
from cranebrake.search_budget import SearchEnded

from helpers import build_core_test, check_plan_by_ode, POLISH_TOL, recorded_stop_time_ok, run_under_valgrind
from make_robust_stop_times import MAX_PERIODS as ROBUST_PERIODS, OUT as ROBUST_STOP_TIMES
from make_shaping_stop_times import OUT as STOP_TIMES
from oracle import exchange as oracle_exchange
from oracle import feasibility as oracle_feasibility

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
CASES = json.loads(STOP_TIMES.read_text())["cases"]
ROBUST_TOL = 1e-7  # s: robust stop times against the recorded Python path (measured <= 1.3e-10 s)
ROBUST_CASES = json.loads(ROBUST_STOP_TIMES.read_text())["cases"]


def slow_robust(case) -> bool:
    """A poly search on the 5 ms grid at L = 2.5 m that finds nothing: ~190 shaping times of up to 3800 cycles,
    each with the band's 41 + 201 lengths (5-15 s in the core; make test-long)."""
    return case["family"] == "poly" and case["cycle_time"] and not case["feasible"] and case["rig"]["length"] > 1


def sequential_polish(A, b, p):
    """The core's polish (cb_exchange.c): sequential sums, cb_lu_solve's LU (first largest pivot)."""
    n = len(p)

    def total(terms):
        s = 0.0
        for t in terms:
            s += t
        return s
    r = [float(b[i]) - total(float(A[i, k]) * float(p[k]) for k in range(n)) for i in range(3)]
    M = [[total(float(A[i, k]) * float(A[j, k]) for k in range(n)) for j in range(3)] for i in range(3)]
    for c in range(3):
        pivot = c
        for i in range(c + 1, 3):
            if abs(M[i][c]) > abs(M[pivot][c]):
                pivot = i
        M[c], M[pivot], r[c], r[pivot] = M[pivot], M[c], r[pivot], r[c]
        for i in range(c + 1, 3):
            f = M[i][c] / M[c][c]
            for j in range(c + 1, 3):
                M[i][j] -= f * M[c][j]
            r[i] -= f * r[c]
    y = [0.0] * 3
    for i in (2, 1, 0):
        s = r[i]
        for j in range(i + 1, 3):
            s -= M[i][j] * y[j]
        y[i] = s / M[i][i]
    return np.array([float(p[k]) + total(float(A[i, k]) * y[i] for i in range(3)) for k in range(n)])


def lu_solve(A, b):
    """cb_lu_solve (first largest pivot) on a 3 x 3 system: (x, |det| as numpy's exp(sum log |u_ii|))."""
    M, r = [[float(x) for x in row] for row in A], [float(x) for x in b]
    for c in range(3):
        pivot = c
        for i in range(c + 1, 3):
            if abs(M[i][c]) > abs(M[pivot][c]):
                pivot = i
        if M[pivot][c] == 0.0:
            return None, 0.0
        M[c], M[pivot], r[c], r[pivot] = M[pivot], M[c], r[pivot], r[c]
        for i in range(c + 1, 3):
            f = M[i][c] / M[c][c]
            for j in range(c + 1, 3):
                M[i][j] -= f * M[c][j]
            r[i] -= f * r[c]
    y = [0.0] * 3
    for i in (2, 1, 0):
        s = r[i]
        for j in range(i + 1, 3):
            s -= M[i][j] * y[j]
        y[i] = s / M[i][i]
    logdet = 0.0
    for i in range(3):
        logdet += math.log(abs(M[i][i]))
    return np.array(y), math.exp(logdet)


class _CoreLinalg:
    """numpy for the oracle's _direct, with det and solve as the core's (cb_problem.c's direct)."""

    def __getattr__(self, name):
        return getattr(np, name)

    class linalg:
        norm = staticmethod(np.linalg.norm)

        @staticmethod
        def det(A):
            return lu_solve(A, np.zeros(3))[1]

        @staticmethod
        def solve(A, b):
            return lu_solve(A, b)[0]


@contextmanager
def core_polish():
    """The originals' polish (the oracle's and the library's Python fallback's) and N = 3's solve with the
    core's arithmetic."""
    saved = oracle_exchange._polish, exchange._polish, oracle_feasibility.np
    oracle_exchange._polish = exchange._polish = sequential_polish
    oracle_feasibility.np = _CoreLinalg()
    try:
        yield
    finally:
        oracle_exchange._polish, exchange._polish, oracle_feasibility.np = saved


@contextmanager
def oracle_planner():
    """plan_stop on the frozen originals (tests/oracle/feasibility.py's ShapingProblem)."""
    saved = plan_module.ShapingProblem
    plan_module.ShapingProblem = oracle_feasibility.ShapingProblem
    try:
        yield
    finally:
        plan_module.ShapingProblem = saved


def request(case):
    return (Rig(**case["rig"]), EStopState(case["speed"]), case["family"], case["inputs"]), case["cycle_time"]


def plans(case):
    args, cycle = request(case)
    mine = plan_stop(*args, cycle_time=cycle)
    with oracle_planner():
        theirs = plan_stop(*args, cycle_time=cycle)
    return mine, theirs


def test_recorded_requests_equal_the_originals_bit_for_bit_with_the_cores_polish():
    for case in CASES:
        with core_polish():
            mine, theirs = plans(case)
        assert (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason), case
        if mine.feasible:
            assert mine.stop_time == theirs.stop_time and mine.shaping_time == theirs.shaping_time, case
            assert mine.inputs == theirs.inputs, case


def test_recorded_requests_give_the_originals_verdicts_and_stop_times():
    """numpy's polish in the originals: same verdicts and reasons, stop times within POLISH_TOL, on a grid
    equal; the recorded stop times likewise; every feasible plan ODE-verified."""
    equal = 0
    for case in CASES:
        mine, theirs = plans(case)
        assert (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason), case
        assert mine.feasible == case["feasible"] and (mine.feasible or mine.reason == case["reason"]), case
        if mine.feasible:
            assert abs(mine.stop_time - theirs.stop_time) <= POLISH_TOL, case
            assert recorded_stop_time_ok(case, mine.stop_time), (case, mine.stop_time)
            if case["cycle_time"]:
                assert mine.stop_time == theirs.stop_time, case
            equal += mine.stop_time == theirs.stop_time
            check_plan_by_ode(mine)
        else:
            equal += 1
    assert equal >= 75, equal  # measured 78 of 120 (88 before the rescue of cb_lp: the poly-8/12 LPs HiGHS answered)


def problem_pair(length, a_max, speed, family, n, cycle, v_max=None, rear=None, robust=0.0):
    rig = Rig(length, a_max, v_max=v_max, rear_limit=rear)
    state = EStopState(speed)
    travel = state.in_travel_frame(state.travel_direction(rig.length))
    stage = apply_braking(rig, travel, cycle)
    band = robust_band(rig, travel, stage.duration_applied, stage.end, robust, stage.breaks, stage.levels)
    args = (rig, stage.end, stage.safety_limit, get_family(family), n, cycle, band)
    return feasibility.ShapingProblem(*args), oracle_feasibility.ShapingProblem(*args)


def same_trial(found, expected):
    """Equal bit for bit (under core_polish)."""
    assert (found.T, found.feasible) == (expected.T, expected.feasible)
    assert (found.p is None) == (expected.p is None)
    assert found.reason == expected.reason
    assert found.peak == expected.peak and found.margin == expected.margin
    if found.p is not None:
        assert np.array_equal(found.p, expected.p)
        assert np.array_equal(found.basis.breaks, expected.basis.breaks)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["steps", "poly"]), st.integers(3, 12), st.sampled_from([None, 0.005]),
       st.floats(0.2, 12.0), st.floats(0.3, 2.0), st.floats(0.05, 1.6), st.sampled_from([None, 1.05]),
       st.sampled_from([None, 0.05]), st.lists(st.tuples(st.floats(0.3, 3.0), st.integers(0, 3)), min_size=1,
                                               max_size=4))
def test_solves_at_fixed_shaping_times_equal_the_originals(family, n, cycle, length, a_max, speed, v_max, rear,
                                                           trials):
    """A sequence of solves (relaxed, decide, margin, plain) on one problem: the warm start carried alike."""
    core, oracle = problem_pair(length, a_max, speed, family, n, cycle, v_max and v_max * speed, rear)
    with core_polish():
        for periods, mode in trials:
            T = periods * core.rig.period
            if cycle:
                T = get_family(family).time_unit(n, cycle) * max(1, round(T / get_family(family).time_unit(n, cycle)))
            kwargs = [dict(relaxed=True), dict(decide=True), dict(decide=True, margin=True), {}][mode]
            same_trial(core.solve(T, **kwargs), oracle.solve(T, **kwargs))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["steps", "poly"]), st.integers(3, 6), st.floats(0.2, 5.0), st.floats(0.2, 2.0),
       st.floats(0.05, 1.5), st.floats(0.05, 1.0))
def test_infeasible_searches_give_the_originals_reasons(family, n, length, a_max, speed, periods):
    """A short maximum shaping time: the search's reason (counts, :.4g and :g numbers) is the originals' text."""
    rig = Rig(length, a_max)
    kwargs = dict(max_shaping_time=periods * rig.period)
    mine = plan_stop(rig, EStopState(speed), family, n, **kwargs)
    with oracle_planner():
        theirs = plan_stop(rig, EStopState(speed), family, n, **kwargs)
    assert (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason)


def robust_plan(case):
    rig = Rig(**case["rig"])
    return plan_stop(rig, EStopState(case["speed"]), case["family"], case["inputs"], cycle_time=case["cycle_time"],
                     robust=case["robust"], max_shaping_time=ROBUST_PERIODS * rig.period)


BREACHES = re.compile(r"and (\d+) of (\d+) shaping times tried let")


def same_reason_but_one_breach(mine: str, recorded: str) -> bool:
    """The reasons are equal but for the count of shaping times that let the payload or trolley pass a limit,
    by one: the recording (4457e05) predates cb_lp's rescue, where some LPs went to HiGHS instead."""
    a, b = BREACHES.search(mine), BREACHES.search(recorded)
    return bool(a and b) and BREACHES.sub("", mine) == BREACHES.sub("", recorded) and a[2] == b[2] and \
        abs(int(a[1]) - int(b[1])) == 1


def check_robust_cases(cases) -> int:
    """The core's robust plans against the recorded Python path's: the same verdicts and reasons (at most two
    reasons with one breach counted differently), the stop times within ROBUST_TOL, on a grid the same cycle
    count; every feasible plan ODE-verified. Returns how many are equal bit for bit (an infeasible one counts
    when its reason is)."""
    equal, recounted = 0, 0
    for case in cases:
        mine = robust_plan(case)
        assert mine.feasible == case["feasible"], case
        if mine.reason != case["reason"]:
            assert same_reason_but_one_breach(mine.reason, case["reason"]), (case, mine.reason)
            recounted += 1
            assert recounted <= 2, case
            continue
        if mine.feasible:
            assert abs(mine.stop_time - case["stop_time"]) <= ROBUST_TOL, case
            if case["cycle_time"]:
                h = case["cycle_time"]
                assert round(mine.shaping_time / h) == round(case["shaping_time"] / h), case
            equal += mine.stop_time == case["stop_time"]
            check_plan_by_ode(mine)
        else:
            equal += 1
    return equal


def test_recorded_robust_requests_give_the_python_paths_verdicts_and_stop_times():
    """tests/data/robust_stop_times.json (the band in the Python exchange and search, numpy's polish): measured
    on the 128 of these (19 feasible) the same verdicts and reasons, 124 bit-equal, the other stop times within
    1.3e-10 s."""
    cases = [case for case in ROBUST_CASES if not slow_robust(case)]
    assert check_robust_cases(cases) >= 120


@pytest.mark.long
def test_recorded_slow_robust_requests_give_the_python_paths_verdicts():
    assert check_robust_cases([case for case in ROBUST_CASES if slow_robust(case)]) >= 0


def test_robust_requests_equal_the_originals_bit_for_bit_with_the_cores_polish():
    """The continuous and steps-on-a-grid robust requests against the frozen originals (the band's rows and ratio
    from cranebrake.robust, the core's own), both with the core's polish: equal bit for bit."""
    for case in ROBUST_CASES:
        if case["cycle_time"] and case["family"] == "poly":
            continue
        with core_polish():
            mine = robust_plan(case)
            with oracle_planner():
                theirs = robust_plan(case)
        assert (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason), case
        if mine.feasible:
            assert mine.stop_time == theirs.stop_time and mine.inputs == theirs.inputs, case


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(["steps", "poly"]), st.integers(3, 8), st.sampled_from([None, 0.005]),
       st.sampled_from([0.05, 0.1, 0.2]), st.floats(0.3, 4.0), st.floats(0.3, 1.5), st.floats(0.1, 1.4),
       st.sampled_from([None, 1.05]), st.sampled_from([None, 0.05]),
       st.lists(st.tuples(st.floats(0.8, 5.0), st.integers(0, 3)), min_size=1, max_size=3))
def test_robust_solves_at_fixed_shaping_times_equal_the_originals(family, n, cycle, E, length, a_max, speed, v_max,
                                                                  rear, trials):
    """With a band (the core's cb_problem band against exchange.py's): a sequence of solves, the warm start
    carried alike, equal bit for bit under the core's polish (also where the core's dense simplex fails and
    the problem goes on in exchange.py, as found at speed 0.4375 m/s, rear limit 0.05 m, T = 1.5 periods)."""
    core, oracle = problem_pair(length, a_max, speed, family, n, cycle, v_max and v_max * speed, rear, E)
    with core_polish():
        for periods, mode in trials:
            T = periods * core.rig.period
            if cycle:
                unit = get_family(family).time_unit(n, cycle)
                T = unit * max(1, round(T / unit))
            kwargs = [dict(relaxed=True), dict(decide=True), dict(decide=True, margin=True), {}][mode]
            same_trial(core.solve(T, **kwargs), oracle.solve(T, **kwargs))


def test_progress_sees_the_originals_shaping_times_and_cancels():
    core, oracle = problem_pair(2.5, 0.8, 1.1, "steps", 5, None)
    seen_core, seen_oracle = [], []
    with core_polish():
        found = core.shortest(20 * core.rig.period, seen_core.append)
        expected = oracle.shortest(20 * oracle.rig.period, seen_oracle.append)
    same_trial(found, expected)
    assert seen_core == seen_oracle and len(seen_core) > 3

    def cancel(T):
        if T > seen_core[2] * (1 - 1e-15):
            raise SearchEnded(f"ended at {T!r}")
    fresh, _ = problem_pair(2.5, 0.8, 1.1, "steps", 5, None)
    with pytest.raises(SearchEnded, match=re.escape(f"ended at {seen_core[2]!r}")):
        fresh.shortest(20 * fresh.rig.period, cancel)
    with pytest.raises(KeyboardInterrupt):  # any exception, as it was raised
        problem_pair(2.5, 0.8, 1.1, "steps", 5, None)[0].shortest(30.0, lambda T: (_ for _ in ()).throw(
            KeyboardInterrupt()))


def test_a_search_budget_ends_the_cores_search_as_the_originals():
    """Under a rear limit no stop exists: plan_stop's SearchBudget (search_budget.py) raises SearchEnded from
    progress after PROOF_AFTER shaping times; the plan's reason is the proof's, as with the originals."""
    rig, state = Rig(12.0, 0.4, rear_limit=0.0), EStopState(1.6)
    mine = plan_stop(rig, state, "poly", 5)
    with oracle_planner():
        theirs = plan_stop(rig, state, "poly", 5)
    assert (mine.feasible, mine.reason) == (theirs.feasible, theirs.reason)


def test_the_core_has_the_constants_of_the_python_side():
    from cranebrake import shortest_search
    defines = {}
    for header in ("cb_problem.h", "cb_search.h"):
        defines.update(re.findall(r"#define (\w+) (\S+)", (CORE / header).read_text()))
    for name in ("LP_PIECES", "ACC_INTERVALS", "EXCHANGE_TOL", "HINT_LEVELS", "BINDING_FRACTION", "WARM_BASES",
                 "DENSE_MAX_INPUTS"):
        assert float(defines["CB_" + name]) == getattr(exchange, name) == getattr(oracle_exchange, name), name
    for name in ("SCAN_PER_PERIOD", "SKIP_FACTOR", "SHAPING_TIME_TOL"):
        assert float(defines["CB_" + name]) == getattr(shortest_search, name), name


def test_a_long_maximum_shaping_time_grows_the_cores_room():
    """solve() beyond the first capacity and a search far beyond it: the workspace is made again, the warm
    start kept (the same trials as the originals)."""
    core, oracle = problem_pair(0.3, 1.5, 0.5, "poly", 5, 0.005)
    with core_polish():
        for T in (0.5, 3.0, 12.0):
            same_trial(core.solve(T, decide=True), oracle.solve(T, decide=True))
        same_trial(core.shortest(60.0), oracle.shortest(60.0))
    assert math.isfinite(core._core.t_cap) and core._core.t_cap >= 60.0


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_search")


def test_c_unit_tests(tmp_path):
    """tests/core/test_search.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

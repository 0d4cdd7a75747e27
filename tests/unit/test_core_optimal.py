"""The C core's time-optimal solves (cranebrake/core/cb_bang_bang.c, behind cranebrake.optimal's switch_times,
bang_bang_residual, _exact_from_guess and _exact_with_holds) against the frozen pure-Python oracle
(tests/oracle/optimal.py, scipy's root 'hybr' where the core runs a damped Newton method): the residual bit for
bit on random unknowns, its Jacobian against differences; the time-optimal plans of random rigs (hypothesis,
derandomized: L 0.1-20 m, v 0.05-2 m/s, a_max 0.1-3 m/s^2, some with v_max in [1.02, 2] v, some swinging
at the e-stop; the rear limit only in the recorded cases: REAR_NOTE) and of recorded cases (holds at v_max, rear
limits on short and long cables, cycle grids) with the library and with the oracle's stage: the same verdict,
reason and note, the stop time within TIME_TOL, every feasible plan ODE-verified; each solve the planner makes,
core and oracle on the same fine-step guess and on perturbed ones: the same acceptance and T within TIME_TOL;
the C unit test program (strict flags, and under valgrind); the argument errors.

The two root finders stop at different last bits of the same root (the residual is at rounding level, ~1e-16
m/s, for both), so the stop times are equal or differ by a few ulps: the worst difference and the count of
bit-equal ones are printed by test_zz_report (pytest -s)."""
import dataclasses
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, families, optimal, plan_stop

from helpers import build_core_test, check_plan_by_ode, run_under_valgrind
from oracle import optimal as oracle_optimal

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
TIME_TOL = 1e-9  # s
# REAR_NOTE: with a rear limit the 40-step LP search that seeds the stage (ShapingProblem.shortest, another layer,
# the same in the library and the oracle) can take minutes of CPU (L 11.4 m, v 0.44 m/s, a 1.56 m/s^2, rear
# 0.71 m; L 18.3 m, v 0.40, a 1.1, rear 0.79; L 1.71 m, v 1.71, a 2.84, rear 0.354): the random rigs have no
# rear limit, the recorded cases have rear limits whose search is quick (short and long cables, a swinging start)
STATS = {"plans": 0, "bit_equal": 0, "worst": 0.0, "solves": 0, "solves_equal": 0, "solve_worst": 0.0,
         "found": 0}


def oracle_plan(monkeypatch, *args, **kwargs):
    """plan_stop with the oracle's time-optimal stage (its solver in the family table)."""
    with monkeypatch.context() as m:
        m.setitem(families.FAMILIES, "time-optimal", dataclasses.replace(
            families.FAMILIES["time-optimal"], solver=oracle_optimal.shortest_time_optimal))
        return plan_stop(*args, **kwargs)


def recorded_solves(monkeypatch, *args, **kwargs):
    """plan_stop with the library's Python stage over the core's solves (optimal._python_stage: the stage itself
    runs in the core, cb_optimal.c, which calls the solves directly), and the (problem, guess) of every solve of
    the exact stage it made."""
    seen = []
    monkeypatch.setitem(families.FAMILIES, "time-optimal", dataclasses.replace(
        families.FAMILIES["time-optimal"], solver=optimal._python_stage))
    for name in ("_exact_from_guess", "_exact_with_holds"):
        original = getattr(optimal, name)

        def spy(problem, guess, _name=name, _original=original):
            seen.append((_name, problem, guess))
            return _original(problem, guess)
        monkeypatch.setattr(optimal, name, spy)
    try:
        plan = plan_stop(*args, **kwargs)
    finally:
        monkeypatch.undo()
    return plan, seen


def compare(monkeypatch, rig, state, **kwargs):
    found = plan_stop(rig, state, "time-optimal", **kwargs)
    staged, solves = recorded_solves(monkeypatch, rig, state, "time-optimal", **kwargs)
    expected = oracle_plan(monkeypatch, rig, state, "time-optimal", **kwargs)
    assert (staged.feasible, staged.note, staged.reason) == (found.feasible, found.note, found.reason)
    assert staged.feasible is False or staged.duration == found.duration
    assert found.feasible == expected.feasible, (found.reason, expected.reason)
    assert found.note == expected.note and found.reason == expected.reason
    if found.feasible:
        diff = abs(found.duration - expected.duration)
        STATS["plans"] += 1
        STATS["bit_equal"] += found.duration == expected.duration
        STATS["worst"] = max(STATS["worst"], diff)
        assert diff <= TIME_TOL, (found.duration, expected.duration)
        check_plan_by_ode(found)
    for name, problem, guess in solves:
        mine = getattr(optimal, name)(problem, guess)
        theirs = getattr(oracle_optimal, name)(problem, guess)
        assert (mine is None) == (theirs is None), name
        STATS["solves"] += 1
        if mine is not None:
            STATS["found"] += 1
            STATS["solves_equal"] += mine.T == theirs.T
            STATS["solve_worst"] = max(STATS["solve_worst"], abs(mine.T - theirs.T))
            assert abs(mine.T - theirs.T) <= TIME_TOL and mine.note == theirs.note
            assert np.allclose(mine.basis.breaks, theirs.basis.breaks, rtol=0, atol=TIME_TOL)
            assert np.array_equal(mine.basis.columns, theirs.basis.columns)
    return found


@st.composite
def rigs(draw):
    L, v, a = draw(st.floats(0.1, 20.0)), draw(st.floats(0.05, 2.0)), draw(st.floats(0.1, 3.0))
    extra = {}
    if draw(st.booleans()):  # (no rear limit: REAR_NOTE)
        extra["v_max"] = v * draw(st.floats(1.02, 2.0))
    if draw(st.booleans()):
        state = EStopState(v, draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.2, 0.2)))
    else:
        state = EStopState(v)
    return Rig(L, a, **extra), state


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rigs())
def test_random_rigs_give_the_oracles_plans(monkeypatch, case):
    compare(monkeypatch, *case)


RECORDED = [  # (rig, state, cycle)
    (dict(length=0.5, a_max=0.9), (0.27,), None),
    (dict(length=0.2, a_max=0.9), (0.27,), None),
    (dict(length=2.0, a_max=0.5), (1.0,), None),
    (dict(length=1.6796282313515578, a_max=0.9805757330170759), (1.3993436052110713,), None),
    (dict(length=14.0, a_max=2.73, v_max=0.7152042310225646), (0.37383588671354595,), None),  # holds at v_max
    (dict(length=12.5, a_max=2.16, v_max=2.3102164340849427), (1.6104045384870729,), None),
    (dict(length=2.5, a_max=0.8, v_max=1.2), (1.1, 0.05, -0.1), None),
    (dict(length=3.23, a_max=2.11, rear_limit=0.0863), (0.408,), None),
    (dict(length=2.35, a_max=0.189, rear_limit=1.5319398731761562), (0.7075668577334583,), None),
    (dict(length=0.413, a_max=1.29, rear_limit=0.41649378671559534), (0.9302757454438656,), None),
    (dict(length=18.7, a_max=0.774, rear_limit=0.5015615236823143), (1.9893242048560311,), None),
    (dict(length=16.2, a_max=1.73, rear_limit=0.11224659504148082), (1.061422652869854,), None),
    (dict(length=10.3, a_max=0.249, rear_limit=1.0501290646395236), (1.183098796778311, -0.0812, 0.121), None),
    (dict(length=0.5, a_max=0.9), (0.27,), 0.001),
    (dict(length=0.5, a_max=0.9), (0.27,), 0.01),
    (dict(length=14.0, a_max=2.73, v_max=0.7152042310225646), (0.37383588671354595,), 0.005),
]


@pytest.mark.parametrize("rig, state, cycle", RECORDED)
def test_recorded_cases_give_the_oracles_plans(monkeypatch, rig, state, cycle):
    compare(monkeypatch, Rig(**rig), EStopState(*state), cycle_time=cycle)


def test_holds_at_v_max_are_solved_exactly(monkeypatch):
    plan = compare(monkeypatch, Rig(14.0, 2.73, v_max=0.7152042310225646), EStopState(0.37383588671354595))
    assert plan.note.startswith("the speed limit binds: bang-bang arcs and holds")


PERTURBED = [  # (rig, state) whose guesses are perturbed
    (dict(length=0.5, a_max=0.9), (0.27,)),
    (dict(length=2.0, a_max=0.5), (1.0, 0.05, -0.1)),
    (dict(length=15.4, a_max=2.59, v_max=1.6792798507092428), (1.1022540244770687,)),
    (dict(length=14.0, a_max=2.73, v_max=0.7152042310225646), (0.37383588671354595,)),
]


@pytest.mark.parametrize("rig, state", PERTURBED)
def test_perturbed_guesses_give_the_oracles_solves(monkeypatch, rig, state):
    """The planner's fine-step guesses with T moved by ~1 % and the levels by ~2 %: the core and the oracle accept
    the same ones and find the same T (the root finders' acceptance decisions agree away from the LP optimum)."""
    _, solves = recorded_solves(monkeypatch, Rig(**rig), EStopState(*state), "time-optimal")
    rng = np.random.default_rng(7)
    for name, problem, guess in solves:
        for trial in range(20):
            p = guess.p * (1 + rng.normal(0, 0.02, len(guess.p))) if trial % 2 else guess.p
            moved = dataclasses.replace(guess, T=guess.T * (1 + rng.normal(0, 0.01)), p=p)
            mine, theirs = getattr(optimal, name)(problem, moved), getattr(oracle_optimal, name)(problem, moved)
            assert (mine is None) == (theirs is None), (name, trial)
            if mine is not None:
                assert abs(mine.T - theirs.T) <= TIME_TOL


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([-1, 1]), st.integers(2, 7), st.floats(0.01, 3.0), st.floats(0.01, 3.0),
       st.floats(0.5, 12.0), st.floats(0.1, 20.0), st.floats(0.1, 3.0), st.floats(-2.0, 2.0),
       st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_the_residual_is_the_oracles_bit_for_bit(sigma, k, s1, g, T, L, a, v, zr, zi):
    rig = Rig(L, a)
    problem = type("P", (), {"rig": rig, "start": type("S", (), {"v": v, "z": complex(zr, zi)})()})()
    x = np.array([s1, g, T])
    r, J = optimal.bang_bang_residual(sigma, k, x, problem)
    assert np.array_equal(r, oracle_optimal._residual(sigma, k, x, problem))
    for c in range(3):  # the Jacobian against central differences of the oracle's residual
        h = 1e-6 * max(1.0, abs(x[c]))
        if k == 2 and c < 2 and abs(x[0] - x[1]) < 2 * h:
            continue  # (the sorted switches' kink)
        up, down = x.copy(), x.copy()
        up[c] += h
        down[c] -= h
        fd = (oracle_optimal._residual(sigma, k, up, problem) - oracle_optimal._residual(sigma, k, down, problem)) / (2 * h)
        assert np.allclose(J[:, c], fd, rtol=1e-6, atol=1e-6 * (1 + a * T))


def test_switch_times_are_the_oracles():
    for args in [(0.3, 0.4, 5, 2.0), (1.1, 0.25, 2, 3.0), (0.0, 0.7, 1, 1.3), (0.2, 0.1, 0, 1.0)]:
        assert np.array_equal(optimal.switch_times(*args), oracle_optimal.switch_times(*args))


def test_bad_arguments_raise_value_errors():
    problem = type("P", (), {"rig": Rig(1.0, 0.9), "start": type("S", (), {"v": 0.3, "z": 0j})()})()
    with pytest.raises(ValueError, match="cb_bang_bang_residual: a bad problem"):
        optimal.bang_bang_residual(2, 2, [0.1, 0.2, 0.5], problem)
    with pytest.raises(ValueError, match="every level of the guess is 0"):
        optimal._from_guess("cb_bang_bang_from_guess", problem, np.zeros(40), 1.0)


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_bang_bang")


def test_c_unit_tests(tmp_path):
    """tests/core/test_bang_bang.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 100


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])


def test_zz_report():
    print(f"\nplans: {STATS['plans']} feasible compared, {STATS['bit_equal']} bit-equal, worst {STATS['worst']:.3g} s; "
          f"solves: {STATS['solves']} ({STATS['found']} found), {STATS['solves_equal']} bit-equal, "
          f"worst {STATS['solve_worst']:.3g} s")

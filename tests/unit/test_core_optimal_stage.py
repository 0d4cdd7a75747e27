"""The C core's time-optimal stage (cranebrake/core/cb_optimal.c: cb_time_optimal_stage, behind
cranebrake.optimal.shortest_time_optimal) against the frozen pure-Python oracle (tests/oracle/optimal.py: its
linear scans over whole cycles): the same verdict, reason and note, the stop time within TIME_TOL (continuous)
or the same cycle count (grid), every feasible plan ODE-verified; robust stops continuous (hypothesis) and on
cycle grids (coarse ones, searched in the core, and 10 ms ones beyond the dense core's inputs, on the library's
galloping search over exchange.py); the recorded corpus' time-optimal cases against their stored answers; the
fewest-M search (galloping + bisection) against the linear scan on monotone predicates; cancellation; the C
unit test program (strict flags, and under valgrind)."""
import dataclasses
import math
import re
import subprocess

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, families, optimal, plan_stop
from cranebrake.search_budget import SearchEnded

from helpers import build_core_test, check_plan_by_ode, run_under_valgrind
from oracle import optimal as oracle_optimal
from test_core_corpus import FEWEST_NOT_PROVEN, STOP_TIME_TOL, ROBUST_STOP_TIME_TOL, corpus

TIME_TOL = 1e-9  # s


def oracle_plan(monkeypatch, *args, **kwargs):
    """plan_stop with the oracle's time-optimal stage (its solver in the family table)."""
    with monkeypatch.context() as m:
        m.setitem(families.FAMILIES, "time-optimal", dataclasses.replace(
            families.FAMILIES["time-optimal"], solver=oracle_optimal.shortest_time_optimal))
        return plan_stop(*args, **kwargs)


def compare(monkeypatch, rig, state, **kwargs):
    found = plan_stop(rig, state, "time-optimal", **kwargs)
    expected = oracle_plan(monkeypatch, rig, state, "time-optimal", **kwargs)
    assert found.feasible == expected.feasible, (found.reason, expected.reason)
    assert found.note == expected.note and found.reason == expected.reason
    if found.feasible:
        assert abs(found.duration - expected.duration) <= TIME_TOL, (found.duration, expected.duration)
        if kwargs.get("cycle_time"):
            h = kwargs["cycle_time"]
            assert round(found.shaping_time / h) == round(expected.shaping_time / h)
        check_plan_by_ode(found)
    return found


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.1, 20.0), st.floats(0.05, 2.0), st.floats(0.1, 3.0), st.sampled_from([0.05, 0.1]))
def test_robust_continuous_stops_are_the_oracles(monkeypatch, L, v, a, E):
    compare(monkeypatch, Rig(L, a), EStopState(v), robust=E)


ROBUST_GRIDS = [  # (L, v, a, cycle): 0.02-0.05 s: every count tried within the core's 64 inputs; 0.01 s: beyond
    (0.1, 0.1, 2.0, 0.02), (0.1, 0.2, 2.0, 0.02), (0.15, 0.1, 3.0, 0.03), (0.1, 0.05, 1.0, 0.05),
    (0.12, 0.3, 3.0, 0.04), (0.3, 0.3, 3.0, 0.05), (0.1, 0.1, 2.0, 0.01), (0.15, 0.1, 3.0, 0.01),
    (0.12, 0.3, 3.0, 0.01),
]


@pytest.mark.parametrize("L, v, a, cycle", ROBUST_GRIDS)
def test_robust_grids_give_the_linear_scans_count(monkeypatch, L, v, a, cycle):
    """The galloping search (core or library) finds the oracle's linear scan's fewest whole cycles."""
    compare(monkeypatch, Rig(L, a), EStopState(v), cycle_time=cycle, robust=0.1)


def test_the_core_searches_coarse_robust_grids_itself(monkeypatch):
    """On a 20 ms grid the counts stay within the dense core's inputs: the library's wide search is not called."""
    calls = []
    monkeypatch.setattr(optimal, "_sampled", lambda *a, **k: calls.append(a))
    plan = plan_stop(Rig(0.1, 2.0), EStopState(0.1), "time-optimal", cycle_time=0.02, robust=0.1)
    assert plan.feasible and not calls


NON_ROBUST_GRIDS = [  # (rig, speed, cycle): whole cycles following the exact or the fine-step optimum
    (dict(length=0.5, a_max=0.9), 0.27, 0.001), (dict(length=2.0, a_max=0.5), 1.0, 0.005),
    (dict(length=14.0, a_max=2.73, v_max=0.7152042310225646), 0.37383588671354595, 0.01),
    (dict(length=3.23, a_max=2.11, rear_limit=0.0863), 0.408, 0.005),
]


@pytest.mark.parametrize("rig, speed, cycle", NON_ROBUST_GRIDS)
def test_grids_without_a_band_are_the_oracles(monkeypatch, rig, speed, cycle):
    compare(monkeypatch, Rig(**rig), EStopState(speed), cycle_time=cycle)


def time_optimal_corpus():
    cases = [c for c in corpus()["cases"] if c["kind"] == "time-optimal" and c["answered"] and c["cpu_s"] <= 0.5]
    return cases[:60]


@pytest.mark.parametrize("part", range(3))
def test_the_corpus_time_optimal_cases(part):
    """The recorded corpus' time-optimal cases (tests/data/core_corpus.json, the reference's stored answers)."""
    from cranebrake import Planner, StopRequest
    for case in time_optimal_corpus()[part::3]:
        plan = Planner().calculate(StopRequest(**case["request"]))
        label = f"case {case['index']} ({case['limit']}, cycle {case['request']['cycle_time']})"
        assert plan.feasible == case["feasible"], (label, plan.reason, case["reason"])
        if not plan.feasible:
            continue
        h = case["request"]["cycle_time"]
        if h is None:
            tol = ROBUST_STOP_TIME_TOL if case["limit"] == "robust" else STOP_TIME_TOL
            assert abs(plan.stop_time - case["stop_time"]) <= tol, label
        elif FEWEST_NOT_PROVEN in plan.note:
            assert round(plan.shaping_time / h) <= case["cycles"], label
        else:
            assert round(plan.shaping_time / h) == case["cycles"], label
        check_plan_by_ode(plan)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 50), st.integers(0, 80), st.integers(-5, 140))
def test_fewest_feasible_is_the_linear_scans(first, span, threshold):
    """Galloping + bisection over a monotone predicate: the linear scan's fewest M, in about 2 log2 span trials,
    the last one at `last` when none is feasible."""
    last, tried = first + span, []

    def trial(M):
        tried.append(M)
        return type("T", (), {"feasible": M >= threshold, "M": M})()
    found, last_trial = optimal.fewest_feasible(first, last, trial)
    linear = next((M for M in range(first, last + 1) if M >= threshold), None)
    assert (found.M if found is not None else None) == linear
    assert len(tried) <= 2 * math.ceil(math.log2(span + 1)) + 2
    if linear is None:
        assert last_trial.M == last


@pytest.mark.parametrize("kwargs", [{}, {"robust": 0.1}, {"cycle_time": 0.02, "robust": 0.1}])
def test_progress_ends_the_stage(kwargs):
    """An exception from progress (the budget's SearchEnded, a cancellation) ends the core's stage."""
    calls = []

    def progress(T):
        calls.append(T)
        if len(calls) == 4:
            raise SearchEnded("budget spent")
    problem_plan = plan_stop(Rig(0.1, 2.0), EStopState(0.1), "time-optimal", progress=progress, **kwargs)
    assert not problem_plan.feasible and problem_plan.reason == "budget spent" and len(calls) == 4


@pytest.mark.parametrize("M", [3, 40, 700])
def test_one_hot_steps_moments_are_the_general_sums_bit_for_bit(M):
    """The moments of a basis of one-cycle steps (cb_conditions.c's short path, O(M)) are those of the general sums
    (the same basis with a zero second coefficient per segment, O(N M)) bit for bit: swing moments, the condition
    matrix, the velocity moments."""
    import ctypes
    import numpy as np
    from cranebrake._core import Basis, lib
    rng = np.random.default_rng(M)
    breaks = np.cumsum(np.concatenate(([0.0], rng.uniform(0.001, 0.02, M))))
    steps = np.zeros((M, M, 1))
    steps[np.arange(M), np.arange(M), 0] = rng.normal(size=M)
    general = np.zeros((M, M, 2))
    general[:, :, 0] = steps[:, :, 0]
    w = np.array([0.7, 3.1, 5.5])
    found = []
    for columns in (steps, general):
        basis = Basis(M, M, columns.shape[2], breaks.ctypes.data, columns.ctypes.data)
        moments, A, v = np.zeros(6 * M), np.zeros(3 * M), np.zeros(M)
        assert lib.cb_swing_moments_of(ctypes.byref(basis), 3, w.ctypes.data, moments.ctypes.data, None, 0) == 0
        assert lib.cb_condition_matrix(ctypes.byref(basis), 2.3, A.ctypes.data, None, 0) == 0
        assert lib.cb_velocity_moments_of(ctypes.byref(basis), v.ctypes.data, None, 0) == 0
        found.append((moments, A, v))
    assert all(np.array_equal(x, y) for x, y in zip(*found))


def build_c_test(tmp_path):
    return build_core_test(tmp_path, "test_optimal_stage")


def test_c_unit_tests(tmp_path):
    """tests/core/test_optimal_stage.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 20


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

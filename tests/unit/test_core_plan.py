"""The plan assembly and the fallback chain in the C core (cranebrake/core/cb_plan.c, cb_planner.h) against the
frozen Python originals (tests/oracle/plan.py, search_budget.py, fallback.py): Planner.calculate's plans (name,
feasibility, reason, note, stop time, segments, inputs: the summary JSON) on random rigs, families, N, limits,
cycles and robust tolerances and on recorded requests, every feasible plan ODE-verified (cranebrake/verify.py
through helpers.check_plan_by_ode); the search budget's texts; the controller's fallback chain in the core
(cb_plan_with_fallback) against the oracle's, and where the core hands the chain back (the time-optimal stage on
a cycle grid without a band: optimal.py's _sampled_near, not in the core) the Python chain's rerun against it;
the C unit test tests/core/test_plan.c, also under valgrind."""
from __future__ import annotations

import ctypes
import json
import math
import re
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Planner, Rig, StopRequest, plan_stop, search_budget
from cranebrake.controller import EStopController
from cranebrake import _core

from helpers import build_core_test, check_plan_by_ode, run_under_valgrind
from oracle import fallback as oracle_fallback
from oracle import plan as oracle_plan
from oracle import search_budget as oracle_budget

ROOT = Path(__file__).resolve().parents[2]
STATS = {"cases": 0, "equal": 0, "worst": 0.0}


def differences(core: dict, oracle: dict) -> float:
    """The largest difference of stop time and segment values (s, m/s²); 0 when the JSON is equal."""
    if core == oracle:
        return 0.0
    for key in core:
        if key not in ("stop_time", "segments", "shaping_time", "inputs") + tuple(k for k in core if k.endswith(
                ("position", "excursion", "velocity", "amplitude", "acceleration", "speed", "jerk", "jump"))):
            assert core[key] == oracle[key], (key, core[key], oracle[key])
    assert len(core["segments"]) == len(oracle["segments"])
    worst = abs(core["stop_time"] - oracle["stop_time"]) if core["feasible"] else 0.0
    for a, b in zip(core["segments"], oracle["segments"]):
        worst = max(worst, abs(a["start"] - b["start"]), abs(a["end"] - b["end"]),
                    *(abs(x - y) for x, y in zip(a["coefficients"], b["coefficients"])))
    return worst


def compare(rig, state, family, n, **options):
    """Core vs oracle plan of one request: equal texts and verdicts, stop time within 1e-9 s; ODE-checked."""
    core = plan_stop(rig, state, family, n, **options)
    oracle = oracle_plan.plan_stop(rig, state, family, n, **options)
    a, b = core.summary(), oracle.summary()
    worst = differences(a, b)
    STATS["cases"] += 1
    STATS["equal"] += a == b
    STATS["worst"] = max(STATS["worst"], worst)
    assert worst <= 1e-9, (a, b)
    if core.feasible and core.duration > 0:
        check_plan_by_ode(core)
    return core


RIGS = st.builds(lambda L, a, v_max, rear: Rig(L, a, v_max=v_max, rear_limit=rear),
                 st.floats(0.3, 12.0), st.floats(0.3, 2.5),
                 st.one_of(st.none(), st.floats(0.2, 2.0)), st.one_of(st.none(), st.floats(0.05, 3.0)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rig=RIGS, speed=st.floats(0.05, 1.5), sign=st.sampled_from([1.0, -1.0]), angle=st.floats(-0.05, 0.05), rate=st.floats(-0.1, 0.1),
       family=st.sampled_from(["steps", "poly"]), n=st.integers(3, 8),
       cycle=st.sampled_from([None, None, 0.005, 0.01]), robust=st.sampled_from([0.0, 0.0, 0.0, 0.05]))
def test_random_requests_give_the_oracles_plans(rig, speed, sign, angle, rate, family, n, cycle, robust):
    compare(rig, EStopState(sign * speed, angle, rate), family, n, cycle_time=cycle, robust=robust,
            max_shaping_time=8 * rig.period)


@pytest.mark.parametrize("rig, state, family, n, options", [
    (Rig(2.5, 0.8), EStopState(1.0), "steps", 4, {}),
    (Rig(2.5, 0.8), EStopState(1.0), "poly", 5, dict(cycle_time=0.005)),
    (Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "steps", 4, {}),
    (Rig(2.0, 0.9, rear_limit=0.1), EStopState(0.27), "steps", 4, {}),        # the proof at the 32nd T
    (Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "poly", 5, {}),         # proof tried, none: the scan's text
    (Rig(2.0, 0.9, v_max=0.3), EStopState(0.27), "steps", 4, {}),
    (Rig(2.0, 0.9, v_max=0.2), EStopState(0.27), "steps", 4, {}),             # the e-stop breaks v_max
    (Rig(2.0, 0.9, rear_limit=0.01), EStopState(0.05, -0.2, 0.4), "steps", 4, {}),  # braking behind R
    (Rig(2.0, 0.9), EStopState(0.5, 0.05, 0.1), "steps", 6, dict(robust=0.05)),
    (Rig(0.5, 0.9, v_max=0.3), EStopState(0.25, 0.02), "steps", 5, dict(robust=0.05, cycle_time=0.01)),
    (Rig(2.0, 0.9), EStopState(0.5), "steps", 4, dict(shaping_time=2.0, cycle_time=0.01)),
    (Rig(2.0, 0.9), EStopState(0.5), "poly", 6, dict(shaping_time=3.3)),
    (Rig(2.0, 0.9), EStopState(0.0), "steps", 4, {}),
    (Rig(2.0, 0.9), EStopState(0.0, 0.0, 0.1), "poly", 4, {}),
    (Rig(2.0, 0.9), EStopState(-0.5), "steps", 4, dict(robust=0.1)),
    (Rig(2.0, 0.9), EStopState(0.8), "steps", 4, dict(max_shaping_time=0.5)),  # the scan's reason
])
def test_recorded_requests_give_the_oracles_plans(rig, state, family, n, options):
    compare(rig, state, family, n, **options)


def test_core_corpus_requests_give_the_oracles_plans():
    """tests/data/core_corpus.json's cheap requests of the linear families (under 50 ms each when recorded)."""
    corpus = json.loads((ROOT / "tests" / "data" / "core_corpus.json").read_text())["cases"]
    cases = [c for c in corpus if c["request"]["family"] != "time-optimal" and c["cpu_s"] < 0.05][:60]
    assert len(cases) == 60
    for case in cases:
        request = StopRequest(**case["request"])
        core, oracle = Planner().calculate(request), oracle_plan.Planner().calculate(request)
        a, b = core.summary(), oracle.summary()
        worst = differences(a, b)
        STATS["cases"] += 1
        STATS["equal"] += a == b
        STATS["worst"] = max(STATS["worst"], worst)
        assert worst <= 1e-9, case
        if core.feasible and core.duration > 0:
            check_plan_by_ode(core)


@pytest.mark.parametrize("trials, proof_after", [(40, 32), (0, 32), (100, 1), (2048, 10 ** 9)])
def test_the_budgets_texts_are_the_oracles(monkeypatch, trials, proof_after):
    """search_budget.py's constants, read at every call, and its texts (the budget spent, the proof tried)."""
    for module in (search_budget, oracle_budget):
        monkeypatch.setattr(module, "SEARCH_TRIALS", trials)
        monkeypatch.setattr(module, "PROOF_AFTER", proof_after)
    for rig in (Rig(2.0, 0.9, rear_limit=0.5), Rig(2.0, 0.9, v_max=0.3), Rig(2.0, 0.9, rear_limit=0.1)):
        tried, seen = [], []
        core = plan_stop(rig, EStopState(0.27), "poly", 5, progress=tried.append)
        oracle = oracle_plan.plan_stop(rig, EStopState(0.27), "poly", 5, progress=seen.append)
        assert core.summary() == oracle.summary() and tried == seen


def test_progress_ends_the_search_with_its_exception():
    class Stop(Exception):
        pass

    def stop(T):
        raise Stop(T)

    with pytest.raises(Stop):
        plan_stop(Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "steps", 4, progress=stop)


FALLBACKS = [  # (rig, state, family, N, robust, cycle)
    (Rig(2.0, 0.9), EStopState(0.5), "steps", 4, 0.0, None),
    (Rig(2.0, 0.9), EStopState(0.5), "poly", 4, 0.05, None),
    (Rig(2.0, 0.9, rear_limit=0.1), EStopState(0.27), "steps", 4, 0.0, None),      # the proof first
    (Rig(2.0, 0.9, rear_limit=0.1), EStopState(0.27), "poly", 5, 0.0, 0.005),
    (Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "poly", 5, 0.0, None),       # poly infeasible: steps-5
    (Rig(2.0, 0.9, v_max=0.2), EStopState(0.27), "steps", 4, 0.0, None),           # every variant: speeding
    (Rig(2.0, 0.9, rear_limit=0.01), EStopState(0.05, -0.2, 0.4), "steps", 4, 0.0, None),
    (Rig(2.0, 0.9), EStopState(0.0), "steps", 4, 0.0, None),
    (Rig(2.0, 0.9), EStopState(0.5), "time-optimal", 3, 0.0, None),             # the stage in the core
    (Rig(2.0, 0.9, v_max=0.3), EStopState(0.27), "time-optimal", 3, 0.0, None),
    (Rig(2.0, 0.9), EStopState(0.5), "time-optimal", 3, 0.05, 0.1),             # the robust grid in the core
    (Rig(2.0, 0.9), EStopState(0.5), "time-optimal", 3, 0.0, 0.01),             # handed back: _sampled_near
    (Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "time-optimal", 3, 0.0, 0.005),
]


@pytest.mark.parametrize("rig, state, family, n, robust, cycle", FALLBACKS)
def test_the_fallback_chain_in_the_core_is_the_oracles(rig, state, family, n, robust, cycle):
    """cb_plan_with_fallback (through the controller's _plan_with_fallback_in_core) against the frozen chain:
    the same plan, verdict, running family, log and limit plan's X; where the core hands the chain back (the
    time-optimal stage on a grid without a band) nothing is logged and the controller's chain, rerun in Python
    from the start, is the oracle's."""
    controller = EStopController(rig, family, n, robust=robust)
    core_log, oracle_log = [], []
    stage = None
    found = controller._plan_with_fallback_in_core(state, cycle, stage, lambda *m: core_log.append(m))
    expected = oracle_fallback.plan_with_fallback(rig, family, n, robust, state, cycle, stage,
                                                  lambda *m: oracle_log.append(m), planner=oracle_plan.Planner())
    if found is None:
        assert core_log == [] and cycle is not None
        found = controller._plan_with_fallback(state, cycle, stage, lambda *m: core_log.append(m))
    plan, feasible, running = found
    assert (plan.summary(), feasible, running) == (expected[0].summary(), expected[1], expected[2])
    assert core_log == oracle_log
    limit = controller._limit_plan
    assert (limit is None) == (expected[3] is None)
    if limit is not None:
        assert (limit.safety_limit, limit.name, limit.reason) == (expected[3].safety_limit, expected[3].name,
                                                                   expected[3].reason)
    if plan.name != "torb" and plan.duration > 0:
        check_plan_by_ode(plan)


def test_the_struct_layouts_are_the_compilers(tmp_path):
    """ctypes' cb_request, cb_plan, cb_planner_limits and cb_fallback_result as gcc lays them out."""
    out = subprocess.run([str(build_core_test(tmp_path, "test_plan")), "--layout"], capture_output=True,
                         text=True, check=True).stdout.split()
    expected = [ctypes.sizeof(_core.Request), _core.Plan.name.offset, _core.Plan.breaks.offset,
                ctypes.sizeof(_core.Plan), ctypes.sizeof(_core.PlannerLimits), _core.FallbackResult.limit_plan.offset,
                ctypes.sizeof(_core.FallbackResult)]
    assert [int(x) for x in out] == expected


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_plan")


def test_c_unit_tests(tmp_path):
    """tests/core/test_plan.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])


def test_report_the_differential_statistics(capsys):
    """(Printed with -s: cases compared so far in this session, bit-equal JSON, the worst difference.)"""
    with capsys.disabled():
        print(f"\ncore vs oracle plans: {STATS['cases']} cases, {STATS['equal']} bit-equal, worst difference "
              f"{STATS['worst']:.3g}")
    assert math.isfinite(STATS["worst"])


@pytest.mark.parametrize("n", [3, 6])
def test_a_poly_basis_of_one_cycle_is_held(n):
    """poly on a grid at T = one cycle (the planner's search reaches it from a tiny e-stop): the held basis of
    the oracle (cb_basis_fill wrote the continuous basis' N x N columns into the N x 1 x 1 its shape gave)."""
    from cranebrake.bases import polynomial
    from oracle import bases as oracle_bases
    core, oracle = polynomial(0.005, n, 0.005), oracle_bases.polynomial(0.005, n, 0.005)
    assert core.breaks.tolist() == oracle.breaks.tolist() and core.columns.tolist() == oracle.columns.tolist()


@pytest.mark.parametrize("status", [_core.EFAIL, _core.ENOSPACE])
def test_a_request_the_core_hands_back_is_planned_in_python(monkeypatch, status):
    """CB_EFAIL / CB_ENOSPACE from cb_plan_calculate (after its search reported its shaping times): the Python
    path plans it (the oracle's plan), and the caller's progress sees each shaping time once, in order."""
    from cranebrake import plan as plan_module

    class HandingBack:
        def __getattr__(self, name):
            return getattr(_core.lib, name)

        def cb_plan_calculate(self, *args):
            _core.lib.cb_plan_calculate(*args)
            return status

    rig, state = Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27)
    seen, expected = [], []
    oracle = oracle_plan.plan_stop(rig, state, "steps", 4, progress=expected.append)
    monkeypatch.setattr(plan_module, "lib", HandingBack())
    core = plan_stop(rig, state, "steps", 4, progress=seen.append)
    assert core.summary() == oracle.summary() and seen == expected and len(seen) > 3

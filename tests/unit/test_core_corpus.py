"""The differential corpus (issue 20, item 4): random requests over rigs, the 6 families, four grids and four
limits (tests/make_core_corpus.py), with the reference planner's answers stored. The planner must give the same
verdict, the stop time within STOP_TIME_TOL (continuous) or the same cycle count (on a grid), and every
feasible plan is judged by the independent ODE (check_plan_by_ode: residual ≤ 1e-9 rad, within X, |u''| ≤
a_max, v_max and the rear limit held).

`make test` runs the reduced corpus: the first REDUCED cases the reference answered in at most REDUCED_CPU s
(the slowest requests, time-optimal with a robust band on a cycle grid, cost the pure-Python planner minutes);
`make test-long` runs every answered case (the generator stores a case it gave more than its CPU budget as
unanswered)."""
import json
import os
from pathlib import Path

import pytest

from cranebrake import Planner, StopRequest
from helpers import check_plan_by_ode

CORPUS = Path(__file__).resolve().parents[1] / "data" / "core_corpus.json"
STOP_TIME_TOL = 1e-9      # s: continuous stop times (the issue's bound)
ROBUST_STOP_TIME_TOL = 1e-7  # s: with a robust band (its rows' last bits move the stop by ~4e-8 s: CHANGELOG)
REDUCED, REDUCED_CPU = 200, 0.5
FEWEST_NOT_PROVEN = "not proven the fewest"  # optimal.py's note on a sampled plan that follows the fine-step LP


def corpus():
    return json.loads(CORPUS.read_text())


def answered(cases):
    """The cases the reference answered within the generator's CPU budget (the others are stored unanswered)."""
    return [c for c in cases if c["answered"]]


def reduced(cases):
    return [c for c in answered(cases) if c["cpu_s"] <= REDUCED_CPU][:REDUCED]


def check_case(case) -> None:
    plan = Planner().calculate(StopRequest(**case["request"]))
    label = f"case {case['index']} ({case['kind']}, {case['limit']}, cycle {case['request']['cycle_time']})"
    assert plan.feasible == case["feasible"], f"{label}: verdict {plan.feasible} ({plan.reason}), reference " \
                                              f"{case['feasible']} ({case['reason']})"
    if not plan.feasible:
        assert plan.reason, label
        return
    if case["request"]["cycle_time"] is None:
        tol = ROBUST_STOP_TIME_TOL if case["limit"] == "robust" else STOP_TIME_TOL
        assert abs(plan.stop_time - case["stop_time"]) <= tol, f"{label}: stop time {plan.stop_time!r} vs " \
                                                               f"{case['stop_time']!r}"
    else:
        cycles = round(plan.shaping_time / case["request"]["cycle_time"])
        if FEWEST_NOT_PROVEN in plan.note:   # the time-optimal stage following the fine-step LP optimum (a limit
            # binds): its small LPs with bounds run on the core's exact bounded simplex, where the reference had
            # HiGHS (within its tolerances), so the core may meet every limit with fewer cycles (case 339: 98 for
            # 99); never more
            assert cycles <= case["cycles"], f"{label}: {cycles} cycles, reference {case['cycles']}"
        else:
            assert cycles == case["cycles"], f"{label}: {cycles} cycles, reference {case['cycles']}"
    check_plan_by_ode(plan)


def test_the_corpus_spans_the_issues_draw():
    """The stored corpus covers every family, grid and limit, and its answers include both verdicts."""
    data = corpus()
    cases = data["cases"]
    assert data["meta"]["cases"] == len(cases) and [c["index"] for c in cases] == list(range(len(cases)))
    assert {c["kind"] for c in cases} == {"steps-3", "steps-4", "steps-5", "poly-4", "poly-5", "time-optimal"}
    assert {c["request"]["cycle_time"] for c in cases} == {None, 0.001, 0.005, 0.010}
    assert {c["limit"] for c in cases} == {"none", "v_max", "rear", "robust"}
    assert {c["feasible"] for c in reduced(cases)} == {True, False}


def test_the_cases_are_regenerated_by_the_script():
    """The stored requests are the generator's draws (so the script regenerates this corpus)."""
    import make_core_corpus
    for stored in corpus()["cases"][:50]:
        drawn = make_core_corpus.case(stored["index"])
        assert {k: stored[k] for k in drawn} == drawn


@pytest.mark.parametrize("part", range(6))
def test_the_reduced_corpus(part):
    """The reduced corpus, in 6 parts (for pytest-xdist)."""
    cases = reduced(corpus()["cases"])
    for case in cases[part::6]:
        check_case(case)


@pytest.mark.long
@pytest.mark.parametrize("part", range(20))
def test_the_whole_corpus(part):
    """Every case, in 20 parts; under `make test-long` each shard (CRANEBRAKE_PROPERTY_SHARD=k/n) takes its
    parts (part mod n = k)."""
    shard, shards = (int(x) for x in os.environ.get("CRANEBRAKE_PROPERTY_SHARD", "0/1").split("/"))
    if part % shards != shard:
        pytest.skip(f"part {part} belongs to shard {part % shards} of {shards}")
    for case in answered(corpus()["cases"])[part::20]:
        check_case(case)

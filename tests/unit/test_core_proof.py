"""The C core's impossible-stop proof (cranebrake/core/cb_proof.c: the rows, the bound on ∫|F|, the reason's text and
the whole certificate, cb_proof_certificate, its LP solved by the bounded dual simplex of cb_lp_bounded.c) behind
cranebrake.impossible_stop, against the frozen original (tests/oracle/impossible_stop.py, HiGHS), on random rigs,
states, limits and horizons (hypothesis) and on the planner's proofs; the %g-compatible formatting against
Python's format; the C unit test program (strict flags, and under valgrind).

Tolerances: rows bit for bit, the bound on ∫|F| within 1e-13; the certificate (another LP solver: other multipliers
of a degenerate LP, HiGHS's violation to its 1e-7 tolerances, the core's after its cost perturbation) the same
violation within 1e-6, the same verdict where the oracle's value is clear of 0 by CLEAR of the scale and the same
text; its value (a valid bound from other multipliers of the degenerate LP) differs up to a few 1e-3 of the scale:
reported, not bounded."""
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, impossible_stop, plan_stop
from cranebrake.braking import apply_braking
from cranebrake.response import PlantState

from oracle import impossible_stop as oracle_proof
from helpers import build_core_test, run_under_valgrind

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
CLEAR = 1e-2
WORST = {"core": 0.0, "core_violation": 0.0}


@st.composite
def proof_cases(draw):
    rig = Rig(draw(st.floats(0.2, 10.0)), draw(st.floats(0.2, 2.0)),
              v_max=draw(st.sampled_from([None, 0.3, 1.0])), rear_limit=draw(st.sampled_from([None, 0.0, 0.1, 0.5])))
    start = PlantState(draw(st.floats(-0.2, 0.2)), draw(st.floats(-1.0, 1.0)),
                       complex(draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.5, 0.5))))
    return rig, start, draw(st.floats(0.0, 1.0)), draw(st.floats(0.3, 3.0)) * rig.period


def scale_of(case) -> float:
    rig, start, limit, horizon = case
    return max(1.0, abs(limit), abs(start.v) * horizon, rig.a_max * horizon ** 2)


@settings(max_examples=60, deadline=None)
@given(proof_cases())
def test_random_proofs_give_the_oracles(case):
    """The library's certificate (all in C: the bounded dual simplex) against the oracle's (HiGHS): the same
    violation within 1e-6, the same verdict where the oracle's value is clear of 0 by CLEAR of the scale, the
    same text; the value (other multipliers of the degenerate LP) reported, not bounded."""
    expected = oracle_proof.certificate(*case)
    found = impossible_stop.certificate(*case)
    scale = scale_of(case)
    if np.isfinite(expected[0]):
        assert np.isfinite(found[0])
        WORST["core_violation"] = max(WORST["core_violation"], abs(found[1] - expected[1]))
        assert abs(found[1] - expected[1]) <= 1e-6
        WORST["core"] = max(WORST["core"], abs(found[0] - expected[0]) / scale)
        if abs(expected[0]) > CLEAR * scale:
            assert (found[0] > 0) == (expected[0] > 0)
    else:
        assert found == (-np.inf, found[1]) and np.isnan(found[1])
    assert impossible_stop.no_shaped_stop.__wrapped__(*case) == oracle_proof.no_shaped_stop.__wrapped__(*case)


@settings(max_examples=40, deadline=None)
@given(proof_cases(), st.integers(0, 2 ** 32 - 1))
def test_rows_and_bound_give_the_oracles(case, seed):
    rig, start, limit, horizon = case
    edges = np.linspace(0.0, horizon, 17)
    s = edges[1:]
    G, c, kinds = impossible_stop._rows(rig, start, limit, edges, s)
    G_o, c_o, kinds_o = oracle_proof._rows(rig, start, limit, edges, s)
    assert np.array_equal(G, G_o) and np.array_equal(kinds, kinds_o)
    assert np.max(np.abs(c - c_o)) <= 1e-15 * max(1.0, np.max(np.abs(c_o)))
    rng = np.random.default_rng(seed)
    lam, nu = rng.uniform(0, 1, len(c)) * (rng.random(len(c)) < 0.3), rng.normal(size=3)
    b = impossible_stop._abs_integral_bound(lam, nu, kinds, s, edges, rig.omega)
    b_o = oracle_proof._abs_integral_bound(lam, nu, kinds, s, edges, rig.omega)
    assert abs(b - b_o) <= 1e-13 * b_o


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e6, 1e6), st.floats(-1e-3, 1e-3)),
       st.integers(1, 17))
def test_format_g_is_pythons(x, precision):
    import ctypes

    from cranebrake._core import lib
    out = ctypes.create_string_buffer(64)
    assert lib.cb_format_g(x, precision, out, 64) == 0
    assert out.value.decode() == format(x, f".{precision}g")


PROOFS = [  # (rig, speed): the planner's proofs (tests/unit/test_search_budget.py's rigs)
    (dict(length=2.0, a_max=0.9, rear_limit=0.1), 0.27),
    (dict(length=2.0, a_max=0.9, rear_limit=0.1, v_max=0.3), 0.27),
    (dict(length=2.0, a_max=0.9, rear_limit=0.5), 0.27),
]


@pytest.mark.parametrize("rig, speed", PROOFS)
def test_the_planners_proofs_are_the_oracles(rig, speed):
    """The proof at the planner's horizon (20 periods): the library's verdict, violation (to HiGHS's 1e-7
    tolerances) and text the oracle's; the plan's reason."""
    rig, state = Rig(**rig), EStopState(speed)
    stage = apply_braking(rig, state.in_travel_frame(state.travel_direction(rig.length)), None)
    args = (rig, stage.end, stage.safety_limit, 20 * rig.period)
    found, expected = impossible_stop.certificate(*args), oracle_proof.certificate(*args)
    assert (found[0] > 0) == (expected[0] > 0) and abs(found[1] - expected[1]) <= 1e-6
    text = impossible_stop.no_shaped_stop(*args)
    assert text == oracle_proof.no_shaped_stop(*args)
    plan = plan_stop(rig, state, "time-optimal")
    assert (not plan.feasible and plan.reason == text) if text else plan.feasible


def test_no_shaped_stop_is_cached():
    assert impossible_stop.no_shaped_stop.cache_info().maxsize == 16


def test_the_core_has_the_constants_of_the_python_side():
    defines = dict(re.findall(r"#define (\w+) (\S+)", (CORE / "cb_proof.h").read_text()))
    assert int(defines["CB_PROOF_CELLS_PER_PERIOD"]) == impossible_stop.CELLS_PER_PERIOD == oracle_proof.CELLS_PER_PERIOD
    assert int(defines["CB_PROOF_SUBCELLS"]) == impossible_stop.SUBCELLS == oracle_proof.SUBCELLS
    assert float(defines["CB_PROOF_MARGIN"]) == impossible_stop.MARGIN == oracle_proof.MARGIN


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="horizon"):
        impossible_stop.certificate(Rig(1.0, 0.9), PlantState(), 0.5, float("nan"))
    with pytest.raises(ValueError, match="cb_proof_certificate: .*X or the state not finite"):
        impossible_stop.certificate(Rig(1.0, 0.9), PlantState(), float("nan"), 3.0)


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_proof")


def test_c_unit_tests(tmp_path):
    """tests/core/test_proof.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 100


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])


def test_zz_report_worst():
    print(f"\nworst: core value {WORST['core']:.3g} (of the scale), "
          f"core violation {WORST['core_violation']:.3g}")

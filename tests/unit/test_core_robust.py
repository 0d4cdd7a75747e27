"""The C core's robust band (cranebrake/core/cb_robust.c, behind cranebrake.robust.RobustBand's _terms, rows and
worst_ratio) against the frozen pure-Python oracle (tests/oracle/robust.py), on random bands and bases
(hypothesis: rigs L 0.1-20 m, tolerances E up to 0.49, general e-stop states, full or piecewise braking commands,
steps and poly with N = 3..12, continuous and on 1-10 ms cycle grids) and on the planner's robust plans (the same
stop with the oracle's band, ODE-verified); the C unit test program (strict flags, and under valgrind); the
argument errors.

Tolerances: the lengths, frequencies, constant parts of R (with numpy's pairwise sum of the braking pieces) and
bounds are computed in the oracle's order and are equal bit for bit on the library's moments; numpy's complex
product uses fused multiply-adds where the CPU has them and the core (-ffp-contract=off) does not, so the moments
and rows may differ in the last bit: rows within REL_TOL of their scale, the worst ratio within REL_TOL. The
shortest robust shaping time moves by up to ~5e-8 s when the band's rows change by one ulp (the same happens with
the core's rows scaled by 1 - 1e-16), so the plans' times agree within PLAN_TOL."""
import re
import subprocess
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, bases, conditions, plan, plan_stop, robust

from helpers import build_core_test, check_plan_by_ode, plan_in_python, run_under_valgrind
from oracle import robust as oracle_robust

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
REL_TOL = 2e-13  # relative to the largest entry: numpy's complex products use FMA, the core does not (worst seen 2.3e-14 over random draws; 1e-14 failed once)
PLAN_TOL = 1e-7  # s
WORST = {"rows": 0.0, "ratio": 0.0}   # the largest relative differences seen (printed by -s)


@contextmanager
def oracle_on_core_moments():
    """The oracle's band on the library's swing moments (so that the band's own assembly is compared)."""
    saved = oracle_robust.swing_moments_of, oracle_robust.complex_times_real
    oracle_robust.swing_moments_of, oracle_robust.complex_times_real = (conditions.swing_moments_of,
                                                                        conditions.complex_times_real)
    try:
        yield
    finally:
        oracle_robust.swing_moments_of, oracle_robust.complex_times_real = saved


@st.composite
def band_cases(draw):
    """(band arguments, basis, inputs p) over the planner's ranges."""
    family, n = draw(st.sampled_from(["steps", "poly"])), draw(st.integers(3, 12))
    cycle = draw(st.sampled_from([None, None, 0.001, 0.005, 0.01]))
    T = draw(st.floats(0.05, 8.0))
    if cycle is not None:
        T = bases.snap_to_grid(T, n * cycle if family == "steps" else cycle)
    basis = (bases.equal_steps if family == "steps" else bases.polynomial)(T, n, cycle)
    rig = Rig(draw(st.floats(0.1, 20.0)), draw(st.floats(0.1, 3.0)))
    tb = draw(st.floats(0.01, 5.0))
    pieces = draw(st.sampled_from([0, 0, 1, 2, 3, 5, 9, 70, 150]))
    breaks = levels = ()
    if pieces:
        breaks = tuple(np.sort(np.array(draw(st.lists(st.floats(0.0, tb), min_size=pieces - 1,
                                                            max_size=pieces - 1)))).tolist())
        breaks = (0.0, *breaks, tb)
        levels = tuple(draw(st.lists(st.floats(-rig.a_max, rig.a_max), min_size=pieces, max_size=pieces)))
    args = (rig, draw(st.floats(0.0, 0.49)), draw(st.floats(0.0, 3.0)), draw(st.floats(-0.3, 0.3)),
            draw(st.floats(-0.5, 0.5)), tb, draw(st.floats(1e-4, 0.1)), breaks, levels)
    p = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    return args, basis, p


def relative(found, expected) -> float:
    scale = max(np.max(np.abs(expected)), 1e-300)
    return float(np.max(np.abs(np.asarray(found) - np.asarray(expected))) / scale)


@settings(max_examples=200, deadline=None)
@given(band_cases())
def test_random_bands_give_the_oracles(case):
    args, basis, p = case
    band, reference = robust.RobustBand(*args), oracle_robust.RobustBand(*args)
    with oracle_on_core_moments():
        for n in (robust.SAMPLES, robust.CHECK_SAMPLES):
            const, moments, bound = band._terms(basis, n)
            const_o, moments_o, bound_o = reference._terms(basis, n)
            assert np.array_equal(const, const_o) and np.array_equal(bound, bound_o)
            assert relative(moments, moments_o) <= REL_TOL
        on_core = reference.rows(basis), reference.worst_ratio(basis, p)
    pure = reference.rows(basis), reference.worst_ratio(basis, p)
    A, b = band.rows(basis)
    ratio = band.worst_ratio(basis, p)
    for A_o, b_o in (on_core[0], pure[0]):
        assert A.shape == A_o.shape and b.shape == b_o.shape
        scale = np.max(np.abs(A_o)) + np.max(np.abs(b_o))
        err = max(np.max(np.abs(A - A_o)), np.max(np.abs(b - b_o))) / scale
        WORST["rows"] = max(WORST["rows"], err)
        assert err <= REL_TOL
    for ratio_o in (on_core[1], pure[1]):
        err = abs(ratio - ratio_o) / ratio_o
        WORST["ratio"] = max(WORST["ratio"], err)
        assert err <= REL_TOL
    assert band.rows(basis, 0.5)[1].shape == b.shape


def test_the_band_pickles_and_compares_as_its_fields():
    import pickle
    band = robust.RobustBand(Rig(2.5, 0.8), 0.1, 1.1, 0.02, -0.01, 1.3, 0.004, (0.0, 0.5, 1.3), (-0.8, -0.4))
    again = pickle.loads(pickle.dumps(band))
    assert again == band and hash(again) == hash(band)
    basis = bases.polynomial(3.0, 5)
    assert again.worst_ratio(basis, np.ones(5)) == band.worst_ratio(basis, np.ones(5))


PLANS = [  # (rig, state, family, N, cycle, E)
    (dict(length=0.5, a_max=0.9), (0.27,), "steps", 10, None, 0.1),
    (dict(length=0.5, a_max=0.9), (0.27,), "poly", 10, None, 0.1),
    (dict(length=2.5, a_max=1.5), (0.6,), "steps", 8, None, 0.1),
    (dict(length=2.5, a_max=1.5), (0.6,), "poly", 8, 0.01, 0.05),
    (dict(length=2.5, a_max=1.5), (0.6, 0.02, -0.05), "poly", 6, None, 0.2),
    (dict(length=2.5, a_max=0.8, rear_limit=0.0), (1.1, 0.1, 0.3), "poly", 10, None, 0.05),  # limited braking
    (dict(length=2.5, a_max=0.8), (1.1,), "time-optimal", 4, None, 0.1),
]


@pytest.mark.parametrize("rig, state, family, n, cycle, E", PLANS)
def test_robust_plans_are_the_oracles(monkeypatch, rig, state, family, n, cycle, E):
    """The planner with the core's band and with the oracle's: the same verdict and shaping time; ODE-verified."""
    found = plan_stop(Rig(**rig), EStopState(*state), family, n, cycle_time=cycle, robust=E)
    monkeypatch.setattr(plan, "robust_band", oracle_robust.robust_band)
    plan_in_python(monkeypatch)  # (the core's plan assembly makes its band in C)
    expected = plan_stop(Rig(**rig), EStopState(*state), family, n, cycle_time=cycle, robust=E)
    assert found.feasible == expected.feasible, (found.reason, expected.reason)
    if found.feasible:
        assert abs(found.duration - expected.duration) <= PLAN_TOL
        check_plan_by_ode(found)
    else:
        assert found.reason == expected.reason


def test_the_core_has_the_constants_of_the_python_side():
    defines = dict(re.findall(r"#define (\w+) (\S+)", (CORE / "cb_robust.h").read_text()))
    assert int(defines["CB_ROBUST_SAMPLES"]) == robust.SAMPLES == oracle_robust.SAMPLES
    assert int(defines["CB_ROBUST_CHECK_SAMPLES"]) == robust.CHECK_SAMPLES == oracle_robust.CHECK_SAMPLES


def test_bad_arguments_raise_value_errors():
    basis = bases.polynomial(3.0, 5)
    band = robust.RobustBand(Rig(2.5, 0.8), 0.1, 1.1, 0.02, -0.01, 1.3, 0.004)
    with pytest.raises(ValueError, match=r"5 inputs needed, p has shape \(4,\)"):
        band.worst_ratio(basis, np.ones(4))
    with pytest.raises(ValueError, match="the braking has 3 breaks for 1 levels"):
        robust.RobustBand(Rig(2.5, 0.8), 0.1, 1.1, 0.0, 0.0, 1.3, 0.004, (0.0, 0.5, 1.3), (-0.8,))
    with pytest.raises(ValueError, match=r"cb_robust_terms: n < 2"):
        band._terms(basis, 1)


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_robust")


def test_c_unit_tests(tmp_path):
    """tests/core/test_robust.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 100


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])


def test_zz_report_worst():
    print(f"\nworst relative difference: rows {WORST['rows']:.3g}, worst ratio {WORST['ratio']:.3g}")

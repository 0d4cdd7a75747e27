"""The C core's shaping parts (cranebrake/core/cb_bases.c, cb_conditions.c, cb_limit_rows.c, behind
cranebrake.bases, conditions and limit_rows) against the frozen pure-Python oracle (tests/oracle/bases.py,
conditions.py, limit_rows.py) on random inputs (hypothesis: N = 3..12, both families, continuous and on
5 ms and 10 ms grids, rigs L 0.1-20 m); the planner's stop times against those it gave with the pure-Python
parts (tests/data/shaping_stop_times.json, tests/make_shaping_stop_times.py), every feasible plan
ODE-verified; the C unit test program (strict flags, and under valgrind); the argument errors.

Tolerances. The core performs the oracle's operations in the same order with the same libm (pow where numpy
raises arrays to integer powers), so these are equal bit for bit: breaks, columns, basis values, snap_to_grid,
the right-hand side, the velocity moments and commands of every basis whose columns have one nonzero per
coefficient (steps, the continuous polynomial), the condition matrix of the continuous polynomial, every
limit row's keys and names, the |u''|, band and t >= 0 rows, and, with the oracle on the core's unit
responses (tests/unit/test_core_response.py compares those: POW_TOL), every G of those bases and the h of
every row without the free swing; row_keys and match_rows. Two exceptions:
- SUM_TOL (1e-14, relative to the largest entry): the sampled polynomial's columns are dense (one held value
  per cycle), and numpy's BLAS sums its products in its own order (measured: <= 2e-15);
- FUSED_TOL (2e-15, relative to T for the condition matrix's swing rows, to max(1, |h|) for the position rows'
  h): numpy multiplies complex numbers with a fused multiply-add where the CPU has one (the core is built
  with -ffp-contract=off): the phase e^{-iws_m} of each step's moment, the free swing e^{iws} z_d (measured:
  <= 6e-17 T and <= 5e-16).
The planner: the same verdict on every case; the stop time within SHAPING_TIME_TOL (1e-10 s, the search's
own tolerance: measured <= 5.1e-11 s, steps-8 and -12 at L = 0.3 m) when continuous, equal on a grid; since the
exchange and the search moved to the core (cb_exchange.c, whose polish of A p = b rounds its own way), within
POLISH_TOL (5e-9 s, measured 2.05e-9 s: poly-8; tests/helpers.py), poly-12 within RESCUED_TOL earlier (cb_lp's rescue)."""
import copy
import json
import pickle
import re
import subprocess
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import Rig, bases, conditions, limit_rows, response
from cranebrake.response import PlantState


from helpers import build_core_test, check_plan_by_ode, recorded_stop_time_ok, run_under_valgrind
from make_shaping_stop_times import OUT as STOP_TIMES
from make_shaping_stop_times import plan
from oracle import bases as oracle_bases
from oracle import conditions as oracle_conditions
from oracle import limit_rows as oracle_limit_rows

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
SUM_TOL = 1e-14
FUSED_TOL = 2e-15
FREE_SWING_ROWS = ("payload", "rear payload")  # their h holds the free swing e^{iws} z_d


@contextmanager
def oracle_on_core_unit_responses():
    """The oracle's limit rows on the core's unit responses (so that the rows' own assembly is compared)."""
    saved = oracle_limit_rows.unit_responses
    oracle_limit_rows.unit_responses = response.unit_responses
    try:
        yield
    finally:
        oracle_limit_rows.unit_responses = saved


def within(found, expected, tol, scale=None) -> bool:
    found, expected = np.asarray(found), np.asarray(expected)
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0))) if scale is None else scale
    return found.shape == expected.shape and bool(np.all(np.abs(found - expected) <= tol * scale))


@st.composite
def shaping_cases(draw):
    """(family, N, T, cycle, rig, start state, problem, inputs p) over the planner's ranges."""
    family, n = draw(st.sampled_from(["steps", "poly"])), draw(st.integers(3, 12))
    cycle = draw(st.sampled_from([None, 0.005, 0.01]))
    T = draw(st.floats(0.05, 8.0))
    if cycle is not None:
        T = bases.snap_to_grid(T, n * cycle if family == "steps" else cycle)
    length = draw(st.floats(0.1, 20.0))
    v_max, rear = draw(st.sampled_from([None, 0.8])), draw(st.sampled_from([None, 0.05]))
    rig = Rig(length, draw(st.floats(0.1, 3.0)), v_max=v_max, rear_limit=rear)
    start = PlantState(draw(st.floats(0.0, 5.0)), draw(st.floats(-2.0, 2.0)),
                       complex(draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))))
    problem = SimpleNamespace(rig=rig, start=start, limit=draw(st.floats(0.0, 6.0)), a_eff=rig.a_max * (1 - 1e-9))
    p = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    return family, n, T, cycle, rig, start, problem, p


def basis_pair(family, T, n, cycle):
    make = {"steps": (bases.equal_steps, oracle_bases.equal_steps), "poly": (bases.polynomial, oracle_bases.polynomial)}
    ours, theirs = make[family]
    return ours(T, n, cycle), theirs(T, n, cycle)


def sparse(basis) -> bool:
    """One nonzero per coefficient: every sum over the basis functions or the coefficients has one term."""
    return bool(np.all(np.count_nonzero(basis.columns.reshape(basis.size, -1), axis=0) <= 1))


@settings(max_examples=120, deadline=None)
@given(shaping_cases(), st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=30))
def test_bases_and_conditions_give_the_oracles_values(case, fractions):
    family, n, T, cycle, rig, start, problem, p = case
    b, o = basis_pair(family, T, n, cycle)
    assert np.array_equal(b.breaks, o.breaks) and np.array_equal(b.columns, o.columns)
    assert (b.size, b.piecewise_constant) == (o.size, o.piecewise_constant)
    s = np.array(fractions) * T
    assert np.array_equal(b.values(s), o.values(s))
    tol = 0.0 if sparse(o) else SUM_TOL
    assert within(b.command(p), o.command(p), tol, float(np.abs(p).sum()))
    A, A_oracle = conditions.condition_matrix(b, rig), oracle_conditions.condition_matrix(o, rig)
    swing_tol = 0.0 if family == "poly" and cycle is None else FUSED_TOL if sparse(o) else SUM_TOL
    assert within(A[:2], A_oracle[:2], swing_tol, T)
    assert within(A[2], A_oracle[2], tol, T)
    assert np.array_equal(conditions.velocity_moments_of(b), A[2])
    omegas = rig.omega * np.array([0.9, 1.0, 1.1])
    moments, moments_oracle = conditions.swing_moments_of(b, omegas), oracle_conditions.swing_moments_of(o, omegas)
    assert np.array_equal(moments[1], A[0] + 1j * A[1])
    assert within(moments, moments_oracle, swing_tol, T)
    combined, combined_oracle = conditions.complex_times_real(moments, p), oracle_conditions.complex_times_real(moments, p)
    assert within(combined, combined_oracle, SUM_TOL, T * float(np.abs(p).sum()))
    assert np.array_equal(conditions.condition_rhs(start, rig), oracle_conditions.condition_rhs(start, rig))
    if n == 3:
        assert conditions.singular_measure(b, rig) == pytest.approx(oracle_conditions.singular_measure(o, rig),
                                                                    rel=1e-9, abs=1e-12)
    unit = n * cycle if family == "steps" and cycle else cycle or 0.01
    assert bases.snap_to_grid(T * 1.37, unit) == oracle_bases.snap_to_grid(T * 1.37, unit)


@settings(max_examples=120, deadline=None)
@given(shaping_cases(), st.integers(1, 60), st.integers(0, 40), st.booleans(), st.booleans(), st.integers(0, 2**32))
def test_limit_rows_give_the_oracles_rows(case, n_pos, n_acc, with_band, margin, seed):
    family, n, T, cycle, rig, start, problem, p = case
    b, o = basis_pair(family, T, n, cycle)
    rng = np.random.default_rng(seed)
    pos_t, acc_t = np.sort(rng.uniform(0.0, T, n_pos)), np.sort(rng.uniform(0.0, T, n_acc))
    band = (rng.normal(size=(4, n)), rng.normal(size=4)) if with_band else None
    shift = 1.0 / rig.omega ** 2 if margin else 0.0
    ours = limit_rows.limit_rows(problem, b, pos_t, acc_t, band, shift)
    theirs = oracle_limit_rows.limit_rows(problem, o, pos_t, acc_t, band, shift)
    with oracle_on_core_unit_responses():
        assembled = oracle_limit_rows.limit_rows(problem, o, pos_t, acc_t, band, shift)
    assert [blk.name for blk in ours] == [blk.name for blk in theirs]
    g_tol = 0.0 if sparse(o) else SUM_TOL
    for mine, reference, same_units in zip(ours, theirs, assembled):
        assert np.array_equal(mine.keys, reference.keys), mine.name
        assert within(mine.G, same_units.G, g_tol), mine.name
        assert within(mine.G, reference.G, g_tol + 1e-14), mine.name  # the oracle's own unit responses: POW_TOL
        h_tol = FUSED_TOL if mine.name in FREE_SWING_ROWS else 0.0
        assert within(mine.h, same_units.h, h_tol), mine.name
    # the warm start's bookkeeping: rows of this LP found again in itself and in the LP at another T
    rows = rng.choice(sum(len(blk.h) for blk in ours), size=min(6, len(pos_t) + len(acc_t)), replace=False)
    keys = limit_rows.row_keys(ours, rows)
    assert _same_keys(keys, oracle_limit_rows.row_keys(theirs, rows))
    assert limit_rows.row_keys(ours, np.append(rows, -1)) == () == oracle_limit_rows.row_keys(theirs, np.append(rows, -1))
    assert limit_rows.match_rows(ours, keys) == oracle_limit_rows.match_rows(theirs, keys)
    other = oracle_limit_rows.limit_rows(problem, o, np.sort(rng.uniform(0.0, T, n_pos + 3)), acc_t[::2], None, 0.0)
    mine_other = limit_rows.limit_rows(problem, b, other[2].keys * T, acc_t[::2], None, 0.0)
    assert limit_rows.match_rows(mine_other, keys) == oracle_limit_rows.match_rows(other, keys)


def _same_keys(a, b) -> bool:
    if a == () or b == ():
        return a == b == ()
    return list(a[0]) == list(b[0]) and np.array_equal(a[1], b[1])


def test_row_matching_edge_cases_match_the_oracle():
    """Ties (the lower row), keys beyond both ends, an empty block that is wanted, a name not among the blocks."""
    def blocks(module, *spec):
        return [module.LimitRows(name, np.zeros((len(keys), 2)), np.zeros(len(keys)), np.array(keys, float))
                for name, keys in spec]

    spec = (("peak+", [0.0, 0.5, 1.0]), ("payload", [0.25, 0.75]), ("speed+", []), ("peak >= 0", [0.0]))
    ours, theirs = blocks(limit_rows, *spec), blocks(oracle_limit_rows, *spec)
    for saved in [(["peak+", "peak+", "peak+"], np.array([0.25, -1.0, 2.0])), (["payload"], np.array([0.5])),
                  (["speed+"], np.array([0.1])), (["trolley"], np.array([0.1])), (), (["peak >= 0", "payload"],
                                                                                     np.array([0.0, 0.8]))]:
        assert limit_rows.match_rows(ours, saved) == oracle_limit_rows.match_rows(theirs, saved), saved
    for rows in ([0, 3, 4, 5], [2, 5], []):
        assert _same_keys(limit_rows.row_keys(ours, rows), oracle_limit_rows.row_keys(theirs, rows)), rows


def stored_cases():
    return json.loads(STOP_TIMES.read_text())["cases"]


def test_the_planner_gives_the_stop_times_of_the_python_parts():
    """plan_stop over 3 rigs x {steps, poly} x N in {3, 4, 5, 8, 12} x {no limit, v_max, rear limit, 5 ms
    grid}: the verdicts and stop times the planner gave with the pure-Python parts, each feasible plan verified
    by the ODE; and at every stored shaping time the condition matrix of the oracle."""
    cases, verified = stored_cases(), 0
    assert len(cases) == 120
    for case in cases:
        got = plan(case["rig"], case["speed"], case["family"], case["inputs"], case["cycle_time"])
        what = (case["family"], case["inputs"], case["limit"], case["rig"])
        assert got.feasible == case["feasible"], what
        # (the exchange's polish, in the core since cb_exchange.c, rounds its own way; poly-12's LPs are exact)
        assert recorded_stop_time_ok(case, got.stop_time), (what, got.stop_time)
        if got.feasible:
            check_plan_by_ode(got)
            verified += 1
            b, o = basis_pair(case["family"], got.shaping_time, case["inputs"], case["cycle_time"])
            tol = SUM_TOL if not sparse(o) else FUSED_TOL
            assert within(conditions.condition_matrix(b, got.rig), oracle_conditions.condition_matrix(o, got.rig),
                          tol, got.shaping_time)
    assert verified >= 100


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match=r"shaping time T = -1 s must be positive"):
        bases.equal_steps(-1.0, 3)
    with pytest.raises(ValueError, match=r"n = 0 in 1..64"):
        bases.polynomial(1.0, 0)
    with pytest.raises(ValueError, match=r"n = 65 in 1..64"):
        bases.polynomial(1.0, 65, 0.01)
    with pytest.raises(ValueError, match=r"T = 0.001 s is 0 cycles of 0.01 s"):
        bases.polynomial(0.001, 4, 0.01)
    with pytest.raises(ValueError, match=r"columns of shape \(N, M, K\)"):
        bases.Basis(np.array([0.0, 1.0, 2.0]), np.ones((2, 1, 1)))
    with pytest.raises(ValueError, match=r"order 1..64"):
        bases.Basis(np.array([0.0, 1.0]), np.ones((1, 1, 65))).values([0.5])
    with pytest.raises(ValueError, match=r"3 inputs needed"):
        bases.equal_steps(1.0, 3).command([1.0, 2.0])
    with pytest.raises(ValueError, match=r"unit = 0 s positive"):
        bases.snap_to_grid(1.0, 0.0)
    with pytest.raises(ValueError, match=r"do not multiply"):
        conditions.complex_times_real(np.ones((2, 3), complex), np.ones(4))
    with pytest.raises(ValueError, match=r"row 99 beyond the 5 rows"):
        limit_rows.row_keys([limit_rows.LimitRows("peak+", np.zeros((5, 2)), np.zeros(5), np.zeros(5))], [99])


def test_many_steps_give_the_oracles_basis():
    """The robust time-optimal stage's one-cycle steps: N = M cycles, beyond the polynomial's 64."""
    b, o = bases.equal_steps(2.48, 248, 0.01), oracle_bases.equal_steps(2.48, 248, 0.01)
    assert np.array_equal(b.breaks, o.breaks) and np.array_equal(b.columns, o.columns)
    rig = Rig(1.0, 0.9)
    assert within(conditions.condition_matrix(b, rig), oracle_conditions.condition_matrix(o, rig), FUSED_TOL, 2.48)


def test_a_basis_pickles_and_copies_with_its_core_view():
    b = bases.polynomial(1.3, 5, 0.01)
    for other in (pickle.loads(pickle.dumps(b)), copy.deepcopy(b)):
        assert np.array_equal(other.columns, b.columns) and other.columns is not b.columns
        assert np.array_equal(other.values([0.1, 0.7]), b.values([0.1, 0.7]))


def test_the_core_has_the_constants_of_the_python_side():
    source = "".join((CORE / name).read_text() for name in ("cb_bases.h", "cb_limit_rows.h"))
    defines = dict(re.findall(r"#define (\w+) (\S+)", source))
    assert int(defines["CB_STEPS"]) == bases.STEPS_CODE == bases.STEPS.code
    assert int(defines["CB_POLY"]) == bases.POLY_CODE == bases.POLY.code
    assert int(defines["CB_BASIS_MAX_ORDER"]) == bases.MAX_ORDER
    kinds = re.search(r"typedef enum \{(.*?)\} cb_rows_kind;", source, re.S).group(1)
    names = re.findall(r'/\* "([^"]+)"', kinds)
    assert tuple(names) == limit_rows.NAMES


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_shaping_parts")


def test_c_unit_tests(tmp_path):
    """tests/core/test_shaping_parts.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 100


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

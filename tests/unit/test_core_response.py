"""The C core's response and extrema (cranebrake/core/cb_response.c, cb_extrema.c, behind cranebrake.response
and cranebrake.extrema) against the frozen pure-Python oracle (tests/oracle/response.py, extrema.py), on random
inputs (hypothesis) and on the planner's plans; the C unit test program (strict flags, and under valgrind); the
argument errors.

Tolerances. The core performs the oracle's plain-float operations (`evolve`, the root and Newton searches) in
the same order with the same libm, so against the oracle on its plain-float paths (break states segment by
segment, `at` one time at a time: `serial_oracle`) every value is equal bit for bit: break states, the
response, swing moments, roots, the grid, every extremum with its time and candidate list. Two exceptions:
- the oracle's unit responses take τ^{k+1} from numpy's pow (the core: repeated products) and numpy's complex
  product is fused (FMA; the core is built with -ffp-contract=off): POW_TOL, 1e-14 of max(1, |x|) for u' and u,
  of 1 + τ^{k+1}/((k+1) L w) (the bound of |θ|) for θ: a few ulp per order;
- over more than 16 segments the oracle's default break states come from cumulative sums in a rotating frame:
  1e-11 of 1 + max |x| (tests/test_response.py's bound for the two).
Against the oracle's default numpy paths (its array path of `at` differs from its one-time path by up to 1e-12
of 1 + |x|: the moment recurrence cancels for small wτ at high order), on the planner's plans: extremum values
within EXTREMUM_TOL (1e-13 of max(1, |x|)) plus 4x the oracle's own disagreement between its two paths on the
payload grid (poly-12's terms cancel: up to ~1e-11 there); their times are ill-conditioned at a flat maximum
(δt ~ √(δx/|x''|)), so each is checked through the value the oracle's response takes there."""
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, _core, extrema, plan_stop, response
from cranebrake.response import PiecewiseInput, PlantState

from helpers import build_core_test, check_plan_by_ode, FIELDS, run_under_valgrind, serial_oracle
from oracle import extrema as oracle_extrema
from oracle import response as oracle_response

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
POW_TOL = 1e-14
EXTREMUM_TOL = 1e-13


def oracle_of(r: PiecewiseInput):
    return oracle_response.PiecewiseInput(r.breaks.copy(), r.coefficients.copy(), r.omega, r.length, r.initial)


def close(a, b, tol) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))))


def assert_same_extremum(found, reference, value_at, tol=EXTREMUM_TOL):
    """(value, time) pairs: the values within tol; the oracle's own value at the core's time is the same."""
    assert close(found[0], reference[0], tol), (found, reference)
    assert close(value_at(found[1]), found[0], tol), (found, reference)


def extrema_of(module, r, period):
    """Every ported extremum search of `module` (extrema or the oracle's) on r, as one comparable tuple."""
    return (module.position_peaks(r, period, "payload"), module.position_peaks(r, period, "trolley"),
            module.min_position(r, period, "payload"), module.min_position(r, period, "trolley"),
            module.peak_speed(r), module.min_velocity(r), module.peak_jerk(r), module.residual_amplitude(r),
            module.swing_peak_after(r), module.swing_low_after(r))


def assert_same_as_oracle(r: PiecewiseInput, times) -> None:
    """Every ported function on r equal to the oracle's on its plain-float paths, bit for bit (u' and u of the
    unit responses, θ: within POW_TOL)."""
    period = 2 * np.pi / r.omega
    with serial_oracle():
        o = oracle_of(r)
        for name in ("u_at_breaks", "v_at_breaks", "z_at_breaks"):
            assert np.array_equal(getattr(r, name), getattr(o, name)), name
        many, reference = r.at(times), o.at(times)
        for field in FIELDS:
            assert np.array_equal(getattr(many, field), getattr(reference, field)), field
        t = float(times[len(times) // 2])
        assert [getattr(r.at(t), f) for f in FIELDS] == [getattr(o.at(t), f) for f in FIELDS]
        K, dur = r.coefficients.shape[1], r.breaks[1:] - r.breaks[:-1]
        assert np.array_equal(response.swing_moments(K, r.omega, dur), oracle_response.swing_moments(K, r.omega, dur))
        unit, unit_reference = (f(r.breaks, K, r.omega, r.length, times)
                                for f in (response.unit_responses, oracle_response.unit_responses))
        assert close(unit[0], unit_reference[0], POW_TOL) and close(unit[1], unit_reference[1], POW_TOL)
        theta_scale = 1.0 + np.abs(unit_reference[0]) / (r.length * r.omega)  # |I_k(τ)| ≤ τ^{k+1}/(k+1)
        assert np.all(np.abs(unit[2] - unit_reference[2]) <= POW_TOL * theta_scale)
        assert np.array_equal(extrema.dense_times(r.breaks, period), oracle_extrema.dense_times(r.breaks, period))
        found, expected = extrema.peak_and_extrema_of_acceleration(r), oracle_extrema.peak_and_extrema_of_acceleration(o)
        assert found[:2] == expected[:2] and np.array_equal(found[2], expected[2])
        assert extrema_of(extrema, r, period) == extrema_of(oracle_extrema, o, period)


def assert_near_the_default_oracle(r: PiecewiseInput) -> None:
    """The extrema against the oracle on its default (numpy) paths: values within EXTREMUM_TOL plus 4x the oracle's own rounding there (its largest difference from the
    one-time path on the payload grid), every time checked through the oracle's value there. (The candidate
    lists may differ there by a root of u' at a break, where u' ≈ 0 rounds either way, e.g. at the stop.)"""
    period, o = 2 * np.pi / r.omega, oracle_of(r)
    grid = extrema.dense_times(r.breaks, period)
    ours, theirs = r.at(grid), o.at(grid)
    noise = {f: 4 * np.max(np.abs(getattr(ours, f) - getattr(theirs, f))) for f in FIELDS}
    value = {"payload": lambda t: o.at(t).payload_position, "trolley": lambda t: o.at(t).position}
    field = {"payload": "payload_position", "trolley": "position"}

    def same(found, reference, value_at, f):
        assert abs(found[0] - reference[0]) <= EXTREMUM_TOL * max(1.0, abs(reference[0])) + noise[f], (found, reference)
        assert abs(value_at(found[1]) - found[0]) <= EXTREMUM_TOL * max(1.0, abs(found[0])) + noise[f]

    for which in ("payload", "trolley"):
        (best, candidates), (best_ref, candidates_ref) = (extrema.position_peaks(r, period, which),
                                                          oracle_extrema.position_peaks(o, period, which))
        same(best, best_ref, value[which], field[which])
        low, low_ref = extrema.min_position(r, period, which), oracle_extrema.min_position(o, period, which)
        same((-low[0], low[1]), (-low_ref[0], low_ref[1]), lambda t: -value[which](t), field[which])
    velocity = lambda t: o.at(t).velocity  # noqa: E731
    same(extrema.peak_speed(r), oracle_extrema.peak_speed(o), lambda t: abs(velocity(t)), "velocity")
    same(extrema.min_velocity(r), oracle_extrema.min_velocity(o), velocity, "velocity")


@st.composite
def inputs(draw):
    segments, order = draw(st.integers(1, 30)), draw(st.integers(1, 8))
    durations = draw(st.lists(st.floats(1e-3, 2.0), min_size=segments, max_size=segments))
    start = draw(st.floats(-3.0, 3.0))
    breaks = start + np.concatenate(([0.0], np.cumsum(durations)))
    coefficients = np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=segments * order,
                                          max_size=segments * order))).reshape(segments, order)
    state = PlantState(*draw(st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))),
                       complex(*draw(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)))))
    r = PiecewiseInput(breaks, coefficients, draw(st.floats(0.3, 12.0)), draw(st.floats(0.1, 20.0)), state)
    fractions = np.array(draw(st.lists(st.floats(-0.2, 1.2), min_size=1, max_size=20)))
    return r, breaks[0] + fractions * (breaks[-1] - breaks[0])


@settings(max_examples=100, deadline=None)
@given(inputs())
def test_random_inputs_give_the_oracles_values(case):
    assert_same_as_oracle(*case)


def test_random_inputs_with_many_segments_match_the_oracles_cumulative_sums():
    rng = np.random.default_rng(20)
    for _ in range(30):
        segments, order = int(rng.integers(17, 200)), int(rng.integers(1, 6))
        breaks = np.concatenate(([0.0], np.cumsum(rng.uniform(0.001, 0.2, segments))))
        r = PiecewiseInput(breaks, rng.normal(size=(segments, order)), rng.uniform(0.5, 8.0), rng.uniform(0.2, 10.0),
                           PlantState(0.0, rng.uniform(0.0, 2.0), complex(*rng.normal(size=2))))
        o = oracle_of(r)
        for name in ("u_at_breaks", "v_at_breaks", "z_at_breaks"):
            a, b = getattr(r, name), getattr(o, name)
            assert np.max(np.abs(a - b)) <= 1e-11 * (1.0 + np.max(np.abs(b))), name


def planner_cases():
    rng = np.random.default_rng(2026)
    families = [("steps", 3), ("steps", 5), ("poly", 4), ("poly", 5), ("poly", 12), ("time-optimal", 0)]
    for i in range(6):
        length, speed, a_max = rng.uniform(0.2, 5.0), rng.uniform(0.05, 1.5), rng.uniform(0.2, 2.0)
        limits = [{}, {"v_max": speed * 1.05}, {"rear_limit": 0.05}][i % 3]
        state = EStopState(speed, angle=rng.uniform(-0.05, 0.05)) if i % 4 == 3 else EStopState(speed)
        for family, n in families:
            cycle = 0.005 if i % 3 == 1 and family != "time-optimal" else None
            yield plan_stop(Rig(length, a_max, **limits), state, family, n, cycle_time=cycle)


def test_the_planners_plans_give_the_oracles_values():
    """The responses of shortest-T plans over 6 rigs x 6 families (some with a speed or rear limit, a swinging
    start or a 5 ms cycle grid); the feasible ones verified by the ODE, except poly-12 (its ill-conditioned basis
    leaves residuals of 1e-9 to 1e-8 rad with the oracle's response as with the core's: rig 2 here)."""
    feasible = 0
    for plan in planner_cases():
        r = plan.response
        assert_same_as_oracle(r, np.linspace(r.breaks[0] - 0.1, r.breaks[-1] + 0.5, 301))
        assert_near_the_default_oracle(r)
        if plan.feasible and r.coefficients.shape[1] < 12:
            feasible += 1
            check_plan_by_ode(plan)
    assert feasible >= 20


def test_the_core_has_the_constants_of_extrema():
    source = "".join((CORE / name).read_text() for name in ("cb_extrema.h", "cb_response.h"))
    defines = dict(re.findall(r"#define (\w+) (\S+)", source))
    assert int(defines["CB_POINTS_PER_PERIOD"]) == extrema.POINTS_PER_PERIOD == oracle_extrema.POINTS_PER_PERIOD
    assert float(defines["CB_PEAK_TOL"]) == extrema.PEAK_TOL == oracle_extrema.PEAK_TOL
    assert int(defines["CB_MAX_POLY"]) == extrema.MAX_POLY
    assert int(defines["CB_RESPONSE_FIELDS"]) == _core.RESPONSE_FIELDS == len(FIELDS)


def test_roots_match_the_oracle():
    rng = np.random.default_rng(5)
    for degree in range(1, 12):
        for _ in range(100):
            c = rng.normal(size=degree + 1).tolist()
            assert extrema.roots_inside(c, 1.5) == oracle_extrema._roots_inside(c, 1.5)


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="omega = 0 rad/s and length = 1 m must be positive"):
        PiecewiseInput([0.0, 1.0], [[1.0]], 0.0, 1.0)
    with pytest.raises(ValueError, match="length = -2 m"):
        PiecewiseInput([0.0, 1.0], [[1.0]], 1.0, -2.0)
    with pytest.raises(ValueError, match="need one coefficient row per segment"):
        PiecewiseInput([0.0, 1.0, 2.0], [[1.0]], 1.0, 1.0)
    with pytest.raises(ValueError, match="34 coefficients, at most 33"):
        extrema.roots_inside([1.0] * 34, 1.0)
    with pytest.raises(ValueError, match="order above 32"):
        extrema.max_position(PiecewiseInput([0.0, 1.0], np.ones((1, 40)), 1.0, 1.0), 1.0, "payload")


def test_long_inputs_need_a_second_call_for_the_candidates():
    """More candidate maxima than the first buffer holds (16): the wrapper asks the core again."""
    w = 2.0
    breaks = np.arange(0.0, 60.0 + 1e-9, 0.5)
    r = PiecewiseInput(breaks, 0.3 * np.sin(np.arange(len(breaks) - 1))[:, None], w, 9.81 / w ** 2)
    with serial_oracle():
        o = oracle_of(r)
        found, reference = (m.position_peaks(s, 2 * np.pi / w, "payload") for m, s in ((extrema, r), (oracle_extrema, o)))
    assert len(found[1]) > 16 and found == reference


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_response")


def test_c_unit_tests(tmp_path):
    """tests/core/test_response.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 150


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

"""The C core's braking stage (cranebrake/core/cb_braking.c, cb_root.c, behind cranebrake.braking,
limited_braking and reachable) against the frozen pure-Python oracle (tests/oracle/braking.py,
limited_braking.py, reachable.py), on random rigs, e-stop states, limits and cycle grids (hypothesis) and on the
planner's plans; the braking stage checked by the independent ODE; the C unit test program (strict flags, and
under valgrind); the argument errors.

Tolerances. The core performs the oracle's operations in the same order, so against the oracle on its
plain-float paths (`serial_oracle`: break states segment by segment, the response one time at a time) every
value that does not come from a root search is equal bit for bit: eq. 11's left side, the full deceleration at a
given time, the limited profiles and their sampling on the cycle grid, the applied command (breaks, levels,
whole cycles), the lowest position. Three exceptions:
- the roots (eq. 11's α, the zeros of x_p' and u'): the core's Brent iteration is its own, not scipy's brentq,
  with the same stopping rule (bracket < 1e-300 + 4 eps |t|); t_d, α and what is evaluated at t_d (X, the end
  state) agree within ROOT_TOL = 1e-13 of max(1, |x|) (measured over 1800 random cases: at most 4.4e-16 for t_d
  and α, 1.0e-15 for X and the end state). Where the core's t_d equals the oracle's, everything equals it;
- the reachable-set bound: numpy's matrix product (BLAS) is fused, the core's dot product is not: BOUND_TOL =
  1e-14 relative (measured: 2.3e-16);
- against the oracle's default paths (its cumulative sums over > 16 segments, numpy's array response):
  DEFAULT_TOL = 1e-11 of 1 + |x| (measured: 5.5e-13 on the end state of a 1 ms sampled braking)."""
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, braking, limited_braking, plan_stop, reachable, verify
from cranebrake.response import PiecewiseInput, PlantState

from helpers import build_core_test, check_plan_by_ode, run_under_valgrind, serial_oracle
from oracle import braking as oracle_braking
from oracle import limited_braking as oracle_limited
from oracle import reachable as oracle_reachable
from oracle import response as oracle_response

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
ROOT_TOL = 1e-13
BOUND_TOL = 1e-14
DEFAULT_TOL = 1e-11
CYCLES = (None, 0.001, 0.005, 0.01)


def values(stage) -> dict:
    """The stage's numbers by name (end state split into floats)."""
    out = {name: getattr(stage, name) for name in ("alpha", "duration", "safety_limit")}
    out.update(end_u=stage.end.u, end_v=stage.end.v, end_zr=complex(stage.end.z).real,
               end_zi=complex(stage.end.z).imag)
    for name in ("duration_applied",):
        if hasattr(stage, name):
            out[name] = getattr(stage, name)
    return out


def assert_same_stage(found, reference, tol=ROOT_TOL) -> None:
    """The applied command bit for bit; the numbers equal where t_d is, else within tol of max(1, |x|)."""
    assert (found.start.u, found.start.v, complex(found.start.z)) == (reference.start.u, reference.start.v,
                                                                      complex(reference.start.z))
    if hasattr(reference, "breaks"):
        assert found.breaks == reference.breaks and found.levels == reference.levels
    ours, theirs = values(found), values(reference)
    if found.duration == reference.duration and tol == ROOT_TOL:
        assert ours == theirs
    for name, value in theirs.items():
        assert abs(ours[name] - value) <= tol * max(1.0, abs(value)), (name, ours[name], value)


@st.composite
def cases(draw):
    """A rig (L 0.1-20 m, a_max 0.1-3 m/s², none, v_max, rear limit or both), an e-stop state in the travel
    frame (v 0.05-2 m/s, from cruise or swinging) and a cycle grid."""
    length, speed, a_max = draw(st.floats(0.1, 20.0)), draw(st.floats(0.05, 2.0)), draw(st.floats(0.1, 3.0))
    kind = draw(st.sampled_from(("none", "v_max", "rear", "both")))
    limits = {}
    if kind in ("v_max", "both"):
        limits["v_max"] = speed * draw(st.floats(0.5, 1.5))
    if kind in ("rear", "both"):
        limits["rear_limit"] = draw(st.floats(0.0, 0.5))
    if draw(st.booleans()):
        state = EStopState(speed)
    else:
        state = EStopState(speed, draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.5, 0.5)))
    return Rig(length, a_max, **limits), state, draw(st.sampled_from(CYCLES))


@settings(max_examples=120, deadline=None)
@given(cases())
def test_random_braking_gives_the_oracles_stage(case):
    rig, state, cycle = case
    with serial_oracle():
        reference = oracle_braking.apply_braking(rig, state, cycle)
        found = braking.apply_braking(rig, state, cycle)
        assert_same_stage(found, reference)
        assert_same_stage(braking.braking_stage(rig, state), oracle_braking.braking_stage(rig, state))
        lowest = braking.braking_lowest(rig, found)   # on the same stage bit for bit; on the oracle's within ROOT_TOL
        assert lowest == oracle_braking.braking_lowest(rig, found)
        assert abs(lowest - oracle_braking.braking_lowest(rig, reference)) <= ROOT_TOL * max(1.0, abs(lowest))
        assert braking.broken_limit(rig, state, found) == oracle_braking.broken_limit(rig, state, found)
    if cycle:
        assert found.duration_applied == reference.duration_applied   # the same whole number of cycles


@settings(max_examples=60, deadline=None)
@given(cases())
def test_random_limited_braking_gives_the_oracles(case):
    """The limited braking's steps one by one: the profile, its sampling, the farthest time, the applied
    command, for every rig with a limit (also where apply_braking keeps full deceleration)."""
    rig, state, cycle = case
    if rig.v_max is None and rig.rear_limit is None:
        rig = Rig(rig.length, rig.a_max, v_max=state.speed)
    start = PlantState.at_estop(state, rig.omega)
    for rear in (rig.rear_limit, None) if rig.v_max is not None else (rig.rear_limit,):
        assert (limited_braking.velocity_profile(rig, state.speed, rear)
                == oracle_limited.velocity_profile(rig, state.speed, rear))
    breaks, levels = limited_braking.velocity_profile(rig, state.speed, rig.rear_limit)
    horizon = breaks[-1] + 3.0 * rig.period
    for h in (0.001, 0.005, 0.01):
        grid, sampled = limited_braking.sampled_profile(breaks, levels, state.speed, h, horizon)
        grid_ref, sampled_ref = oracle_limited.sampled_profile(breaks, levels, state.speed, h, horizon)
        assert np.array_equal(grid, grid_ref) and np.array_equal(sampled, sampled_ref)
    with serial_oracle():
        found, reference = (module.limited_braking(rig, start, cycle) for module in (limited_braking, oracle_limited))
        assert found[3:] == reference[3:]                                    # breaks, levels
        if cycle:
            assert found[2] == reference[2]
        for ours, theirs in zip(found[:3], reference[:3]):
            assert abs(ours - theirs) <= ROOT_TOL * max(1.0, abs(theirs))
        response = PiecewiseInput(breaks, np.asarray(levels)[:, None], rig.omega, rig.length, start)
        t = limited_braking.farthest_time(rig, response, horizon)
        o = oracle_response.PiecewiseInput(breaks, np.asarray(levels)[:, None], rig.omega, rig.length, start)
        assert abs(t - oracle_limited.farthest_time(rig, o, horizon)) <= ROOT_TOL * max(1.0, t)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 1.0), st.one_of(st.just(0.0), st.floats(1e-300, 50.0)))
def test_eq11_pieces_give_the_oracles(alpha, ratio):
    """α - sin α bit for bit (both branches); eq. 11's root within ROOT_TOL (measured: 1.6e-14 relative near
    α = 0.1, where α - sin α cancels and its rounding blurs the root for either iteration) and to its residual:
    the bracket's 4 eps α times the slope 1 - cos α ≤ 2 (measured: 5.1e-16 of max(1, ratio), the oracle's too).
    Not below 1e-300: for a subnormal ratio α³/6 underflows and neither iteration converges in its 500 steps."""
    assert braking.alpha_minus_sin(alpha) == oracle_braking.alpha_minus_sin(alpha)
    found, reference = braking.solve_alpha(ratio), oracle_braking.solve_alpha(ratio)
    assert abs(found - reference) <= ROOT_TOL * max(1.0, reference)
    assert abs(braking.alpha_minus_sin(found) - ratio) <= 8 * np.finfo(float).eps * max(1.0, ratio)


@settings(max_examples=100, deadline=None)
@given(cases(), st.floats(0.0, 20.0))
def test_full_deceleration_at_a_time_gives_the_oracles(case, t):
    rig, state, _ = case
    start = PlantState.at_estop(state, rig.omega)
    assert braking.decelerated(rig, start, t) == oracle_braking.decelerated(rig, start, t)
    times = np.linspace(0.0, t, 7)
    for ours, theirs in zip(braking.decelerated(rig, start, times), oracle_braking.decelerated(rig, start, times)):
        assert np.allclose(ours, theirs, rtol=1e-13, atol=1e-13)


@settings(max_examples=100, deadline=None)
@given(cases())
def test_reachable_bound_gives_the_oracles(case):
    rig, state, cycle = case
    end = braking.apply_braking(rig, state, cycle).end
    args = (-end.v, -rig.length * end.z, rig.a_max, rig.omega)
    found, reference = reachable.shortest_time_bound(*args), oracle_reachable.shortest_time_bound(*args)
    assert abs(found - reference) <= BOUND_TOL * reference


def planner_cases():
    """Shortest-T plans over rigs with and without limits, from cruise and swinging, on and off a grid."""
    rng = np.random.default_rng(2020)
    limits = [{}, {"v_max": 0.27}, {"rear_limit": 0.1}, {"v_max": 0.3, "rear_limit": 0.05}]
    for i in range(7):  # (an 8th rig's infeasible poly-5 search takes minutes: the planner's, not the braking's)
        length, speed = float(rng.uniform(0.3, 10.0)), float(rng.uniform(0.1, 1.0))
        rig = Rig(length, float(rng.uniform(0.3, 2.0)), **limits[i % 4])
        if rig.v_max is not None:
            speed = min(speed, rig.v_max)
        state = EStopState(speed, float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.1, 0.1))) if i % 3 == 2 \
            else EStopState(speed)
        for family, n in (("steps", 4), ("poly", 5)):
            yield plan_stop(rig, state, family, n, cycle_time=CYCLES[i % 4])


def test_the_planners_braking_stages_give_the_oracles():
    """Each plan's braking stage against the oracle's for its state (plain-float paths: ROOT_TOL; default
    paths: DEFAULT_TOL), and the feasible plans verified by the ODE."""
    feasible = 0
    for plan in planner_cases():
        travel = plan.state.in_travel_frame(plan.direction)
        with serial_oracle():
            assert_same_stage(plan.stage, oracle_braking.apply_braking(plan.rig, travel, plan.cycle_time))
        assert_same_stage(plan.stage, oracle_braking.apply_braking(plan.rig, travel, plan.cycle_time), DEFAULT_TOL)
        if plan.feasible:
            feasible += 1
            check_plan_by_ode(plan)
    assert feasible >= 10


def merged(stage: braking.AppliedStage, a_max: float):
    """The applied braking command as ODE segments, runs of one level merged into one segment."""
    breaks, levels = stage.command(a_max)
    segments = []
    for start, end, (level,) in zip(breaks[:-1], breaks[1:], levels):
        if segments and segments[-1]["coefficients"] == [level]:
            segments[-1]["end"] = end
        else:
            segments.append({"start": start, "end": end, "coefficients": [level]})
    return segments


@settings(max_examples=25, deadline=None)
@given(st.floats(0.1, 20.0), st.floats(0.05, 2.0), st.floats(0.3, 3.0))
def test_braking_from_cruise_by_ode(length, speed, a_max):
    """Integrated independently (verify, DOP853): under u'' = -a_max the payload velocity is zero at t_d, the
    payload there is at X, and X is the largest max(u, x_p) under full deceleration."""
    rig = Rig(length, a_max)
    stage = braking.braking_stage(rig, EStopState(speed))
    y = verify.final_state([{"start": 0.0, "end": stage.duration, "coefficients": [-a_max]}], length, speed=speed)
    assert abs(y[1] - length * y[3]) <= 1e-9 * speed                        # x_p' = u' - L θ' = 0
    assert abs(y[0] - length * y[2] - stage.safety_limit) <= 1e-9 * max(1.0, stage.safety_limit)
    end, dt = stage.duration + rig.period, rig.period / 2000
    traj = verify.simulate([{"start": 0.0, "end": end, "coefficients": [-a_max]}], length, speed=speed, t_end=end,
                           dt=dt)
    farthest = np.maximum(traj.u, traj.x_payload).max()   # on the grid: within |x_p''| dt²/2 ≤ a dt² of X
    assert stage.safety_limit - a_max * dt * dt <= farthest <= stage.safety_limit + 1e-9


@settings(max_examples=25, deadline=None)
@given(cases())
def test_applied_braking_by_ode(case):
    """The applied braking (full, or limited under v_max / R, on its grid) integrated independently: the ODE
    reaches X at t_d and never passes it over the stage, its lowest point is the closed form's
    (braking_lowest), and the limited braking holds v_max and stops the trolley within R."""
    rig, state, cycle = case
    stage = braking.apply_braking(rig, state, cycle)
    if stage.duration_applied == 0.0:
        return
    segments = merged(stage, rig.a_max)
    args = (rig.length, rig.gravity, state.speed, state.angle, state.rate)
    at_td = verify.final_state([dict(s, end=min(s["end"], stage.duration)) for s in segments
                                if s["start"] < stage.duration], *args)
    farthest_at_td = max(at_td[0], at_td[0] - rig.length * at_td[2])           # max(u, x_p), x_p = u - L θ
    assert abs(farthest_at_td - stage.safety_limit) <= 1e-9 * max(1.0, stage.safety_limit)
    traj = verify.simulate(segments, *args, dt=min(rig.period / 2000, 1e-3))
    assert max(traj.u.max(), traj.x_payload.max()) <= stage.safety_limit + 1e-9
    lowest = braking.braking_lowest(rig, stage)               # the closed form's, against the ODE's grid
    assert lowest - 1e-9 <= min(traj.u.min(), traj.x_payload.min()) <= lowest + 1e-6
    if stage.levels:
        if rig.v_max is not None:
            assert traj.v.min() >= -rig.v_max - 1e-9
        if rig.rear_limit is not None:   # the trolley arrested at -R (the payload: not proven, broken_limit says)
            assert traj.u.min() >= -rig.rear_limit - 1e-9
        # sampled: each level is a velocity change over a cycle divided by it, rounded to eps |u'| / h
        rounding = 4 * np.finfo(float).eps * np.abs(traj.v).max() / cycle if cycle else 0.0
        assert abs(traj.acceleration).max() <= rig.a_max * (1 + 1e-12) + rounding


def test_the_core_has_the_constants_of_the_modules():
    defines = dict(re.findall(r"#define (\w+) (\S+)", (CORE / "cb_braking.h").read_text()))
    assert int(defines["CB_SEARCH_PER_PERIOD"]) == limited_braking.SEARCH_PER_PERIOD == oracle_limited.SEARCH_PER_PERIOD
    assert float(defines["CB_REAR_TOL"]) == braking.REAR_TOL == oracle_braking.REAR_TOL
    assert int(defines["CB_BOUND_CELLS"]) == reachable.CELLS == oracle_reachable.CELLS
    coarse = (int(defines["CB_BOUND_PHASES"]), int(defines["CB_BOUND_TILTS"]))
    assert coarse == reachable.COARSE == oracle_reachable.COARSE
    assert int(defines["CB_BOUND_REFINE"]) == reachable.REFINE == oracle_reachable.REFINE


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="cb_solve_alpha: the ratio w v / a is not finite"):
        braking.solve_alpha(math.nan)
    with pytest.raises(ValueError, match="neither v_max nor a rear limit"):
        limited_braking.velocity_profile(Rig(1.0, 0.9), 0.3, None)
    with pytest.raises(ValueError, match="a positive finite cycle"):
        limited_braking.sampled_profile([0.0, 1.0], [-0.9], 0.3, 0.0, 2.0)
    with pytest.raises(ValueError, match="cb_apply_braking: the cycle must be finite and >= 0"):
        braking.apply_braking(Rig(1.0, 0.9), EStopState(0.3), -0.001)
    with pytest.raises(ValueError, match="cb_shortest_time_bound: v and the swing must be finite"):
        reachable.shortest_time_bound(math.inf, 0j, 0.9, 2.0)


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_braking")


def test_c_unit_tests(tmp_path):
    """tests/core/test_braking.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 1000


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

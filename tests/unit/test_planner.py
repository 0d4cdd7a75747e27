"""The planner library, every result checked by the independent ODE (cranebrake.verify)."""
import math

import numpy as np
import pytest

from cranebrake import verify
from cranebrake.braking import braking_stage, solve_alpha
from cranebrake.plan import plan_stop
from cranebrake.rig import EStopState, Rig
from cranebrake.singular import singular_times

from helpers import check_plan_by_ode

RIGS = [(0.5, 0.27, 0.9), (0.2, 0.27, 0.9), (2.0, 1.0, 0.5)]
FAMILIES = [("steps", 3), ("steps", 4), ("steps", 5), ("poly", 4), ("poly", 5)]


def test_eq11_alpha_to_machine_precision():
    for ratio in [1e-6, 0.01, 0.5, 1.33, 3.0, 10.0]:
        a = solve_alpha(ratio)
        assert abs((a - math.sin(a)) - ratio) <= 4e-16 * max(1.0, ratio)


def test_braking_stage_ends_where_the_ode_payload_velocity_is_zero():
    rig = Rig(0.5, 0.9)
    stage = braking_stage(rig, EStopState(0.27))
    seg = [{"start": 0.0, "end": stage.duration, "coefficients": [-0.9]}]
    y = verify.final_state(seg, 0.5, speed=0.27)
    assert abs(y[1] - 0.5 * y[3]) < 1e-12            # x_p' = u' - L θ' = 0 at t_d
    assert abs((y[0] - 0.5 * y[2]) - stage.safety_limit) < 1e-12
    traj = verify.simulate(seg, 0.5, speed=0.27, t_end=stage.duration + 0.3, dt=1e-4)
    assert traj.x_payload.max() <= stage.safety_limit + 1e-12  # X is the payload's farthest point


@pytest.mark.parametrize("length,speed,a_max", RIGS)
@pytest.mark.parametrize("family,n", FAMILIES)
def test_shortest_plan_verified_by_ode(length, speed, a_max, family, n):
    plan = plan_stop(Rig(length, a_max), EStopState(speed), family, n)
    if not plan.feasible:
        assert plan.reason
        pytest.skip(f"infeasible here: {plan.reason}")
    assert plan.peak_acceleration <= a_max
    check_plan_by_ode(plan)


def test_more_inputs_are_never_slower():
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    times = [plan_stop(rig, state, "steps", n).shaping_time for n in (3, 4, 5)]
    assert times[0] >= times[1] - 1e-9 >= times[2] - 2e-9


@pytest.mark.parametrize("family,n,T", [("steps", 3, 3.0), ("steps", 5, 2.5), ("poly", 3, 7.0), ("poly", 4, 2.0)])
def test_given_shaping_time(family, n, T):
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), family, n, shaping_time=T)
    if plan.feasible:
        assert plan.shaping_time == T
        check_plan_by_ode(plan)
    else:
        assert "a_max" in plan.reason or "safety limit" in plan.reason


def test_min_peak_for_n_above_3_is_no_worse_than_n3():
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    p3 = plan_stop(rig, state, "steps", 3, shaping_time=3.0)
    p6 = plan_stop(rig, state, "steps", 6, shaping_time=3.0)
    assert p6.peak_acceleration <= p3.peak_acceleration + 1e-12


@pytest.mark.parametrize("angle,rate", [(0.05, 0.0), (-0.04, 0.2), (0.0, -0.3), (0.1, 0.4)])
def test_plan_from_a_swinging_state(angle, rate):
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27, angle, rate), "steps", 5)
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)


def test_reversing_trolley_is_mirrored():
    rig = Rig(0.5, 0.9)
    fwd = plan_stop(rig, EStopState(0.27), "steps", 4)
    back = plan_stop(rig, EStopState(-0.27), "steps", 4)
    assert back.direction == -1 and fwd.direction == 1
    assert back.shaping_time == pytest.approx(fwd.shaping_time, rel=1e-9)
    check_plan_by_ode(back)


def test_sampled_plan_on_the_cycle_grid():
    h = 0.01
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "poly", 4, cycle_time=h)
    assert plan.feasible, plan.reason
    for seg in plan.segments:
        assert abs(seg.start / h - round(seg.start / h)) < 1e-9
        assert len(seg.coefficients) == 1  # constant over every cycle
    check_plan_by_ode(plan)


def test_singular_times_reproduce_the_paper():
    rig = Rig(9.81 / 4.43 ** 2, 0.9)
    steps = singular_times(rig, "steps", 5.0)
    poly = singular_times(rig, "poly", 6.0)
    assert np.round(steps, 2).tolist() == [2.13, 4.25] or np.round(steps, 2).tolist() == [2.13, 4.26]
    assert np.allclose(steps, [3 * math.pi / 4.43, 6 * math.pi / 4.43], atol=1e-9)
    assert np.allclose(poly, [2.03, 2.60, 3.49, 4.11, 4.92, 5.56], atol=0.006)


def test_infeasible_family_is_reported_not_returned():
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "poly", 3, max_shaping_time=4.0)
    assert not plan.feasible
    assert "no shaping time up to 4" in plan.reason
    assert plan.summary()["shaping_time"] is None


def test_speed_limit_is_held():
    plan = plan_stop(Rig(0.5, 0.9, v_max=0.2), EStopState(0.19), "steps", 6)
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)


@pytest.mark.parametrize("kwargs,word", [
    (dict(length=float("nan"), a_max=0.9), "length"), (dict(length=0.0, a_max=0.9), "length"),
    (dict(length=0.5, a_max=-1.0), "a_max"), (dict(length=0.5, a_max=float("inf")), "a_max"),
    (dict(length=0.5, a_max=0.9, v_max=0.0), "v_max"), (dict(length=0.5, a_max=0.9, gravity=-9.8), "gravity")])
def test_bad_rig_raises_value_error_naming_the_value(kwargs, word):
    with pytest.raises(ValueError, match=word):
        Rig(**kwargs)


@pytest.mark.parametrize("call,word", [
    (lambda r, s: plan_stop(r, s, "spline", 4), "spline"),
    (lambda r, s: plan_stop(r, s, "steps", 2), "2"),
    (lambda r, s: plan_stop(r, s, "steps", 4, cycle_time=-0.001), "-0.001"),
    (lambda r, s: plan_stop(r, s, "steps", 4, shaping_time=float("nan")), "nan"),
    (lambda r, s: plan_stop(r, EStopState(float("inf")), "steps", 4), "inf")])
def test_bad_plan_arguments(call, word):
    with pytest.raises(ValueError, match=word):
        call(Rig(0.5, 0.9), EStopState(0.27))


def test_plan_queries_match_the_ode_at_any_time():
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "poly", 4)
    traj = check_plan_by_ode(plan)
    sample = plan.at_time(traj.t)
    assert np.max(np.abs(sample.theta - traj.theta)) < 1e-9
    assert np.max(np.abs(sample.payload_position - traj.x_payload)) < 1e-9
    assert np.max(np.abs(sample.velocity - traj.v)) < 1e-9


def test_nonlinear_plant_stays_close():
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 4)
    y = verify.final_state([s.as_dict() for s in plan.segments], 0.5, speed=0.27, nonlinear=True)
    assert math.hypot(y[2], y[3] / plan.rig.omega) < 2e-3  # small-angle model error only


def test_speed_limit_already_broken_is_reported_at_once():
    plan = plan_stop(Rig(0.5, 0.9, v_max=0.1), EStopState(0.27), "steps", 4)
    assert not plan.feasible and "0.27 m/s at the e-stop already exceeds v_max" in plan.reason

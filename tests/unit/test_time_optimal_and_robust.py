"""The time-optimal shaping stage (the physical limit) and robust shaping, verified by the ODE."""
import math

import numpy as np
import pytest

from cranebrake import verify
from cranebrake.plan import plan_stop
from cranebrake.rig import EStopState, Rig

from helpers import check_plan_by_ode

RIGS = [(0.5, 0.27, 0.9), (0.2, 0.27, 0.9), (2.0, 1.0, 0.5)]


@pytest.mark.parametrize("length,speed,a_max", RIGS)
def test_time_optimal_is_verified_and_no_slower_than_any_family(length, speed, a_max):
    rig, state = Rig(length, a_max), EStopState(speed)
    best = plan_stop(rig, state, "time-optimal")
    assert best.feasible, best.reason
    check_plan_by_ode(best)
    assert best.peak_acceleration <= a_max * (1 + 1e-12)
    for family, n in [("steps", 3), ("steps", 4), ("steps", 6), ("poly", 4), ("poly", 6)]:
        other = plan_stop(rig, state, family, n)
        if other.feasible:
            assert best.shaping_time <= other.shaping_time + 1e-9, (family, n)


def test_time_optimal_is_bang_bang_with_two_switches_at_the_default_rig():
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "time-optimal")
    assert plan.inputs == [0.9, -0.9, 0.9] and not plan.note  # exact, not the fine-step fallback


@pytest.mark.parametrize("h", [0.001, 0.01])
def test_sampled_time_optimal_within_two_cycles(h):
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    exact = plan_stop(rig, state, "time-optimal")
    sampled = plan_stop(rig, state, "time-optimal", cycle_time=h)
    assert sampled.feasible, sampled.reason
    assert exact.duration - 1e-9 <= sampled.duration <= exact.duration + 2 * h + 1e-9
    check_plan_by_ode(sampled)


def _band_residuals(plan, E, nonlinear=False):
    segs = [s.as_dict() for s in plan.segments]
    swing_at_td = abs(plan.stage.end.z) / plan.rig.omega
    out = []
    for f in np.linspace(1 - E, 1 + E, 9):
        L = plan.rig.length * f
        y = verify.final_state(segs, L, speed=plan.state.speed, nonlinear=nonlinear)
        out.append(math.hypot(y[2], y[3] / math.sqrt(plan.rig.gravity / L)) / swing_at_td)
    return np.array(out)


@pytest.mark.parametrize("family,n", [("steps", 10), ("poly", 10)])
def test_robust_plan_bounds_the_residual_over_the_length_band(family, n):
    E = 0.1
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), family, n, robust=E)
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)                       # still exact at the nominal length
    assert np.all(_band_residuals(plan, E) <= 0.05 + 1e-6)
    nominal = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 4)
    assert _band_residuals(nominal, E).max() > 0.05  # the nominal plan does not meet the band
    assert plan.duration > nominal.duration


def test_robust_plan_with_the_nonlinear_plant():
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 10, robust=0.1)
    assert np.all(_band_residuals(plan, 0.1, nonlinear=True) <= 0.06)


@pytest.mark.parametrize("bad", [-0.1, 0.5, float("nan")])
def test_bad_robust_tolerance(bad):
    with pytest.raises(ValueError, match="robust tolerance"):
        plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 10, robust=bad)


def test_time_optimal_refuses_a_given_shaping_time():
    with pytest.raises(ValueError, match="shaping time"):
        plan_stop(Rig(0.5, 0.9), EStopState(0.27), "time-optimal", shaping_time=1.0)

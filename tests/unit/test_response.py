"""The closed-form response and the extremum search: the fast paths agree with the general ones and the ODE."""
import numpy as np
import pytest

from cranebrake import extrema, verify
from cranebrake.response import PiecewiseInput, PlantState

from oracle import response as oracle_response


def random_input(rng, segments, order):
    breaks = np.concatenate(([0.0], np.cumsum(rng.uniform(0.01, 1.0, segments))))
    start = PlantState(rng.normal(), rng.normal(), complex(*rng.normal(size=2)))
    return PiecewiseInput(breaks, rng.normal(size=(segments, order)), rng.uniform(0.5, 10.0),
                          rng.uniform(0.1, 20.0), start)


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_one_time_in_plain_floats_equals_the_array_path(order):
    rng = np.random.default_rng(order)
    for _ in range(30):
        r = random_input(rng, int(rng.integers(1, 6)), order)
        times = rng.uniform(-0.5, r.breaks[-1] + 1.0, 15)
        many = r.at(times)
        for i, t in enumerate(times):
            one = r.at(float(t))
            for field in ("acceleration", "velocity", "position", "theta", "dtheta", "payload_position"):
                a, b = getattr(many, field)[i], getattr(one, field)
                assert isinstance(b, float)
                assert abs(a - b) <= 1e-12 * (1.0 + abs(a)), (field, t)


@pytest.mark.parametrize("order", [1, 3])
def test_break_states_segment_by_segment_equal_the_cumulative_sums(order, monkeypatch):
    rng = np.random.default_rng(10 + order)
    for _ in range(20):
        few = random_input(rng, 12, order)  # (the C core, segment by segment; the frozen oracle's cumulative sums)
        monkeypatch.setattr(oracle_response, "FEW_SEGMENTS", 0)
        many = oracle_response.PiecewiseInput(few.breaks, few.coefficients, few.omega, few.length, few.initial)
        monkeypatch.undo()
        for name in ("u_at_breaks", "v_at_breaks", "z_at_breaks"):
            a, b = getattr(few, name), getattr(many, name)
            assert np.max(np.abs(a - b)) <= 1e-11 * (1.0 + np.max(np.abs(a))), name


def test_polynomial_roots_match_eigenvalue_roots():
    rng = np.random.default_rng(7)
    for degree in range(1, 7):
        for _ in range(300):
            roots = np.sort(rng.uniform(-1.0, 3.0, degree))
            if degree > 1 and np.min(np.diff(roots)) < 1e-3:
                continue  # nearly double roots are ill-conditioned for any method
            c = (np.poly(roots) * rng.normal())[::-1].tolist()
            found = extrema.roots_inside(c, 2.0)
            expected = roots[(roots > 0.0) & (roots < 2.0)]
            assert len(found) == len(expected)
            assert np.allclose(sorted(found), expected, atol=1e-9)


def test_payload_maximum_matches_a_fine_ode_grid_for_a_payload_coming_to_rest():
    """The shaped stop ends with x_p' → 0 at a multiple root: the peak search must stop quickly and exactly."""
    from cranebrake import EStopState, Rig, plan_stop
    rig = Rig(2.79315704389086, 0.32396313319921205)
    plan = plan_stop(rig, EStopState(0.8007183430939896), "steps", 3, shaping_time=1.3 * rig.period)
    x, _ = extrema.max_position(plan.response, rig.period, "payload")
    traj = verify.simulate([s.as_dict() for s in plan.segments], rig.length, speed=0.8007183430939896,
                           t_end=plan.duration, dt=1e-4)
    assert abs(traj.x_payload.max() - x) <= 1e-8
    assert traj.x_payload.max() <= x + 1e-12

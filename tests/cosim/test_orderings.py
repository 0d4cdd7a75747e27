"""The same stop under every master: 3 orderings x 4 step patterns x 3 e-stop times, on the built FMUs
through our one master loop (`CosimSession.run` with `order=` and `steps=`).

Default rig (L 0.5 m, v 0.27 m/s, a_max 0.9 m/s²), steps N = 4, linear plant (the plant FMU is the
exact zero-order-hold solution, independent of the planner's closed form). Patterns: 1 ms, 10 ms,
random 0.5-5 ms (seeded), 1 ms switching to 2 ms at the e-stop. E-stop: t = 0, on a communication
point near 0.5 s, 37 % of a step after it. What each pattern must give (issue 11):

- fixed steps (and the 1 ms -> 2 ms switch: the plan is made on the 2 ms step at the e-stop):
  residual swing <= 1e-6 rad, |trolley speed| <= 1e-6 m/s, payload excursion <= X (both from the trolley
  at the plan start, which is one step late, plan_start_delay = h, in a Jacobi master and plant-first
  at t = 0);
- random steps: residual <= 2 % of the swing at t_d, |speed| <= 1e-4 m/s (the planner tracks the
  plan's speed from the measured v_trolley).
"""
import numpy as np
import pytest

from cranebrake_fmi.cosim import CosimSession, Scenario, predicted_stop_time
from cranebrake_fmi.orderings import ORDERINGS, step_pattern, swing_at_braking_end

PATTERNS = {"1ms": ("fixed", 1e-3), "10ms": ("fixed", 1e-2), "random": ("random", 1e-3),
            "1ms-then-2ms": ("switch", 1e-3)}
WHEN = ("t0", "on-grid", "between")
NEAR = 0.5   # s: the e-stop of the on-grid / between cases is near here
CASES = [(p, w, o) for p in PATTERNS for w in WHEN for o in ORDERINGS]


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


def scenario_and_steps(pattern_id: str, when: str):
    pattern, h = PATTERNS[pattern_id]
    horizon = NEAR + predicted_stop_time(Scenario(step=2 * h)) + 1.5
    first = step_pattern(pattern, horizon, h, NEAR, seed=3)
    grid = np.concatenate(([0.0], np.cumsum(first)))
    k = int(np.searchsorted(grid, NEAR))
    t_e = {"t0": 0.0, "on-grid": float(grid[k]), "between": float(grid[k] + 0.37 * first[k])}[when]
    return Scenario(step=h, estop_time=t_e), step_pattern(pattern, horizon, h, t_e, seed=3)


@pytest.mark.parametrize("pattern,when,ordering", CASES, ids=["-".join(c) for c in CASES])
def test_the_same_stop_under_every_master(session, pattern, when, ordering):
    scenario, steps = scenario_and_steps(pattern, when)
    r = session.run(scenario, order=ordering, steps=steps)
    m = r.metrics()
    assert (m["shaper_active"], m["fallback"], m["plan_feasible"]) == ("proposed-steps-4", False, True)
    assert not r.braking[-1] and m["peak_acceleration"] <= scenario.a_max
    h_estop = steps[min(r.estop_index, len(steps) - 1)]
    if PATTERNS[pattern][0] == "random":
        assert m["residual_swing_amplitude"] <= 0.02 * swing_at_braking_end(scenario), m
        assert abs(m["final_trolley_velocity"]) <= 1e-4, m
    else:
        assert m["residual_swing_amplitude"] <= 1e-6, m
        assert abs(m["final_trolley_velocity"]) <= 1e-6, m
        assert m["payload_max_excursion"] <= m["safety_limit"] + 1e-9 and not m["excursion_above_limit"], m
        late = ordering == "jacobi" or (ordering == "plant-first" and when == "t0")
        assert m["plan_start_delay"] == pytest.approx(h_estop if late else 0.0, abs=1e-12), m


def test_random_steps_really_vary_and_switching_really_switches():
    _, steps = scenario_and_steps("random", "on-grid")
    assert min(steps) >= 5e-4 and max(steps) <= 5e-3 and np.std(steps) > 1e-3
    scenario, steps = scenario_and_steps("1ms-then-2ms", "between")
    grid = np.concatenate(([0.0], np.cumsum(steps)))
    k = int(np.searchsorted(grid, scenario.estop_time - 1e-12))
    assert set(steps[:k]) == {1e-3} and set(steps[k:]) == {2e-3}
    assert grid[k - 1] < scenario.estop_time < grid[k]   # between two points: latched at the next one


def test_until_rest_ends_at_the_point_the_planner_reports_rest(session):
    scenario, steps = scenario_and_steps("1ms", "on-grid")
    times: list = []
    r = session.run(scenario, steps=steps, until_rest=True, step_times=times)
    assert r.braking[r.estop_index:-1].all() and not r.braking[-1]
    assert len(times) == len(r.t) < len(steps) + 1
    assert abs(r.v_trolley[-1]) <= 1e-6 and r.t[-1] - scenario.estop_time == pytest.approx(r.predicted_stop_time,
                                                                                          abs=1.5e-3)


def test_an_unknown_order_is_named(session):
    with pytest.raises(ValueError, match="'gauss'"):
        session.run(Scenario(), order="gauss")

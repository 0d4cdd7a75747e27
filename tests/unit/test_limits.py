"""Issue 12: the speed limit in both stages, the rear limit, the reversal reported.

- The braking of least payload excursion under |u'| ≤ v_max, |u''| ≤ a_max (limited_braking.py) is
  checked against an independent LP over a fine grid of piecewise-constant inputs.
- Plans under v_max and a rear limit R, every family, are verified by the ODE (conftest.check_plan_by_ode
  checks |u'| ≤ v_max, u ≥ -R, x_p ≥ -R on a 0.1 ms grid); infeasible ones carry a reason.
- Without limits (or with limits that do not bind) the plan is the paper's, bit for bit.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.optimize import linprog

from cranebrake import EStopState, Rig, extrema, families, optimal, plan_stop
from cranebrake.cli import main
from cranebrake.braking import lowest_position
from cranebrake.response import PiecewiseInput, PlantState

from helpers import check_plan_by_ode


def least_excursion_lp(rig: Rig, speed: float, horizon: float, steps: int = 240, points: int = 960):
    """min over piecewise-constant u'' (`steps` equal steps on [0, horizon]) of max x_p on a grid of
    `points`, with |u''| ≤ a_max, |u'| ≤ v_max at every step end (u' is piecewise linear, so exactly) and
    u, x_p ≥ -R on the grid: an independent check. Returns (the LP's grid maximum, the LP's input as a PiecewiseInput)."""
    w, L = rig.omega, rig.length
    breaks = np.linspace(0.0, horizon, steps + 1)
    t = np.linspace(0.0, horizon, points + 1)
    free = PiecewiseInput(breaks, np.zeros((steps, 1)), w, L, PlantState(0.0, speed, 0j)).at(t)
    G, U = np.empty((len(t), steps)), np.empty((len(t), steps))
    for k in range(steps):
        column = np.zeros((steps, 1))
        column[k] = 1.0
        unit = PiecewiseInput(breaks, column, w, L).at(t)
        G[:, k], U[:, k] = unit.payload_position, unit.position
    dt = horizon / steps
    V = np.tril(np.ones((steps, steps))) * dt  # u' at step ends = speed + V @ levels
    rows = [np.hstack((G, -np.ones((len(t), 1))))]
    rhs = [-free.payload_position]
    if rig.v_max is not None:
        rows += [np.hstack((V, np.zeros((steps, 1)))), np.hstack((-V, np.zeros((steps, 1))))]
        rhs += [np.full(steps, rig.v_max - speed), np.full(steps, rig.v_max + speed)]
    if rig.rear_limit is not None:  # -x_p <= R and -u <= R on the grid
        rows += [np.hstack((-G, np.zeros((len(t), 1)))), np.hstack((-U, np.zeros((len(t), 1))))]
        rhs += [rig.rear_limit + free.payload_position, rig.rear_limit + free.position]
    cost = np.zeros(steps + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=np.vstack(rows), b_ub=np.concatenate(rhs),
                  bounds=[(-rig.a_max, rig.a_max)] * steps + [(None, None)], method="highs")
    assert res.status == 0, res.message
    levels = np.clip(res.x[:steps], -rig.a_max, rig.a_max)
    optimum = PiecewiseInput(breaks, levels[:, None], w, L, PlantState(0.0, speed, 0j))
    return float(res.x[-1]), optimum


@pytest.mark.parametrize("length,speed,v_max", [(1.0, 0.27, 0.27), (2.0, 0.27, 0.27), (10.0, 0.27, 0.27),
                                                (10.0, 0.5, 0.5), (20.0, 1.0, 1.0)])
def test_speed_limited_braking_is_least_excursion(length, speed, v_max):
    """The braking stage's X equals the LP's least payload excursion (to the LP's discretisation), and the
    LP never finds a smaller one than X (the proof in docs/limits.md)."""
    rig = Rig(length, 0.9, v_max=v_max)
    plan = plan_stop(rig, EStopState(speed), "steps", 4, shaping_time=rig.period)
    X = plan.safety_limit
    lp, optimum = least_excursion_lp(rig, speed, horizon=plan.stage.duration + 0.5 * rig.period)
    assert plan.stage.levels, "the speed limit binds in the braking stage here"
    assert extrema.peak_speed(optimum)[0] <= v_max * (1 + 1e-9)
    true_lp = extrema.max_position(optimum, rig.period, "payload")[0]  # the LP input's exact excursion
    assert true_lp >= X - 1e-12, (true_lp, X)   # nothing admissible does better than X
    assert lp <= X * (1 + 2e-3), (lp, X)        # and the LP gets there (to its discretisation)


@pytest.mark.parametrize("length,speed,rear", [(10.0, 0.27, 0.1), (2.0, 0.27, 0.0), (5.0, 0.27, 0.1)])
def test_rear_limited_braking_is_least_excursion_to_the_lp_grid(length, speed, rear):
    """The arrested braking (docs/limits.md, not proven least) against the same LP with the rear rows on its
    grid: the LP finds no smaller excursion than X beyond its discretisation (measured: relative gap of the
    grid optimum -1.9e-6 .. +3.5e-5; the LP input's exact excursion is above X at all three rigs, while it
    passes -R between grid points by up to 2.6e-6 m, so this is a check to the grid, not a proof)."""
    rig = Rig(length, 0.9, rear_limit=rear)
    plan = plan_stop(rig, EStopState(speed), "steps", 4, shaping_time=rig.period)
    X = plan.safety_limit
    assert plan.stage.levels, "the rear limit arrests the braking here"
    lp, optimum = least_excursion_lp(rig, speed, horizon=plan.stage.duration + 0.5 * rig.period)
    assert lp >= X * (1 - 1e-5), (lp, X)
    assert extrema.max_position(optimum, rig.period, "payload")[0] >= X - 1e-9
    assert lowest_position(optimum, rig.period) >= -rear - 1e-5   # the LP input holds R to its grid


def test_limits_that_do_not_bind_keep_the_paper_braking():
    """v_max and R that the paper's stop meets: the same braking stage bit for bit, the same plan to
    rounding (the LP has the extra rows; without limits the code path is the paper's, unchanged)."""
    state = EStopState(0.27)
    paper = plan_stop(Rig(0.5, 0.9), state, "steps", 4).summary()
    limited = plan_stop(Rig(0.5, 0.9, v_max=0.27, rear_limit=1.0), state, "steps", 4).summary()
    for key in ("alpha", "braking_time", "safety_limit"):
        assert paper[key] == limited[key], key
    for key in ("stop_time", "payload_max_excursion", "peak_reverse_speed", "trolley_min_position"):
        assert limited[key] == pytest.approx(paper[key], rel=1e-12, abs=1e-14), key
    # the shortest T is searched to ~1e-10 s, so the reverse speed is anchored to that precision
    assert paper["peak_reverse_speed"] == pytest.approx(0.2455230291890334, abs=1e-9)
    assert paper["v_max"] is None and paper["rear_limit"] is None


def test_speed_limit_binds_in_both_stages_and_is_reported():
    """Issue 12: `plan --length 1 --vmax 0.27` was infeasible for every family (the braking alone reached
    -0.273 m/s); now the braking holds -v_max and X grows by what that costs."""
    for family, n in (("steps", 4), ("poly", 5), ("time-optimal", 3)):
        plan = plan_stop(Rig(1.0, 0.9, v_max=0.27), EStopState(0.27), family, n)
        assert plan.feasible, plan.reason
        check_plan_by_ode(plan)
        assert plan.peak_reverse_speed <= 0.27 + 1e-12
        assert plan.safety_limit >= plan_stop(Rig(1.0, 0.9), EStopState(0.27), family, n).safety_limit


def test_speed_above_vmax_stays_infeasible_with_its_reason():
    plan = plan_stop(Rig(0.5, 0.9, v_max=0.2), EStopState(0.27), "steps", 4)
    assert not plan.feasible and "0.27 m/s at the e-stop already exceeds v_max" in plan.reason


@pytest.mark.parametrize("family,n,robust,cycle", [("steps", 4, 0.0, None), ("poly", 5, 0.0, None),
                                                   ("time-optimal", 3, 0.0, None), ("steps", 10, 0.05, None),
                                                   ("steps", 4, 0.0, 0.01)])
def test_rear_limit_holds_by_ode_in_every_family(family, n, robust, cycle):
    rig = Rig(10.0, 0.9, rear_limit=0.1)
    plan = plan_stop(rig, EStopState(0.27), family, n, robust=robust, cycle_time=cycle)
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)
    assert plan.stage.levels, "the rear limit binds in the braking stage here"
    free = plan_stop(Rig(10.0, 0.9), EStopState(0.27), family, n, robust=robust, cycle_time=cycle)
    assert free.trolley_min_position < -0.1 - 1e-3  # without the limit the trolley goes farther back


@pytest.mark.parametrize("family,n", [("steps", 4), ("poly", 4), ("time-optimal", 3)])
def test_speed_limit_with_a_cycle_time(family, n):
    plan = plan_stop(Rig(2.0, 0.9, v_max=0.27), EStopState(0.27), family, n, cycle_time=0.005)
    assert plan.feasible, plan.reason
    assert plan.stage.levels and all(b % 0.005 < 1e-9 or 0.005 - b % 0.005 < 1e-9 for b in plan.stage.breaks)
    check_plan_by_ode(plan)   # |u'| <= v_max on the 0.1 ms grid among the rest


@pytest.mark.parametrize("length,speed,limits,h", [(2.0, 0.27, dict(v_max=0.27), 0.001),
                                                   (0.5, 0.27, dict(v_max=0.3), 0.005),
                                                   (1.0, 0.27, dict(v_max=0.27), 0.01),
                                                   (2.0, 1.0, dict(v_max=1.0), 0.005),
                                                   (10.0, 0.27, dict(rear_limit=0.1), 0.005)])
def test_sampled_time_optimal_under_the_limits(length, speed, limits, h):
    """The sampled time-optimal stop under v_max (or a rear limit) follows the continuous optimum (the exact
    arcs with holds at v_max, else the fine-step LP optimum) on the cycle grid (optimal._sampled_near):
    feasible, verified by the ODE (|u'| <= v_max, u and x_p >= -R on a 0.1 ms grid), and no more than a few
    cycles longer than the continuous stop, nor more than one cycle shorter."""
    rig = Rig(length, 0.9, **limits)
    sampled = plan_stop(rig, EStopState(speed), "time-optimal", cycle_time=h)
    assert sampled.feasible, sampled.reason
    check_plan_by_ode(sampled)
    if rig.v_max is not None:
        assert sampled.peak_speed <= rig.v_max * (1 + 1e-12)
    continuous = plan_stop(rig, EStopState(speed), "time-optimal")
    assert continuous.duration - h - 1e-9 <= sampled.duration <= continuous.duration + 4 * h + 1e-9


@pytest.mark.parametrize("length,speed", [(2.0, 0.27), (5.0, 0.27)])
def test_time_optimal_holds_v_max_with_exact_switches(length, speed, monkeypatch):
    """Where v_max binds, the continuous time-optimal stage is the fine-step LP optimum's arcs (±a_max, holds
    at ±v_max; at L = 5 m one at each sign) with exact switches: verified by the ODE, at v_max, and shorter
    than the fine-step LP plan it starts from (by 35 and 4.6 ms, measured)."""
    rig = Rig(length, 0.9, v_max=speed)
    plan = plan_stop(rig, EStopState(speed), "time-optimal")
    assert plan.feasible and "holds at v_max" in plan.note
    check_plan_by_ode(plan)
    assert plan.peak_speed == pytest.approx(speed, abs=1e-12)
    # the Python stage (optimal._python_stage, over the same core solves) without the holds: the core's stage
    # (cb_optimal.c) calls its solves directly
    monkeypatch.setitem(families.FAMILIES, "time-optimal", dataclasses.replace(
        families.FAMILIES["time-optimal"], solver=optimal._python_stage))
    monkeypatch.setattr(optimal, "_exact_with_holds", lambda problem, guess: None)
    fine = plan_stop(rig, EStopState(speed), "time-optimal")
    assert "fine-step LP optimum" in fine.note and plan.duration < fine.duration - 1e-3


def test_impossible_rear_limit_is_reported_with_a_reason():
    plan = plan_stop(Rig(0.5, 0.9, rear_limit=0.0), EStopState(0.27), "steps", 4, max_shaping_time=2.0)
    assert not plan.feasible
    assert "R = 0 m behind the e-stop point" in plan.reason
    assert plan.summary()["reason"] == plan.reason


def test_cli_reports_the_reversal(capsys):
    assert main(["plan", "--length", "2", "--speed", "0.27", "--a-max", "0.9"]) == 0
    assert "trolley reverses to 0.48 m/s, ends 0.49 m behind the e-stop point" in capsys.readouterr().out
    assert main(["plan", "--length", "10", "--speed", "0.27", "--a-max", "0.9", "--rear-limit", "0.1",
                 "--v-max", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] and out["rear_limit"] == 0.1
    assert out["trolley_min_position"] >= -0.1 - 1e-10 and out["payload_min_position"] >= -0.1 - 1e-10
    assert 0.0 < out["peak_reverse_speed"] <= 0.5
    assert main(["compare", "--length", "2", "--speed", "0.27", "--a-max", "0.9", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert all({"peak_reverse_speed", "trolley_min_position", "payload_min_position"} <= set(r) for r in rows)
    assert main(["plan", "--length", "2", "--speed", "0.27", "--a-max", "0.9", "--rear-limit", "-0.1"]) == 2
    assert "rear limit" in capsys.readouterr().err


def test_sweep_key_rear_limit_library_only():
    from cranebrake_fmi.sweep import expand, parse_config, run_scenario
    fixed, axes = parse_config({"scenario": {"length": 10.0, "speed": 0.27}, "sweep": {"rear_limit": [0, 0.1]}})
    rows = [run_scenario(values, library_only=True) for values in expand(fixed, axes)]
    assert [r["rear_limit"] for r in rows] == [0.0, 0.1]
    for r in rows:
        assert r["status"] == "ok", r["error"]
        assert r["trolley_min_position"] >= -r["rear_limit"] - 1e-10
        assert r["payload_min_position"] >= -r["rear_limit"] - 1e-10


def test_rear_limit_with_no_braking_stage():
    """Regression (found by the property tests): with the payload already moving back at the e-stop the
    braking stage is empty (t_d = 0), and the rear-limit check of the braking must not fail on it."""
    rig = Rig(6.980784229539644, 1.3717508858684737, v_max=0.5735887913776785, rear_limit=0.7694006873453482)
    state = EStopState(0.3333333333333333, -0.0497636842326594, 0.050929656349818685)
    plan = plan_stop(rig, state, "steps", 4, shaping_time=5.037601658569464)
    assert plan.summary()["braking_time"] == 0.0
    if plan.feasible:
        check_plan_by_ode(plan)
    else:
        assert plan.reason


def _count_solves(monkeypatch):
    """Count the shaping LP solves (ShapingProblem.solve) from here on: the work a plan does."""
    from cranebrake import feasibility
    solves = []
    original = feasibility.ShapingProblem.solve
    monkeypatch.setattr(feasibility.ShapingProblem, "solve", lambda self, *a, **k: solves.append(1) or
                        original(self, *a, **k))
    return solves


def test_impossible_rear_limit_ends_the_fallback_chain_at_once(monkeypatch):
    """Issue 12: L = 1 m, R = 0.1 m, 10 ms cycle took the planner FMU minutes (every family's shortest-T
    search up to 20 periods). The LP dual certificate proves no shaped stop exists, so no family is searched
    (zero shaping LP solves), and the controller runs full deceleration, saying why and what it does to R."""
    from cranebrake.controller import EStopController, Measurement
    solves = _count_solves(monkeypatch)
    messages = []
    ctl = EStopController(Rig(1.0, 0.9, rear_limit=0.1), "steps", 4, cycle_time=0.01,
                          log=lambda level, msg: messages.append((level, msg)))
    ctl.command(0.0, Measurement(True, 0.0, 0.27, 0.0, 0.0))
    assert (ctl.plan.name, ctl.feasible, ctl.fallback, ctl.running) == ("torb", False, True, None)
    assert solves == []
    text = " ".join(msg for _, msg in messages)
    assert "proposed-steps-4 infeasible, no family searched" in text and "LP dual certificate" in text
    assert "no shaped stop exists: full deceleration until the trolley stands" in text
    assert "within the rear limit R = 0.1 m" in text   # what full deceleration does to R (it holds it here)
    torb = ctl.plan
    assert min(torb.trolley_min_position, torb.payload_min_position) >= -0.1
    assert ctl.safety_limit == plan_stop(Rig(1.0, 0.9, rear_limit=0.1), EStopState(0.27), "steps", 4,
                                         cycle_time=0.01, max_shaping_time=0.5).safety_limit


@pytest.mark.parametrize("in_core", [True, False])
def test_the_fallback_families_share_a_budget_of_shaping_times(monkeypatch, in_core):
    """Without a proof, the fallback families together try at most FALLBACK_TRIALS shaping times, then the
    chain stops with that reason (here the budget is cut to 0: steps-5, which would succeed, runs out at its
    first shaping time); in the core's chain (cb_plan_with_fallback, its budget the controller's) and in the
    Python chain (where the core hands a chain back), whose budget counts here."""
    from cranebrake import controller
    monkeypatch.setattr(controller, "FALLBACK_TRIALS", 0)
    if not in_core:
        monkeypatch.setattr(controller, "time_optimal_in_core", lambda: False)
    tried = []
    count = controller._TrialBudget.__call__
    monkeypatch.setattr(controller._TrialBudget, "__call__", lambda self, *a: tried.append(1) or count(self, *a))
    messages = []
    ctl = controller.EStopController(Rig(1.2, 0.5), "poly", 3, cycle_time=0.01,
                                     log=lambda level, msg: messages.append((level, msg)))
    ctl.command(0.0, controller.Measurement(True, 0.0, 0.5, 0.0, 0.0))
    assert (ctl.plan.name, ctl.feasible, ctl.running) == ("torb", False, None)
    assert len(tried) == (0 if in_core else 1)   # the first shaping time past the budget ends the chain
    assert any("the fallback families tried 0 shaping times without meeting the limits; stopped at proposed-steps-5" in msg for _, msg in messages)


@pytest.mark.parametrize("length,rear,speed,family", [(10.0, 0.1, 0.27, "steps"), (5.0, 0.1, 0.27, "time-optimal"),
                                                      (2.0, 0.0, 0.27, "time-optimal"), (0.5, 1.0, 0.27, "steps")])
def test_the_certificate_never_rules_out_a_stop_that_exists(length, rear, speed, family):
    """Soundness at rigs where a family does meet the rear limit (docs/results.md): no proof claimed."""
    from cranebrake.plan import shaped_stop_impossible
    rig = Rig(length, 0.9, rear_limit=rear)
    plan = plan_stop(rig, EStopState(speed), family, 4)
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)
    assert shaped_stop_impossible(rig, EStopState(speed), None, 20 * rig.period, "x") is None


def test_certificate_rows_are_the_closed_form_response():
    """The certificate's LP rows (cell integrals of the kernels) reproduce u, x_p and u' of a random
    piecewise-constant input from a swinging start, as the closed-form response gives them."""
    from cranebrake.impossible_stop import _rows
    rig = Rig(1.0, 0.9, rear_limit=0.1, v_max=0.5)
    start = PlantState(0.02, -0.1, complex(0.3, -0.2))
    edges = np.linspace(0.0, 3.0, 31)
    s = edges[1:]
    q = np.random.default_rng(1).uniform(-0.9, 0.9, 30)
    G, c, _ = _rows(rig, start, 0.2, edges, s)
    r = PiecewiseInput(edges, q[:, None], rig.omega, rig.length, start).at(s)
    n = len(s)
    np.testing.assert_allclose(G[:n] @ q, r.position - (0.2 - c[:n]), atol=1e-12)   # c = X - u_free
    np.testing.assert_allclose(G[n:2 * n] @ q, r.payload_position - (0.2 - c[n:2 * n]), atol=1e-12)
    np.testing.assert_allclose(-G[2 * n:3 * n] @ q, r.position - (c[2 * n:3 * n] - 0.1), atol=1e-12)
    np.testing.assert_allclose(G[4 * n:5 * n] @ q, r.velocity - start.v, atol=1e-12)


def test_the_certificate_is_sound_on_random_limited_stops():
    """Property: whenever a family finds a stop with shaping time T ≤ H (random rigs, v_max and rear limits
    of tests/unit/test_properties.py), the certificate over the horizon H claims no proof."""
    from hypothesis import given, settings

    from cranebrake.plan import shaped_stop_impossible
    from test_properties import DEFAULT, limited_stops

    checked = []

    @settings(DEFAULT, max_examples=40)
    @given(limited_stops())
    def sound(case):
        rig, state, family, n = case
        horizon = 3 * rig.period
        plan = plan_stop(rig, state, family, n, max_shaping_time=horizon)
        if plan.feasible and rig.rear_limit is not None:
            assert shaped_stop_impossible(rig, state, None, horizon, plan.name) is None, plan.summary()
            checked.append(plan.name)

    sound()
    assert len(checked) >= 3, checked   # the property was exercised, not skipped

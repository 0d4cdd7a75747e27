"""Issue 18: `plan` and `compare` answer promptly under impossible limits (search_budget.py).

At L = 2 m, v = 0.27 m/s, a_max = 0.9 m/s² the rear limit R = 0.1 m admits no stop (the time-optimal
search ran for more than 10 minutes); R = 0.5 m does (the same braking stage). Counts of shaping times
tried stand for the time (no wall-clock bound); the infeasibility is checked by an LP of its own.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import linprog

from cranebrake import EStopState, Rig, plan_stop, search_budget
from cranebrake.cli import main
from cranebrake.response import PiecewiseInput

from helpers import check_plan_by_ode

ISSUE = ["--length", "2", "--speed", "0.27", "--a-max", "0.9"]
PROOF = "proven by an LP dual certificate"


def least_violation_lp(rig: Rig, start, limit: float, horizon: float, per_period: int = 16):
    """min σ over piecewise-constant u'' (`per_period` equal steps per swing period on [0, horizon]) from
    `start` to rest at `horizon` (u' = θ = θ' = 0), with |u''| ≤ a_max and -R - σ ≤ u, x_p ≤ X + σ on a
    grid of the step ends: σ > 0 means no such input meets the limits. Independent of
    impossible_stop.py: unit responses from the closed form, its own grid and rows."""
    steps = int(np.ceil(per_period * horizon / rig.period))
    breaks = np.linspace(0.0, horizon, steps + 1)
    t = breaks[1:]
    w, L = rig.omega, rig.length
    free, free_end = (PiecewiseInput(breaks, np.zeros((steps, 1)), w, L, start).at(x) for x in (t, horizon))
    unit = [PiecewiseInput(breaks, np.eye(steps)[:, [k]], w, L).at(np.append(t, horizon)) for k in range(steps)]
    U = np.column_stack([u.position[:-1] for u in unit])
    P = np.column_stack([u.payload_position[:-1] for u in unit])
    E = np.array([[getattr(u, q)[-1] for u in unit] for q in ("velocity", "theta", "dtheta")])
    e = -np.array([free_end.velocity, free_end.theta, free_end.dtheta], float)
    one = -np.ones((len(t), 1))
    rows = [np.hstack((U, one)), np.hstack((P, one)), np.hstack((-U, one)), np.hstack((-P, one))]
    rhs = [limit - free.position, limit - free.payload_position,
           rig.rear_limit + free.position, rig.rear_limit + free.payload_position]
    res = linprog(np.eye(1, steps + 1, steps)[0], A_ub=np.vstack(rows), b_ub=np.concatenate(rhs),
                  A_eq=np.hstack((E, np.zeros((3, 1)))), b_eq=e,
                  bounds=[(-rig.a_max, rig.a_max)] * steps + [(None, None)], method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


def _counted(progress_calls):
    return lambda T: progress_calls.append(T)


def test_impossible_rear_limit_is_proven_after_proof_after_shaping_times():
    """The issue's rig: the time-optimal search stops at its PROOF_AFTER-th shaping time with the proof as
    reason; an independent piecewise-constant LP from the same braking stage agrees (σ > 0 at R = 0.1 m),
    and finds the limits met at R = 0.5 m, where the plan is feasible (ODE-checked)."""
    tried = []
    plan = plan_stop(Rig(2.0, 0.9, rear_limit=0.1), EStopState(0.27), "time-optimal", progress=_counted(tried))
    assert not plan.feasible and PROOF in plan.reason, plan.reason
    assert len(tried) == search_budget.PROOF_AFTER
    feasible = plan_stop(Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "time-optimal")
    assert feasible.feasible, feasible.reason
    check_plan_by_ode(feasible)
    assert (feasible.stage.end, feasible.safety_limit) == (plan.stage.end, plan.safety_limit)  # one braking
    horizon = 20 * plan.rig.period   # the proof's horizon (the default search bound)
    assert least_violation_lp(plan.rig, plan.stage.end, plan.safety_limit, horizon) > 0.1
    assert least_violation_lp(feasible.rig, plan.stage.end, plan.safety_limit, horizon) <= 0.0


def test_cli_plan_exits_1_with_the_proof(capsys):
    assert main(["plan", *ISSUE, "--family", "time-optimal", "--rear-limit", "0.1", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] is False and PROOF in out["reason"] and "R = 0.1 m" in out["reason"]
    assert out["safety_limit"] > 0 and out["stop_time"] is None


def test_cli_compare_answers_under_the_impossible_limit(capsys):
    """Every shaped method of `compare` is infeasible with the proof as reason; the baselines still answer."""
    assert main(["compare", *ISSUE, "--rear-limit", "0.1", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    shaped = [name for name in rows if name.startswith("proposed-") or name == "time-optimal"]
    assert len(shaped) == 7
    for name in shaped:
        assert rows[name]["feasible"] is False and PROOF in rows[name]["reason"], rows[name]
    assert rows["torb"]["feasible"]


@pytest.mark.parametrize("in_core", [True, False])
def test_a_feasible_plan_is_the_same_when_the_proof_runs_in_its_search(monkeypatch, in_core):
    """The proof, run at the first shaping time (PROOF_AFTER = 1) of a feasible search, claims nothing and
    changes nothing: the plan's JSON is the one of a search that never runs it; in the core's plan assembly
    (its proof in C: the Python one not called) and in the Python path."""
    from cranebrake import plan as plan_module
    if not in_core:
        monkeypatch.setattr(plan_module, "time_optimal_in_core", lambda: False)
    rig, state = Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27)
    proofs = []
    original = search_budget.no_shaped_stop
    monkeypatch.setattr(search_budget, "no_shaped_stop", lambda *a: proofs.append(1) or original(*a))
    monkeypatch.setattr(search_budget, "PROOF_AFTER", 10 ** 9)
    plain = plan_stop(rig, state, "time-optimal").summary()
    monkeypatch.setattr(search_budget, "PROOF_AFTER", 1)
    checked = plan_stop(rig, state, "time-optimal")
    assert proofs == ([] if in_core else [1]) and checked.feasible
    assert checked.summary() == plain


def test_a_spent_budget_says_so_and_claims_no_proof(monkeypatch):
    """poly-5 finds no stop at R = 0.5 m (its full scan tries 633 shaping times) and the proof does not
    hold (other families stop there): with the budget cut to 40 the answer says the budget ran out."""
    monkeypatch.setattr(search_budget, "SEARCH_TRIALS", 40)
    tried = []
    plan = plan_stop(Rig(2.0, 0.9, rear_limit=0.5), EStopState(0.27), "poly", 5, progress=_counted(tried))
    assert not plan.feasible and len(tried) == 41
    assert plan.reason.startswith("search budget exhausted: 40 shaping times tried"), plan.reason
    assert "the impossible-stop proof found no certificate" in plan.reason and "LP dual certificate" not in plan.reason
    assert plan.summary()["reason"] == plan.reason


@pytest.mark.parametrize("limits", [dict(v_max=0.3), dict()])
def test_the_budget_applies_under_a_limit_only(monkeypatch, limits):
    """A speed limit alone is a limit (budget, no proof: it applies with a rear limit); no limit, no budget."""
    monkeypatch.setattr(search_budget, "SEARCH_TRIALS", 0)
    plan = plan_stop(Rig(2.0, 0.9, **limits), EStopState(0.27), "steps", 4)
    if limits:
        assert not plan.feasible and plan.reason.startswith("search budget exhausted: 0 shaping times tried")
        assert "certificate" not in plan.reason
    else:
        assert plan.feasible, plan.reason

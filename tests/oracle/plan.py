"""Planner.calculate and its helpers (plan_stop, shaped_stop_impossible, plan_name, _limits_note).

Frozen oracle (tests/oracle/): cranebrake/plan.py before the plan assembly moved to the C core (cb_plan.c,
cb_planner.h); it returns the library's BrakingPlan, and its building blocks (the braking stage, the robust
band, the shaping problem and the time-optimal family) are the library's, each checked against its own oracle
by tests/unit/test_core_*.py. The search budget is the frozen search_budget.py (tests/oracle/search_budget.py)."""
from __future__ import annotations

import numpy as np

from cranebrake.braking import AppliedStage, apply_braking, broken_limit
from cranebrake.families import get_family, snap_to_grid
from cranebrake.feasibility import ShapingProblem, WarmStart
from cranebrake.impossible_stop import no_shaped_stop
from cranebrake.plan import BrakingPlan
from cranebrake.request import StopRequest
from cranebrake.response import PlantState
from cranebrake.rig import EStopState, Rig
from cranebrake.robust import robust_band
from cranebrake.schema import DEFAULT_MAX_PERIODS

from .search_budget import SearchBudget, SearchEnded


class Planner:
    """Plans emergency stops: `calculate(request)` → `BrakingPlan` (Ruckig's InputParameter → calculate →
    Trajectory). Each calculation gets fresh warm-start caches (feasibility.WarmStart): carried from one
    request to the next they would change plans in their last bits, so a plan depends on its request alone."""

    def calculate(self, request: StopRequest, progress=None, stage: AppliedStage | None = None) -> BrakingPlan:
        """Plan the stop of `request` (paper §2; method.md §2-6): the braking stage (eq. 11), then the shaping
        stage of its family with the shortest feasible shaping time (or the given one), on its cycle grid if
        it has one. `robust` = E > 0 also bounds the residual swing over cable lengths L(1 ± E) (robust.py).
        Under a speed or rear limit the search has a budget of shaping times and, with a rear limit, ends
        with the impossible-stop proof as reason when that holds (search_budget.py). `progress` is called
        with every shaping time tried (cancellation, a progress display). `stage`: the request's braking stage
        as applied (`apply_braking` of its state in the travel frame on its cycle), when the caller has it."""
        rig, state, fam = request.rig, request.state, get_family(request.family)
        n = request.inputs if fam.uses_inputs else 0
        E, h, T_given = request.robust, request.cycle_time, request.shaping_time
        t_max = rig.period * DEFAULT_MAX_PERIODS if request.max_shaping_time is None else request.max_shaping_time
        direction = state.travel_direction(rig.length)
        name = plan_name(fam.name, n, E)
        if state.is_at_rest():
            return BrakingPlan(name, rig, state, direction, [0.0], np.zeros((0, 1)), shaping_time=0.0,
                               stage=AppliedStage(0.0, 0.0, 0.0, PlantState(), PlantState(), 0.0), cycle_time=h)
        travel = state.in_travel_frame(direction)
        stage = apply_braking(rig, travel, h) if stage is None else stage
        speeding = broken_limit(rig, travel, stage)
        if speeding:  # no shaping can repair a limit the e-stop state or the forced braking already breaks
            braking = stage.command(rig.a_max)
            return BrakingPlan(name, rig, state, direction, *braking, stage=stage, feasible=False, reason=speeding,
                               cycle_time=h, shaping_time=None)
        band = robust_band(rig, travel, stage.duration_applied, stage.end, E, stage.breaks, stage.levels)
        problem = ShapingProblem(rig, stage.end, stage.safety_limit, fam, n, h, band, warm=WarmStart())
        limited = rig.rear_limit is not None or rig.v_max is not None
        search = SearchBudget(rig, stage.end, stage.safety_limit, t_max, progress) if limited else progress
        braking = stage.command(rig.a_max)
        try:
            if fam.solver is not None:
                if T_given is not None:
                    raise ValueError(f"the {fam.name} family chooses its own shaping time; got shaping time "
                                     f"{T_given!r}")
                shaping = fam.solver(problem, t_max, search)
            elif T_given is not None:
                T = snap_to_grid(T_given, fam.time_unit(n, h)) if h else T_given
                shaping = problem.solve(T)
            else:
                shaping = problem.shortest(t_max, search)
        except SearchEnded as ended:
            return BrakingPlan(name, rig, state, direction, *braking, stage=stage, feasible=False,
                               reason=ended.reason, cycle_time=h, shaping_time=None)
        if not shaping.feasible:
            proof = search.impossible() if limited and T_given is None else ""
            return BrakingPlan(name, rig, state, direction, *braking, stage=stage, feasible=False,
                               reason=proof or shaping.reason + _limits_note(rig), cycle_time=h, shaping_time=None)
        basis = shaping.basis
        C = basis.command(shaping.p)
        order = max(1, C.shape[1])
        head = np.zeros((len(braking[1]), order))
        if len(braking[1]):
            head[:, 0] = np.asarray(braking[1])[:, 0]
        breaks = np.concatenate((braking[0], stage.duration_applied + basis.breaks[1:]))
        inputs = fam.inputs_from(shaping.p, shaping.T) if fam.uses_inputs else [float(c) for c in C[:, 0]]
        return BrakingPlan(name, rig, state, direction, breaks, np.vstack((head, C)), stage=stage,
                           shaping_time=float(shaping.T), inputs=inputs, cycle_time=h, note=shaping.note,
                           robust=E)


def plan_stop(rig: Rig, state: EStopState, family: str = "steps", inputs: int = 4, *,
              shaping_time: float | None = None, max_shaping_time: float | None = None,
              cycle_time: float | None = None, robust: float = 0.0, progress=None) -> BrakingPlan:
    """`Planner().calculate` of the request (`rig` at the e-stop `state`, the options) with `progress`."""
    request = StopRequest.of(rig, state, family=family, inputs=inputs, shaping_time=shaping_time,
                             max_shaping_time=max_shaping_time, cycle_time=cycle_time, robust=robust)
    return Planner().calculate(request, progress)


def shaped_stop_impossible(rig: Rig, state: EStopState, cycle: float | None, horizon: float, name: str,
                           stage: AppliedStage | None = None):
    """For the e-stop `state`: when no shaped stop exists after the braking stage that plan_stop applies on
    `cycle` (the same for every family), the infeasible plan `name` with that braking (its X) and the
    proof (impossible_stop.py) as its reason; None when not proven, or when plan_stop refuses the e-stop
    itself (at rest, or a braking that already breaks a limit: its own answer is quick). `stage`: that
    braking (`apply_braking`), when the caller has it."""
    if state.is_at_rest():
        return None
    direction = state.travel_direction(rig.length)
    travel = state.in_travel_frame(direction)
    stage = apply_braking(rig, travel, cycle) if stage is None else stage
    if broken_limit(rig, travel, stage):
        return None
    why = no_shaped_stop(rig, stage.end, stage.safety_limit, horizon)
    if not why:
        return None
    return BrakingPlan(name, rig, state, direction, *stage.command(rig.a_max), stage=stage, feasible=False,
                       reason=why, cycle_time=cycle, shaping_time=None)


def plan_name(family: str, inputs: int, robust: float = 0.0) -> str:
    """The name `plan_stop` gives a plan: proposed-steps-4, proposed-poly-5-robust-0.1, time-optimal."""
    fam = get_family(family)
    return (f"proposed-{fam.name}-{inputs}" if fam.uses_inputs else fam.name) + (f"-robust-{robust:g}" if robust else "")


def _limits_note(rig: Rig) -> str:
    """The limits an infeasible shaping stage was held to, beyond a_max and X (for its reason)."""
    held = ([f"|u'| ≤ v_max = {rig.v_max:g} m/s"] if rig.v_max is not None else []) + \
        ([f"trolley and payload within R = {rig.rear_limit:g} m behind the e-stop point"]
         if rig.rear_limit is not None else [])
    return f" (with {' and '.join(held)})" if held else ""

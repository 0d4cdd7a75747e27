"""The fallback chain: fallback.py's variants and controller.py's _plan_with_fallback and _full_deceleration.

Frozen oracle (tests/oracle/): cranebrake/fallback.py and EStopController._plan_with_fallback / _full_deceleration
(with _TrialBudget) before the chain moved to the C core (cb_plan.c: cb_plan_with_fallback), as functions of the
controller's rig, family, N and robustness; the plans from the frozen Planner.calculate (tests/oracle/plan.py)."""
from __future__ import annotations

from dataclasses import dataclass, replace

from cranebrake.baselines import torb
from cranebrake.braking import REAR_TOL
from cranebrake.families import get_family
from cranebrake.request import StopRequest
from cranebrake.rig import EStopState, Rig
from cranebrake.schema import DEFAULT_MAX_PERIODS

from .plan import Planner, plan_name, shaped_stop_impossible


@dataclass(frozen=True)
class Variant:
    """The requested stop with another family (None: the requested one), N = `inputs` (None: the requested N,
    at least `min_inputs`) and robust tolerance `robust`."""

    family: str | None = None
    inputs: int | None = None
    min_inputs: int = 0
    robust: float = 0.0

    def of(self, request: StopRequest) -> StopRequest:
        family = self.family or request.family
        inputs = self.inputs if self.inputs is not None else max(request.inputs, self.min_inputs)
        own_time = get_family(family).solver is not None   # it chooses its own shaping time
        return replace(request, family=family, inputs=inputs, robust=self.robust,
                       shaping_time=None if own_time else request.shaping_time)


FALLBACK = (
    Variant(),                              # the same without robustness
    Variant("steps", min_inputs=5),         # more steps
    Variant("steps", inputs=8),
    Variant("poly", min_inputs=5),
    Variant("time-optimal", inputs=3),      # the shortest stop within X
)

FALLBACK_TRIALS = 640  # shaping times the fallback families may try together (one default scan: 20 periods × 32)


def variants(request: StopRequest) -> list[StopRequest]:
    """`request`, then its FALLBACK variants, each distinct request once."""
    return list(dict.fromkeys([request] + [variant.of(request) for variant in FALLBACK]))


class _OutOfTrials(Exception):
    """The fallback chain's budget of shaping times is spent."""


class _TrialBudget:
    def __init__(self, budget: int, check=None):
        self.left, self.check = budget, check

    def __call__(self, *_):
        if self.check:
            self.check()
        self.left -= 1
        if self.left < 0:
            raise _OutOfTrials


def plan_with_fallback(rig: Rig, family: str, inputs: int, robust: float, state: EStopState, cycle, stage, log,
                       check=None, planner=None):
    """(plan, requested family feasible, running (family, N) or None, the limit plan): the controller's
    _plan_with_fallback of a controller with this rig, family, N and robustness."""
    planner = Planner() if planner is None else planner
    limit_plan = None
    impossible = None if rig.rear_limit is None else shaped_stop_impossible(
        rig, state, cycle, rig.period * DEFAULT_MAX_PERIODS, plan_name(family, inputs, robust), stage)
    if impossible is not None:
        log("warning", f"{impossible.name} infeasible, no family searched: {impossible.reason}")
        return (*full_deceleration(rig, state, log, "no shaped stop exists"), impossible)
    wanted = StopRequest.of(rig, state, family=family, inputs=inputs, cycle_time=cycle, robust=robust)
    trials = _TrialBudget(FALLBACK_TRIALS, check)
    for request in variants(wanted):
        if check:
            check()
        requested = request == wanted
        try:
            plan = planner.calculate(request, progress=check if requested else trials, stage=stage)
        except _OutOfTrials:
            log("warning", f"the fallback families tried {FALLBACK_TRIALS} shaping times without meeting "
                f"the limits; stopped at {plan_name(request.family, request.inputs, request.robust)}")
            break
        if plan.safety_limit is not None:
            limit_plan = plan
        if plan.feasible:
            if not requested:
                log("warning", f"the requested {family} plan (N = {inputs}, robust {robust:g}) "
                    f"is infeasible here; fell back to {plan.name}")
            return plan, requested, (request.family, request.inputs), limit_plan
        log("warning", f"{plan.name} infeasible: {plan.reason}")
    return (*full_deceleration(rig, state, log, "no shaping family meets the limits"), limit_plan)


def full_deceleration(rig: Rig, state: EStopState, log, why: str):
    """The last resort, with what it does to the limits (it has no swing control)."""
    plan = torb(rig, state)
    rear = rig.rear_limit
    lowest, which = min((plan.trolley_min_position, "trolley"), (plan.payload_min_position, "payload"))
    held = "" if rear is None else (
        f"; it keeps trolley and payload within the rear limit R = {rear:g} m" if lowest >= -rear - REAR_TOL
        else f"; the {which} reaches {-lowest:.3g} m behind the e-stop point, beyond the rear limit "
             f"R = {rear:g} m")
    log("error", f"{why}: full deceleration until the trolley stands{held}")
    return plan, False, None

"""The shortest-T search's margin (feasibility.ShapingProblem.solve(margin=True), shortest_search.bisect): continuous where
the safety limit binds, its sign the feasibility verdict, and the T found the boundary to the search tolerance."""
import numpy as np
import pytest

from cranebrake.families import get_family
from cranebrake.feasibility import ACCEL_MARGIN, SHAPING_TIME_TOL, ShapingProblem
from cranebrake.braking import apply_braking
from cranebrake.plan import plan_stop
from cranebrake.rig import EStopState, Rig

from helpers import check_plan_by_ode

# (L, v, a_max, family, N): where the safety limit binds at the shortest T (benchmarks/plan_latency.py rig 451,
# the slowest steps-4 rig before the margin search), and where the acceleration limit binds (rig 3)
LIMIT_BINDS = (0.25761263563039966, 0.9917981970170826, 0.991519338492103, "steps", 4)
PEAK_BINDS = (2.6818134553250954, 0.9091658977063404, 0.4649524750136176, "poly", 5)


def problem_of(length, speed, a_max, family, n):
    rig = Rig(length, a_max)
    stage = apply_braking(rig, EStopState(speed), None)
    return rig, ShapingProblem(rig, stage.end, stage.safety_limit, get_family(family), n)


@pytest.mark.parametrize("case", [LIMIT_BINDS, PEAK_BINDS], ids=["safety-limit-binds", "peak-binds"])
def test_shortest_T_is_the_feasibility_boundary(case):
    rig, _ = problem_of(*case)
    plan = plan_stop(rig, EStopState(case[1]), case[3], case[4])
    assert plan.feasible
    check_plan_by_ode(plan)
    T = plan.shaping_time
    # a fresh problem each time (no warm start from the search): feasible at T, infeasible just below
    above = problem_of(*case)[1].solve(T)
    below = problem_of(*case)[1].solve(T - 1e3 * SHAPING_TIME_TOL)
    assert above.feasible and not below.feasible, (above.reason, below.reason)


def test_margin_is_continuous_where_the_plain_peak_jumps():
    """Where the safety limit binds, the smallest peak jumps at the boundary (no inputs below it; ~5 % under
    a_max above it), while the margin passes through a_eff: the root finder sees a continuous function."""
    rig, _ = problem_of(*LIMIT_BINDS)
    T = plan_stop(rig, EStopState(LIMIT_BINDS[1]), "steps", 4).shaping_time
    a_eff = rig.a_max * (1 - ACCEL_MARGIN)
    margins, peaks = {}, {}
    for dT in (-1e-4, -1e-6, 1e-6, 1e-4):
        margins[dT] = problem_of(*LIMIT_BINDS)[1].solve(T + dT, decide=True, margin=True)
        peaks[dT] = problem_of(*LIMIT_BINDS)[1].solve(T + dT)
    assert all(not margins[d].feasible and margins[d].margin > a_eff for d in (-1e-4, -1e-6))
    assert all(margins[d].feasible and margins[d].margin < a_eff for d in (1e-6, 1e-4))
    # continuous: the distance from a_eff shrinks with |dT| (about linearly)
    for sign in (-1, 1):
        near, far = abs(margins[sign * 1e-6].margin - a_eff), abs(margins[sign * 1e-4].margin - a_eff)
        assert near < 0.05 * far
    # the plain peak: infeasible (no inputs) below, and well under a_max just above
    assert not peaks[-1e-6].feasible and "safety limit" in peaks[-1e-6].reason
    assert peaks[1e-6].feasible and peaks[1e-6].peak < 0.97 * rig.a_max


@pytest.mark.parametrize("case", [LIMIT_BINDS, PEAK_BINDS], ids=["safety-limit-binds", "peak-binds"])
def test_margin_sign_is_the_verdict(case):
    """Over shaping times around the boundary, a margin trial is feasible exactly when its margin ≤ a_eff
    (within the exchange's tolerance) and agrees with the ordinary trial's verdict away from the boundary."""
    rig, _ = problem_of(*case)
    T = plan_stop(rig, EStopState(case[1]), case[3], case[4]).shaping_time
    a_eff = rig.a_max * (1 - ACCEL_MARGIN)
    for dT in np.concatenate((-np.logspace(-2, -6, 5), np.logspace(-6, -2, 5))):
        m = problem_of(*case)[1].solve(T + dT, decide=True, margin=True)
        plain = problem_of(*case)[1].solve(T + dT)
        assert m.feasible == plain.feasible == (dT > 0), (dT, m.reason, plain.reason)
        assert (m.margin <= a_eff * (1 + 1e-8)) == m.feasible

"""Property tests of the planner library with hypothesis: random rigs, every family, swinging states.

Every feasible plan from `cranebrake.plan_stop` is verified by the independent ODE
(`helpers.check_plan_by_ode`: residual swing ≤ 1e-8 rad, trolley stopped, X and a_max held on a
0.1 ms grid); every infeasible plan carries a reason; invalid input raises ValueError naming the value,
and nothing else ever escapes.

Runs and what they record (JSON in <records>/property-stats/<test>.json, rewritten after every example, so
a long run stopped early still leaves its count; also printed at the end with `pytest -s`):
- default run (`pytest`): derandomized (same examples every run), a few hundred examples in ~1-2 min;
- `make test-long` (`pytest -m long`): the `cranebrake-long` profile, 10^4 random examples per test,
  split over one process per core: with CRANEBRAKE_PROPERTY_SHARD=k/n a process runs its share
  ceil(10^4 / n) of every long test and records it as <test>.shard<k>of<n>.json; `property_stats.py`
  then sums the shards into <test>.json (`make test-long` does all of it).
The record holds the number of plans checked, feasible/infeasible counts, the worst residual swing
(ODE, rad) with the example that gave it, and the inputs that hit a known library bug (see the strict
regression tests at the end; such examples would be counted, not hidden). <records> is $CRANEBRAKE_RECORDS
(`make test-long`: build/), else a temporary folder (helpers.records_dir).
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings, target
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, plan_stop

from helpers import check_plan_by_ode, records_dir

RESIDUAL_TOL = 1e-8  # rad
STATS_DIR = Path(os.environ.get("CRANEBRAKE_PROPERTY_STATS", records_dir() / "property-stats"))

# No shrinking: one plan costs up to seconds, and the assertion message carries the reproducer.
_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
               phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target])
settings.register_profile("cranebrake-default", derandomize=True, database=None, **_COMMON)
SHARD, SHARDS = (int(x) for x in os.environ.get("CRANEBRAKE_PROPERTY_SHARD", "0/1").split("/"))
LONG_EXAMPLES = int(os.environ.get("CRANEBRAKE_LONG_EXAMPLES", 10_000))  # per test, over all shards
# no example database: shards run at once and must not replay each other's examples
settings.register_profile("cranebrake-long", max_examples=-(-LONG_EXAMPLES // SHARDS), database=None, **_COMMON)
DEFAULT = settings.get_profile("cranebrake-default")
LONG = settings.get_profile("cranebrake-long")

# Known library bugs by message (none open: the ones this suite found are fixed and kept as regression
# tests at the end of this file): a hit would be counted here instead of failing the run.
KNOWN_BUGS: dict[str, str] = {}
# ... and plans that the ODE shows violating a limit (the start of the check's message).
KNOWN_ODE_BUGS: dict[str, str] = {}


# ----------------------------------------------------------------------------------------- records
class Record:
    """Counts and the worst residual of one property test, written to STATS_DIR/<name>.json."""

    def __init__(self, name: str):
        shard = f".shard{SHARD}of{SHARDS}" if SHARDS > 1 and name.startswith("long-") else ""
        self.path = STATS_DIR / f"{name}{shard}.json"
        self.data = dict(test=name, plans=0, feasible=0, infeasible=0, worst_residual=0.0, worst_case=None,
                         known_bug_hits=[], started=time.strftime("%Y-%m-%d %H:%M:%S"), elapsed_s=0.0)
        self._t0 = time.monotonic()

    def add(self, case: dict, plan=None, residual: float | None = None, known_bug: str | None = None):
        d = self.data
        if known_bug:
            d["known_bug_hits"].append(dict(case, bug=known_bug))
        else:
            d["plans"] += 1
            d["feasible" if plan.feasible else "infeasible"] += 1
            if residual is not None and residual >= d["worst_residual"]:
                d["worst_residual"], d["worst_case"] = residual, case
        d["elapsed_s"] = round(time.monotonic() - self._t0, 1)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(d, indent=1))
        tmp.replace(self.path)

    def summary(self) -> str:
        d = self.data
        return (f"{d['test']}: {d['plans']} plans ({d['feasible']} feasible, {d['infeasible']} infeasible), "
                f"worst residual {d['worst_residual']:.3e} rad, known-bug hits {len(d['known_bug_hits'])}, "
                f"{d['elapsed_s']} s -> {self.path}")


_RECORDS: dict[str, Record] = {}


def record(name: str) -> Record:
    if name not in _RECORDS:
        _RECORDS[name] = Record(name)
    return _RECORDS[name]


@pytest.fixture(scope="module", autouse=True)
def _print_records():
    yield
    for r in _RECORDS.values():
        print("\n" + r.summary())


# -------------------------------------------------------------------------------------- strategies
@st.composite
def stops(draw):
    """(rig, state, family, N): L in [0.1, 20] m, |v| in [0.01, 4] m/s (either direction), a in
    [0.05, 3] m/s², and half the time a swinging payload (|θ| ≤ 0.05 rad, |θ'| ≤ 0.05 w)."""
    length = draw(st.floats(0.1, 20.0))
    speed = draw(st.floats(0.01, 4.0)) * draw(st.sampled_from([1, -1]))
    a_max = draw(st.floats(0.05, 3.0))
    family = draw(st.sampled_from(["steps", "poly"]))
    n = draw(st.integers(3, 6))
    rig = Rig(length, a_max)
    if draw(st.booleans()):
        state = EStopState(speed, draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05)) * rig.omega)
    else:
        state = EStopState(speed)
    return rig, state, family, n


@st.composite
def limited_stops(draw):
    """`stops` with a speed limit and a rear limit (issue 12), each present most of the time: v_max in
    [0.9, 3] |v| (below |v| a tenth of the time: infeasible with its reason), R in [0, 2] (v²/a + L/10)."""
    rig, state, family, n = draw(stops())
    v_max = draw(st.none() | st.floats(0.9, 3.0).map(lambda k: k * abs(state.speed)))
    scale = state.speed ** 2 / rig.a_max + 0.1 * rig.length
    rear = draw(st.none() | st.floats(0.0, 2.0).map(lambda k: k * scale))
    family = draw(st.sampled_from([family, "time-optimal"])) if draw(st.integers(0, 4)) == 0 else family
    return Rig(rig.length, rig.a_max, v_max=v_max, rear_limit=rear), state, family, n


def describe(rig, state, family, n, **kw) -> dict:
    return dict(length=rig.length, a_max=rig.a_max, v_max=rig.v_max, rear_limit=rig.rear_limit, speed=state.speed,
                angle=state.angle, rate=state.rate, family=family, inputs=n, **kw)


def check(name: str, rig, state, family, n, **kw):
    """Plan, then verify: feasible → ODE check (residual ≤ 1e-8 rad, limits); infeasible → a reason."""
    case = describe(rig, state, family, n, **kw)
    try:
        plan = plan_stop(rig, state, family, n, **kw)
    except ValueError as exc:  # valid input: a ValueError here is a library bug
        known = next((v for k, v in KNOWN_BUGS.items() if k in str(exc)), None)
        if known is None:
            raise AssertionError(f"valid input raised ValueError: {exc}; reproducer: {case}") from exc
        record(name).add(case, known_bug=known)
        assume(False)
    if not plan.feasible:
        assert isinstance(plan.reason, str) and plan.reason.strip(), case
        assert plan.summary()["reason"] == plan.reason
        record(name).add(case, plan)
        return plan
    assert plan.peak_acceleration <= rig.a_max * (1 + 1e-12), case
    try:
        _, final = check_plan_by_ode(plan, residual_tol=RESIDUAL_TOL, with_final=True)
    except AssertionError as exc:
        known = next((v for k, v in KNOWN_ODE_BUGS.items() if str(exc).startswith(k)), None)
        if known is None:
            raise AssertionError(f"ODE check failed: {exc}; reproducer: {case}") from exc
        record(name).add(dict(case, detail=" ".join(str(exc).splitlines()[:2])[:200]), known_bug=known)
        assume(False)
    residual = float(math.hypot(final[2], final[3] / rig.omega))
    record(name).add(case, plan, residual)
    target(residual / RESIDUAL_TOL, label="residual / tolerance")  # steer the search towards large residuals
    return plan


# ---------------------------------------------------------------------------- feasible plans by ODE
# The shortest-shaping-time search costs up to a few seconds per plan (poly: one LP per scanned T), so
# the default run bounds it to 3 swing periods and checks fewer of them; plans with a given shaping
# time (one solve) are cheap and cover the rest of the default run.

@settings(DEFAULT, max_examples=30)
@given(stops())
def test_shortest_plans_verified_by_ode(case):
    rig, state, family, n = case
    check("shortest", rig, state, family, n, max_shaping_time=3 * rig.period)


@settings(DEFAULT, max_examples=150)
@given(stops(), st.floats(0.2, 4.0))
def test_given_shaping_time_plans_verified_by_ode(case, periods):
    rig, state, family, n = case
    check("given", rig, state, family, n, shaping_time=periods * rig.period)


@settings(DEFAULT, max_examples=60)
@given(limited_stops())
def test_limited_shortest_plans_verified_by_ode(case):
    """Issue 12: random v_max and rear limits; feasible ⇒ both hold by ODE (check_plan_by_ode), else a reason."""
    rig, state, family, n = case
    check("limited-shortest", rig, state, family, n, max_shaping_time=3 * rig.period)


@settings(DEFAULT, max_examples=200)
@given(limited_stops().filter(lambda c: c[2] != "time-optimal"), st.floats(0.2, 4.0))
def test_limited_given_shaping_time_plans_verified_by_ode(case, periods):
    rig, state, family, n = case
    check("limited-given", rig, state, family, n, shaping_time=periods * rig.period)


@pytest.mark.long
@settings(LONG)
@given(stops())
def test_long_shortest_plans_verified_by_ode(case):
    rig, state, family, n = case
    check("long-shortest", rig, state, family, n, max_shaping_time=6 * rig.period)


@pytest.mark.long
@settings(LONG)
@given(stops(), st.floats(0.2, 6.0))
def test_long_given_shaping_time_plans_verified_by_ode(case, periods):
    rig, state, family, n = case
    check("long-given", rig, state, family, n, shaping_time=periods * rig.period)


# ------------------------------------------------------------------------------------ invalid input
NON_FINITE = [math.nan, math.inf, -math.inf]
NOT_A_NUMBER = ["abc", 1j, "", [1.0]]
# None is the default (no limit) of v_max and the times, so it is a fault only where a number is required.
optional_positive_faults = (st.sampled_from(NON_FINITE + NOT_A_NUMBER + [0.0, -0.0])
                            | st.floats(max_value=0.0, allow_nan=False))
positive_faults = optional_positive_faults | st.none()
finite_faults = st.sampled_from(NON_FINITE + NOT_A_NUMBER + [None])
angle_faults = finite_faults | st.floats(math.pi / 2, 1e6) | st.floats(-1e6, -math.pi / 2)
# inputs=None, a list as family and integers too large for a float are known bugs (TypeError,
# OverflowError instead of ValueError): fixed, see the regression tests below.
inputs_faults = (st.integers(-10**6, 2) | st.sampled_from(NON_FINITE + [True, False, "four", 3.5, 2.0])
                 | st.floats(3.0, 1e6).filter(lambda x: not x.is_integer()))
family_faults = st.sampled_from([None, 3, "", "Steps", "zv", "steps "]) | st.text(max_size=8).filter(
    lambda s: s not in ("steps", "poly", "time-optimal"))

FAULTS = {
    "length": positive_faults, "a_max": positive_faults, "gravity": positive_faults,
    "v_max": optional_positive_faults,
    "rear_limit": st.sampled_from(NON_FINITE + NOT_A_NUMBER) | st.floats(max_value=-1e-300, min_value=-1e300),
    "speed": finite_faults, "angle": angle_faults, "rate": finite_faults,
    "family": family_faults, "inputs": inputs_faults,
    "cycle_time": optional_positive_faults, "shaping_time": optional_positive_faults,
    "max_shaping_time": optional_positive_faults,
}


def names_value(message: str, value) -> bool:
    """The message shows the value: repr/str of it, or of it as a float (e.g. 2 -> '2' or '2.0')."""
    shown = {repr(value), str(value)}
    try:
        shown |= {repr(float(value)), str(float(value))}
    except (TypeError, ValueError):
        pass
    return any(s and s in message for s in shown) or (value == "" and "''" in message)


@settings(DEFAULT, max_examples=300)
@given(st.sampled_from(sorted(FAULTS)).flatmap(lambda k: st.tuples(st.just(k), FAULTS[k])))
def test_invalid_input_raises_value_error_naming_the_value(fault):
    """One argument invalid, the others valid: ValueError naming the value, nothing else."""
    name, bad = fault
    rig_kw = dict(length=0.5, a_max=0.9, gravity=9.81, v_max=None, rear_limit=None)
    state_kw = dict(speed=0.27, angle=0.0, rate=0.0)
    plan_kw = dict(family="steps", inputs=4)
    for kw in (rig_kw, state_kw, plan_kw):
        if name in kw:
            kw[name] = bad
    if name in ("cycle_time", "shaping_time", "max_shaping_time"):
        plan_kw[name] = bad
    with pytest.raises(ValueError) as exc:
        plan_stop(Rig(**rig_kw), EStopState(**state_kw), plan_kw.pop("family"), plan_kw.pop("inputs"), **plan_kw)
    assert names_value(str(exc.value), bad), (name, bad, str(exc.value))


# ------------------------------------------------------------------- known library bugs (reported)
def test_fixed_bug_shortest_search_bracket():
    """Was: feasibility._bisect called brentq on a bracket without a sign change."""
    # also Rig(19.217745835101276, 2.2391061534597387),
    #      EStopState(0.3289938701948063, -0.022940011899897583, 0.0205057508447063), "steps", 6
    plan = plan_stop(Rig(0.99999, 0.99999), EStopState(2.00001), "steps", 6)
    assert plan.feasible or plan.reason


def test_fixed_bug_trolley_passes_x():
    """Was: a 'feasible' plan whose trolley passed X (ODE max u = 2.5772e-05 m > X = 2.5e-05 m): the trolley
    maximum is now exact (roots of u' per segment)."""
    # found by test_long_given_shaping_time_plans_verified_by_ode after 703 plans
    plan = plan_stop(Rig(1.0, 2.0), EStopState(0.01, 0.0, 0.08770576223655874), "poly", 4,
                     shaping_time=3.4047620403696723)
    assert plan.feasible
    check_plan_by_ode(plan, residual_tol=RESIDUAL_TOL)


@pytest.mark.parametrize("family,inputs", [("steps", None), (["steps"], 4), ("steps", 10**400)],
                         ids=["inputs-None", "family-list", "inputs-huge-int"])
def test_fixed_bug_non_value_errors(family, inputs):
    """Was: TypeError / OverflowError instead of ValueError."""
    with pytest.raises(ValueError):
        plan_stop(Rig(0.5, 0.9), EStopState(0.27), family, inputs)


@pytest.mark.parametrize("speed,rate", [(1e200, 0.0), (0.27, 1e300)], ids=["speed-1e200", "rate-1e300"])
def test_fixed_bug_huge_finite_state(speed, rate):
    """Was: scipy/numpy errors that did not name the value; now the state's physical range is checked."""
    try:
        plan = plan_stop(Rig(0.5, 0.9), EStopState(speed, 0.0, rate), "steps", 4)
    except ValueError as exc:
        assert names_value(str(exc), speed if speed != 0.27 else rate), str(exc)
    else:
        assert plan.feasible or plan.reason

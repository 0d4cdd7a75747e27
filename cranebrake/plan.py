"""The braking plan: computed once from a `StopRequest`, then queried (Ruckig-style).

`Planner.calculate` runs the method (`plan_stop` is the same for a rig, a state and options): the braking
stage (eq. 11), then the shaping stage of the chosen family with the shortest feasible shaping time (or a
given one), optionally on a controller's cycle grid (method.md §6). The resulting `BrakingPlan` holds the command as segments covering [0, duration) and
answers `at_time(t)`, its extrema and its residual swing from the exact closed-form response.
All positions are in the travel frame, relative to the trolley at the e-stop; `direction` (±1) maps
them back to the caller's x axis. The plan is assembled by the C core (cranebrake/core/cb_plan.c, through
ctypes, the time-optimal stage too); what the core hands back (the time-optimal stage on a grid without a
band, a dense LP failure, room run out) is planned in Python here.
"""
from __future__ import annotations

import ctypes
import math
import threading
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from . import _core, extrema, search_budget
from ._core import EFAIL, ENOSPACE, lib
from .braking import AppliedStage, BrakingStage, apply_braking, broken_limit, c_rig, stage_of
from .families import FULL_DECELERATION_CODE as CB_FULL_DECELERATION, family_of_code, get_family, snap_to_grid
from .feasibility import ShapingProblem, WarmStart
from .impossible_stop import no_shaped_stop
from .optimal import shortest_time_optimal
from .request import StopRequest
from .robust import robust_band
from .search_budget import SearchBudget, SearchEnded
from .response import PiecewiseInput, PlantState
from .rig import EStopState, Rig
from .schema import DEFAULT_MAX_PERIODS

AT_REST_TOL = 1e-9        # rad and m/s: residual swing and final trolley speed of a stop that ends at rest
REVERSE_TOL = 1e-9        # m/s: rounding allowed before a reversal counts as faster than the travel speed


def reverses_faster(peak_reverse_speed: float, speed: float) -> bool:
    """True when the trolley runs backwards faster than |speed|, its speed at the e-stop (both m/s)."""
    return bool(peak_reverse_speed > abs(speed) + REVERSE_TOL)


@dataclass(frozen=True)
class Segment:
    """u''(t) = Σ_k coefficients[k] (t - start)^k on [start, end), t in s from the e-stop."""

    start: float
    end: float
    coefficients: tuple[float, ...]

    def as_dict(self) -> dict:
        return {"start": self.start, "end": self.end, "coefficients": list(self.coefficients)}


@dataclass(frozen=True)
class Sample:
    """The plan at some times: u'' (m/s²), u' (m/s), u (m), θ (rad), θ' (rad/s), x_p (m)."""

    acceleration: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    payload_position: np.ndarray


class BrakingPlan:
    """A braking command with its exact linear-plant response; metrics are computed lazily, once."""

    def __init__(self, name: str, rig: Rig, state: EStopState, direction: int, breaks, coefficients, *,
                 stage: BrakingStage | None = None, shaping_time: float | None = None, inputs=(),
                 feasible: bool = True, reason: str = "", cycle_time: float | None = None, note: str = "",
                 robust: float = 0.0):
        self.name, self.rig, self.state, self.direction = name, rig, state, direction
        self.note, self.robust = note, robust
        self.stage, self.shaping_time, self.inputs = stage, shaping_time, list(inputs)
        self.feasible, self.reason, self.cycle_time = feasible, reason, cycle_time
        travel = state.in_travel_frame(direction)
        start = PlantState.at_estop(travel, rig.omega)
        breaks = np.asarray(breaks, float)
        if len(breaks) < 2:  # nothing to do: an empty command
            breaks, coefficients = np.array([0.0, 0.0]), np.zeros((1, 1))
        coefficients = np.asarray(coefficients, float).reshape(len(breaks) - 1, -1)
        self.response = PiecewiseInput(breaks, coefficients, rig.omega, rig.length, start)

    # -- the command -------------------------------------------------------------------------------
    @cached_property
    def duration(self) -> float:
        """Time from the e-stop to the end of the command (s); `stop_time` is its schema name."""
        return float(self.response.breaks[-1])

    @property
    def stop_time(self) -> float:
        """Time from the e-stop to rest (s): the name the JSON, the FMU and cosim use (= `duration`)."""
        return self.duration

    @cached_property
    def segments(self) -> list[Segment]:
        b, C = self.response.breaks, self.response.coefficients
        return [Segment(float(b[m]), float(b[m + 1]), tuple(float(c) for c in (np.trim_zeros(C[m], "b") + 0.0))
                or (0.0,)) for m in range(len(C)) if b[m + 1] > b[m]]

    def command_at(self, t: float) -> float:
        """u''(t) (m/s², travel frame) from the segment table alone; 0 outside [0, duration)."""
        return self.response.acceleration_at(t) if 0.0 <= t < self.duration else 0.0

    def at_time(self, t) -> Sample:
        """(u'', u', u, θ, θ', x_p) at time(s) t (s from the e-stop), travel frame; after the end, free motion."""
        r = self.response.at(t)
        return Sample(r.acceleration, r.velocity, r.position, r.theta, r.dtheta, r.payload_position)

    # -- metrics, from the closed form -------------------------------------------------------------
    @property
    def safety_limit(self) -> float | None:
        return None if self.stage is None else self.stage.safety_limit

    @cached_property
    def payload_max_excursion(self) -> float:
        """Farthest payload position (m), over the command and the free swing after it."""
        inside, _ = extrema.max_position(self.response, self.rig.period, "payload")
        return max(inside, extrema.swing_peak_after(self.response))

    @cached_property
    def trolley_max_position(self) -> float:
        return extrema.max_position(self.response, self.rig.period, "trolley")[0]

    @property
    def trolley_final_position(self) -> float:
        return float(self.response.end.u)

    @property
    def final_trolley_velocity(self) -> float:
        return float(self.response.end.v)

    @property
    def residual_swing_amplitude(self) -> float:
        """Amplitude (rad) of the swing left after the command ends."""
        return extrema.residual_amplitude(self.response)

    @property
    def at_rest(self) -> bool:
        """True when the command leaves trolley and payload at rest (TORB, for one, never does)."""
        return self.residual_swing_amplitude <= AT_REST_TOL and abs(self.final_trolley_velocity) <= AT_REST_TOL

    @cached_property
    def peak_acceleration(self) -> float:
        return extrema.peak_acceleration(self.response)[0]

    @cached_property
    def peak_speed(self) -> float:
        return extrema.peak_speed(self.response)[0]

    @cached_property
    def peak_reverse_speed(self) -> float:
        """Fastest backward trolley speed (m/s, ≥ 0; 0 when the trolley never reverses)."""
        return max(0.0, -extrema.min_velocity(self.response)[0])

    @property
    def reverses_faster_than_travel(self) -> bool:
        """Whether the trolley reverses faster than it travelled at the e-stop."""
        return reverses_faster(self.peak_reverse_speed, self.state.speed)

    @cached_property
    def trolley_min_position(self) -> float:
        """Rearmost trolley position (m, negative = behind the e-stop point)."""
        return min(extrema.min_position(self.response, self.rig.period, "trolley")[0], self.trolley_final_position)

    @cached_property
    def payload_min_position(self) -> float:
        """Rearmost payload position (m), over the command and the free swing after it."""
        inside, _ = extrema.min_position(self.response, self.rig.period, "payload")
        return min(inside, extrema.swing_low_after(self.response))

    @cached_property
    def jerk(self) -> tuple[float, float]:
        """(peak |u'''| inside segments, largest jump of u'')."""
        return extrema.peak_jerk(self.response)

    def summary(self) -> dict:
        """The plan as the JSON object of the `cranebrake plan` contract."""
        stage = self.stage
        ok = self.feasible
        metric = (lambda v: float(v)) if ok else (lambda v: None)
        return {
            "name": self.name,
            "feasible": ok,
            "reason": self.reason if not ok else None,
            "direction": self.direction,
            "alpha": None if stage is None else stage.alpha,
            "braking_time": None if stage is None else stage.duration_applied,
            "safety_limit": self.safety_limit,
            "shaping_time": self.shaping_time if ok else None,
            "stop_time": metric(self.duration),
            "cycle_time": self.cycle_time,
            "robust_tolerance": self.robust,
            "note": self.note or None,
            "payload_max_excursion": metric(self.payload_max_excursion),
            "trolley_max_position": metric(self.trolley_max_position),
            "trolley_final_position": metric(self.trolley_final_position),
            "final_trolley_velocity": metric(self.final_trolley_velocity),
            "residual_swing_amplitude": metric(self.residual_swing_amplitude),
            "peak_acceleration": metric(self.peak_acceleration),
            "peak_speed": metric(self.peak_speed),
            "peak_reverse_speed": metric(self.peak_reverse_speed),
            "reverses_faster_than_travel": self.reverses_faster_than_travel if ok else None,
            "trolley_min_position": metric(self.trolley_min_position),
            "payload_min_position": metric(self.payload_min_position),
            "v_max": self.rig.v_max,
            "rear_limit": self.rig.rear_limit,
            "peak_jerk": metric(self.jerk[0]),
            "max_acceleration_jump": metric(self.jerk[1]),
            "inputs": self.inputs if ok else [],
            "segments": [s.as_dict() for s in self.segments],
        }


class Planner:
    """Plans emergency stops: `calculate(request)` → `BrakingPlan` (Ruckig's InputParameter → calculate →
    Trajectory). The plan is assembled by the C core (cranebrake/core/cb_plan.c: cb_plan_calculate) in a
    planner laid out once for the requests' limits and reused while they fit; every calculation starts from a
    fresh shaping problem (no warm start carried from one request to the next: they would change plans in their
    last bits, so a plan depends on its request alone). What the core hands back (the time-optimal stage on a
    cycle grid without a band, optimal.py's _sampled_near, or a robust grid beyond 64 cycles; a dense LP failure;
    room run out) is planned in Python (`_calculate_in_python`, the same method), as feasibility.py does."""

    def __init__(self):
        self._core: _CorePlanner | None = None
        self._lock = threading.Lock()

    def calculate(self, request: StopRequest, progress=None, stage: AppliedStage | None = None) -> BrakingPlan:
        """Plan the stop of `request` (paper §2; method.md §2-6): the braking stage (eq. 11), then the shaping
        stage of its family with the shortest feasible shaping time (or the given one), on its cycle grid if
        it has one. `robust` = E > 0 also bounds the residual swing over cable lengths L(1 ± E) (robust.py).
        Under a speed or rear limit the search has a budget of shaping times and, with a rear limit, ends
        with the impossible-stop proof as reason when that holds (search_budget.py). `progress` is called
        with every shaping time tried (cancellation, a progress display; what it raises is raised here).
        `stage`: the request's braking stage as applied (`apply_braking` of its state in the travel frame on
        its cycle), when the caller has it (the core computes the same)."""
        fam = get_family(request.family)
        if fam.solver is not None and request.shaping_time is not None:
            raise ValueError(f"the {fam.name} family chooses its own shaping time; got shaping time "
                             f"{request.shaping_time!r}")
        if fam.solver is not None and (not time_optimal_in_core() or handed_back(request)):
            return _calculate_in_python(request, progress, stage)
        limits = _limits_of(request)
        if not self._lock.acquire(blocking=False):  # (another thread plans with this planner: one of its own)
            return _CorePlanner(limits).calculate(request, progress, stage)
        try:
            if self._core is None or not self._core.covers(limits):
                self._core = _CorePlanner(limits if self._core is None else self._core.merged(limits))
            return self._core.calculate(request, progress, stage)
        finally:
            self._lock.release()

    def _with_fallback_in_core(self, request: StopRequest, progress, stage: AppliedStage | None,
                               fallback_trials: int):
        """The controller's fallback chain in the core (cb_plan_with_fallback): (plan, requested family feasible,
        running (family, N) or None, the limit plan or None, the log as (level, text) pairs), or None when the
        core hands the chain back (CB_EFAIL: a time-optimal variant on a grid without a band or a dense LP
        failure; CB_ENOSPACE). What `progress` raises is raised here."""
        limits = _limits_of(request, fallback_trials, 8)
        with self._lock:
            if self._core is None or not self._core.covers(limits):
                self._core = _CorePlanner(limits if self._core is None else self._core.merged(limits))
            return self._core.with_fallback(request, progress, stage)


def time_optimal_in_core() -> bool:
    """The time-optimal family's stage runs in the core's plan assembly (cb_planner_has_time_optimal) as the
    family table's solver (optimal.shortest_time_optimal); another solver there (the tests' oracles, the Python
    stage) runs in Python (`_calculate_in_python`), and so does the controller's fallback chain, which ends
    with that family."""
    return bool(lib.cb_planner_has_time_optimal()) and get_family("time-optimal").solver is shortest_time_optimal


def handed_back(request: StopRequest) -> bool:
    """The core would hand `request` back after its time-optimal stage's fine-step search (a time-optimal
    request on a cycle grid without a band: optimal.py's _sampled_near is not in the core): planned in Python
    from the start, the search not run twice."""
    return get_family(request.family).solver is not None and bool(request.cycle_time) and not request.robust


def _calculate_in_python(request: StopRequest, progress=None, stage: AppliedStage | None = None) -> BrakingPlan:
    """Planner.calculate in Python (plan.py before cb_plan.c; the same method and texts): the requests the core
    hands back (CB_EFAIL: the time-optimal stage on a grid without a band or a robust grid beyond 64 cycles, a
    dense LP failure; CB_ENOSPACE)."""
    rig, state, fam = request.rig, request.state, get_family(request.family)
    n = request.inputs if fam.uses_inputs else 0
    E, h, T_given = request.robust, request.cycle_time, request.shaping_time
    t_max = rig.period * DEFAULT_MAX_PERIODS if request.max_shaping_time is None else request.max_shaping_time
    direction = state.travel_direction(rig.length)
    name = plan_name(fam.name, n, E)
    if state.is_at_rest():
        return BrakingPlan(name, rig, state, direction, [0.0], np.zeros((0, 1)), shaping_time=0.0,
                           stage=_AT_REST, cycle_time=h)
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


_AT_REST = AppliedStage(0.0, 0.0, 0.0, PlantState(), PlantState(), 0.0)   # the stage of a plan at rest


def _ended(request: StopRequest, reason: str, stage: AppliedStage | None) -> BrakingPlan:
    """The infeasible plan (its braking command) of a search `progress` ended with SearchEnded, as
    _calculate_in_python returns it."""
    rig, state, fam, h = request.rig, request.state, get_family(request.family), request.cycle_time
    direction = state.travel_direction(rig.length)
    stage = apply_braking(rig, state.in_travel_frame(direction), h) if stage is None else stage
    return BrakingPlan(plan_name(fam.name, request.inputs if fam.uses_inputs else 0, request.robust), rig, state,
                       direction, *stage.command(rig.a_max), stage=stage, feasible=False, reason=reason,
                       cycle_time=h, shaping_time=None)


def _limits_of(request: StopRequest, fallback_trials: int = 0, n: int = 3) -> tuple:
    """The cb_planner_limits a request needs (exactly: its rig, N (at least n), longest shaping time, speed,
    cycle, band), the budgets of search_budget.py as they are now and the fallback chain's, as a tuple."""
    rig, fam = request.rig, get_family(request.family)
    n = max(n, request.inputs if fam.uses_inputs else 3)
    h = request.cycle_time or 0.0
    t_max = rig.period * DEFAULT_MAX_PERIODS if request.max_shaping_time is None else request.max_shaping_time
    if request.shaping_time is not None:
        T = snap_to_grid(request.shaping_time, fam.time_unit(n, h)) if h else request.shaping_time
        t_max = max(t_max, T)
    return (rig, n, float(t_max), abs(request.state.speed), h, request.robust != 0.0,
            search_budget.PROOF_AFTER, search_budget.SEARCH_TRIALS, fallback_trials)


class _CorePlanner:
    """A cb_planner for `limits` (_limits_of's tuple) in a workspace owned here (numpy)."""

    def __init__(self, limits: tuple):
        self.limits = limits
        rig, n, t_max, speed, h, robust, proof_after, trials, fallback_trials = limits
        c = _core.PlannerLimits(c_rig(rig), n, t_max, speed, h, int(robust), 1, proof_after, trials, fallback_trials)
        self._c = c
        size = lib.cb_planner_size(ctypes.byref(c))
        if size == 0:
            raise ValueError(f"cb_planner_size: the limits are out of range: {limits!r}")
        self.work = np.empty(size // 8 + 1)
        pointer = ctypes.c_void_p()
        args = (ctypes.byref(c), self.work.ctypes.data, size, ctypes.byref(pointer))
        _core.check(lib.cb_planner_init(*args, None, 0), "cb_planner_init",
                    lambda reason, size: lib.cb_planner_init(*args, reason, size))
        self.pointer = pointer.value

    def covers(self, limits: tuple) -> bool:
        mine = self.limits
        return (mine[0] == limits[0] and mine[1] >= limits[1] and mine[2] >= limits[2] and mine[3] >= limits[3]
                and (mine[4] == limits[4] or 0.0 < mine[4] <= limits[4]) and mine[5] >= limits[5]
                and mine[6:] == limits[6:])

    def merged(self, limits: tuple) -> tuple:
        """Limits covering both this planner's and `limits` (the same rig and budgets), else `limits`."""
        mine = self.limits
        if mine[0] != limits[0] or mine[6:] != limits[6:]:
            return limits
        cycles = [h for h in (mine[4], limits[4]) if h > 0.0]
        return (limits[0], max(mine[1], limits[1]), max(mine[2], limits[2]), max(mine[3], limits[3]),
                min(cycles) if cycles else 0.0, mine[5] or limits[5], *limits[6:])

    def calculate(self, request: StopRequest, progress, stage: AppliedStage | None) -> BrakingPlan:
        raised, reported = [], []

        def report(context, T: float) -> int:  # (cb_progress: nonzero ends the search)
            reported.append(T)
            try:
                progress(T)
            except BaseException as error:  # SearchEnded, a cancellation: raised again below
                raised.append(error)
                return 1
            return 0

        c = self._request(request)
        callback = _core.PROGRESS(report) if progress else ctypes.cast(None, _core.PROGRESS)
        out, cancelled = _core.Plan(), ctypes.c_int()
        args = (self.pointer, ctypes.byref(c), callback, None, ctypes.byref(out), ctypes.byref(cancelled))
        status = lib.cb_plan_calculate(*args, None, 0)
        if cancelled.value and isinstance(raised[0], SearchEnded):  # (the Python path's verdict: infeasible)
            return _ended(request, raised[0].reason, stage)
        if cancelled.value:
            raise raised[0]
        if status in (EFAIL, ENOSPACE):
            return _calculate_in_python(request, search_budget.silent_for(progress, reported), stage)
        _core.check(status, "cb_plan_calculate", lambda reason, size: lib.cb_plan_calculate(*args, reason, size))
        return self._plan(request, out, stage)

    def with_fallback(self, request: StopRequest, progress, stage: AppliedStage | None):
        """Planner._with_fallback_in_core in this planner."""
        raised, messages = [], []

        def report(context, T: float) -> int:
            try:
                progress(T)
            except BaseException as error:
                raised.append(error)
                return 1
            return 0

        def log(context, level: int, text: bytes) -> None:
            messages.append((("info", "warning", "error")[level], text.decode()))

        rig, state = request.rig, request.state
        c = self._request(request)
        callback = _core.PROGRESS(report) if progress else ctypes.cast(None, _core.PROGRESS)
        out, result, cancelled = _core.Plan(), _core.FallbackResult(), ctypes.c_int()
        args = (self.pointer, ctypes.byref(c), callback, None, _core.PLAN_LOG(log), None, ctypes.byref(out),
                ctypes.byref(result), ctypes.byref(cancelled))
        status = lib.cb_plan_with_fallback(*args, None, 0)
        if cancelled.value:
            raise raised[0]
        if status != _core.OK:
            return None
        if result.family == CB_FULL_DECELERATION:  # the limit plan: an infeasible one's braking and X, or none
            kept, limit = result.limit_plan, None
            if result.has_limit_plan:
                if stage is None:
                    stage = apply_braking(rig, state.in_travel_frame(kept.direction), request.cycle_time)
                limit = BrakingPlan(kept.name.decode(), rig, state, kept.direction, *stage.command(rig.a_max),
                                    stage=stage, feasible=False, reason=kept.reason.decode(),
                                    cycle_time=request.cycle_time, shaping_time=None)
            torb = BrakingPlan(out.name.decode(), rig, state, out.direction, *self._command(out))  # (baselines.torb)
            return torb, False, None, limit, messages
        family = family_of_code(result.family).name
        running = replace(request, family=family, inputs=result.inputs,
                          robust=request.robust if result.requested_feasible else 0.0,
                          shaping_time=None if get_family(family).solver is not None else request.shaping_time)
        plan = self._plan(running, out, stage)
        return plan, bool(result.requested_feasible), (family, result.inputs), plan, messages

    def _request(self, request: StopRequest) -> _core.Request:
        rig, state, fam = request.rig, request.state, get_family(request.family)
        nan = math.nan
        return _core.Request(c_rig(rig), state.speed, state.angle, state.rate, fam.code, request.inputs,
                             nan if request.shaping_time is None else request.shaping_time,
                             nan if request.max_shaping_time is None else request.max_shaping_time,
                             request.cycle_time or 0.0, request.robust)

    @staticmethod
    def _command(out: _core.Plan):
        """(breaks, coefficients: segments x order) of the core's plan, copied."""
        segments, order = out.segments, out.order
        breaks = np.ctypeslib.as_array(out.breaks, (segments + 1,)).copy()
        coefficients = np.ctypeslib.as_array(out.coefficients, (segments * order,)).copy() if segments else \
            np.zeros(0)
        return breaks, coefficients.reshape(segments, order)

    def _plan(self, request: StopRequest, out: _core.Plan, stage: AppliedStage | None) -> BrakingPlan:
        """The BrakingPlan of the core's plan `out`."""
        rig, state, h = request.rig, request.state, request.cycle_time
        name = out.name.decode()
        if not out.has_stage:  # at rest
            return BrakingPlan(name, rig, state, out.direction, [0.0], np.zeros((0, 1)), shaping_time=0.0,
                               stage=_AT_REST, cycle_time=h)
        if stage is None:
            c = _core.Stage()
            _core.check(lib.cb_planner_stage(self.pointer, ctypes.byref(c), None, 0), "cb_planner_stage",
                        lambda reason, size: lib.cb_planner_stage(self.pointer, ctypes.byref(c), reason, size))
            stage = stage_of(c, self.work)
        breaks, coefficients = self._command(out)
        if not out.feasible:
            return BrakingPlan(name, rig, state, out.direction, breaks, coefficients, stage=stage, feasible=False,
                               reason=out.reason.decode(), cycle_time=h, shaping_time=None)
        fam = get_family(request.family)
        inputs = list(out.inputs_values[:out.n_inputs]) if fam.uses_inputs else \
            [float(x) for x in coefficients[len(stage.command(rig.a_max)[1]):, 0]]
        return BrakingPlan(name, rig, state, out.direction, breaks, coefficients, stage=stage,
                           shaping_time=float(out.shaping_time), inputs=inputs, cycle_time=h,
                           note=out.note.decode(), robust=request.robust)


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


FULL_DECELERATION = "full-deceleration"   # the controller's last resort (no shaping family met the limits)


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

"""The e-stop controller that the planner FMU wraps: latch, plan once, replay the plan on the grid.

A sampled controller between the operator's command and the trolley drive (method.md §6):
- until the e-stop it passes the operator's acceleration `a_ref` through;
- the e-stop latches the first time it is seen (when the command is read, or at a step); the plan
  starts at the first instant whose command has not been delivered yet, from the measured state there
  (or, when a command was already delivered for the current step, from the state predicted exactly
  at the end of that step with the linear plant);
- the plan is computed on the cycle grid (cycle = the communication step at the e-stop unless given),
  so with a fixed step the plant stops with no residual swing; it runs to rest even if e-stop chatters;
  a command latches on the previous step's size, and the step then re-plans if its own size differs;
- while an e-stop is requested but not yet latched (no cycle known yet, or an invalid measurement) the
  command is 0: a_ref is never passed through once e_stop is true;
- a step longer than the whole stop while braking is refused (ValueError, state unchanged): the command
  is held over a step, so no part of the plan could be realised;
- after rest the command is 0; passing a_ref through again needs e_stop to be false; the residual swing
  is measured at the first step after the end of the plan (from that step's inputs: a command may be
  read with stale inputs, a step is always given the current ones);
- if the chosen family is infeasible it falls back to other families, and as a last resort to full
  deceleration until the trolley stands (no swing control), and says so: `feasible` is whether the
  *requested* family (with its robustness) was feasible, `fallback` whether another plan runs, and
  `running` which one (family, N), None for full deceleration;
- `background=True` (the planner FMU) reacts at once and plans off the caller's thread: every plan
  the fallback chain can return starts with full deceleration (eq. 11: -a_max for the braking stage,
  ceil(t_d / cycle) cycles; full deceleration for |v| / a_max), so for the cycles inside the shorter
  of the two the command is -a_max in closed form while the worker (background.py) plans; the first
  call that needs more of the plan waits for it. The commands are exactly the synchronous ones. When
  that window is empty (t_d = 0: payload at rest, or already swinging back, at the e-stop; or no
  speed to take off) the plan is made synchronously in the call that latches the e-stop;
- with steps off the plan's cycle grid (a master with variable steps) the command tracks the plan's
  trolley speed from the measured `v_trolley`: the plan's mean acceleration over the next step (the
  last step size as its estimate) plus a correction of the speed error over the largest step seen,
  and after the plan ends the speed is brought to zero the same way (at most SETTLE_LIMIT s);
  steps on the grid replay the plan exactly.
Units SI; commands and measurements in the plant's x axis (the plan's travel frame is mapped back).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from . import background as _background
from .baselines import torb
from .braking import REAR_TOL
from ._core import lib
from .controller_state import BrakingWindow, Latch, StepTracking
from .fallback import variants
from .plan import DEFAULT_MAX_PERIODS, BrakingPlan, Planner, plan_name, shaped_stop_impossible
from .request import StopRequest
from .response import PiecewiseInput, PlantState
from .rig import EStopState, Rig

DRIVE, BRAKING, REST = "drive", "braking", "rest"
_LIBRARY_CALCULATE = Planner.calculate   # (a test's stand-in planner keeps the chain in Python)
AT_REST_SPEED = 1e-6   # m/s: below this, and ...
AT_REST_SWING = 1e-6   # rad: ... with less swing than this, an e-stop has nothing to stop
SETTLE_LIMIT = 1.0     # s: the longest the speed is tracked to zero after the plan ends (variable steps)


def _clip(value: float, limit: float) -> float:
    return float(min(max(value, -limit), limit))


_HALF_PI = math.pi / 2
_isfinite = math.isfinite


class Measurement(NamedTuple):
    """Inputs at a communication point: e-stop, operator command (m/s²), trolley speed (m/s), θ, θ'.

    Immutable (a named tuple: built twice per communication step by the planner FMU, so it must be
    cheap to make)."""

    e_stop: bool
    a_ref: float
    v_trolley: float
    theta: float
    dtheta: float

    def bad_value(self) -> tuple[str, float, str] | None:
        """(name, value, why) of the first input the controller cannot use, else None."""
        _, a_ref, v, theta, dtheta = self
        if _isfinite(a_ref) and _isfinite(v) and _isfinite(dtheta) and -_HALF_PI < theta < _HALF_PI:
            return None   # the common case (θ in (-π/2, π/2) is finite)
        for name in ("a_ref", "v_trolley", "theta", "dtheta"):
            value = getattr(self, name)
            if not math.isfinite(value):
                return name, value, "not finite"
        if abs(self.theta) >= math.pi / 2:
            return "theta", self.theta, "outside ±π/2 rad"
        return None


@dataclass
class EStopController:
    """Stateful controller; `command(t, m)` delivers the command for [t, next step), `step(t, h, m)` advances."""

    rig: Rig
    family: str = "steps"
    inputs: int = 4
    cycle_time: float | None = None
    log: callable = print
    robust: float = 0.0
    background: bool = False
    planner: Planner = field(default_factory=Planner, repr=False)
    mode: str = DRIVE
    plan: BrakingPlan | None = None
    origin: float = 0.0
    feasible: bool = True
    fallback: bool = False
    running: tuple[str, int] | None = None
    residual_swing: float = 0.0
    _delivered: tuple[float, float] | None = field(default=None, repr=False)
    _last_step: float | None = field(default=None, repr=False)
    _latched: Latch = field(default_factory=Latch, repr=False)
    _measure_residual: bool = field(default=False, repr=False)
    _guess: float | None = field(default=None, repr=False)
    _limit_plan: BrakingPlan | None = field(default=None, repr=False)   # X when only the fallback is left
    # a plan in the making (background): the request (state, cycle, braking stage) until submitted, then
    # the job; meanwhile the window's -a_max is commanded
    _request: tuple | None = field(default=None, repr=False)
    _job: _background.PlanJob | None = field(default=None, repr=False)
    _window: BrakingWindow = field(default_factory=BrakingWindow, repr=False)
    _steps: StepTracking = field(default_factory=StepTracking, repr=False)   # variable steps
    _holds_worker: bool = field(default=False, repr=False)

    def __post_init__(self):
        self.running = (self.family, self.inputs)
        if self.background:
            _background.WORKER.hold()
            self._holds_worker = True

    # -- outputs -----------------------------------------------------------------------------------
    @property
    def braking(self) -> bool:
        return self.mode == BRAKING

    @property
    def planning(self) -> bool:
        """True while the shaping plan is being made in the background (the braking stage runs). The plan
        is taken over only at the step that needs it, however early it is ready, so every output is the
        same whatever the worker's timing (determinism across hosts and runs)."""
        return self._request is not None or self._job is not None

    @property
    def stop_time(self) -> float:
        """Predicted time from the e-stop to rest (s); 0 before an e-stop and while the plan is made."""
        if self.planning or self.plan is None:
            return 0.0
        return self.origin - self._latched.seen + self.plan.duration

    @property
    def safety_limit(self) -> float:
        """X (m) relative to the trolley at the start of the plan, in the plant's x axis (while the plan
        is made: the braking stage's X; with only the fallback left: the braking stage's X, still known)."""
        if self.planning:
            return self._window.safety_limit
        plan = self.plan if self.plan is None or self.plan.safety_limit is not None else self._limit_plan
        if plan is None or plan.safety_limit is None:
            return 0.0
        return plan.direction * plan.safety_limit   # the fallback's: X of the braking stage, still known

    # -- the two calls -----------------------------------------------------------------------------
    def command(self, t: float, m: Measurement) -> float:
        """The acceleration command (m/s²) to hold from time t until the next communication point."""
        cycle = self.cycle_time or self._last_step  # unknown before the first step: latch in step()
        if self.mode == DRIVE and m.e_stop and cycle and m.bad_value() is None:
            self._latch(t, t, m, None, cycle)
            self._guess = None if self.cycle_time else cycle  # the previous step: step() checks it
        value = self._value(t, m)
        self._delivered = (t, value)
        return value

    def step(self, t: float, h: float, m: Measurement) -> None:
        """Advance over [t, t + h) with the inputs measured at t."""
        self._observe(m)
        if self.mode == BRAKING and not self._known_until(t + h, h):
            self._resolve()
        if self.mode == BRAKING and self.plan is not None and h > self.plan.duration:
            raise ValueError(f"communication step size {h!r} s is longer than the whole stop "
                             f"({self.plan.duration:.6g} s): the braking command cannot be held that long")
        guess, self._guess = self._guess, None
        if guess is not None and self.mode == BRAKING and t == self.origin and h != guess:
            self._replan(t, h, guess)
        if self.mode == DRIVE and m.e_stop:
            delivered = self._delivered if self._delivered and self._delivered[0] == t else None
            # nothing read for [t, t + h) yet (a master that steps the planner before reading a_cmd, at
            # its first step): the command for this step is the one read after it, so plan from t + h
            # as if the unlatched e-stop's 0 had been held over it
            self._latch(t, t + h, m, delivered[1] if delivered else 0.0, h)
        elif self.mode == REST and not m.e_stop:
            self.mode, self.plan = DRIVE, None
        if self.mode == BRAKING:
            self._steps.follow(t, h, self.origin, self.cycle_time is not None)
            if self._done_after(t, h, m):
                self.mode, self._measure_residual = REST, True
                self.log("info", f"plan complete at t = {t + h:.6g} s (e-stop to rest {self.stop_time:.6g} s)")
        self._last_step = h
        if self._request is not None:
            self._submit()

    def close(self) -> None:
        """The instance is going away (terminate, free): cancel a plan still in the making and wait until
        the worker has let go of it (at most background.STOP_TIMEOUT s; the plan stops at its next check),
        then release the worker (the last controller to do so stops the thread). Nothing of this
        controller runs on the worker afterwards, so the host may exit at once. Idempotent."""
        job, self._job, self._request = self._job, None, None
        if job is not None:
            job.cancel()
            if not job.wait(_background.STOP_TIMEOUT):
                self.log("warning", f"the cancelled plan is still running after {_background.STOP_TIMEOUT:g} s")
        if self._holds_worker:
            self._holds_worker = False
            _background.WORKER.release()

    # -- internals ---------------------------------------------------------------------------------
    def _observe(self, m: Measurement) -> None:
        """The first step's measurement after the plan ended gives the residual swing."""
        if self._measure_residual and m.bad_value() is None:
            self.residual_swing = math.hypot(m.theta, m.dtheta / self.rig.omega)
            self._measure_residual = False

    def _value(self, t: float, m: Measurement) -> float:
        if self.mode == DRIVE:
            if m.e_stop:
                return 0.0
            return _clip(m.a_ref, self.rig.a_max) if math.isfinite(m.a_ref) else 0.0
        if self.mode == REST:
            return 0.0
        tau = t - self.origin
        if tau < 0.0:
            return self._latched.pending
        # every plan it can be starts with full deceleration for the window: with tracking, as long as the
        # next step (estimated as the last) ends inside it (the speed then follows the plan's exactly)
        tracking, window = self._steps.tracking, self._window
        ahead = self._last_step if tracking else 0.0
        if tau + ahead + window.eps < window.length and (self.plan is None or tracking):
            return window.command
        if self.plan is None:
            self._resolve()
            if self.plan is None:   # closed (terminated) while the plan was in the making: nothing to command
                return 0.0
        if tracking and m is not None:
            return self._tracked(tau, m)
        eps = 1e-9 * (self.plan.cycle_time or 1e-3)
        return _clip(self.plan.direction * self.plan.command_at(tau + eps), self.rig.a_max)

    def _latch(self, seen: float, origin: float, m: Measurement, pending: float | None, h: float):
        """Plan from the state at `origin` (measured at `seen`, advanced under `pending` if origin > seen)."""
        state = EStopState(m.v_trolley, m.theta, m.dtheta)
        if origin > seen:
            w, L = self.rig.omega, self.rig.length
            ahead = PiecewiseInput([seen, origin], [[pending]], w, L, PlantState.at_estop(state, w)).end
            state = EStopState(ahead.v, ahead.z.imag / w, ahead.z.real)
        cycle = self.cycle_time or h
        self.origin, self._steps = origin, StepTracking(cycle)
        if abs(state.speed) < AT_REST_SPEED and math.hypot(state.angle, state.rate / self.rig.omega) < AT_REST_SWING:
            state = EStopState(0.0)
        self._latched = Latch(seen, pending or 0.0, state)
        if self._open_window(state, cycle) and self.background:
            self.plan, self.mode = None, BRAKING
            self.feasible, self.fallback, self.running = True, False, self._requested()
            self._request = (state, cycle, self._window.stage)
            self.log("info", f"e-stop latched at t = {seen:.6g} s: full deceleration now (braking stage "
                     f"{self._window.length:.6g} s, safety limit {self._window.safety_limit:.6g} m); planning the "
                     f"{self.family} shaping stage in the background")
            return
        self._install(self._plan_with_fallback(state, cycle, self._window.stage, self.log))
        self.log("info", f"e-stop latched at t = {seen:.6g} s: {self.plan.name}, stop in {self.stop_time:.6g} s, "
                 f"safety limit {self.safety_limit:.6g} m")

    def _open_window(self, state: EStopState, cycle: float) -> bool:
        """The braking window of `state` on `cycle` (controller_state.BrakingWindow: its braking stage is
        the one the plans get); True if it covers the first command."""
        self._window = BrakingWindow.of(self.rig, state, cycle)
        return self._window.open

    def _known_until(self, end: float, h: float) -> bool:
        """Whether the step ending at `end` needs nothing of a plan still in the making (it cannot be
        the last step of the plan, nor longer than it)."""
        if self.plan is not None:
            return True
        return end < self.origin + self._window.length - 1e-9 * max(h, 1e-9)

    def _submit(self) -> None:
        state, cycle, stage = self._request
        self._request = None
        self._job = _background.submit(lambda job: self._plan_in_background(state, cycle, stage, job))

    def _plan_in_background(self, state, cycle, stage, job):
        messages = []
        result = self._plan_with_fallback(state, cycle, stage, lambda level, msg: messages.append((level, msg)),
                                          job.check)
        return result, messages

    def _resolve(self) -> None:
        """Install the plan now: make it here if it was not handed to the worker yet, else wait for it."""
        if self._request is not None:
            state, cycle, stage = self._request
            self._request = None
            self._install(self._plan_with_fallback(state, cycle, stage, self.log))
        elif self._job is not None:
            job, self._job = self._job, None
            result, messages = job.result()
            for level, msg in messages:
                self.log(level, msg)
            self._install(result)
        else:
            return
        self.log("info", f"plan ready: {self.plan.name}, stop in {self.stop_time:.6g} s, "
                 f"safety limit {self.safety_limit:.6g} m")

    def _install(self, result) -> None:
        self.plan, self.feasible, self.running = result
        self.fallback = not self.feasible
        if self.mode != BRAKING:
            self.mode = BRAKING if self.plan.duration > 0 else REST

    def _requested(self) -> tuple[str, int]:
        return self.family, self.inputs

    def _replan(self, t: float, h: float, guess: float) -> None:
        """Latched by a command on a guessed cycle (the previous step), but the step at the e-stop is h:
        plan again on h, kept if it starts with the command already delivered at t."""
        if self._request is not None:
            state = self._request[0]
            if self._open_window(state, h):   # both start with full deceleration: take the plan on h
                self._request, self._steps.cycle = (state, h, self._window.stage), h
                self.log("info", f"e-stop re-planned on the {h:.6g} s step at the e-stop (not the previous "
                         f"{guess:.6g} s)")
                return
            self._open_window(state, guess)
            self._resolve()
        old, state = (self.plan, self.feasible, self.running), self._latched.state
        self._open_window(state, h)
        self._install(self._plan_with_fallback(state, h, self._window.stage, self.log))
        if self._delivered is None or self._delivered[0] != t or self._value(t, None) != self._delivered[1]:
            self._install(old)
            self._open_window(state, guess)
            self.log("warning", f"e-stop planned on a {guess:.6g} s cycle, but the step at the e-stop is {h:.6g} s")
            return
        self.log("info", f"e-stop re-planned on the {h:.6g} s step at the e-stop (not the previous {guess:.6g} s): "
                 f"{self.plan.name}, stop in {self.stop_time:.6g} s")
        self._steps.cycle = h

    # -- variable steps: track the plan's speed ------------------------------------------------------
    def _tracked(self, tau: float, m: Measurement) -> float:
        """The plan's mean acceleration over the next step (estimated as the last one), plus the
        measured speed error taken off over the largest step seen (stable for any step up to twice it)."""
        d = self.plan.direction
        h_next = self._last_step or self.plan.cycle_time or 1e-3
        v_now, v_next = self._plan_speed(tau), self._plan_speed(tau + h_next)
        error = d * m.v_trolley - v_now
        relax = max(self._steps.largest_step, h_next)
        return _clip(d * ((v_next - v_now) / h_next - error / relax), self.rig.a_max)

    def _plan_speed(self, tau: float) -> float:
        """The plan's trolley speed (travel frame) tau after its start; 0 after its end."""
        if tau >= self.plan.duration:
            return 0.0
        return self.plan.response.at(max(tau, 0.0)).velocity

    def _done_after(self, t: float, h: float, m: Measurement) -> bool:
        """Whether the step [t, t + h) ends the stop: the end of the plan on the grid; with tracking,
        once the plan has ended and the speed predicted at t + h is at rest (or SETTLE_LIMIT passed)."""
        end = self.origin + self.plan.duration if self.plan is not None else math.inf
        if not t + h >= end - 1e-9 * max(h, 1e-9):
            return False
        if not self._steps.tracking:
            return True
        delivered = self._delivered[1] if self._delivered and self._delivered[0] == t else 0.0
        speed = m.v_trolley + delivered * h
        return abs(speed) < AT_REST_SPEED or t + h >= end + SETTLE_LIMIT

    def stop_request(self, state: EStopState, cycle: float | None) -> StopRequest:
        """The request this controller plans for the e-stop `state` on `cycle` (its rig, family, N, robustness)."""
        return StopRequest.of(self.rig, state, family=self.family, inputs=self.inputs, cycle_time=cycle,
                              robust=self.robust)

    def _plan_with_fallback(self, state: EStopState, cycle: float | None, stage, log, check=None):
        """(plan, requested family feasible, running (family, N) or None): the first feasible plan of the
        request and its fallback variants (fallback.py); else full deceleration. In the C core
        (cb_plan_with_fallback) once the time-optimal family is (cb_planner_has_time_optimal) and the planner
        is the library's; else here, with the core's Planner.calculate (and so when the core hands it back).

        Bounded: with a rear limit an LP dual certificate (impossible_stop.py, one LP) first checks whether
        any shaped stop exists; when none does, no family is searched. The fallback families together try
        at most FALLBACK_TRIALS shaping times (counted through the planner's progress), then give up.
        `stage`: the braking stage as applied for `state` on `cycle` (the window's), which every plan gets."""
        if lib.cb_planner_has_time_optimal() and type(self.planner).calculate is _LIBRARY_CALCULATE:
            found = self._plan_with_fallback_in_core(state, cycle, stage, log, check)
            if found is not None:
                return found
        self._limit_plan = None
        impossible = None if self.rig.rear_limit is None else shaped_stop_impossible(
            self.rig, state, cycle, self.rig.period * DEFAULT_MAX_PERIODS,
            plan_name(self.family, self.inputs, self.robust), stage)
        if impossible is not None:
            self._limit_plan = impossible   # the braking stage and X, still known
            log("warning", f"{impossible.name} infeasible, no family searched: {impossible.reason}")
            return self._full_deceleration(state, log, "no shaped stop exists")
        wanted = self.stop_request(state, cycle)
        trials = _TrialBudget(FALLBACK_TRIALS, check)
        for request in variants(wanted):
            if check:
                check()
            requested = request == wanted
            try:
                plan = self.planner.calculate(request, progress=check if requested else trials, stage=stage)
            except _OutOfTrials:
                log("warning", f"the fallback families tried {FALLBACK_TRIALS} shaping times without meeting "
                    f"the limits; stopped at {plan_name(request.family, request.inputs, request.robust)}")
                break
            if plan.safety_limit is not None:
                self._limit_plan = plan     # an infeasible plan still has its braking stage and X
            if plan.feasible:
                if not requested:
                    log("warning", f"the requested {self.family} plan (N = {self.inputs}, robust {self.robust:g}) "
                        f"is infeasible here; fell back to {plan.name}")
                return plan, requested, (request.family, request.inputs)
            log("warning", f"{plan.name} infeasible: {plan.reason}")
        return self._full_deceleration(state, log, "no shaping family meets the limits")

    def _plan_with_fallback_in_core(self, state: EStopState, cycle: float | None, stage, log, check=None):
        """_plan_with_fallback in the core (cb_plan_with_fallback, `check` its cancellation), its log passed
        on; None (nothing logged) when the core hands the chain back."""
        found = self.planner._with_fallback_in_core(self.stop_request(state, cycle), check, stage, FALLBACK_TRIALS)
        if found is None:
            return None
        plan, feasible, running, self._limit_plan, messages = found
        for level, text in messages:
            log(level, text)
        return plan, feasible, running

    def _full_deceleration(self, state: EStopState, log, why: str):
        """The last resort, with what it does to the limits (it has no swing control)."""
        plan = torb(self.rig, state)
        rear = self.rig.rear_limit
        lowest, which = min((plan.trolley_min_position, "trolley"), (plan.payload_min_position, "payload"))
        held = "" if rear is None else (
            f"; it keeps trolley and payload within the rear limit R = {rear:g} m" if lowest >= -rear - REAR_TOL
            else f"; the {which} reaches {-lowest:.3g} m behind the e-stop point, beyond the rear limit "
                 f"R = {rear:g} m")
        log("error", f"{why}: full deceleration until the trolley stands{held}")
        return plan, False, None


FALLBACK_TRIALS = 640  # shaping times the fallback families may try together (one default scan: 20 periods × 32)


class _OutOfTrials(Exception):
    """The fallback chain's budget of shaping times is spent."""


class _TrialBudget:
    """plan_stop's `progress` for the fallback families: counts shaping times tried, raises _OutOfTrials
    beyond the budget (after `check`, the background job's cancellation point)."""

    def __init__(self, budget: int, check=None):
        self.left, self.check = budget, check

    def __call__(self, *_):
        if self.check:
            self.check()
        self.left -= 1
        if self.left < 0:
            raise _OutOfTrials

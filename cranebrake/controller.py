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

The state machine runs in the C core (core/cb_controller.c); this class is its thin wrapper: the core asks
for plans through a provider, here a ctypes callback that runs `_plan_with_fallback` (or, in the background
mode, waits for the worker's job) and copies the BrakingPlan into the core's storage; the BrakingPlan stays
`plan`. An exception inside the provider (SearchEnded, Cancelled, errors) comes out of command/step.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from . import _core
from . import background as _background
from ._core import lib
from .baselines import torb
from .braking import REAR_TOL, c_rig, stage_of
from .controller_state import BrakingWindow, Latch
from .fallback import variants
from .families import FAMILY_CODES
from .plan import (DEFAULT_MAX_PERIODS, BrakingPlan, Planner, handed_back, plan_name, shaped_stop_impossible,
                   time_optimal_in_core)
from .request import StopRequest
from .rig import EStopState, Rig

DRIVE, BRAKING, REST = "drive", "braking", "rest"
_MODES = {_core.DRIVE: DRIVE, _core.BRAKING: BRAKING, _core.REST: REST}
_LIBRARY_CALCULATE = Planner.calculate   # (a test's stand-in planner keeps the chain in Python)
AT_REST_SPEED = 1e-6   # m/s: below this, and ...   (cb_controller.h: CB_AT_REST_SPEED)
AT_REST_SWING = 1e-6   # rad: ... with less swing than this, an e-stop has nothing to stop
SETTLE_LIMIT = 1.0     # s: the longest the speed is tracked to zero after the plan ends (variable steps)
# the core's first room for a plan (segments, order, coefficients) and for a limited braking stage on the cycle grid
# (cb_braking_work_size: 6 doubles per cycle); a plan or a stage that needs more moves the core into a larger
# block (cb_controller_move) and the call is repeated
SEGMENTS, ORDER, COEFFICIENTS, BRAKING_WORK = 2048, _core.MAX_INPUTS + 2, 4096, 6 * 1024

_command, _step = _core.held.cb_controller_command, _core.held.cb_controller_step  # (the GIL held)
_REASON = 2 * _core.REASON_SIZE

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
        """(name, value, why) of the first input the controller cannot use, else None (= cb_measurement_bad)."""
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


def _text(value: str) -> bytes:
    """A cb_plan text field's bytes (UTF-8, cut to CB_PLAN_TEXT_SIZE - 1 on a character boundary)."""
    data = value.encode()
    if len(data) < _core.PLAN_TEXT_SIZE:
        return data
    return data[:_core.PLAN_TEXT_SIZE - 1].decode(errors="ignore").encode()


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

    def __post_init__(self):
        self._limit_plan = None   # X when only the fallback is left (set by _plan_with_fallback)
        self._job = None          # the worker's job (background): the core's job handed over
        self._plans = [None, None]  # the BrakingPlan in each of the core's two plan slots
        self._raised = None       # an exception of the provider or the log, re-raised after the core returns
        self._holds_worker = False
        self._names = {code: name for name, code in FAMILY_CODES.items()}
        code = FAMILY_CODES.get(self.family, -1)
        self._names[code] = self.family
        self._held = None         # a plan too large for the core's storage, for the repeated call
        self._need = None         # (segments, order) it needs
        self._capacity = _core.ControllerCapacity(SEGMENTS, ORDER, COEFFICIENTS,
                                                  0 if self.rig.v_max is None and self.rig.rear_limit is None
                                                  else BRAKING_WORK)
        self._block = self._work = self._allocate(self._capacity)   # the limited braking's command is in it
        self._provider = _core.PLAN_PROVIDER(self._provide)
        self._logger = _core.LOG(self._log)
        config = _core.ControllerConfig(c_rig(self.rig), code, int(self.inputs), _text(str(self.family))[:31],
                                        float(self.cycle_time or 0.0), int(bool(self.background)), self._provider,
                                        None, self._logger, None)
        out, reason = ctypes.c_void_p(), ctypes.create_string_buffer(_core.REASON_SIZE)
        status = lib.cb_controller_init(self._block.ctypes.data, self._block.nbytes, ctypes.byref(config),
                                        ctypes.byref(self._capacity), ctypes.byref(out), reason, _core.REASON_SIZE)
        if status != _core.OK:
            raise (ValueError if status == _core.EINVAL else RuntimeError)(reason.value.decode())
        self._c = out.value
        self._m = _core.Measurement()
        self._m_ref = ctypes.byref(self._m)
        self._out = _core.ControllerOutputs.from_address(lib.cb_controller_outputs_view(self._c))  # (in the block)
        self._last_m = None       # the measurement in self._m (a Measurement is immutable)
        self._value = ctypes.c_double()
        self._value_ref = ctypes.byref(self._value)
        self._reason = ctypes.create_string_buffer(_REASON)
        if self.background:
            _background.WORKER.hold()
            self._holds_worker = True

    # -- outputs -----------------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        return _MODES[self._out.mode]

    @property
    def plan(self) -> BrakingPlan | None:
        slot = self._out.plan_slot
        return None if slot < 0 else self._plans[slot]

    @property
    def origin(self) -> float:
        return self._out.origin

    @property
    def feasible(self) -> bool:
        return bool(self._out.feasible)

    @property
    def fallback(self) -> bool:
        return bool(self._out.fallback)

    @property
    def running(self) -> tuple[str, int] | None:
        o = self._out
        if o.running_family == _core.FULL_DECELERATION:
            return None
        return self._names[o.running_family], o.running_inputs

    @property
    def residual_swing(self) -> float:
        return self._out.residual_swing

    @property
    def braking(self) -> bool:
        return self._out.mode == _core.BRAKING

    @property
    def planning(self) -> bool:
        """True while the shaping plan is being made in the background (the braking stage runs). The plan
        is taken over only at the step that needs it, however early it is ready, so every output is the
        same whatever the worker's timing (determinism across hosts and runs)."""
        return bool(self._out.planning)

    @property
    def stop_time(self) -> float:
        """Predicted time from the e-stop to rest (s); 0 before an e-stop and while the plan is made."""
        return self._out.stop_time

    @property
    def safety_limit(self) -> float:
        """X (m) relative to the trolley at the start of the plan, in the plant's x axis (while the plan
        is made: the braking stage's X; with only the fallback left: the braking stage's X, still known)."""
        return self._out.safety_limit

    # the core's state, as the former attributes (tests and diagnostics)
    @property
    def _latched(self) -> Latch:
        o = self._out
        return Latch(o.seen, o.pending, EStopState(o.speed, o.angle, o.rate) if o.has_state else None)

    @property
    def _window(self) -> BrakingWindow:
        w = lib.cb_controller_window(self._c).contents
        if not w.valid:
            return BrakingWindow()
        return BrakingWindow(stage_of(w.stage, self._work), w.length, w.eps, w.command, w.safety_limit)

    @property
    def _request(self) -> tuple | None:
        """(state, cycle, braking stage) of a plan recorded at the latch and not handed to the worker yet."""
        if not self._out.request:
            return None
        job = lib.cb_controller_last_job(self._c).contents
        return EStopState(job.speed, job.angle, job.rate), job.cycle, stage_of(job.stage, self._work)

    # -- the two calls -----------------------------------------------------------------------------
    def command(self, t: float, m: Measurement) -> float:
        """The acceleration command (m/s²) to hold from time t until the next communication point."""
        if m is not self._last_m:
            c, self._last_m = self._m, m
            c.e_stop, c.a_ref, c.v_trolley, c.theta, c.dtheta = m
        status = _command(self._c, t, self._m_ref, self._value_ref, self._reason, _REASON)
        while status == _core.ENOSPACE and self._grow():
            status = _command(self._c, t, self._m_ref, self._value_ref, self._reason, _REASON)
        if status or self._raised is not None:
            self._fail(status)
        return self._value.value

    def step(self, t: float, h: float, m: Measurement) -> None:
        """Advance over [t, t + h) with the inputs measured at t."""
        if m is not self._last_m:
            c, self._last_m = self._m, m
            c.e_stop, c.a_ref, c.v_trolley, c.theta, c.dtheta = m
        status = _step(self._c, t, h, self._m_ref, self._reason, _REASON)
        while status == _core.ENOSPACE and self._grow():
            status = _step(self._c, t, h, self._m_ref, self._reason, _REASON)
        if status or self._raised is not None:
            self._fail(status)
        if self._out.request:   # a plan recorded at the latch goes to the worker at the end of the step
            self._submit(lib.cb_controller_take_job(self._c).contents)

    def close(self) -> None:
        """The instance is going away (terminate, free): cancel a plan still in the making and wait until
        the worker has let go of it (at most background.STOP_TIMEOUT s; the plan stops at its next check),
        then release the worker (the last controller to do so stops the thread). Nothing of this
        controller runs on the worker afterwards, so the host may exit at once. Idempotent."""
        job, self._job = self._job, None
        lib.cb_controller_close(self._c)
        if job is not None:
            job.cancel()
            if not job.wait(_background.STOP_TIMEOUT):
                self.log("warning", f"the cancelled plan is still running after {_background.STOP_TIMEOUT:g} s")
        if self._holds_worker:
            self._holds_worker = False
            _background.WORKER.release()

    # -- the core's storage ------------------------------------------------------------------------
    @staticmethod
    def _allocate(capacity) -> np.ndarray:
        """A block for a core controller of `capacity` (doubles: aligned; touched only by the core)."""
        return np.empty(lib.cb_controller_size(ctypes.byref(capacity)) // 8 + 1)

    def _grow(self) -> bool:
        """After a CB_ENOSPACE: move the core into a block with room for the held plan or the braking stage
        (doubling), True; False when nothing asked for room (the status is then an error)."""
        old, braking = self._capacity, self._out.braking_work_needed
        if self._need is None and not braking:
            return False
        segments, order = self._need or (0, 0)
        capacity = _core.ControllerCapacity(max(old.max_segments, segments, 2 * old.max_segments if segments else 0),
                                            max(old.max_order, order),
                                            max(old.max_coefficients, segments * order,
                                                2 * old.max_coefficients if segments else 0),
                                            max(old.braking_work, braking, 2 * old.braking_work if braking else 0))
        self._need = None
        block = self._allocate(capacity)
        out = ctypes.c_void_p()
        status = lib.cb_controller_move(self._c, block.ctypes.data, block.nbytes, ctypes.byref(capacity),
                                        ctypes.byref(out), self._reason, _REASON)
        if status != _core.OK:
            return False
        self._block = self._work = block
        self._capacity, self._c = capacity, out.value
        self._out = _core.ControllerOutputs.from_address(lib.cb_controller_outputs_view(self._c))
        self._last_m = None   # the measurement struct is the wrapper's: refilled anyway
        return True

    # -- the core's callbacks ----------------------------------------------------------------------
    def _fail(self, status: int):
        self._held = self._need = None
        raised, self._raised = self._raised, None
        if raised is not None:
            raise raised
        reason = self._reason.value.decode()
        raise (ValueError if status == _core.EINVAL else RuntimeError)(reason)

    def _log(self, _ctx, level: bytes, message: bytes) -> None:
        try:
            self.log(level.decode(), message.decode())
        except BaseException as exc:  # re-raised when the core returns
            if self._raised is None:
                self._raised = exc

    def _submit(self, job) -> None:
        """Hand the core's job to the worker (background mode: at the end of the step that recorded it)."""
        state, cycle, stage = EStopState(job.speed, job.angle, job.rate), job.cycle, stage_of(job.stage, self._work)
        self._job = _background.submit(lambda worker_job: self._plan_in_background(state, cycle, stage, worker_job))

    def _plan_in_background(self, state, cycle, stage, job):
        messages = []
        result = self._plan_with_fallback(state, cycle, stage, lambda level, msg: messages.append((level, msg)),
                                          job.check)
        return result, messages, self._limit_plan

    def _provide(self, _ctx, job_p, out_p, feasible_p, family_p, inputs_p, limit_p, reason, size):
        """cb_plan_provider: the plan of the core's job, made here (or the worker's), copied into `out`."""
        try:
            job = job_p.contents
            if self._held is not None:   # the repeated call after the core moved into a larger block
                (result, messages, limit_plan), self._held = self._held, None
            elif job.submitted:
                worker_job, self._job = self._job, None
                result, messages, limit_plan = worker_job.result()
            else:
                state = EStopState(job.speed, job.angle, job.rate)
                result = self._plan_with_fallback(state, job.cycle, stage_of(job.stage, self._work), self.log)
                limit_plan, messages = self._limit_plan, []
            plan, feasible, running = result
            segments, order = plan.response.coefficients.shape
            room = self._capacity
            if segments > room.max_segments or order > room.max_order or segments * order > room.max_coefficients:
                self._held, self._need = (result, messages, limit_plan), (segments, order)
                return _core.ENOSPACE
            for level, msg in messages:
                self.log(level, msg)
            self._fill(out_p, plan, running)
            self._plans[job.slot] = plan
            feasible_p[0] = int(bool(feasible))
            family_p[0], inputs_p[0] = ((_core.FULL_DECELERATION, 0) if running is None
                                        else (FAMILY_CODES.get(running[0], -1), int(running[1])))
            limit_p[0] = (math.nan if limit_plan is None or limit_plan.safety_limit is None
                          else limit_plan.direction * limit_plan.safety_limit)
            return _core.OK
        except BaseException as exc:  # SearchEnded, Cancelled, errors: re-raised when the core returns
            self._raised = exc
            return _core.EFAIL

    @staticmethod
    def _fill(out_p, plan: BrakingPlan, running) -> None:
        """The BrakingPlan as a cb_plan, its segment table copied into the core's storage."""
        out = out_p.contents
        breaks, coefficients = plan.response.breaks, plan.response.coefficients
        segments, order = coefficients.shape
        stage = plan.stage
        out.feasible, out.direction = int(bool(plan.feasible)), int(plan.direction)
        out.family, out.inputs = ((_core.FULL_DECELERATION, 0) if running is None
                                  else (FAMILY_CODES.get(running[0], -1), int(running[1])))
        out.has_stage = int(stage is not None)
        if stage is not None:
            out.alpha, out.braking_time, out.safety_limit = stage.alpha, stage.duration_applied, stage.safety_limit
        out.shaping_time = math.nan if plan.shaping_time is None else plan.shaping_time
        out.cycle_time = plan.cycle_time or 0.0
        out.robust = plan.robust
        out.segments, out.order = segments, order
        ctypes.memmove(out.breaks, breaks.ctypes.data, breaks.nbytes)
        ctypes.memmove(out.coefficients, np.ascontiguousarray(coefficients).ctypes.data, coefficients.nbytes)
        values = [float(v) for v in plan.inputs][:_core.MAX_INPUTS]
        out.n_inputs = len(values)
        out.inputs_values[:len(values)] = values
        out.name, out.reason, out.note = _text(plan.name), _text(plan.reason or ""), _text(plan.note or "")

    # -- planning (the provider's work) -------------------------------------------------------------
    def stop_request(self, state: EStopState, cycle: float | None) -> StopRequest:
        """The request this controller plans for the e-stop `state` on `cycle` (its rig, family, N, robustness)."""
        return StopRequest.of(self.rig, state, family=self.family, inputs=self.inputs, cycle_time=cycle,
                              robust=self.robust)

    def _plan_with_fallback(self, state: EStopState, cycle: float | None, stage, log, check=None):
        """(plan, requested family feasible, running (family, N) or None): the first feasible plan of the
        request and its fallback variants (fallback.py); else full deceleration. In the C core
        (cb_plan_with_fallback) when the time-optimal family is (plan.time_optimal_in_core) and the planner
        is the library's; else here, with the core's Planner.calculate, and so from the start when the core
        hands the chain back (a time-optimal variant on a grid without a band, CB_EFAIL, CB_ENOSPACE) or would
        at once (plan.handed_back: the requested family time-optimal on such a grid).

        Bounded: with a rear limit an LP dual certificate (impossible_stop.py, one LP) first checks whether
        any shaped stop exists; when none does, no family is searched. The fallback families together try
        at most FALLBACK_TRIALS shaping times (counted through the planner's progress), then give up.
        `stage`: the braking stage as applied for `state` on `cycle` (the window's), which every plan gets."""
        if time_optimal_in_core() and type(self.planner).calculate is _LIBRARY_CALCULATE and \
                not handed_back(self.stop_request(state, cycle)):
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

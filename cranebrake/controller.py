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
  deceleration until the trolley stands (no swing control), and says so.
Units SI; commands and measurements in the plant's x axis (the plan's travel frame is mapped back).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from .baselines import torb
from .plan import BrakingPlan, plan_stop
from .response import PiecewiseInput, PlantState
from .rig import EStopState, Rig

DRIVE, BRAKING, REST = "drive", "braking", "rest"
AT_REST_SPEED = 1e-6   # m/s: below this, and ...
AT_REST_SWING = 1e-6   # rad: ... with less swing than this, an e-stop has nothing to stop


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
    mode: str = DRIVE
    plan: BrakingPlan | None = None
    origin: float = 0.0
    feasible: bool = True
    residual_swing: float = 0.0
    _delivered: tuple[float, float] | None = field(default=None, repr=False)
    _last_step: float | None = field(default=None, repr=False)
    _latched_at: float = field(default=0.0, repr=False)
    _pending: float = field(default=0.0, repr=False)
    _measure_residual: bool = field(default=False, repr=False)
    _guess: float | None = field(default=None, repr=False)
    _state: EStopState | None = field(default=None, repr=False)
    _limit_plan: BrakingPlan | None = field(default=None, repr=False)   # X when only the fallback is left

    # -- outputs -----------------------------------------------------------------------------------
    @property
    def braking(self) -> bool:
        return self.mode == BRAKING

    @property
    def stop_time(self) -> float:
        """Predicted time from the e-stop to rest (s); 0 before an e-stop."""
        return 0.0 if self.plan is None else self.origin - self._latched_at + self.plan.duration

    @property
    def safety_limit(self) -> float:
        """X (m) relative to the trolley at the start of the plan, in the plant's x axis."""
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
        if self.mode == BRAKING and h > self.plan.duration:
            raise ValueError(f"communication step size {h!r} s is longer than the whole stop "
                             f"({self.plan.duration:.6g} s): the braking command cannot be held that long")
        guess, self._guess = self._guess, None
        if guess is not None and self.mode == BRAKING and t == self.origin and h != guess:
            self._replan(t, h, guess)
        if self.mode == DRIVE and m.e_stop:
            delivered = self._delivered if self._delivered and self._delivered[0] == t else None
            self._latch(t, t + h if delivered else t, m, delivered[1] if delivered else None, h)
        elif self.mode == REST and not m.e_stop:
            self.mode, self.plan = DRIVE, None
        if self.mode == BRAKING and t + h >= self.origin + self.plan.duration - 1e-9 * max(h, 1e-9):
            self.mode, self._measure_residual = REST, True
            self.log("info", f"plan complete at t = {t + h:.6g} s (e-stop to rest {self.stop_time:.6g} s)")
        self._last_step = h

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
            return self._pending
        eps = 1e-9 * (self.plan.cycle_time or 1e-3)
        return _clip(self.plan.direction * self.plan.command_at(tau + eps), self.rig.a_max)

    def _latch(self, seen: float, origin: float, m: Measurement, pending: float | None, h: float):
        """Plan from the state at `origin` (measured at `seen`, advanced under `pending` if origin > seen)."""
        state = EStopState(m.v_trolley, m.theta, m.dtheta)
        if origin > seen:
            w, L = self.rig.omega, self.rig.length
            ahead = PiecewiseInput([seen, origin], [[pending]], w, L,
                                   PlantState(0.0, m.v_trolley, complex(m.dtheta, w * m.theta))).end
            state = EStopState(ahead.v, ahead.z.imag / w, ahead.z.real)
        cycle = self.cycle_time or h
        self._latched_at, self.origin, self._pending = seen, origin, pending or 0.0
        if abs(state.speed) < AT_REST_SPEED and math.hypot(state.angle, state.rate / self.rig.omega) < AT_REST_SWING:
            state = EStopState(0.0)
        self._state = state
        self.plan, self.feasible = self._plan_with_fallback(state, cycle)
        self.mode = BRAKING if self.plan.duration > 0 else REST
        self.log("info", f"e-stop latched at t = {seen:.6g} s: {self.plan.name}, stop in {self.stop_time:.6g} s, "
                 f"safety limit {self.safety_limit:.6g} m")

    def _replan(self, t: float, h: float, guess: float) -> None:
        """Latched by a command on a guessed cycle (the previous step), but the step at the e-stop is h:
        plan again on h, kept if it starts with the command already delivered at t."""
        old = self.plan, self.feasible
        self.plan, self.feasible = self._plan_with_fallback(self._state, h)
        if self._delivered is None or self._delivered[0] != t or self._value(t, None) != self._delivered[1]:
            self.plan, self.feasible = old
            self.log("warning", f"e-stop planned on a {guess:.6g} s cycle, but the step at the e-stop is {h:.6g} s")
            return
        self.log("info", f"e-stop re-planned on the {h:.6g} s step at the e-stop (not the previous {guess:.6g} s): "
                 f"{self.plan.name}, stop in {self.stop_time:.6g} s")

    def _plan_with_fallback(self, state: EStopState, cycle: float | None) -> tuple[BrakingPlan, bool]:
        """The requested plan; else the same without robustness, more steps, poly, the time-optimal stop."""
        n = self.inputs
        wanted = (self.family, n, self.robust)
        candidates = [wanted] + [c for c in [(self.family, n, 0.0), ("steps", max(n, 5), 0.0), ("steps", 8, 0.0),
                                             ("poly", max(n, 5), 0.0), ("time-optimal", 3, 0.0)] if c != wanted]
        self._limit_plan = None
        for family, count, robust in dict.fromkeys(candidates):
            plan = plan_stop(self.rig, state, family, count, cycle_time=cycle, robust=robust)
            if plan.safety_limit is not None:
                self._limit_plan = plan     # an infeasible plan still has its braking stage and X
            if plan.feasible:
                if (family, count, robust) != wanted:
                    self.log("warning", f"the requested {self.family} plan (N = {n}, robust {self.robust:g}) is "
                             f"infeasible here; fell back to {plan.name}")
                return plan, True
            self.log("warning", f"{plan.name} infeasible: {plan.reason}")
        self.log("error", "no shaping family meets the limits: full deceleration until the trolley stands")
        return torb(self.rig, state), False

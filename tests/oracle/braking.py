"""The braking stage (paper eqs. 8–11, method.md §2): full deceleration until the payload's farthest point.

From cruise (payload at rest relative to the trolley) the payload velocity
x_p'(t) = v_c - a t + (a/w) sin(w t) first returns to zero at t_d = α/w with

    α - sin α = w v_c / a                                  (eq. 11)

and the safety limit is X = x_p(t_d) = v_c t_d - a t_d²/2 + (a/w²)(1 - cos α).

From a general state (v0, θ0, θ0') the same full deceleration is applied. Under u'' = -a every
position x_p(t) and u(t) is the smallest any admissible input can reach (the kernel t - sin(wt)/w of
x_p is non-negative), so the farthest point that *must* be reached is the maximum over t ≥ 0 of
max(u, x_p) under full deceleration; t_d is the time of that maximum and X its value. When the payload
moves forward this is the first zero of the payload velocity (eq. 11 from cruise). When the payload is
already moving backwards (x_p'(0) ≤ 0) while the trolley still moves forward, braking continues to the
later of: the trolley's stop (u' = 0), or the payload's next forward maximum if it comes farther.
As applied (`apply_braking`, what the planner and the controller both use): on a controller's cycle
grid the braking lasts whole cycles, and where full deceleration would break v_max or the rear limit the
limited braking of limited_braking.py replaces it.
Everything here is in the travel frame (x forward in the direction of travel).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from cranebrake.rig import EStopState, Rig

from . import extrema
from .limited_braking import limited_braking
from .response import PiecewiseInput, PlantState, evolve

REAR_TOL = 1e-10          # m: allowed pass of the rear limit by rounding


@dataclass(frozen=True)
class BrakingStage:
    """Result of the braking stage in the travel frame.

    alpha = w t_d (rad), duration t_d (s), safety_limit X (m, from the trolley at the e-stop),
    start: plant state at the e-stop, end: plant state at t_d (u, u', z = θ' + i w θ).
    """

    alpha: float
    duration: float
    safety_limit: float
    start: PlantState
    end: PlantState


def alpha_minus_sin(alpha: float) -> float:
    """α - sin α without cancellation for small α (series below 0.1)."""
    if abs(alpha) < 0.1:
        a2 = alpha * alpha
        return alpha * a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0)))
    return alpha - math.sin(alpha)


def solve_alpha(ratio: float) -> float:
    """The root α ≥ 0 of α - sin α = ratio (eq. 11), to machine precision (Brent on a bracket)."""
    if ratio <= 0.0:
        return 0.0
    upper = ratio + 1.0  # α - sin α ≥ α - 1
    lower = min((6.0 * ratio) ** (1.0 / 3.0), upper) * 0.5
    return brentq(lambda x: alpha_minus_sin(x) - ratio, lower if alpha_minus_sin(lower) < ratio else 0.0,
                  upper, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)


def decelerated(rig: Rig, start: PlantState, t: np.ndarray):
    """u, x_p, x_p' and z under u'' = -a from `start` at t = 0 (closed form of eq. 1); floats for a float t."""
    a, w, L = rig.a_max, rig.omega, rig.length
    if isinstance(t, (float, int)):
        _, v, u, z = evolve(w, L, start.u, start.v, complex(start.z), (-a,), float(t))
        return u, u - L * z.imag / w, v - L * z.real, z
    t = np.asarray(t, dtype=float)
    rot = np.exp(1j * w * t)
    z = rot * start.z + 1j * a / (w * L) * (rot - 1.0)
    u = start.u + start.v * t - 0.5 * a * t * t
    x_p = u - L * z.imag / w
    v_p = start.v - a * t - L * z.real
    return u, x_p, v_p, z


def braking_stage(rig: Rig, state: EStopState) -> BrakingStage:
    """Full deceleration from `state` (already in the travel frame) to the farthest point (eq. 11)."""
    a, w, L = rig.a_max, rig.omega, rig.length
    start = PlantState.at_estop(state, w)
    if state.angle == 0.0 and state.rate == 0.0:
        if state.speed <= 0.0:
            return BrakingStage(0.0, 0.0, 0.0, start, start)
        alpha = solve_alpha(w * state.speed / a)
        return _stage_at(rig, start, alpha / w)
    # General state: candidates are t = 0, the trolley's stop and every downward zero of x_p'.
    horizon = (abs(start.v) + L * abs(start.z) + 2.0 * a / w) / a + rig.period
    grid = np.linspace(0.0, horizon, int(math.ceil(horizon / rig.period * 64)) + 2)
    _, _, v_p, _ = decelerated(rig, start, grid)
    candidates = [0.0, max(start.v, 0.0) / a]
    for i in np.nonzero((v_p[:-1] > 0.0) & (v_p[1:] <= 0.0))[0]:
        f = lambda t: float(decelerated(rig, start, t)[2])
        candidates.append(grid[i + 1] if v_p[i + 1] == 0.0 else
                          brentq(f, grid[i], grid[i + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps))
    times = np.array(candidates)
    u, x_p, _, _ = decelerated(rig, start, times)
    best = int(np.argmax(np.maximum(u, x_p)))
    return _stage_at(rig, start, float(times[best]))


def _stage_at(rig: Rig, start: PlantState, t_d: float) -> BrakingStage:
    u, x_p, _, z = decelerated(rig, start, t_d)
    limit = max(float(u), float(x_p))
    end = PlantState(float(u), start.v - rig.a_max * t_d, complex(z))
    return BrakingStage(rig.omega * t_d, t_d, limit, start, end)


@dataclass(frozen=True)
class AppliedStage(BrakingStage):
    """The braking stage as applied: on a cycle grid it lasts a whole number of cycles (≥ t_d).

    `breaks`, `levels`: its command u'' (constant levels); empty = full deceleration over the stage."""

    duration_applied: float = 0.0
    breaks: tuple[float, ...] = ()
    levels: tuple[float, ...] = ()

    def command(self, a_max: float):
        """(breaks, [[level], ...]) of the braking command on [0, duration_applied]."""
        if self.levels:
            return list(self.breaks), [[level] for level in self.levels]
        return ([0.0, self.duration_applied], [[-a_max]]) if self.duration_applied > 0 else ([0.0], [])


def apply_braking(rig: Rig, state: EStopState, cycle: float | None) -> AppliedStage:
    """Eq. 11 in the travel frame; with a cycle time the braking lasts ceil(t_d / h) cycles, so the
    payload's farthest point X is still reached inside the braking stage. When that braking would break
    the rig's speed limit or rear limit, the limited braking of limited_braking.py replaces it."""
    stage = braking_stage(rig, state)
    t_apply = stage.duration
    if cycle:
        t_apply = math.ceil(stage.duration / cycle - 1e-9) * cycle
    u, _, _, z = decelerated(rig, stage.start, t_apply)
    end = PlantState(float(u), stage.start.v - rig.a_max * t_apply, complex(z))
    applied = AppliedStage(stage.alpha, stage.duration, stage.safety_limit, stage.start, end, t_apply)
    if not _breaks_limits(rig, applied) or state.speed > (rig.v_max or math.inf):
        return applied
    t_d, limit, t_apply, breaks, levels = limited_braking(rig, stage.start, cycle)
    response = PiecewiseInput(breaks, np.asarray(levels, float).reshape(-1, 1), rig.omega, rig.length, stage.start)
    return AppliedStage(rig.omega * t_d, t_d, limit, stage.start, response.end, duration_applied=t_apply,
                        breaks=tuple(breaks), levels=tuple(levels))


def _breaks_limits(rig: Rig, stage: AppliedStage) -> bool:
    """Whether full deceleration over the applied stage passes -v_max or the rear limit."""
    if rig.v_max is not None and stage.end.v < -rig.v_max:
        return True
    if rig.rear_limit is None:
        return False
    return braking_lowest(rig, stage) < -rig.rear_limit


def braking_lowest(rig: Rig, stage: AppliedStage) -> float:
    """min of the trolley and payload positions (m) over the applied braking stage; with no braking
    (t_d = 0: the payload already at rest or moving back) their positions at the e-stop."""
    breaks, levels = stage.command(rig.a_max)
    if len(breaks) < 2:
        start = stage.start
        return min(start.u, start.u - rig.length * start.z.imag / rig.omega)   # x_p = u - L θ
    return lowest_position(PiecewiseInput(breaks, levels, rig.omega, rig.length, stage.start), rig.period)


def lowest_position(response: PiecewiseInput, period: float) -> float:
    """min over the input of the trolley and payload positions (m)."""
    return min(extrema.min_position(response, period, which)[0] for which in ("trolley", "payload"))


def broken_limit(rig: Rig, travel: EStopState, stage: AppliedStage) -> str:
    """Why no shaping can hold the rig's limits after the applied braking `stage` from `travel` (the
    speed at the e-stop or at the end of the braking beyond v_max, or the braking past the rear limit),
    else ''."""
    return _speed_limit_broken(rig, travel, stage) or _rear_limit_broken(rig, stage)


def _speed_limit_broken(rig: Rig, travel: EStopState, stage) -> str:
    """Why |u'| ≤ v_max cannot hold (speed at the e-stop, or at the end of the forced braking), else ''."""
    if rig.v_max is None:
        return ""
    for when, speed in (("at the e-stop", travel.speed), ("at the end of the braking stage", stage.end.v)):
        if abs(speed) > rig.v_max * (1 + 1e-12):
            return f"the trolley speed {speed:.6g} m/s {when} already exceeds v_max = {rig.v_max:g} m/s"
    return ""


def _rear_limit_broken(rig: Rig, stage: AppliedStage) -> str:
    """Why trolley and payload cannot stay within the rear limit (already broken by the braking), else ''."""
    if rig.rear_limit is None:
        return ""
    lowest = braking_lowest(rig, stage)
    if lowest < -rig.rear_limit - REAR_TOL:
        return (f"the braking stage already takes the trolley or payload {-lowest:.6g} m behind the e-stop "
                f"point, beyond the rear limit R = {rig.rear_limit:g} m")
    return ""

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
Everything here is in the travel frame (x forward in the direction of travel). The stage is computed by the
C core (cranebrake/core/cb_braking.c, eq. 11's root by Brent's method in cb_root.c, through ctypes).
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from . import _core, extrema
from ._core import ENOSPACE, lib
from .response import PiecewiseInput, PlantState
from .rig import EStopState, Rig

REAR_TOL = 1e-10          # m: allowed pass of the rear limit by rounding (cb_braking.h: CB_REAR_TOL)
_D = ctypes.c_double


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


def c_rig(rig: Rig) -> _core.Rig:
    """The rig as the core takes it (cb_rig: math.inf for no v_max or no rear limit)."""
    return _core.Rig(rig.length, rig.a_max, rig.gravity, math.inf if rig.v_max is None else rig.v_max,
                     math.inf if rig.rear_limit is None else rig.rear_limit)


def c_state(state: PlantState) -> _core.State:
    z = complex(state.z)
    return _core.State(state.u, state.v, (_D * 2)(z.real, z.imag))


def plant_state(s: _core.State) -> PlantState:
    return PlantState(s.u, s.v, complex(s.z[0], s.z[1]))


def _call(name: str, *args) -> None:
    function = getattr(lib, name)
    _core.check(function(*args, None, 0), name, lambda reason, size: function(*args, reason, size))


def alpha_minus_sin(alpha: float) -> float:
    """α - sin α without cancellation for small α (series below 0.1): the left side of eq. 11."""
    return lib.cb_alpha_minus_sin(float(alpha))


def solve_alpha(ratio: float) -> float:
    """The root α ≥ 0 of α - sin α = ratio (eq. 11), to machine precision (Brent on a bracket)."""
    alpha = _D()
    _call("cb_solve_alpha", float(ratio), ctypes.byref(alpha))
    return alpha.value


def decelerated(rig: Rig, start: PlantState, t):
    """u, x_p, x_p' and z under u'' = -a from `start` at t = 0 (closed form of eq. 1); floats for a float t,
    arrays of t's shape otherwise."""
    r, s, out = ctypes.byref(c_rig(rig)), ctypes.byref(c_state(start)), (_D * 5)()
    if isinstance(t, (float, int)):
        lib.cb_decelerated(r, s, float(t), out)
        return out[0], out[1], out[2], complex(out[3], out[4])
    t = np.asarray(t, dtype=float)
    values = np.empty((5,) + t.shape)
    for index, time in np.ndenumerate(t):
        lib.cb_decelerated(r, s, float(time), out)
        values[(slice(None),) + index] = out[:]
    return values[0], values[1], values[2], values[3] + 1j * values[4]


def braking_stage(rig: Rig, state: EStopState) -> BrakingStage:
    """Full deceleration from `state` (already in the travel frame) to the farthest point (eq. 11)."""
    stage = _core.Stage()
    _call("cb_braking_stage", ctypes.byref(c_rig(rig)), state.speed, state.angle, state.rate, ctypes.byref(stage))
    return BrakingStage(stage.alpha, stage.duration, stage.safety_limit, plant_state(stage.start),
                        plant_state(stage.end))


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


def command_of(stage: _core.Stage, work: np.ndarray) -> tuple[list[float], list[float]]:
    """The limited braking's command (breaks, levels) of a cb_stage, read from the workspace it points into."""
    at = (stage.breaks - work.ctypes.data) // work.itemsize, (stage.levels - work.ctypes.data) // work.itemsize
    return work[at[0]:at[0] + stage.segments + 1].tolist(), work[at[1]:at[1] + stage.segments].tolist()


def stage_of(stage: _core.Stage, work: np.ndarray | None) -> AppliedStage:
    """The AppliedStage of a cb_stage whose command (if limited) is in `work`."""
    breaks = levels = ()
    if stage.limited:
        breaks, levels = map(tuple, command_of(stage, work))
    return AppliedStage(stage.alpha, stage.duration, stage.safety_limit, plant_state(stage.start),
                        plant_state(stage.end), stage.duration_applied, breaks, levels)


def apply_braking(rig: Rig, state: EStopState, cycle: float | None) -> AppliedStage:
    """Eq. 11 in the travel frame; with a cycle time the braking lasts ceil(t_d / h) cycles, so the
    payload's farthest point X is still reached inside the braking stage. When that braking would break
    the rig's speed limit or rear limit, the limited braking of limited_braking.py replaces it."""
    r, h, stage, work = c_rig(rig), float(cycle) if cycle else 0.0, _core.Stage(), None
    args = [ctypes.byref(r), state.speed, state.angle, state.rate, h, None, 0, ctypes.byref(stage)]
    status = lib.cb_apply_braking(*args, None, 0)
    if status == ENOSPACE:  # the limited braking: its command needs a workspace (cb_braking_work_size)
        start = _core.State(0.0, state.speed, (_D * 2)(state.rate, rig.omega * state.angle))
        size = lib.cb_braking_work_size(ctypes.byref(r), ctypes.byref(start), h)
        work = np.empty(size)
        args[5:7] = work.ctypes.data, size
        status = lib.cb_apply_braking(*args, None, 0)
    _core.check(status, "cb_apply_braking", lambda reason, size: lib.cb_apply_braking(*args, reason, size))
    return stage_of(stage, work)


def braking_lowest(rig: Rig, stage: AppliedStage) -> float:
    """min of the trolley and payload positions (m) over the applied braking stage; with no braking
    (t_d = 0: the payload already at rest or moving back) their positions at the e-stop."""
    breaks, levels = stage.command(rig.a_max)
    return _lowest(rig, stage.start, breaks, [row[0] for row in levels])


def _lowest(rig: Rig, start: PlantState, breaks, levels) -> float:
    b, c = np.ascontiguousarray(breaks, dtype=float), np.ascontiguousarray(levels, dtype=float)
    segments = len(c) if len(b) >= 2 else 0
    work, lowest = np.empty(5 * segments + 4), _D()
    _call("cb_braking_lowest", ctypes.byref(c_rig(rig)), ctypes.byref(c_state(start)), segments, b.ctypes.data,
          c.ctypes.data, work.ctypes.data, work.size, ctypes.byref(lowest))
    return lowest.value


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

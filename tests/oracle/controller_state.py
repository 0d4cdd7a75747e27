"""Frozen oracle: cranebrake/controller_state.py before the controller moved into the C core (the braking
stage stays the library's: see controller.py here).

The e-stop controller's state between calls, in small objects (controller.py): the latch, the braking
window at the start of every plan, and the tracking of variable steps."""
from __future__ import annotations

from dataclasses import dataclass

from cranebrake.braking import AppliedStage, apply_braking
from cranebrake.rig import EStopState, Rig


@dataclass(frozen=True)
class Latch:
    """The latched e-stop: when it was seen (s), the command held until the plan starts (m/s²), and the
    state the plan starts from."""

    seen: float = 0.0
    pending: float = 0.0
    state: EStopState | None = None


@dataclass(frozen=True)
class BrakingWindow:
    """The closed-form start of every plan the fallback chain can return, for one e-stop state and cycle:
    the shaping plans brake at -a_max for the applied braking stage (`stage`: eq. 11 on the cycle grid),
    full deceleration for |v| / a_max; -a_max (`command`, plant axis) holds for tau + eps < `length`, the
    shorter of the two (eps: the replay's 1e-9 of a cycle, or 1e-12 s for full deceleration, which has no
    grid). `safety_limit`: the braking stage's X in the plant axis."""

    stage: AppliedStage | None = None
    length: float = 0.0
    eps: float = 0.0
    command: float = 0.0
    safety_limit: float = 0.0

    @classmethod
    def of(cls, rig: Rig, state: EStopState, cycle: float) -> "BrakingWindow":
        direction = state.travel_direction(rig.length)
        stage = apply_braking(rig, state.in_travel_frame(direction), cycle)
        return cls(stage, min(stage.duration_applied, abs(state.speed) / rig.a_max), max(1e-9 * cycle, 1e-12),
                   float(min(max(direction * -rig.a_max, -rig.a_max), rig.a_max)), direction * stage.safety_limit)

    @property
    def open(self) -> bool:
        """Whether the window covers the first command."""
        return self.eps < self.length


@dataclass
class StepTracking:
    """Variable steps: the plan's cycle, the step size the stop began with, whether commands track the
    plan's speed (the grid is lost) and the largest step seen (s)."""

    cycle: float = 0.0
    braking_step: float | None = None
    tracking: bool = False
    largest_step: float = 0.0

    def follow(self, t: float, h: float, origin: float, fixed_cycle: bool) -> None:
        """From the first step of another size on (than the plan's cycle, or with a fixed cycle time, than
        the first step of the stop), commands track the plan's speed."""
        self.largest_step = max(self.largest_step, h)
        if self.tracking or t + h <= origin:
            return
        if self.braking_step is None:
            self.braking_step = self.cycle if not fixed_cycle else h
        self.tracking = abs(h - self.braking_step) > 1e-9 * self.braking_step

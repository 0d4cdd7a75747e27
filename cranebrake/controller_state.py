"""The e-stop controller's state between calls, in small objects: the latch and the braking window at the start
of every plan. The state itself lives in the C core (core/cb_controller.c: cb_window, the latch, the tracking
of variable steps); controller.py shows it through these (EStopController._latched, ._window), and
BrakingWindow.of is the Python statement of cb_controller.c's open_window."""
from __future__ import annotations

from dataclasses import dataclass

from .braking import AppliedStage, apply_braking
from .rig import EStopState, Rig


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

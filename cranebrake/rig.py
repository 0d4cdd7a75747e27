"""The crane rig and the state at the e-stop (method.md §1), with input validation.

SI units throughout. `x` points in the direction of travel at the e-stop; the swing angle `theta` is
positive when the payload hangs behind the trolley (x_p = u - L*theta), so braking makes theta < 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .schema import STANDARD_GRAVITY, check, check_optional, require_finite, require_positive

__all__ = ["Rig", "EStopState", "STANDARD_GRAVITY", "require_finite", "require_positive"]


@dataclass(frozen=True)
class Rig:
    """Cable length L (m), acceleration limit a_max (m/s²), gravity g (m/s²), optional speed limit v_max (m/s)
    and optional rear limit R (m): trolley and payload stay within R behind the trolley's e-stop position."""

    length: float
    a_max: float
    gravity: float = STANDARD_GRAVITY
    v_max: float | None = None
    rear_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("length", "a_max", "gravity"):       # ranges: cranebrake/schema.py
            object.__setattr__(self, name, check(name, getattr(self, name)))
        for name in ("v_max", "rear_limit"):               # None = no limit
            object.__setattr__(self, name, check_optional(name, getattr(self, name)))

    @property
    def omega(self) -> float:
        """Natural frequency w = sqrt(g/L) in rad/s (eq. 2)."""
        return math.sqrt(self.gravity / self.length)

    @property
    def period(self) -> float:
        """Swing period 2π/w in s."""
        return 2.0 * math.pi / self.omega


@dataclass(frozen=True)
class EStopState:
    """Measured state at the e-stop: trolley speed (m/s, either sign), swing angle (rad) and rate (rad/s).

    The defaults describe cruise: the payload at rest relative to the trolley.
    """

    speed: float
    angle: float = 0.0
    rate: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", check("speed", self.speed))
        object.__setattr__(self, "angle", check("angle", self.angle, "initial angle"))
        object.__setattr__(self, "rate", check("rate", self.rate, "initial rate"))

    def travel_direction(self, length: float) -> int:
        """+1 or -1: the sign of the trolley speed; at standstill the sign of the payload's motion or offset."""
        for value in (self.speed, self.speed - length * self.rate, -self.angle):
            if value != 0.0:
                return 1 if value > 0 else -1
        return 1

    def in_travel_frame(self, direction: int) -> "EStopState":
        """The same state seen with x mirrored so that the direction of travel is +x."""
        return EStopState(direction * self.speed, direction * self.angle, direction * self.rate)

    def is_at_rest(self) -> bool:
        return self.speed == 0.0 and self.angle == 0.0 and self.rate == 0.0

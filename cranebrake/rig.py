"""The crane rig and the state at the e-stop (method.md §1), with input validation.

SI units throughout. `x` points in the direction of travel at the e-stop; the swing angle `theta` is
positive when the payload hangs behind the trolley (x_p = u - L*theta), so braking makes theta < 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

STANDARD_GRAVITY = 9.81  # m/s², the paper's value


def require_finite(name: str, value: float) -> float:
    """Return `value` as float, or raise ValueError naming it when it is NaN or infinite."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number!r}")
    return number


def require_positive(name: str, value: float, upper: float = math.inf) -> float:
    """Return `value` as float, or raise ValueError naming it unless it is finite, > 0 and ≤ upper."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {number!r}")
    if number > upper:
        raise ValueError(f"{name} must be at most {upper:g}, got {number!r}")
    return number


def require_non_negative(name: str, value: float, upper: float = math.inf) -> float:
    """Return `value` as float, or raise ValueError naming it unless it is finite, ≥ 0 and ≤ upper."""
    number = require_finite(name, value)
    if not 0.0 <= number <= upper:
        raise ValueError(f"{name} must be within [0, {upper:g}], got {number!r}")
    return number


def require_within(name: str, value: float, bound: float) -> float:
    """Return `value` as float, or raise ValueError naming it unless it is finite and |value| ≤ bound."""
    number = require_finite(name, value)
    if abs(number) > bound:
        raise ValueError(f"{name} must be within ±{bound:g}, got {number!r}")
    return number


# Physical ranges beyond which an input is a mistake, not a crane (and numerics would overflow).
MAX_LENGTH, MAX_ACCEL, MAX_GRAVITY, MAX_SPEED, MAX_RATE = 1e4, 1e3, 1e3, 1e3, 1e3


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
        object.__setattr__(self, "length", require_positive("length", self.length, MAX_LENGTH))
        object.__setattr__(self, "a_max", require_positive("a_max", self.a_max, MAX_ACCEL))
        object.__setattr__(self, "gravity", require_positive("gravity", self.gravity, MAX_GRAVITY))
        if self.v_max is not None:
            object.__setattr__(self, "v_max", require_positive("v_max", self.v_max, MAX_SPEED))
        if self.rear_limit is not None:
            object.__setattr__(self, "rear_limit", require_non_negative("rear limit", self.rear_limit, MAX_LENGTH))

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
        object.__setattr__(self, "speed", require_within("speed", self.speed, MAX_SPEED))
        object.__setattr__(self, "angle", require_finite("initial angle", self.angle))
        object.__setattr__(self, "rate", require_within("initial rate", self.rate, MAX_RATE))
        if abs(self.angle) >= math.pi / 2:
            raise ValueError(f"initial angle must be within ±π/2 rad, got {self.angle!r}")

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

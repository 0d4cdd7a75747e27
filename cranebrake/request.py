"""One emergency-stop request: the rig, the state at the e-stop and the plan options, in the schema's names.

`StopRequest` is what `Planner.calculate` plans (Ruckig's InputParameter). Every field is a quantity of
cranebrake/schema.py, checked there when the request is made; `rig` and `state` are its physics views.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from .rig import EStopState, Rig
from .schema import STANDARD_GRAVITY, check, check_duration, check_optional

# the words the messages use for a field where they are not its name
LABELS = {"angle": "initial angle", "rate": "initial rate", "robust": "robust tolerance", "cycle_time": "cycle time",
          "max_shaping_time": "max shaping time", "shaping_time": "shaping time"}
OPTIONAL = ("v_max", "rear_limit", "cycle_time")   # None = no limit, continuous


@dataclass(frozen=True, kw_only=True)
class StopRequest:
    """An e-stop to plan: cable length (m), a_max (m/s²), gravity (m/s²), optional v_max (m/s) and rear limit
    (m); trolley speed (m/s), swing angle (rad) and rate (rad/s) at the e-stop; the shaping family and its N
    (ignored by families that take none), an optional fixed shaping time or longest one searched (s), an
    optional controller cycle (s) and the robust tolerance E."""

    length: float
    a_max: float
    gravity: float = STANDARD_GRAVITY
    v_max: float | None = None
    rear_limit: float | None = None
    speed: float
    angle: float = 0.0
    rate: float = 0.0
    family: str = "steps"
    inputs: int = 4
    shaping_time: float | None = None
    max_shaping_time: float | None = None
    cycle_time: float | None = None
    robust: float = 0.0

    def __post_init__(self) -> None:
        from .families import get_family   # (here: the command line builds requests without the solvers)

        def put(name, value):
            object.__setattr__(self, name, value)

        for name in ("length", "a_max", "gravity", "v_max", "rear_limit", "speed", "angle", "rate"):
            put(name, (check_optional if name in OPTIONAL else check)(name, getattr(self, name), LABELS.get(name)))
        if get_family(self.family).uses_inputs:   # (the family table checks the name)
            put("inputs", check("inputs", self.inputs))
        for name in ("robust", "cycle_time"):
            put(name, (check_optional if name in OPTIONAL else check)(name, getattr(self, name), LABELS[name]))
        period = self.rig.period
        for name in ("max_shaping_time", "shaping_time"):
            if getattr(self, name) is not None:
                put(name, check_duration(name, getattr(self, name), period, LABELS[name]))

    @classmethod
    def of(cls, rig: Rig, state: EStopState, **options) -> "StopRequest":
        """The request for `rig` at the e-stop `state`, with the plan `options` (family, inputs, ...)."""
        return cls(length=rig.length, a_max=rig.a_max, gravity=rig.gravity, v_max=rig.v_max,
                   rear_limit=rig.rear_limit, speed=state.speed, angle=state.angle, rate=state.rate, **options)

    @property
    def rig(self) -> Rig:
        return Rig(self.length, self.a_max, self.gravity, self.v_max, self.rear_limit)

    @property
    def state(self) -> EStopState:
        return EStopState(self.speed, self.angle, self.rate)


FIELDS = tuple(f.name for f in fields(StopRequest))   # every one a quantity of the schema

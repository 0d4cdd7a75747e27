"""The fallback chain: the requests the controller tries, in order, when the requested stop is infeasible.

`FALLBACK` is data: each `Variant` changes the requested stop (family, N, robustness); `variants(request)`
is the request followed by its variants, each once. After the last, the controller decelerates fully.
The core's chain (cb_plan.c's cb_plan_with_fallback) holds the same table.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from .families import get_family
from .request import StopRequest


@dataclass(frozen=True)
class Variant:
    """The requested stop with another family (None: the requested one), N = `inputs` (None: the requested N,
    at least `min_inputs`) and robust tolerance `robust`."""

    family: str | None = None
    inputs: int | None = None
    min_inputs: int = 0
    robust: float = 0.0

    def of(self, request: StopRequest) -> StopRequest:
        family = self.family or request.family
        inputs = self.inputs if self.inputs is not None else max(request.inputs, self.min_inputs)
        own_time = get_family(family).solver is not None   # it chooses its own shaping time
        return replace(request, family=family, inputs=inputs, robust=self.robust,
                       shaping_time=None if own_time else request.shaping_time)


FALLBACK = (
    Variant(),                              # the same without robustness
    Variant("steps", min_inputs=5),         # more steps
    Variant("steps", inputs=8),
    Variant("poly", min_inputs=5),
    Variant("time-optimal", inputs=3),      # the shortest stop within X
)


def variants(request: StopRequest) -> list[StopRequest]:
    """`request`, then its FALLBACK variants, each distinct request once."""
    return list(dict.fromkeys([request] + [variant.of(request) for variant in FALLBACK]))

"""Step patterns for driving the planner + plant pair the ways other hosts do.

Our one master loop (:class:`~cranebrake_fmi.loop.MasterLoop`, through
:meth:`CosimSession.run <cranebrake_fmi.master.CosimSession.run>`) takes an ordering of the calls at each
communication point (``order``, :data:`ORDERINGS`: ``plant-first`` and ``planner-first`` Gauss-Seidel,
``jacobi``), any sequence of step sizes (``steps``) and real-time pacing (``pace``, ``step_times``).
This module makes the step sequences (:func:`step_pattern`: fixed, random, switching at the e-stop)
and gives the swing the braking stage leaves (:func:`swing_at_braking_end`), what a random-step run is
measured against.
"""
from __future__ import annotations

from typing import List

import numpy as np

from .loop import ORDERINGS
from .scenario import Scenario

__all__ = ["ORDERINGS", "PATTERNS", "step_pattern", "swing_at_braking_end"]

PATTERNS = ("fixed", "random", "switch")


def step_pattern(pattern: str, horizon: float, step: float, estop_time: float = 0.0, seed: int = 0,
                 low: float = 5e-4, high: float = 5e-3) -> List[float]:
    """Step sizes covering [0, horizon]: ``fixed`` (all `step`), ``random`` (uniform in [low, high],
    seeded), ``switch`` (`step` until the first point at or after estop_time, then 2 * step)."""
    if pattern not in PATTERNS:
        raise ValueError(f"pattern must be one of {', '.join(PATTERNS)}, got {pattern!r}")
    rng = np.random.default_rng(seed)
    steps, t = [], 0.0
    while t < horizon:
        if pattern == "fixed":
            h = step
        elif pattern == "random":
            h = float(rng.uniform(low, high))
        else:
            h = step if t < estop_time - 1e-9 * step else 2 * step
        steps.append(h)
        t += h
    return steps


def swing_at_braking_end(scenario: Scenario) -> float:
    """Swing amplitude (rad) at t_d of the braking stage from the scenario's cruise (eq. 11)."""
    from cranebrake.braking import braking_stage
    from cranebrake.rig import EStopState

    stage = braking_stage(scenario.rig, EStopState(abs(scenario.speed)))
    return abs(stage.end.z) / scenario.omega

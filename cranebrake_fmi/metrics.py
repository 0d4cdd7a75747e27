"""The metrics object of a co-simulated e-stop (``cranebrake cosim --json``, a sweep row's metric columns):
its keys, in order, and the one builder of it. Standard library only (the sweep imports it for every
command line)."""
from __future__ import annotations

__all__ = ["METRIC_KEYS", "metric_dict"]

METRIC_KEYS = ("engine", "stop_time", "predicted_stop_time", "plan_start_delay", "payload_max_excursion",
               "safety_limit", "residual_swing_amplitude", "peak_acceleration", "final_trolley_velocity",
               "plan_feasible", "excursion_above_limit", "excursion_within_steps",
               "excursion_between_steps_unchecked", "peak_reverse_speed", "trolley_min_position",
               "payload_min_position", "reverses_faster_than_travel", "shaper_active", "fallback")


def metric_dict(**values) -> dict:
    """The metrics object in :data:`METRIC_KEYS` order; every key must be given, and no other (a new
    metric is added to METRIC_KEYS and given by every builder: the co-simulation's and the library's)."""
    missing, unknown = set(METRIC_KEYS) - values.keys(), values.keys() - set(METRIC_KEYS)
    if missing or unknown:
        raise ValueError(f"metrics: missing {sorted(missing)}, unknown {sorted(unknown)}")
    return {key: values[key] for key in METRIC_KEYS}

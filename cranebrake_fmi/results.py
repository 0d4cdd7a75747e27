"""Results and metrics of a co-simulation: :class:`CosimResult` (the time series on the communication
grid and the planner's outputs at the end), its metrics (the JSON object of ``cranebrake cosim --json``,
built by :func:`cranebrake_fmi.metrics.metric_dict`), CSV and plot; :func:`from_columns` makes
a result from an external master's recorded columns.
"""
from __future__ import annotations

import csv
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from cranebrake.plan import FULL_DECELERATION, plan_name, reverses_faster

from .grid import on_grid
from .metrics import METRIC_KEYS, metric_dict  # noqa: F401 (METRIC_KEYS re-exported)
from .scenario import SHAPER_CODES, Scenario

__all__ = ["CosimResult", "METRIC_KEYS", "SERIES", "PLANT_OUTPUTS", "PLANNER_SUMMARY", "active_name",
           "metric_dict", "from_columns"]

SERIES = ("t", "a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload",
          "braking", "e_stop")
PLANT_OUTPUTS = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")
PLANNER_SUMMARY = ("stop_time", "safety_limit", "residual_swing")

def active_name(code: int, n_inputs: int, fallback: bool, scenario: Scenario) -> str:
    """The running family's plan name from the planner outputs shaper_active / n_inputs_active /
    fallback: e.g. proposed-steps-5, time-optimal, or full-deceleration (code 0). Only the requested
    plan carries the scenario's robustness (every fallback plan is planned without)."""
    if code == 0:
        return FULL_DECELERATION
    family = {c: name for name, c in SHAPER_CODES.items()}[code]
    return plan_name(family, n_inputs, 0.0 if fallback else scenario.robust)


# ------------------------------------------------------------------------------------------- result
@dataclass
class CosimResult:
    """Time series on the communication grid (value at t_k; ``a_cmd[k]`` is held over [t_k, t_k+1))
    plus the planner's discrete outputs at the end of the run.

    Positions are in the plant's x axis (x = 0 at t = 0). ``braking`` is the planner output read at
    t_k; ``e_stop`` what the master requested (t_k >= estop_time).
    """

    scenario: Scenario
    engine: str
    estop: str
    t: np.ndarray
    a_cmd: np.ndarray
    x_trolley: np.ndarray
    v_trolley: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    x_payload: np.ndarray
    v_payload: np.ndarray
    braking: np.ndarray
    e_stop: np.ndarray
    plan_feasible: bool = True
    predicted_stop_time: float = 0.0          # planner output stop_time (e-stop seen -> rest)
    planner_safety_limit: float = 0.0         # planner output, plant axis, rel. to the trolley at the plan start
    planner_residual_swing: float = 0.0       # planner output (see README: sampled one step before the end)
    shaper_active: Optional[str] = None       # name of the family running at the end (planner outputs
    fallback: bool = False                    # shaper_active, n_inputs_active, fallback; see active_name)
    wall_time: float = 0.0
    log: List[Tuple[str, int, str, str]] = field(default_factory=list)

    # -- indices ---------------------------------------------------------------------------------
    @property
    def direction(self) -> int:
        return -1 if self.scenario.speed < 0 else 1

    @property
    def estop_index(self) -> int:
        """First row at or after the e-stop (the communication point where the e-stop is requested)."""
        k = int(np.searchsorted(self.t, self.scenario.estop_time - 1e-9 * self.scenario.step))
        if k >= len(self.t):
            raise ValueError("the run ends before the e-stop")
        return k

    @property
    def plan_start_index(self) -> int:
        """The row of the plan's first command: the first row at or after the e-stop whose command leaves
        the cruise command (the one held before the e-stop, 0 from t = 0); failing that the first where the
        planner reports braking; the e-stop row itself when there was nothing to stop."""
        k_e = self.estop_index
        cruise = float(self.a_cmd[k_e - 1]) if k_e > 0 else 0.0
        for hits in (np.flatnonzero(self.a_cmd[k_e:] != cruise), np.flatnonzero(self.braking[k_e:])):
            if len(hits):
                return k_e + int(hits[0])
        return k_e

    @property
    def plan_start_delay(self) -> float:
        """Time from the e-stop's communication point to the plan's first command (s; 0 when the master
        hands the plan's command to the plant in the e-stop's own step), rounded to 1e-12 s."""
        return round(float(self.t[self.plan_start_index] - self.t[self.estop_index]), 12)

    @property
    def rest_index(self) -> Optional[int]:
        """First row after the plan start where braking is false again; None if still braking at the end."""
        k0 = self.plan_start_index
        if not self.braking[k0]:
            return k0
        off = np.flatnonzero(~self.braking[k0:])
        return k0 + int(off[0]) if len(off) else None

    @property
    def safety_limit_position(self) -> float:
        """The safety limit as an absolute position: trolley position at the plan start + X."""
        return float(self.x_trolley[self.plan_start_index] + self.planner_safety_limit)

    # -- metrics ---------------------------------------------------------------------------------
    def metrics(self) -> dict:
        """The JSON object of ``cranebrake cosim --json``.

        Distances are measured in the direction of travel. ``stop_time``: measured, from the e-stop
        (the communication point where it is requested) until braking goes false (None if still
        braking at the end). ``plan_start_delay``: from the e-stop to the plan's first command (s).
        ``payload_max_excursion``: max payload position after the e-stop and ``safety_limit`` (the
        planner's X) both relative to the trolley at the plan start; ``excursion_above_limit``: the
        first beyond the second. ``residual_swing_amplitude``: sqrt(θ² + (θ'/ω)²) at the end (rad).
        ``peak_acceleration``: max |a_cmd| from the e-stop on. ``predicted_stop_time``: the planner's
        stop_time output.
        """
        from .excursion import above_limit, payload_excursion

        k_e = self.estop_index
        d = self.direction
        rest = self.rest_index
        w = self.scenario.omega
        excursion = payload_excursion(self)
        limit = float(d * self.planner_safety_limit)
        return metric_dict(
            engine=self.engine,
            stop_time=None if rest is None else on_grid(self.t[rest] - self.t[k_e], self.scenario.step),
            predicted_stop_time=float(self.predicted_stop_time),
            plan_start_delay=self.plan_start_delay,
            payload_max_excursion=excursion["payload_max_excursion"],
            safety_limit=limit,
            residual_swing_amplitude=float(math.hypot(self.theta[-1], self.dtheta[-1] / w)),
            peak_acceleration=float(np.max(np.abs(self.a_cmd[k_e:]))),
            final_trolley_velocity=float(self.v_trolley[-1]),
            plan_feasible=bool(self.plan_feasible),
            excursion_above_limit=above_limit(excursion["payload_max_excursion"], limit),
            excursion_within_steps=excursion["excursion_within_steps"],
            excursion_between_steps_unchecked=excursion["excursion_between_steps_unchecked"],
            **self.reversal(),
            shaper_active=self.shaper_active,
            fallback=bool(self.fallback),
        )

    @property
    def trolley_final_position(self) -> float:
        """Trolley position at the end of the run relative to its e-stop position, direction of travel (m)."""
        return float(self.direction * (self.x_trolley[-1] - self.x_trolley[self.estop_index]))

    def reversal(self) -> dict:
        """How far the stop reverses, from the e-stop on, in the direction of travel: the fastest backward
        trolley speed (m/s, ≥ 0; exact, the velocity being piecewise linear), whether it exceeds the
        trolley's speed at the e-stop, and the rearmost trolley and payload positions relative to the
        trolley at the e-stop (m, negative = behind it), on the communication grid."""
        k_e, d = self.estop_index, self.direction
        origin = self.x_trolley[k_e]
        peak = float(max(0.0, np.max(-d * self.v_trolley[k_e:])))
        return {"peak_reverse_speed": peak,
                "trolley_min_position": float(np.min(d * (self.x_trolley[k_e:] - origin))),
                "payload_min_position": float(np.min(d * (self.x_payload[k_e:] - origin))),
                "reverses_faster_than_travel": reverses_faster(peak, float(self.v_trolley[k_e]))}

    def series(self) -> Dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in SERIES}

    def to_csv(self, path) -> None:
        """Write the time series (one row per communication point, full precision)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = self.series()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(SERIES)
            for k in range(len(self.t)):
                w.writerow([int(cols[n][k]) if n in ("braking", "e_stop") else
                            repr(on_grid(cols[n][k], self.scenario.step) if n == "t" else float(cols[n][k]))
                            for n in SERIES])

    def figure(self):
        """Command, positions with the safety limit X, swing angle: see :mod:`cranebrake_fmi.cosim_plot`."""
        from .cosim_plot import cosim_figure

        return cosim_figure(self)

    def plot(self, path) -> None:
        """Write :meth:`figure` to `path` (PNG)."""
        from cranebrake.plots import save_figure

        save_figure(self.figure(), path, dpi=120)


#: The columns an external master records for :func:`from_columns` ("component.variable").
RECORDED = ("planner.a_cmd", "planner.braking", "planner.plan_feasible", "planner.stop_time",
            "planner.safety_limit", "planner.residual_swing", "planner.shaper_active", "planner.fallback",
            "planner.n_inputs_active", *(f"plant.{v}" for v in PLANT_OUTPUTS))


def from_columns(scenario: Scenario, engine: str, estop: str, cols: Mapping[str, np.ndarray],
                 t0: float) -> CosimResult:
    """The result of an external master (libcosim, FMPy's simulate_ssp) from its recorded columns
    ("time" and :data:`RECORDED`); ``t0``: ``time.perf_counter()`` at the start of the run."""
    t = np.asarray(cols["time"], float)
    h = scenario.step
    get = lambda name: np.asarray(cols[name], float).copy()  # noqa: E731
    fallback = bool(np.asarray(cols["planner.fallback"])[-1])
    last = lambda name: float(np.asarray(cols[name])[-1]) if name in cols else math.nan  # noqa: E731
    return CosimResult(
        scenario, engine, estop, t, get("planner.a_cmd"), *(get(f"plant.{v}") for v in PLANT_OUTPUTS),
        braking=np.asarray(cols["planner.braking"], bool).copy(),
        e_stop=t >= scenario.estop_time - 1e-9 * h,
        plan_feasible=bool(np.asarray(cols["planner.plan_feasible"])[-1]),
        predicted_stop_time=last("planner.stop_time"),
        planner_safety_limit=last("planner.safety_limit"),
        planner_residual_swing=last("planner.residual_swing"),  # not an SSD connector: NaN in fmpy-ssp
        shaper_active=active_name(int(np.asarray(cols["planner.shaper_active"])[-1]),
                                  int(np.asarray(cols["planner.n_inputs_active"])[-1]), fallback, scenario),
        fallback=fallback, wall_time=_time.perf_counter() - t0)

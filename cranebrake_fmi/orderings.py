"""One small master for the ways an importer may drive the planner + plant pair (FMPy's low-level API).

`CosimSession` runs the contract's ordering as fast as it can on a fixed step. Real hosts differ, so
`run_ordered` takes, on a session's FMU instances:

- an ordering of the calls at each communication point t_k (`ORDERINGS`):
    - ``plant-first``: plant outputs -> set the planner's inputs -> read ``a_cmd`` -> set the plant's
      input -> doStep planner, doStep plant (Gauss-Seidel; `CosimSession`'s order);
    - ``planner-first``: plant outputs -> set the planner's inputs -> doStep planner -> read ``a_cmd``
      (the planner's output after its step) -> set the plant's input -> doStep plant (Gauss-Seidel);
    - ``jacobi``: read every output (plant outputs and ``a_cmd``) -> set every input -> doStep both;
- any sequence of step sizes (`step_pattern`: fixed, random, switching at the e-stop);
- optionally real-time pacing: each communication point starts at its wall-clock tick (time.sleep
  to the tick), and per point the wall time of its FMI calls and their end measured from the tick
  are recorded (a real-time host's view: the point misses its deadline if that end is after the
  next tick).

The e-stop is the planner's ``e_stop`` input, true from the first point t_k >= estop_time. The result
is a `CosimResult` (rows at the points t_k; ``a_cmd[k]`` is what the plant held over [t_k, t_k+1)).
"""
from __future__ import annotations

import time
from typing import List, Optional, Sequence

import numpy as np

from .master import CosimSession
from .results import PLANNER_SUMMARY, PLANT_OUTPUTS, CosimResult, active_name
from .scenario import Scenario

ORDERINGS = ("plant-first", "planner-first", "jacobi")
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


def run_ordered(session: CosimSession, scenario: Scenario, ordering: str, steps: Sequence[float], *,
                pace: bool = False, parameters=None, step_times: Optional[list] = None,
                until_rest: bool = False) -> CosimResult:
    """Run `scenario` (its estop_time and rig; its step is ignored) over `steps` with `ordering`.

    With `pace`, point k starts at wall-clock start + t_k. `step_times` gets, per point, (wall time of
    its FMI calls, their end minus the point's tick) in s. `until_rest`: end at the first point where
    the planner reports braking false again after the e-stop."""
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {', '.join(ORDERINGS)}, got {ordering!r}")
    run = session.start(scenario, parameters, "input")   # initialised instances, parameters set
    planner, plant = session.planner, session.plant
    pn, pt = planner.slave, plant.slave
    y_vr = [plant.vr(v) for v in PLANT_OUTPUTS]
    u_vr = [planner.vr(v) for v in ("v_trolley", "theta", "dtheta")]
    vr_e, vr_a, vr_b, vr_at = planner.vr("e_stop"), planner.vr("a_cmd"), planner.vr("braking"), plant.vr("a_trolley")
    n = len(steps)
    t_grid = np.concatenate(([0.0], np.cumsum(steps)))
    rows = np.zeros((n + 1, 7))
    braking = np.zeros(n + 1, dtype=bool)
    e_stop = t_grid >= scenario.estop_time - 1e-9 * min(steps)
    t = 0.0
    wall0 = time.perf_counter()
    end = n
    for k in range(n + 1):
        tick = wall0 + t_grid[k]
        if pace:
            delay = tick - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        began = time.perf_counter()
        y = pt.getReal(y_vr)
        if ordering == "jacobi":
            a = pn.getReal([vr_a])[0]
            braking[k] = pn.getBoolean([vr_b])[0]
        pn.setBoolean([vr_e], [bool(e_stop[k])])
        pn.setReal(u_vr, y[1:4])
        if ordering == "plant-first":
            a = pn.getReal([vr_a])[0]
            braking[k] = pn.getBoolean([vr_b])[0]
        if k < n:
            h = steps[k]
            if ordering == "planner-first":
                pn.doStep(t, h)
                a = pn.getReal([vr_a])[0]
                braking[k] = pn.getBoolean([vr_b])[0]
            pt.setReal([vr_at], [a])
            if ordering != "planner-first":
                pn.doStep(t, h)
            pt.doStep(t, h)
            t += h
        elif ordering == "planner-first":
            a = pn.getReal([vr_a])[0]
            braking[k] = pn.getBoolean([vr_b])[0]
        if step_times is not None:
            done = time.perf_counter()
            step_times.append((done - began, done - tick))
        rows[k, 0], rows[k, 1:] = a, y
        if until_rest and e_stop[k] and k > 0 and braking[k - 1] and not braking[k]:
            end = k
            break
    stop_time, limit, residual = pn.getReal([planner.vr(v) for v in PLANNER_SUMMARY])
    feasible, fallback = map(bool, pn.getBoolean([planner.vr("plan_feasible"), planner.vr("fallback")]))
    code, n_active = pn.getInteger([planner.vr("shaper_active"), planner.vr("n_inputs_active")])
    for fmu in (pn, pt):
        fmu.terminate()
    run.abort()
    rows, t_grid, braking, e_stop = rows[:end + 1], t_grid[:end + 1], braking[:end + 1], e_stop[:end + 1]
    return CosimResult(
        scenario, f"fmpy-{ordering}", "input", t_grid, rows[:, 0].copy(), *(rows[:, i].copy() for i in range(1, 7)),
        braking=braking, e_stop=e_stop, plan_feasible=feasible, predicted_stop_time=stop_time,
        planner_safety_limit=limit, planner_residual_swing=residual,
        shaper_active=active_name(code, n_active, fallback, scenario), fallback=fallback,
        wall_time=time.perf_counter() - wall0, log=list(session.messages[run._log_start:]))


def swing_at_braking_end(scenario: Scenario) -> float:
    """Swing amplitude (rad) at t_d of the braking stage from the scenario's cruise (eq. 11)."""
    from cranebrake.braking import braking_stage
    from cranebrake.rig import EStopState

    stage = braking_stage(scenario.rig(), EStopState(abs(scenario.speed)))
    return abs(stage.end.z) / scenario.omega

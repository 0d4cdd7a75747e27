"""Run the CraneBrake SSP (or any SSP, or loose FMUs) with libcosim via ``libcosimpy``.

What libcosimpy 0.0.6 offers, as used here (findings from its source and from
running our FMUs):

* ``CosimExecution.from_ssp_file(path, step_size_ns)`` accepts a packed
  ``.ssp`` zip, an SSP *directory*, or a ``SystemStructure.ssd`` path; it
  applies the SSD's inline ``ParameterBindings`` (Real/Integer/Boolean, to
  parameters *and* inputs; unknown names only give a warning) and the
  connections.  System-level connectors are rejected.  Without
  ``step_size`` the step comes from an OSP annotation in the SSD, so always
  pass it.
* FMUs can also be loaded without an SSP: ``CosimExecution.from_step_size`` +
  ``add_local_slave(CosimLocalSlave(fmu, name))`` + ``connect_*_variables``
  (see :func:`build_execution_from_fmus`).
* our FMUs load fine (the FMU's binary attaches to the running
  interpreter); several instances of the same FMU, and different FMUs,
  coexist in one process.
* Times are int64 **nanoseconds**.  The fixed-step master steps all slaves
  in parallel (Jacobi: an input sees the other slave's output from the
  previous communication point) and transfers connections once during
  initialisation, so at t = 0 inputs already see the initial outputs.
* Initial values (``real/integer/boolean_initial_value``) may be set before
  the first step; they override the SSD bindings.
* Run-time input changes (e.g. the e-stop) go through an *override
  manipulator*: ``CosimManipulator.create_override()`` +
  ``slave_boolean_values(slave, [vr], [True])``; the value is applied before
  the next step and kept until ``reset_variables``.
* Observers: ``create_last_value()`` (Real/Integer/Boolean/String after the
  last step; zeros before the first step) and ``create_time_series()``
  (Real/Integer only, with step 0 = initialisation).  Pitfall:
  ``time_series_*_samples`` trims its result by counting zero step numbers,
  so a request starting at step 0 silently loses its *last* sample; there
  is no Boolean time series at all.

* ``cosim_file_observer_create_from_cfg`` (LogConfig.xml, CSV per slave)
  exists in libcosimc but its libcosimpy wrapper is commented out; it is
  wrapped with ctypes in :mod:`~cranebrake_fmi.libcosim_access` (with the
  access by variable name).  The CSV is only flushed when the execution is
  destroyed.

This module therefore steps one communication step at a time and reads all
recorded variables from a last-value observer (and, without a stop time, asks
a ``horizon`` after every step whether the run's end is known yet: the engine
reads the planner's ``stop_time`` and ``braking`` there, see
:func:`planner_horizon`); the t = 0 row comes from a
time-series observer (Real/Integer) and, for Booleans, from a file observer
that logs only step 0 (huge decimation factor), read after the execution has
been destroyed.  That is why the public functions build the execution
themselves (:func:`run_ssp_libcosim`, :func:`run_fmus_libcosim`).
"""
from __future__ import annotations

import gc
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message

from .libcosim_access import (BOOL, INT, REAL, LibcosimError, build_execution_from_fmus, file_observer_from_cfg,
                              override, read_step0_booleans, set_initial, slaves_of, split, to_ns,
                              write_log_config)
from .hosting import CosimError
from .master import SSP_FILE, qualified_values, packed_ssp
from .results import RECORDED, CosimResult, from_columns
from .scenario import MAX_STEPS, Scenario

__all__ = ["run_ssp_libcosim", "run_fmus_libcosim", "build_execution_from_fmus", "LibcosimError",
           "LibcosimEngine", "ENGINE", "planner_horizon"]

#: After point k (k >= 1), with a reader of the last values ("comp.var" -> value): the last point, or None.
Horizon = Callable[[int, Callable[[str], object]], Optional[int]]
_FIRST_CAPACITY = 4096  # points allocated before the horizon is known

def _set_log_level(level: str) -> None:
    log_output_level(CosimLogLevel[level.upper()])


def _run(
    make_execution: Callable[[], CosimExecution],
    step: float,
    stop_time: Optional[float],
    initial_values: Optional[Mapping[str, object]] = None,
    events: Sequence[Tuple[float, str, object]] = (),
    record: Optional[Iterable[str]] = None,
    horizon: Optional[Horizon] = None,
) -> Dict[str, np.ndarray]:
    if stop_time is None:
        if horizon is None:
            raise ValueError("a run needs its stop_time or a horizon")
        n_steps = None
    else:
        n_steps = int(round(stop_time / step))
        if n_steps < 1 or not math.isclose(n_steps * step, stop_time, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"stop_time {stop_time!r} must be a positive multiple of step {step!r}")
    step_ns = to_ns(step, "step")
    # The execution is created here and destroyed before returning (the
    # step-0 Boolean CSV is only flushed then), so no one else may hold it.
    execution = make_execution()
    slaves = slaves_of(execution)

    for qualified, value in (initial_values or {}).items():
        comp, var = split(qualified)
        set_initial(execution, slaves[comp], var, value)

    # Events at t <= 0 are initial values, and overrides from the first step on (a connected input, such as
    # planner.e_stop wired to the SSP's e-stop schedule, gets its connection's value during initialisation);
    # the rest are overrides applied before the first step that starts at or after the event time.
    pending = []
    for t_ev, qualified, value in sorted(events, key=lambda e: e[0]):
        comp, var = split(qualified)
        if t_ev <= 0.0:
            set_initial(execution, slaves[comp], var, value)
        pending.append((max(int(math.ceil(t_ev / step - 1e-9)), 0), comp, var, value))
    manipulator = None
    if pending:
        manipulator = CosimManipulator.create_override()
        execution.add_manipulator(manipulator)

    if record is None:
        names = [f"{s.name}.{v}" for s in slaves.values() for v, (_, _, c) in s.vars.items()
                 if c is CosimVariableCausality.OUTPUT]
    else:
        names = list(record)
    groups: Dict[Tuple[str, CosimVariableType], list] = {}
    for qualified in names:
        comp, var = split(qualified)
        ref, vtype = slaves[comp].ref(var)
        if vtype not in (REAL, INT, BOOL):
            raise ValueError(f"cannot record {qualified} of type {vtype.name}")
        groups.setdefault((comp, vtype), []).append((qualified, ref))

    tmp = tempfile.TemporaryDirectory(prefix="cranebrake_libcosim_")
    log_dir = Path(tmp.name)
    last = CosimObserver.create_last_value()
    execution.add_observer(last)
    series = CosimObserver.create_time_series(buffer_size=4)
    execution.add_observer(series)
    for (comp, vtype), items in groups.items():
        if vtype in (REAL, INT):
            for _, ref in items:
                series.start_time_series(slaves[comp].index, ref, vtype)
    booleans = {comp: [q.split(".", 1)[1] for q, _ in items]
                for (comp, vtype), items in groups.items() if vtype is BOOL}
    file_obs = None
    if booleans:
        write_log_config(log_dir / "LogConfig.xml", booleans)
        file_obs = file_observer_from_cfg(str(log_dir / "logs"), str(log_dir / "LogConfig.xml"))
        execution.add_observer(file_obs)

    dtype_of = {REAL: float, INT: np.int64, BOOL: bool}
    out, capacity = {}, (_FIRST_CAPACITY if n_steps is None else n_steps) + 1
    for (comp, vtype), items in groups.items():
        for qualified, _ in items:
            out[qualified] = np.zeros(capacity, dtype=dtype_of[vtype])
    readers = {REAL: last.last_real_values, INT: last.last_integer_values,
               BOOL: last.last_boolean_values}

    def last_value(qualified: str):
        comp, var = split(qualified)
        ref, vtype = slaves[comp].ref(var)
        return readers[vtype](slaves[comp].index, [ref])[0]

    try:
        ev, k = 0, 0
        while n_steps is None or k < n_steps:
            if n_steps is None and k >= MAX_STEPS:
                raise LibcosimError(f"no end of the run (horizon) within {MAX_STEPS} steps")
            while ev < len(pending) and pending[ev][0] <= k:
                _, comp, var, value = pending[ev]
                override(manipulator, slaves[comp], var, value)
                ev += 1
            if not execution.step(1):
                raise LibcosimError(f"step {k} (t = {k * step:g} s) failed: "
                                    f"{get_last_error_message()}")
            if k == 0:  # initialisation (step 0) samples, Real/Integer
                for (comp, vtype), items in groups.items():
                    if vtype is BOOL:
                        continue
                    fetch = (series.time_series_real_samples if vtype is REAL
                             else series.time_series_integer_samples)
                    for qualified, ref in items:
                        # from_step=0, count 2: libcosimpy drops the last sample.
                        _, steps, values = fetch(slaves[comp].index, ref, 0, 2)
                        if not steps or steps[0] != 0:
                            raise LibcosimError(f"no initial sample for {qualified}")
                        out[qualified][0] = values[0]
            if k + 1 == capacity:                # no horizon yet: twice the room
                out, capacity = {q: np.concatenate((a, np.zeros_like(a))) for q, a in out.items()}, 2 * capacity
            for (comp, vtype), items in groups.items():
                values = readers[vtype](slaves[comp].index, [ref for _, ref in items])
                for (qualified, _), v in zip(items, values):
                    out[qualified][k + 1] = v
            k += 1
            if n_steps is None and (n := horizon(k, last_value)) is not None:
                n_steps = max(n, k)
        out = {q: a[:n_steps + 1] for q, a in out.items()}
        out["time"] = np.arange(n_steps + 1) * step
        final_ns = execution.status().current_time
        if final_ns != n_steps * step_ns:
            raise LibcosimError(f"execution time {final_ns} ns != {n_steps * step_ns} ns")
    finally:
        # Destroy the execution first (flushes and closes the file observer).
        del execution, manipulator, last, series, file_obs
        gc.collect()
        try:
            for comp, names_ in booleans.items():
                step0 = read_step0_booleans(log_dir / "logs", comp)
                for name in names_:
                    if name in step0:
                        out[f"{comp}.{name}"][0] = step0[name]
                    else:  # should not happen; fall back to the first step
                        out[f"{comp}.{name}"][0] = out[f"{comp}.{name}"][1]
        finally:
            tmp.cleanup()
    return out


def run_fmus_libcosim(
    fmus: Mapping[str, os.PathLike | str],
    connections: Iterable[Tuple[str, str]] = (),
    step: float = 1e-3,
    stop_time: float = 10.0,
    initial_values: Optional[Mapping[str, object]] = None,
    *,
    events: Sequence[Tuple[float, str, object]] = (),
    record: Optional[Iterable[str]] = None,
    log_level: str = "warning",
) -> Dict[str, np.ndarray]:
    """Like :func:`run_ssp_libcosim` but from loose FMUs (no SSP, no bindings).

    ``fmus`` maps instance name -> FMU path, ``connections`` are
    ``("plant.v_trolley", "planner.v_trolley")`` pairs.
    """
    _set_log_level(log_level)
    connections = list(connections)
    return _run(lambda: build_execution_from_fmus(fmus, step, connections), step, stop_time,
                initial_values=initial_values, events=events, record=record)


def run_ssp_libcosim(
    ssp_path: os.PathLike | str,
    step: float = 1e-3,
    stop_time: Optional[float] = 10.0,
    initial_values: Optional[Mapping[str, object]] = None,
    e_stop_time: Optional[float] = None,
    *,
    e_stop_variable: str = "planner.e_stop",
    events: Sequence[Tuple[float, str, object]] = (),
    record: Optional[Iterable[str]] = None,
    log_level: str = "warning",
    horizon: Optional[Horizon] = None,
) -> Dict[str, np.ndarray]:
    """Simulate an SSP with libcosim's fixed-step master.

    Parameters
    ----------
    ssp_path:
        ``.ssp`` file, SSP directory or ``SystemStructure.ssd``.
    step, stop_time:
        Communication step and stop time in seconds (``stop_time`` must be a
        multiple of ``step``; both are converted to integer nanoseconds).
        ``None``: ``horizon`` decides the end as the run goes.
    initial_values:
        ``{"plant.v0": 0.27, "planner.a_max": 0.9, ...}`` applied before
        initialisation (override the SSD parameter bindings).  Types follow the
        FMU variable (Real/Integer/Boolean/String).
    e_stop_time:
        If given, ``e_stop_variable`` is set to ``True`` from the first
        communication point ``t_k >= e_stop_time`` on (``<= 0``: already
        during initialisation).
    events:
        Extra ``(time, "comp.var", value)`` input changes, same semantics.
    record:
        Variables to record (default: all outputs of all components).
    log_level:
        libcosim console log level (trace/debug/info/warning/error/fatal).
    horizon:
        Without ``stop_time``: called after every step with the point k
        and a reader of the last values (``"comp.var"`` -> value); returns
        the last point n once it knows it, else None.

    Returns
    -------
    dict
        ``"time"`` (n+1 points from 0 to stop_time) and one array per
        recorded ``"component.variable"``: value at t = 0 (after
        initialisation) then after every step.
    """
    _set_log_level(log_level)
    ssp_path = Path(ssp_path).resolve()
    if not ssp_path.exists():
        raise FileNotFoundError(ssp_path)
    all_events = list(events)
    if e_stop_time is not None:
        all_events.append((float(e_stop_time), e_stop_variable, True))

    def make():
        return CosimExecution.from_ssp_file(str(ssp_path), step_size=to_ns(step, "step"))

    return _run(make, step, stop_time, initial_values=initial_values, events=all_events,
                record=record, horizon=horizon)


def planner_horizon(scenario: Scenario, latency_steps: int) -> Horizon:
    """The default horizon read from the planner FMU as the run goes, as our master does: from the
    first point where the planner's outputs show the e-stop (``latency_steps`` after k_e) on, at the
    first point where its ``stop_time`` output is published (> 0) or ``braking`` is false, the end is
    e-stop + stop_time + 1 s, in whole steps (:meth:`Scenario.n_steps`). The planner counts stop_time
    from the e-stop it latched, so a plan that starts a step late has a stop_time a step longer."""
    first = scenario.estop_index + latency_steps

    def end(k: int, value) -> Optional[int]:
        if k < first:
            return None
        stop_time = float(value("planner.stop_time"))
        if stop_time > 0.0 or not value("planner.braking"):
            return max(scenario.n_steps(predicted=stop_time), k)
        return None
    return end


# ----------------------------------------------------------------- the engine
class LibcosimEngine:
    """The ``libcosim`` engine: the packed SSP (``build/CraneBrake.ssp``) with libcosim's fixed-step
    master, every SSD parameter binding overridden by the scenario's values. With ``estop="input"`` (the
    default) the SSP's e-stop schedule (``estop.e_stop_time`` = the scenario's estop_time) drives the
    planner's e_stop input through its connection. libcosim is a Jacobi master: it reads ``a_cmd`` right
    after the step that ends at t_e, before the connection delivers the e-stop, so over [t_e, t_e + h)
    the plant still gets the pre-e-stop command and the planner's plan starts at t_e + h (the default
    horizon is one step longer). With ``estop="parameter"`` the planner's ``e_stop_time`` parameter
    schedules the e-stop instead (the schedule is set to never).
    Without ``sim_end`` the run ends where the planner's outputs say (:func:`planner_horizon`)."""

    name = "libcosim"
    estop_modes = ("input", "parameter")
    files = (SSP_FILE,)

    def run(self, scenario: Scenario, build_dir, estop: str, parameters=None) -> CosimResult:
        t0 = time.perf_counter()
        ssp = packed_ssp(build_dir)
        scheduled = estop == "parameter"
        bounded = scenario.sim_end is not None
        try:
            cols = run_ssp_libcosim(ssp, step=scenario.step,
                                    stop_time=scenario.n_steps() * scenario.step if bounded else None,
                                    initial_values=qualified_values(scenario, scheduled, parameters),
                                    record=RECORDED,
                                    horizon=None if bounded else planner_horizon(scenario, 0 if scheduled else 1))
        except LibcosimError as exc:
            raise CosimError(f"libcosim: {exc}") from exc
        return from_columns(scenario, "libcosim", estop, cols, t0)


ENGINE = LibcosimEngine()

"""Our co-simulation master: one Gauss-Seidel loop (:class:`GaussSeidel`) for the planner + plant pair,
and :class:`CosimSession`, which runs a :class:`~cranebrake_fmi.scenario.Scenario` with it.

The loop, at every communication point t_k (k = 0..n)::

    read the plant outputs -> set the planner inputs (e_stop = k >= k_e, v, θ, θ')
    -> read the planner's a_cmd and braking -> set the plant's a_trolley -> doStep(planner), doStep(plant)

(no step after the last point). ``a_cmd`` is a direct-feedthrough output, so the e-stop latches at t_e
and the plan starts at t_e from the state measured there. The same loop serves ``cranebrake cosim``
(the ``fmpy`` engine), the recording of the FMI cross-check files (``fmu_build.cross_check.record_closed_loop``),
the FMPy twin of the C host (``tests/chost/fmpy_master.py``) and the throughput benchmark; each passes
its own :class:`Clock` (which times the FMUs are given) so their runs stay what they were, bit for bit.

The horizon: with a given end (``Scenario.sim_end``) the loop runs n + 1 points. Without one it asks
the planner FMU: from the e-stop on it reads the planner's ``stop_time`` output (0 while the plan is
being made during the braking stage) and, at the first point where it is published (> 0) or the
planner reports no braking (nothing to stop), fixes the end at e-stop + stop_time + 1 s to watch the
payload settle (:meth:`Scenario.n_steps` with ``predicted=`` that output). The host's copy of the
library is not asked: the horizon is what the FMU's own (bundled) planner says.

The FMI calls are FMPy's functions (same status check: a status worse than Warning raises FMPy's
FMICallException, which the session turns into :class:`~cranebrake_fmi.hosting.CosimError` with the
FMU's log), made on preallocated buffers through the hosted FMU's call adapter
(:class:`~cranebrake_fmi.hosting.Fmi2Calls`; an FMI 3.0 adapter with the same five calls fits too):
the plant's outputs and the planner's a_cmd are read straight into the result rows, the planner's
measurements and the plant's input are set from those rows.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import fields
from functools import lru_cache
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional

import numpy as np

from .hosting import (FAILED, CosimError, HostedFmu, LogMessage, claim_logger, log_callbacks, refs,
                      release_log, status_name)
from .results import PLANNER_SUMMARY, PLANT_OUTPUTS, CosimResult, active_name
from .scenario import MAX_STEPS, Scenario

__all__ = ["GaussSeidel", "Clock", "CosimSession", "initialise", "FmpyEngine", "fmu_values", "qualified_values", "first_point",
           "planner_stop_time", "horizon_steps", "PLANNER_FMU", "PLANT_FMU", "SSP_FILE", "ESTOP_MODES",
           "MEASUREMENTS"]

PLANNER_FMU = "CraneBrakePlanner.fmu"
PLANT_FMU = "CranePlant.fmu"
SSP_FILE = "CraneBrake.ssp"
ESTOP_MODES = ("input", "parameter")
MEASUREMENTS = ("v_trolley", "theta", "dtheta")   # plant outputs the planner measures
_FIRST_CAPACITY = 4096                            # points allocated before the horizon is known


def packed_ssp(build_dir) -> Path:
    """The packed SSP in ``build_dir`` (FileNotFoundError if it is not there)."""
    ssp = Path(build_dir) / SSP_FILE
    if not ssp.exists():
        raise FileNotFoundError(f"{ssp} not found (build it with build_fmu.py)")
    return ssp


class Clock:
    """The times a master gives the FMUs: ``accumulate`` (t_{k+1} = t_k + h, as FMI 2.0 suggests) or on
    the grid t_k = start + k·h; every step h, or (``grid_steps``) t_{k+1} - t_k."""

    def __init__(self, step: float, start: float = 0.0, accumulate: bool = True, grid_steps: bool = False):
        self.step, self.start, self.accumulate, self.grid_steps = step, start, accumulate, grid_steps
        self.times: List[float] = [start]
        self.steps: List[float] = []

    def extend(self, n: int) -> None:
        """Make the first n steps known."""
        h, times, steps = self.step, self.times, self.steps
        while len(steps) < n:
            k = len(steps)
            t = times[k]
            t_next = t + h if self.accumulate else self.start + (k + 1) * h
            times.append(t_next)
            steps.append(t_next - t if self.grid_steps else h)


def first_point(reached: Callable[[int], bool], guess: int = 0) -> int:
    """The first k >= 0 with ``reached(k)`` (a predicate that stays true once true), searched near ``guess``."""
    k = max(0, guess - 2)
    while not reached(k):
        k += 1
    while k > 0 and reached(k - 1):
        k -= 1
    return k


class GaussSeidel:
    """The loop of the module docstring over two hosted FMUs (initialised, ready to step).

    ``n``: the last point (None: from the planner's outputs, see the module docstring; ``horizon`` maps
    the planner's stop_time output to n). ``estop_index``: k_e, the first point with e_stop true;
    ``set_estop`` False leaves the planner's e_stop input alone (the e-stop is its e_stop_time
    parameter). Rows: ``rows[k] = (a_cmd, *PLANT_OUTPUTS)`` at t_k, ``braking[k]``.
    """

    def __init__(self, planner: HostedFmu, plant: HostedFmu, clock: Clock, n: Optional[int] = None,
                 estop_index: int = 0, set_estop: bool = True,
                 horizon: Optional[Callable[[float], int]] = None):
        from fmpy.fmi1 import FMICallException

        if n is None and horizon is None:
            raise ValueError("the loop needs either its last point n or a horizon from the planner's stop_time")
        self._exc_type = FMICallException
        self.planner, self.plant, self.clock = planner, plant, clock
        self.n, self.k, self.k_e, self.set_estop, self._horizon = n, 0, estop_index, set_estop, horizon
        self.failed: Optional[HostedFmu] = None        # the FMU whose call failed
        self._calls = (planner.calls(), plant.calls())  # bound to the instances as they are now
        self.rows = np.zeros((0, 1 + len(PLANT_OUTPUTS)))
        self.braking = np.zeros(0, dtype=self._calls[0].BOOLEAN)
        self._reserve(n if n is not None else estop_index + _FIRST_CAPACITY)
        self._y = refs([plant.vr(v) for v in PLANT_OUTPUTS])
        self._u = refs([planner.vr(v) for v in MEASUREMENTS])
        self._e, self._a, self._b = (refs([planner.vr(v)]) for v in ("e_stop", "a_cmd", "braking"))
        self._stop = refs([planner.vr("stop_time")]) if n is None else None
        self._at = refs([plant.vr("a_trolley")])
        self._on = np.ones(1, dtype=self.braking.dtype)
        self._off = np.zeros(1, dtype=self.braking.dtype)
        self._stop_time = np.zeros(1)

    @property
    def done(self) -> bool:
        return self.n is not None and self.k > self.n

    def _reserve(self, last: int) -> None:
        """Room for the points 0..last (the buffers are the FMUs' targets: re-read their addresses)."""
        if last + 1 > len(self.rows):
            rows = np.zeros((last + 1, self.rows.shape[1]))
            braking = np.zeros(last + 1, dtype=self.braking.dtype)
            rows[:len(self.rows)], braking[:len(self.braking)] = self.rows, self.braking
            self.rows, self.braking = rows, braking
        self.clock.extend(last + 1)

    def _failed_call(self, fmu: HostedFmu, function: str, status: int):
        """A call returned worse than Warning: FMPy's exception (``self.failed`` names the FMU)."""
        self.failed = fmu
        raise self._exc_type(function, status)

    def advance(self, points: Optional[int] = None) -> bool:
        """Do up to ``points`` communication points (all remaining if None); returns :attr:`done`."""
        last = math.inf if points is None else self.k + points - 1
        while not self.done and self.k <= last:
            self._run(last)
        return self.done

    def _run(self, last) -> None:
        planner, plant = self.planner, self.plant
        cp, ct = self._calls
        n = self.n
        end = min(last, len(self.rows) - 1 if n is None else n)
        rows, braking = self.rows, self.braking
        row0, stride = rows.ctypes.data, rows.strides[0]          # &rows[k, 0] = row0 + k * stride
        b0, bstride = braking.ctypes.data, braking.strides[0]
        y_vr, u_vr, vr_e, vr_a, vr_b, vr_at = self._y, self._u, self._e, self._a, self._b, self._at
        on, off = self._on.ctypes.data, self._off.ctypes.data
        k_e, set_estop = self.k_e, self.set_estop
        watch = n is None
        stop_vr, stop_at = self._stop, self._stop_time.ctypes.data
        pl_set_bool, pl_set_real, pl_get_real, pl_get_bool, pl_step = \
            cp.set_boolean, cp.set_real, cp.get_real, cp.get_boolean, cp.do_step
        pt_get_real, pt_set_real, pt_step = ct.get_real, ct.set_real, ct.do_step
        times, steps = self.clock.times, self.clock.steps
        k = self.k
        try:
            while k <= end:
                row = row0 + k * stride
                # plant outputs -> rows[k, 1:7]
                if (st := pt_get_real(y_vr, 6, row + 8)) > FAILED:
                    self._failed_call(plant, ct.NAMES["get_real"], st)
                if set_estop and (st := pl_set_bool(vr_e, 1, on if k >= k_e else off)) > FAILED:
                    self._failed_call(planner, cp.NAMES["set_boolean"], st)
                # v_trolley, theta, dtheta = rows[k, 2:5] -> planner
                if (st := pl_set_real(u_vr, 3, row + 16)) > FAILED:
                    self._failed_call(planner, cp.NAMES["set_real"], st)
                # a_cmd -> rows[k, 0]; braking -> braking[k]
                if (st := pl_get_real(vr_a, 1, row)) > FAILED:
                    self._failed_call(planner, cp.NAMES["get_real"], st)
                if (st := pl_get_bool(vr_b, 1, b0 + k * bstride)) > FAILED:
                    self._failed_call(planner, cp.NAMES["get_boolean"], st)
                if watch and k >= k_e:
                    if (st := pl_get_real(stop_vr, 1, stop_at)) > FAILED:
                        self._failed_call(planner, cp.NAMES["get_real"], st)
                    if self._stop_time[0] > 0.0 or not braking[k]:
                        n = self.n = max(self._horizon(float(self._stop_time[0])), k)
                        end = min(end, n)
                        watch = False
                if n is None or k < n:
                    if (st := pt_set_real(vr_at, 1, row)) > FAILED:       # a_trolley = rows[k, 0]
                        self._failed_call(plant, ct.NAMES["set_real"], st)
                    t, h = times[k], steps[k]
                    if (st := pl_step(t, h)) > FAILED:
                        self._failed_call(planner, cp.NAMES["do_step"], st)
                    if (st := pt_step(t, h)) > FAILED:
                        self._failed_call(plant, ct.NAMES["do_step"], st)
                k += 1
        finally:
            self.k = k
        if self.n is not None:
            self._reserve(self.n)                          # the horizon may lie beyond the first buffers
        elif k >= len(self.rows):                          # no horizon yet: twice the room
            if k > MAX_STEPS:
                raise CosimError(f"the planner published no stop_time within {MAX_STEPS} steps (no horizon)")
            self._reserve(min(2 * len(self.rows) - 1, MAX_STEPS))

    def series(self):
        """(rows, braking) of the points done (views)."""
        return self.rows[:self.k], self.braking[:self.k] != 0


def initialise(fmus, values: Mapping[str, Mapping[str, object]], start: float = 0.0,
               stop: Optional[float] = None, track: Callable[[HostedFmu], None] = lambda fmu: None) -> None:
    """Each FMU (restarted if it ran before): into initialization mode (FMI 2.0: setupExperiment,
    enterInitializationMode), ``values[fmu.name]``; then each: exitInitializationMode. ``track`` is told
    the FMU in hand."""
    for fmu in fmus:
        track(fmu)
        fmu.restart()
        fmu.used = True
        fmu.begin_initialisation(start, stop)
        fmu.set(values.get(fmu.name, {}))
    for fmu in fmus:
        track(fmu)
        fmu.slave.exitInitializationMode()


# ------------------------------------------------------------------------------------ the session
def fmu_values(scenario: Scenario, scheduled: bool,
               parameters: Optional[Mapping[str, object]] = None) -> Dict[str, Dict[str, object]]:
    """{"planner": {...}, "plant": {...}}: every FMU parameter (and input start value) of the scenario,
    then ``parameters`` ({"plant.damping": 0.1}); ``scheduled``: the e-stop is the planner's e_stop_time."""
    values = {"planner": scenario.planner_parameters(scheduled), "plant": scenario.plant_parameters()}
    for qualified, value in (parameters or {}).items():
        comp, _, var = qualified.partition(".")
        if comp not in values or not var:
            raise ValueError(f"parameter name must be 'planner.<var>' or 'plant.<var>', got {qualified!r}")
        values[comp][var] = value
    return values


def qualified_values(scenario: Scenario, scheduled: bool,
                     parameters: Optional[Mapping[str, object]] = None) -> Dict[str, object]:
    """:func:`fmu_values` as one {"planner.L": ..., "plant.v0": ...} map (what SSP masters take)."""
    return {f"{comp}.{var}": value for comp, values in fmu_values(scenario, scheduled, parameters).items()
            for var, value in values.items()}


class _Run:
    """One scenario in progress on a session's FMU instances."""

    def __init__(self, session: "CosimSession", scenario: Scenario, parameters: Mapping[str, object],
                 estop: str, horizon: Optional[Callable[[float], int]] = None):
        from fmpy.fmi1 import FMICallException

        self._exc_type = FMICallException
        self.session, self.scenario, self.estop = session, scenario, estop
        self.finished = False
        self._log_start = len(session.messages)
        self._t0 = _time.perf_counter()
        h = scenario.step
        n = scenario.n_steps() if scenario.sim_end is not None else None
        values = fmu_values(scenario, estop == "parameter", parameters)
        self._fmu = None
        try:
            initialise((session.planner, session.plant), values, 0.0, None if n is None else n * h,
                       track=lambda fmu: setattr(self, "_fmu", fmu))
        except FMICallException as exc:
            self._fail(exc, "initialisation")
        k_e = first_point(lambda k: k * h >= scenario.estop_time - 1e-9 * h, scenario.estop_index)
        self.loop = GaussSeidel(session.planner, session.plant, Clock(h), n, k_e, set_estop=estop == "input",
                                horizon=horizon or (lambda stop_time: scenario.n_steps(predicted=stop_time)))

    @property
    def n(self) -> Optional[int]:
        """The last point (None until the planner has published its stop_time, without ``sim_end``)."""
        return self.loop.n

    @property
    def k(self) -> int:
        return self.loop.k

    @property
    def done(self) -> bool:
        return self.loop.done

    def _fail(self, exc, where: str):
        self.finished = True
        fmu = self._fmu
        name = fmu.name if fmu else "?"
        msgs = [m for m in self.session.messages[self._log_start:] if m[0] == name and m[1] >= 1]
        if not msgs:
            msgs = [m for m in self.session.messages[self._log_start:] if m[0] == name][-3:]
        text = "; ".join(dict.fromkeys(m[3] for m in msgs)) or "(no log message)"  # each message once
        status = getattr(exc, "status", None)
        raise CosimError(f"{name}: {getattr(exc, 'function', 'FMI call')} returned fmi2"
                         f"{status_name(status) if status is not None else 'Error'} during {where}: "
                         f"{text}") from exc

    def abort(self) -> None:
        self.finished = True

    def advance(self, steps: Optional[int] = None) -> bool:
        """Do up to ``steps`` communication points (all remaining if None); returns :attr:`done`."""
        if self.finished:
            raise RuntimeError("this run is finished (or was aborted by a newer run on the session)")
        if self.session._active is not self:
            raise RuntimeError("another run is active on this session")
        try:
            return self.loop.advance(steps)
        except self._exc_type as exc:
            self._fmu = self.loop.failed
            self._fail(exc, f"the communication point t = {self.loop.k * self.scenario.step:.6g} s")

    def result(self) -> CosimResult:
        """Finish the run (fmi2Terminate) and return its result."""
        if not self.done:
            n = "?" if self.n is None else self.n + 1
            raise RuntimeError(f"run not finished: {self.k} of {n} communication points done")
        pl = self.session.planner
        self._fmu = pl
        try:
            stop_time, limit, residual, feasible, fallback, code, n_active = pl.get(
                (*PLANNER_SUMMARY, "plan_feasible", "fallback", "shaper_active", "n_inputs_active"))
            feasible, fallback = bool(feasible), bool(fallback)
            for fmu in (self.session.planner, self.session.plant):
                self._fmu = fmu
                fmu.slave.terminate()
        except self._exc_type as exc:
            self._fail(exc, "termination")
        self.finished = True
        rows, braking = self.loop.series()
        t = np.arange(self.n + 1) * self.scenario.step
        return CosimResult(
            self.scenario, "fmpy", self.estop, t, rows[:, 0].copy(), *(rows[:, i].copy() for i in range(1, 7)),
            braking=braking.copy(), e_stop=np.arange(self.n + 1) >= self.loop.k_e, plan_feasible=feasible,
            predicted_stop_time=stop_time, planner_safety_limit=limit, planner_residual_swing=residual,
            shaper_active=active_name(code, n_active, fallback, self.scenario), fallback=fallback,
            wall_time=_time.perf_counter() - self._t0, log=list(self.session.messages[self._log_start:]))


class CosimSession:
    """Our FMPy master: extracts and loads the planner and plant FMUs once, then runs many scenarios.

    >>> with CosimSession("build") as session:
    ...     for s in scenarios:
    ...         metrics = session.run(s).metrics()

    Between runs both instances go through fmi2Reset and get *every* parameter again (the FMU's
    reset restores the start values). One run at a time per session; several sessions may coexist
    in one process (each has its own instances) and may be advanced interleaved (:meth:`start`).
    A failed step (fmi2Discard/Error/Fatal) raises :class:`CosimError` with the FMU's log messages;
    the session stays usable (the next run resets, or re-instantiates, the instances).

    ``engine="libcosim"`` or ``"fmpy-ssp"`` gives the same ``run()`` interface over the SSP engines
    (:func:`cranebrake_fmi.engines.open_session`, what ``cranebrake_fmi.cosim.CosimSession`` is).
    """

    engine = "fmpy"
    built = None            # the planner FMU's mtime, for the horizon probe's sessions

    def __init__(self, build_dir="build"):
        self._closed = True
        self.build_dir = Path(build_dir)
        self.messages: List[LogMessage] = []
        self._fmus: Dict[str, HostedFmu] = {}
        self._active: Optional[_Run] = None
        self._closed = False
        build_dir = self.build_dir
        missing = [f for f in (PLANNER_FMU, PLANT_FMU) if not (build_dir / f).exists()]
        if missing:
            raise FileNotFoundError(f"{', '.join(missing)} not found in {build_dir} "
                                    f"(build them with build_fmu.py)")
        # The callbacks struct must outlive the instances (they keep a pointer to it).
        self._callbacks, self._log_id = log_callbacks(self.messages)
        try:
            self._fmus["planner"] = HostedFmu(build_dir / PLANNER_FMU, "planner", self._callbacks)
            self._fmus["plant"] = HostedFmu(build_dir / PLANT_FMU, "plant", self._callbacks)
        except Exception:
            self.close()
            raise

    @property
    def planner(self) -> HostedFmu:
        return self._fmus["planner"]

    @property
    def plant(self) -> HostedFmu:
        return self._fmus["plant"]

    def start(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
              estop: str = "input") -> _Run:
        """Initialise both FMUs for ``scenario`` and return the run, to be :meth:`_Run.advance`-d.

        ``parameters`` ({"plant.damping": 0.1, ...}) override FMU variables after the scenario's.
        ``estop``: ``"input"`` sets the planner's e_stop input at t_k >= estop_time; ``"parameter"``
        schedules it with the planner's e_stop_time parameter instead (same result with this master).
        """
        if self._closed:
            raise RuntimeError("session is closed")
        if estop not in ESTOP_MODES:
            raise ValueError(f"estop must be one of {', '.join(ESTOP_MODES)}, got {estop!r}")
        return self._begin(scenario, parameters or {}, estop)

    def _begin(self, scenario, parameters, estop, horizon=None) -> _Run:
        if self._active is not None and not self._active.finished:
            self._active.abort()
        claim_logger()
        run = _Run(self, scenario, parameters, estop, horizon)
        self._active = run
        return run

    def run(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
            estop: Optional[str] = None) -> CosimResult:
        """Run ``scenario`` to the end (see :meth:`start`; ``estop`` None = the engine's default)."""
        run = self.start(scenario, parameters, estop or "input")
        run.advance()
        return run.result()

    def close(self) -> None:
        self._closed = True
        fmus, self._fmus = self._fmus, {}
        for fmu in fmus.values():
            try:
                fmu.close()
            except Exception:  # noqa: BLE001 - best effort on teardown
                pass
        release_log(getattr(self, "_log_id", None))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


# ------------------------------------------------------------------------------ the horizon probe
_PROBES: Dict[str, CosimSession] = {}


def planner_stop_time(build_dir, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None) -> float:
    """The planner FMU's stop_time output for ``scenario`` (and ``parameters``): our master runs it (on a
    session kept per build folder) until the planner publishes it, then stops. For masters that need
    their end before they start (the SSP engines): their plans start from the same cruise state."""
    planner = Path(build_dir).resolve() / PLANNER_FMU
    if not planner.exists():
        raise FileNotFoundError(f"{planner} not found (build it with build_fmu.py)")
    return _probed(str(planner.parent), planner.stat().st_mtime_ns, _unbounded(scenario),
                   tuple(sorted((parameters or {}).items())))


def _unbounded(scenario: Scenario) -> Scenario:
    """The scenario without its sim_end (dataclasses.replace would read the deprecated stop_time)."""
    return Scenario(**{**{f.name: getattr(scenario, f.name) for f in fields(scenario)}, "sim_end": None})


@lru_cache(maxsize=256)
def _probed(folder: str, built: int, scenario: Scenario, parameters) -> float:
    session = _PROBES.get(folder)
    if session is None or session.built != built:
        if session is not None:
            session.close()
        session = _PROBES[folder] = CosimSession(folder)
        session.built = built
    published: List[float] = []

    def horizon(stop_time: float) -> int:
        published.append(stop_time)
        return 0                                   # the run ends at this point

    run = session._begin(scenario, dict(parameters), "input", horizon)
    run.advance()
    run.abort()
    return published[0]


def horizon_steps(scenario: Scenario, build_dir, parameters=None, latency_steps: int = 0) -> int:
    """Communication steps of a run whose master needs its end before it starts: ``sim_end``, else the
    default horizon from the planner FMU's stop_time (:func:`planner_stop_time`), ``latency_steps``
    later when the master's plan starts that many steps after the e-stop."""
    if scenario.sim_end is not None:
        return scenario.n_steps()
    return scenario.n_steps(latency_steps, predicted=planner_stop_time(build_dir, scenario, parameters))


class FmpyEngine:
    """The ``fmpy`` engine: our master (:class:`CosimSession`)."""

    name = "fmpy"
    estop_modes = ESTOP_MODES
    files = (PLANNER_FMU, PLANT_FMU)

    def open(self, build_dir) -> CosimSession:
        return CosimSession(build_dir)

    def run(self, scenario: Scenario, build_dir, estop: str, parameters=None) -> CosimResult:
        with CosimSession(build_dir) as session:
            return session.run(scenario, parameters, estop)


FMPY = FmpyEngine()

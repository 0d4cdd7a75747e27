"""Our co-simulation master: :class:`CosimSession` runs a :class:`~cranebrake_fmi.scenario.Scenario` on
the planner and plant FMUs with the one master loop (:class:`~cranebrake_fmi.loop.MasterLoop`).

By default the loop is plant-first Gauss-Seidel on the scenario's fixed step: ``a_cmd`` is a
direct-feedthrough output, so the e-stop latches at t_e and the plan starts at t_e from the state
measured there. The same loop serves ``cranebrake cosim`` (the ``fmpy`` engine), the recording of the FMI
cross-check files (``fmu_build.cross_check.record_closed_loop``), the FMPy twin of the C host
(``tests/chost/fmpy_master.py``) and the benchmarks; :meth:`CosimSession.start` also takes the other
orderings, any step sequence and real-time pacing (how other hosts drive the pair).

The horizon: with a given end (``Scenario.sim_end``, or a step sequence) the loop runs n + 1 points.
Without one it asks the planner FMU: from the e-stop on it reads the planner's ``stop_time`` output and,
at the first point where it is published (> 0) or, after the e-stop point, the planner reports no
braking (nothing to stop), fixes the end at e-stop + stop_time + 1 s to watch the payload settle (:meth:`Scenario.n_steps` with
``predicted=`` that output). The host's copy of the library is not asked: the horizon is what the FMU's
own (bundled) planner says. A master that needs its end before it starts asks
:func:`planner_stop_time` (a short run of this master up to that point).

A failed FMI call (worse than Warning) becomes :class:`~cranebrake_fmi.hosting.CosimError` with the
FMU's log.
"""
from __future__ import annotations

import time as _time
from dataclasses import fields
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np

from .hosting import CosimError, HostedFmu, LogMessage, claim_logger, log_callbacks, release_log, status_name
from .loop import MEASUREMENTS, ORDERINGS, Clock, MasterLoop, first_point
from .results import PLANNER_SUMMARY, CosimResult, active_name
from .scenario import Scenario

__all__ = ["MasterLoop", "Clock", "CosimSession", "initialise", "FmpyEngine", "fmu_values", "qualified_values",
           "first_point", "planner_stop_time", "PLANNER_FMU", "PLANT_FMU", "SCHEDULE_FMU", "SSP_FILE",
           "ESTOP_MODES",
           "MEASUREMENTS", "ORDERINGS"]

PLANNER_FMU = "CraneBrakePlanner.fmu"
PLANT_FMU = "CranePlant.fmu"
SCHEDULE_FMU = "EStopSchedule.fmu"   # the SSP's e-stop schedule (component estop)
SSP_FILE = "CraneBrake.ssp"
ESTOP_MODES = ("input", "parameter")


def packed_ssp(build_dir) -> Path:
    """The packed SSP in ``build_dir`` (FileNotFoundError if it is not there)."""
    ssp = Path(build_dir) / SSP_FILE
    if not ssp.exists():
        raise FileNotFoundError(f"{ssp} not found (build it with build_fmu.py)")
    return ssp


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
    """:func:`fmu_values` as one {"planner.L": ..., "plant.v0": ...} map, with the SSP's e-stop schedule
    ("estop.e_stop_time": the scenario's estop_time, or never when ``scheduled``: then the planner's
    e_stop_time schedules it): what SSP masters take."""
    schedule = {f"estop.{var}": value for var, value in scenario.schedule_parameters(scheduled).items()}
    return {**schedule, **{f"{comp}.{var}": value for comp, values in fmu_values(scenario, scheduled, parameters).items()
                           for var, value in values.items()}}


class _Run:
    """One scenario in progress on a session's FMU instances."""

    def __init__(self, session: "CosimSession", scenario: Scenario, parameters: Mapping[str, object],
                 estop: str, horizon: Optional[Callable[[float], int]] = None,
                 steps: Optional[Sequence[float]] = None, **options):
        from fmpy.fmi1 import FMICallException

        self._exc_type = FMICallException
        self.session, self.scenario, self.estop = session, scenario, estop
        self.finished = False
        self._log_start = len(session.messages)
        self._t0 = _time.perf_counter()
        h = scenario.step
        if steps is None:
            clock, self._grid = Clock(h), None
            n = scenario.n_steps() if scenario.sim_end is not None else None
            stop = None if n is None else n * h
        else:
            clock = Clock.of_steps(steps)
            self._grid = np.array(clock.times)
            n, stop = len(clock.steps), clock.times[-1]
        values = fmu_values(scenario, estop == "parameter", parameters)
        self._fmu = None
        try:
            initialise((session.planner, session.plant), values, 0.0, stop,
                       track=lambda fmu: setattr(self, "_fmu", fmu))
        except FMICallException as exc:
            self._fail(exc, "initialisation")
        if steps is None:
            k_e = first_point(lambda k: k * h >= scenario.estop_time - 1e-9 * h, scenario.estop_index)
        else:
            latched = self._grid >= scenario.estop_time - 1e-9 * min(clock.steps)
            k_e = int(np.argmax(latched)) if latched.any() else n + 1
        self.loop = MasterLoop(session.planner, session.plant, clock, n, k_e, set_estop=estop == "input",
                               horizon=horizon or (lambda stop_time: scenario.n_steps(predicted=stop_time)),
                               **options)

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
            k = self.loop.k
            t = k * self.scenario.step if self._grid is None else self._grid[k]
            self._fail(exc, f"the communication point t = {t:.6g} s")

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
        t = np.arange(self.n + 1) * self.scenario.step if self._grid is None else self._grid[:self.n + 1].copy()
        custom = self._grid is not None or self.loop.order != ORDERINGS[0]   # driven as another host would
        return CosimResult(
            self.scenario, f"fmpy-{self.loop.order}" if custom else "fmpy", self.estop, t, rows[:, 0].copy(), *(rows[:, i].copy() for i in range(1, 7)),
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
              estop: str = "input", *, order: str = "plant-first", steps: Optional[Sequence[float]] = None,
              until_rest: bool = False, pace: bool = False, step_times: Optional[list] = None) -> _Run:
        """Initialise both FMUs for ``scenario`` and return the run, to be :meth:`_Run.advance`-d.

        ``parameters`` ({"plant.damping": 0.1, ...}) override FMU variables after the scenario's.
        ``estop``: ``"input"`` sets the planner's e_stop input at t_k >= estop_time; ``"parameter"``
        schedules it with the planner's e_stop_time parameter instead (same result with this master).
        How the host drives the pair (:mod:`~cranebrake_fmi.loop`): ``order`` (:data:`ORDERINGS`);
        ``steps``: the step sizes (the run ends after them; the scenario's step and horizon are not
        used, the e-stop latches at the first point t_k >= estop_time); ``until_rest``: end at the first
        point after the e-stop where the planner reports braking false again; ``pace``: each point
        starts at its wall-clock tick; ``step_times`` gets, per point, (wall time of its FMI calls,
        their end minus the point's tick) in s.
        """
        if self._closed:
            raise RuntimeError("session is closed")
        if estop not in ESTOP_MODES:
            raise ValueError(f"estop must be one of {', '.join(ESTOP_MODES)}, got {estop!r}")
        if order not in ORDERINGS:
            raise ValueError(f"order must be one of {', '.join(ORDERINGS)}, got {order!r}")
        return self._begin(scenario, parameters or {}, estop, steps=steps, order=order, until_rest=until_rest,
                           pace=pace, step_times=step_times)

    def _begin(self, scenario, parameters, estop, horizon=None, **options) -> _Run:
        if self._active is not None and not self._active.finished:
            self._active.abort()
        # the earlier runs' messages are in their results (CosimResult.log): a long-lived session (a sweep's
        # worker) keeps only the current run's, so its memory stays flat
        del self.messages[:]
        claim_logger()
        run = _Run(self, scenario, parameters, estop, horizon, **options)
        self._active = run
        return run

    def run(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
            estop: Optional[str] = None, **options) -> CosimResult:
        """Run ``scenario`` to the end (see :meth:`start` for ``options``; ``estop`` None = the
        engine's default)."""
        run = self.start(scenario, parameters, estop or "input", **options)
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
def planner_stop_time(source, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None) -> float:
    """The planner FMU's stop_time output for ``scenario`` (and ``parameters``): our master runs it until
    the planner publishes it, then stops. ``source``: an open :class:`CosimSession`, or a build folder
    (a session opened for this and closed). For masters that need their end before they start: their
    plans start from the same cruise state."""
    if not isinstance(source, CosimSession):
        with CosimSession(source) as session:
            return planner_stop_time(session, scenario, parameters)
    published: List[float] = []

    def horizon(stop_time: float) -> int:
        published.append(stop_time)
        return 0                                   # the run ends at this point

    unbounded = Scenario(**{**{f.name: getattr(scenario, f.name) for f in fields(scenario)}, "sim_end": None})
    run = source._begin(unbounded, dict(parameters or {}), "input", horizon)
    run.advance()
    run.abort()
    return published[0]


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

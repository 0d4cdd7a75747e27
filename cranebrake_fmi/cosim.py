"""Co-simulate an e-stop: the CraneBrakePlanner FMU in closed loop with the CranePlant FMU.

Three ways to run one :class:`Scenario` (:func:`run_cosim`), all returning a :class:`CosimResult`:

``engine="fmpy"`` -- our own master on FMPy's low-level API (:class:`CosimSession`, ``FMU2Slave``
    on FMUs extracted once). Gauss-Seidel order at every communication point t_k::

        read plant outputs -> set planner inputs (e_stop = t_k >= estop_time, v, θ, θ')
        -> read planner a_cmd -> set plant a_trolley -> doStep(planner), doStep(plant)

    ``a_cmd`` is a direct-feedthrough output, so the e-stop latches at t_e and the plan starts at t_e
    from the state measured there: the command applied over [t_e, t_e + h) is already the plan's.

``engine="libcosim"`` -- the packed SSP (``build/CraneBrake.ssp``) with libcosim's fixed-step master
    (:func:`cranebrake_fmi.libcosim_engine.run_ssp_libcosim`), every SSD parameter binding overridden
    by the scenario's values. libcosim is a Jacobi master: it reads ``a_cmd`` right after the step
    that ends at t_e, before the e-stop input is set, so over [t_e, t_e + h) the plant still gets the
    pre-e-stop command and the planner's plan starts at t_e + h from the state it predicts there
    (``estop="input"``, the default). With ``estop="parameter"`` the planner's ``e_stop_time``
    parameter schedules the e-stop instead; the getter then sees it at t_e and the plan starts at
    t_e (planned from the inputs of t_e - h, which equal those of t_e while the trolley cruises).

``engine="fmpy-ssp"`` -- the same SSP with FMPy's ``simulate_ssp`` (:func:`run_ssp_fmpy`); its inputs
    cannot change at run time, so the e-stop is always scheduled (``estop="parameter"``). Also a
    Jacobi master; the rows start at t = h (FMPy records no t = 0 row).

What agrees (linear plant, fixed step; measured ~1e-13, tested to 1e-9): ``fmpy``, ``fmpy-ssp`` and
``libcosim`` with ``estop="parameter"`` give the same trajectory; ``libcosim`` with ``estop="input"``
gives the same trajectory one step later (velocities, angles and ``a_cmd`` shifted by h, positions
additionally offset by v·h, measured stop time longer by h).

Default horizon (``Scenario.sim_end=None``): e-stop time + the predicted e-stop-to-rest time (the
library's :class:`cranebrake.controller.EStopController` on the step grid -- the same computation the
planner FMU runs) + the one step of latency when the plan starts one step late + 1 s to watch the
payload settle, rounded up to a whole number of steps.
"""
from __future__ import annotations

import csv
import math
import shutil
import tempfile
import time as _time
from ctypes import CFUNCTYPE, addressof, byref, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from cranebrake.plan import FULL_DECELERATION, plan_name

from .scenario import (DEPRECATED_STOP_TIME, MAX_STEPS, SETTLE_TIME, SHAPER_CODES,  # noqa: F401 (re-exported)
                       Scenario, predicted_stop_time)

__all__ = ["Scenario", "CosimResult", "CosimSession", "CosimError", "run_cosim", "ENGINES",
           "PLANNER_FMU", "PLANT_FMU", "SSP_FILE", "predicted_stop_time"]

PLANNER_FMU = "CraneBrakePlanner.fmu"
PLANT_FMU = "CranePlant.fmu"
SSP_FILE = "CraneBrake.ssp"
ENGINES = ("fmpy", "libcosim", "fmpy-ssp")
ESTOP_MODES = ("input", "parameter")
SERIES = ("t", "a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload",
          "braking", "e_stop")
PLANT_OUTPUTS = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")
PLANNER_SUMMARY = ("stop_time", "safety_limit", "residual_swing")
METRIC_KEYS = ("engine", "stop_time", "predicted_stop_time", "payload_max_excursion", "safety_limit",
               "residual_swing_amplitude", "peak_acceleration", "final_trolley_velocity", "plan_feasible",
               "excursion_above_limit", "excursion_within_steps", "excursion_between_steps_unchecked",
               "peak_reverse_speed", "trolley_min_position", "payload_min_position", "shaper_active", "fallback")


class CosimError(RuntimeError):
    """An FMU failed (fmi2Discard / fmi2Error / fmi2Fatal); the message carries the FMU's log."""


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
        """First row at or after the e-stop where the planner reports braking (the plan's first command);
        the e-stop row itself when there was nothing to stop."""
        k_e = self.estop_index
        hits = np.flatnonzero(self.braking[k_e:])
        return k_e + int(hits[0]) if len(hits) else k_e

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
        """The safety limit as an absolute position: trolley position at the plan start + X (for the
        Gauss-Seidel master that is the payload position at the e-stop + X)."""
        return float(self.x_trolley[self.plan_start_index] + self.planner_safety_limit)

    # -- metrics ---------------------------------------------------------------------------------
    def metrics(self) -> dict:
        """The JSON object of ``cranebrake cosim --json``.

        Distances are measured in the direction of travel. ``stop_time``: measured, from the e-stop
        (the communication point where it is requested) until braking goes false (None if still
        braking at the end). ``payload_max_excursion``: max payload position after the e-stop minus the
        payload position at the e-stop. ``safety_limit``: the planner's X, relative to the trolley at
        the plan start (= the payload at the e-stop for the Gauss-Seidel master; one step of travel,
        v·h, further for libcosim with the e-stop as an input). ``residual_swing_amplitude``:
        sqrt(θ² + (θ'/ω)²) at the end (rad). ``peak_acceleration``: max |a_cmd| from the e-stop on.
        ``predicted_stop_time``: the planner's stop_time output.
        """
        from .excursion import above_limit, payload_excursion

        k_e = self.estop_index
        d = self.direction
        rest = self.rest_index
        w = self.scenario.omega
        excursion = payload_excursion(self)
        limit = float(d * self.planner_safety_limit)
        return {
            "engine": self.engine,
            "stop_time": None if rest is None else float(self.t[rest] - self.t[k_e]),
            "predicted_stop_time": float(self.predicted_stop_time),
            "payload_max_excursion": excursion["payload_max_excursion"],
            "safety_limit": limit,
            "residual_swing_amplitude": float(math.hypot(self.theta[-1], self.dtheta[-1] / w)),
            "peak_acceleration": float(np.max(np.abs(self.a_cmd[k_e:]))),
            "final_trolley_velocity": float(self.v_trolley[-1]),
            "plan_feasible": bool(self.plan_feasible),
            "excursion_above_limit": above_limit(excursion["payload_max_excursion"], limit),
            "excursion_within_steps": excursion["excursion_within_steps"],
            "excursion_between_steps_unchecked": excursion["excursion_between_steps_unchecked"],
            **self.reversal(),
            "shaper_active": self.shaper_active,
            "fallback": bool(self.fallback),
        }

    @property
    def trolley_final_position(self) -> float:
        """Trolley position at the end of the run relative to its e-stop position, direction of travel (m)."""
        return float(self.direction * (self.x_trolley[-1] - self.x_trolley[self.estop_index]))

    def reversal(self) -> dict:
        """How far the stop reverses, from the e-stop on, in the direction of travel: the fastest backward
        trolley speed (m/s, ≥ 0) and the rearmost trolley and payload positions relative to the trolley
        at the e-stop (m, negative = behind it), on the communication grid."""
        k_e, d = self.estop_index, self.direction
        origin = self.x_trolley[k_e]
        return {"peak_reverse_speed": float(max(0.0, np.max(-d * self.v_trolley[k_e:]))),
                "trolley_min_position": float(np.min(d * (self.x_trolley[k_e:] - origin))),
                "payload_min_position": float(np.min(d * (self.x_payload[k_e:] - origin)))}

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
                w.writerow([int(cols[n][k]) if n in ("braking", "e_stop") else repr(float(cols[n][k]))
                            for n in SERIES])

    def plot(self, path) -> None:
        """Command, trolley and payload positions with the safety limit, swing angle (matplotlib Agg)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        s, m = self.scenario, self.metrics()
        t_e = self.t[self.estop_index]
        fig, ax = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
        fig.suptitle(f"co-simulation ({self.engine}): L = {s.length:g} m, v = {s.speed:g} m/s, "
                     f"a_max = {s.accel:g} m/s², {s.shaper} N = {s.inputs}, h = {s.step * 1e3:g} ms")
        ax[0].plot(self.t, self.a_cmd, drawstyle="steps-post", label="a_cmd")
        for sign in (1, -1):
            ax[0].axhline(sign * s.accel, color="r", ls=":", lw=1, label="±a_max" if sign > 0 else None)
        ax[0].set_ylabel("command [m/s²]")
        ax[0].legend(loc="upper right")
        ax[1].plot(self.t, self.x_trolley, label="trolley")
        ax[1].plot(self.t, self.x_payload, label="payload")
        ax[1].axhline(self.safety_limit_position, color="r", ls="--", lw=1,
                      label=f"safety limit (X = {m['safety_limit']:.4f} m)")
        if s.rear_limit is not None:
            rear = self.x_trolley[self.plan_start_index] - self.direction * s.rear_limit
            ax[1].axhline(rear, color="m", ls="--", lw=1, label=f"rear limit (R = {s.rear_limit:g} m)")
        ax[1].set_ylabel("position [m]")
        ax[1].legend(loc="lower right")
        from cranebrake.plots import SWING_PER_RAD, SWING_UNIT

        ax[2].plot(self.t, self.theta * SWING_PER_RAD)
        ax[2].set_ylabel(f"swing θ [{SWING_UNIT}]")
        ax[2].set_xlabel("time [s]")
        rest = self.rest_index
        for a in ax:
            a.grid(alpha=0.3)
            a.axvline(t_e, color="0.5", lw=0.8)
            if rest is not None:
                a.axvline(self.t[rest], color="0.5", lw=0.8, ls="--")
        ax[2].text(0.01, 0.04, f"e-stop {t_e:g} s, stop {m['stop_time']:.4g} s, residual "
                   f"{m['residual_swing_amplitude'] * SWING_PER_RAD:.2e} {SWING_UNIT}", transform=ax[2].transAxes,
                   fontsize=8)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
        plt.close(fig)


# ------------------------------------------------------------------------------ our own FMPy master
class _Fmu:
    """One extracted FMU instance on FMPy's FMU2Slave, addressed by variable name."""

    def __init__(self, session: "CosimSession", fmu_path: Path, instance: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.session, self.name, self.path = session, instance, fmu_path
        md = read_model_description(str(fmu_path), validate=False)
        self.vars = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.unzipdir = extract(str(fmu_path), unzipdir=tempfile.mkdtemp(prefix=f"cranebrake_{instance}_"))
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate(callbacks=session._callbacks, loggingOn=True)
        self.used = False

    def vr(self, name: str) -> int:
        try:
            return self.vars[name][0]
        except KeyError:
            raise ValueError(f"{self.name} has no variable {name!r}") from None

    def set(self, values: Mapping[str, object]) -> None:
        groups: Dict[str, Tuple[list, list]] = {}
        for name, value in values.items():
            if name not in self.vars:
                raise ValueError(f"{self.name} has no variable {name!r}")
            vr, vtype = self.vars[name]
            refs, vals = groups.setdefault(vtype, ([], []))
            refs.append(vr)
            vals.append(value)
        for vtype, (refs, vals) in groups.items():
            if vtype == "Real":
                self.slave.setReal(refs, [float(v) for v in vals])
            elif vtype in ("Integer", "Enumeration"):
                self.slave.setInteger(refs, [int(v) for v in vals])
            elif vtype == "Boolean":
                self.slave.setBoolean(refs, [bool(v) for v in vals])
            else:
                raise ValueError(f"{self.name}: cannot set {vtype} variables")

    def restart(self) -> None:
        """Back to the instantiated state: fmi2Reset (the FMU re-creates its slave object, so every
        parameter is back at its class default), or a fresh instance if the reset fails."""
        from fmpy.fmi1 import FMICallException

        if not self.used:
            return
        try:
            self.slave.reset()
        except FMICallException:
            try:
                self.slave.fmi2FreeInstance(self.slave.component)
            finally:
                self.slave.instantiate(callbacks=self.session._callbacks, loggingOn=True)
        self.used = False

    def close(self) -> None:
        try:
            self.slave.fmi2FreeInstance(self.slave.component)
            self.slave.freeLibrary()
        finally:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


# FMU log messages. FMPy's native logger proxy (fmpy.logging.addLoggerProxy, which formats the variadic
# message) forwards to ONE process-global Python callback: the one of the latest addLoggerProxy call.
# A callback per session would get every session's messages, and once that session is gone the
# callback is freed and the next message crashes the process (segmentation fault). So there is one
# module-level dispatcher, never freed, and every session's callback struct carries its own
# componentEnvironment id, by which the dispatcher routes the message to the session.
_SINKS: Dict[int, list] = {}
_DISPATCHER = None
_NEXT_ID = [1]


def _dispatch(env, instance, status, category, message):
    sink = _SINKS.get(env or 0)
    if sink is not None:
        sink.append((instance.decode(errors="replace") if instance else "", int(status),
                     category.decode(errors="replace") if category else "",
                     message.decode(errors="replace") if message else ""))


def _session_callbacks(sink: list):
    """(callbacks struct, id) for a new session whose FMU messages go to `sink`."""
    global _DISPATCHER
    from ctypes import c_void_p

    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)

    if _DISPATCHER is None:
        _DISPATCHER = fmi2CallbackLoggerTYPE(_dispatch)
    ident = _NEXT_ID[0]
    _NEXT_ID[0] += 1
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _DISPATCHER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = c_void_p(ident)
    _claim_logger(callbacks)
    _SINKS[ident] = sink
    return callbacks, ident


def _claim_logger(callbacks=None) -> None:
    """Make our dispatcher FMPy's global logger again (someone else may have installed theirs)."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    if callbacks is None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _DISPATCHER
    addLoggerProxy(byref(callbacks))  # s_logger = our dispatcher; callbacks.logger = the C proxy


def _status_name(status: int) -> str:
    return {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}.get(status, str(status))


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
    (for callers that switch engines, e.g. a sweep); those load the FMUs anew for every run
    (libcosim's execution is destroyed after each run to flush its file observer) and have no
    :meth:`start`.
    """

    def __init__(self, build_dir="build", engine: str = "fmpy"):
        self._closed = True
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        self.engine = engine
        self.build_dir = Path(build_dir)
        self.messages: List[Tuple[str, int, str, str]] = []
        self._fmus: Dict[str, _Fmu] = {}
        self._active: Optional[_Run] = None
        self._closed = False
        if engine != "fmpy":
            if not (self.build_dir / SSP_FILE).exists():
                raise FileNotFoundError(f"{self.build_dir / SSP_FILE} not found (build it with build_fmu.py)")
            return
        build_dir = self.build_dir
        missing = [f for f in (PLANNER_FMU, PLANT_FMU) if not (build_dir / f).exists()]
        if missing:
            raise FileNotFoundError(f"{', '.join(missing)} not found in {build_dir} "
                                    f"(build them with build_fmu.py)")
        # The callbacks struct must outlive the instances (they keep a pointer to it).
        self._callbacks, self._log_id = _session_callbacks(self.messages)
        try:
            self._fmus["planner"] = _Fmu(self, build_dir / PLANNER_FMU, "planner")
            self._fmus["plant"] = _Fmu(self, build_dir / PLANT_FMU, "plant")
        except Exception:
            self.close()
            raise

    @property
    def planner(self) -> _Fmu:
        return self._fmus["planner"]

    @property
    def plant(self) -> _Fmu:
        return self._fmus["plant"]

    def start(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
              estop: str = "input") -> "_Run":
        """Initialise both FMUs for ``scenario`` and return the run, to be :meth:`_Run.advance`-d.

        ``parameters`` ({"plant.damping": 0.1, ...}) override FMU variables after the scenario's.
        ``estop``: ``"input"`` sets the planner's e_stop input at t_k >= estop_time; ``"parameter"``
        schedules it with the planner's e_stop_time parameter instead (same result with this master).
        """
        if self._closed:
            raise RuntimeError("session is closed")
        if self.engine != "fmpy":
            raise RuntimeError(f"start() needs engine 'fmpy'; this session runs {self.engine!r} (use run())")
        if estop not in ESTOP_MODES:
            raise ValueError(f"estop must be one of {', '.join(ESTOP_MODES)}, got {estop!r}")
        if self._active is not None and not self._active.finished:
            self._active.abort()
        _claim_logger()
        run = _Run(self, scenario, parameters or {}, estop)
        self._active = run
        return run

    def run(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
            estop: Optional[str] = None) -> CosimResult:
        """Run ``scenario`` to the end (see :meth:`start`; ``estop`` None = the engine's default)."""
        if self.engine != "fmpy":
            if self._closed:
                raise RuntimeError("session is closed")
            return run_cosim(scenario, self.engine, self.build_dir, estop=estop, parameters=parameters)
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
        _SINKS.pop(getattr(self, "_log_id", None), None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


def _refs(vrs):
    """A C array of value references."""
    return (c_uint * len(vrs))(*vrs)


class _FmiCalls:
    """The FMI 2.0 functions our master calls per communication step, taken from the shared library
    FMPy loaded for `slave`, with prototypes whose arrays are plain addresses (c_void_p), so a step
    passes preallocated buffers and the result rows themselves. Each returns the fmi2Status; the
    loop raises FMICallException for a status > fmi2Warning, as FMPy's wrappers do."""

    _ARRAY = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p)
    _STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)

    def __init__(self, slave):
        self.component = slave.component
        self.getReal = self._ARRAY(("fmi2GetReal", slave.dll))
        self.setReal = self._ARRAY(("fmi2SetReal", slave.dll))
        self.getBoolean = self._ARRAY(("fmi2GetBoolean", slave.dll))
        self.setBoolean = self._ARRAY(("fmi2SetBoolean", slave.dll))
        self.doStep = self._STEP(("fmi2DoStep", slave.dll))


class _Run:
    """One scenario in progress on a session's FMU instances."""

    def __init__(self, session: CosimSession, scenario: Scenario, parameters: Mapping[str, object],
                 estop: str):
        from fmpy.fmi1 import FMICallException

        self._exc_type = FMICallException
        self.session, self.scenario, self.estop = session, scenario, estop
        self.n = scenario.n_steps()
        self.k = 0
        self.finished = False
        self._log_start = len(session.messages)
        self._t0 = _time.perf_counter()
        h = scenario.step
        n = self.n
        self.t = np.arange(n + 1) * h
        self._rows = np.zeros((n + 1, 7))   # a_cmd + the six plant outputs (C order: the FMUs write here)
        self._braking = np.zeros(n + 1, dtype=np.int32)   # fmi2Boolean, written by fmi2GetBoolean
        self._estop = self.t >= scenario.estop_time - 1e-9 * h
        pl, pt = session.planner, session.plant
        self._time = 0.0   # time passed to the FMUs: accumulated t + h, as FMI 2.0 wants
        overrides: Dict[str, Dict[str, object]] = {"planner": {}, "plant": {}}
        for qualified, value in parameters.items():
            comp, _, var = qualified.partition(".")
            if comp not in overrides or not var:
                raise ValueError(f"parameter name must be 'planner.<var>' or 'plant.<var>', got {qualified!r}")
            overrides[comp][var] = value
        values = {"planner": {**scenario.planner_parameters(estop == "parameter"), **overrides["planner"]},
                  "plant": {**scenario.plant_parameters(), **overrides["plant"]}}
        self._fmu = None
        try:
            for fmu in (pl, pt):
                self._fmu = fmu
                fmu.restart()
                fmu.used = True
                fmu.slave.setupExperiment(startTime=0.0, stopTime=n * h)
                fmu.set(values[fmu.name])
                fmu.slave.enterInitializationMode()
            for fmu in (pl, pt):
                self._fmu = fmu
                fmu.slave.exitInitializationMode()
        except FMICallException as exc:
            self._fail(exc, "initialisation")
        # value references, resolved once
        self._y = [pt.vr(v) for v in PLANT_OUTPUTS]
        self._u = [pl.vr(v) for v in ("v_trolley", "theta", "dtheta")]
        self._vr_estop, self._vr_acmd, self._vr_braking = pl.vr("e_stop"), pl.vr("a_cmd"), pl.vr("braking")
        self._vr_atrolley = pt.vr("a_trolley")
        self._use_input = estop == "input"
        self._calls = (_FmiCalls(pl.slave), _FmiCalls(pt.slave))

    @property
    def done(self) -> bool:
        return self.k > self.n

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
                         f"{_status_name(status) if status is not None else 'Error'} during {where}: "
                         f"{text}") from exc

    def abort(self) -> None:
        self.finished = True

    def _failed_call(self, fmu, function: str, status: int):
        """A per-step FMI call returned worse than fmi2Warning: FMPy's exception, naming the FMU."""
        self._fmu = fmu
        raise self._exc_type(function, status)

    def advance(self, steps: Optional[int] = None) -> bool:
        """Do up to ``steps`` communication points (all remaining if None); returns :attr:`done`.

        The FMI calls are FMPy's (same functions, same status check: fmi2Discard and worse raise
        FMICallException), made on preallocated buffers: the plant's outputs and the planner's
        a_cmd are read straight into the result rows, the planner's measurements and the plant's
        input are set from those rows (no Python lists, no per-call ctypes arrays)."""
        if self.finished:
            raise RuntimeError("this run is finished (or was aborted by a newer run on the session)")
        if self.session._active is not self:
            raise RuntimeError("another run is active on this session")
        planner, plant = self.session.planner, self.session.plant
        cp, ct = self._calls
        h, n = self.scenario.step, self.n
        end = n if steps is None else min(n, self.k + steps - 1)
        rows, braking = self._rows, self._braking
        row0, stride = rows.ctypes.data, rows.strides[0]          # &rows[k, 0] = row0 + k * stride
        b0, bstride = braking.ctypes.data, braking.strides[0]
        y_vr, u_vr = _refs(self._y), _refs(self._u)
        vr_e, vr_a, vr_b, vr_at = (_refs([v]) for v in (self._vr_estop, self._vr_acmd, self._vr_braking,
                                                            self._vr_atrolley))
        on, off = (c_int * 1)(1), (c_int * 1)(0)
        estop = [addressof(on) if e else addressof(off) for e in self._estop.tolist()] \
            if self._use_input else None
        c_pl, c_pt = cp.component, ct.component
        pl_set_bool, pl_set_real, pl_get_real, pl_get_bool, pl_step = \
            cp.setBoolean, cp.setReal, cp.getReal, cp.getBoolean, cp.doStep
        pt_get_real, pt_set_real, pt_step = ct.getReal, ct.setReal, ct.doStep
        t = self._time
        k = self.k
        self._fmu = None
        try:
            while k <= end:
                row = row0 + k * stride
                # plant outputs -> rows[k, 1:7]
                if (st := pt_get_real(c_pt, y_vr, 6, row + 8)) > 1:
                    self._failed_call(plant, "fmi2GetReal", st)
                if estop is not None and (st := pl_set_bool(c_pl, vr_e, 1, estop[k])) > 1:
                    self._failed_call(planner, "fmi2SetBoolean", st)
                # v_trolley, theta, dtheta = rows[k, 2:5] -> planner
                if (st := pl_set_real(c_pl, u_vr, 3, row + 16)) > 1:
                    self._failed_call(planner, "fmi2SetReal", st)
                # a_cmd -> rows[k, 0]; braking -> braking[k]
                if (st := pl_get_real(c_pl, vr_a, 1, row)) > 1:
                    self._failed_call(planner, "fmi2GetReal", st)
                if (st := pl_get_bool(c_pl, vr_b, 1, b0 + k * bstride)) > 1:
                    self._failed_call(planner, "fmi2GetBoolean", st)
                if k < n:
                    if (st := pt_set_real(c_pt, vr_at, 1, row)) > 1:       # a_trolley = rows[k, 0]
                        self._failed_call(plant, "fmi2SetReal", st)
                    if (st := pl_step(c_pl, t, h, 1)) > 1:
                        self._failed_call(planner, "fmi2DoStep", st)
                    if (st := pt_step(c_pt, t, h, 1)) > 1:
                        self._failed_call(plant, "fmi2DoStep", st)
                    t += h
                k += 1
        except self._exc_type as exc:
            self.k, self._time = k, t
            self._fail(exc, f"the communication point t = {k * h:.6g} s")
        self.k, self._time = k, t
        return self.done

    def result(self) -> CosimResult:
        """Finish the run (fmi2Terminate) and return its result."""
        if not self.done:
            raise RuntimeError(f"run not finished: {self.k} of {self.n + 1} communication points done")
        pl = self.session.planner
        self._fmu = pl
        try:
            stop_time, limit, residual = pl.slave.getReal([pl.vr(v) for v in PLANNER_SUMMARY])
            feasible, fallback = map(bool, pl.slave.getBoolean([pl.vr("plan_feasible"), pl.vr("fallback")]))
            code, n_active = pl.slave.getInteger([pl.vr("shaper_active"), pl.vr("n_inputs_active")])
            for fmu in (self.session.planner, self.session.plant):
                self._fmu = fmu
                fmu.slave.terminate()
        except self._exc_type as exc:
            self._fail(exc, "termination")
        self.finished = True
        r = self._rows
        return CosimResult(
            self.scenario, "fmpy", self.estop, self.t, r[:, 0].copy(), *(r[:, i].copy() for i in range(1, 7)),
            braking=self._braking != 0, e_stop=self._estop.copy(), plan_feasible=feasible,
            predicted_stop_time=stop_time, planner_safety_limit=limit, planner_residual_swing=residual,
            shaper_active=active_name(code, n_active, fallback, self.scenario), fallback=fallback,
            wall_time=_time.perf_counter() - self._t0, log=list(self.session.messages[self._log_start:]))


# ------------------------------------------------------------------------------ SSP-based engines
def _ssp_initial_values(scenario: Scenario, scheduled: bool,
                        parameters: Optional[Mapping[str, object]] = None) -> Dict[str, object]:
    values = {f"planner.{k}": v for k, v in scenario.planner_parameters(scheduled).items()}
    values.update({f"plant.{k}": v for k, v in scenario.plant_parameters().items()})
    for name in parameters or {}:
        if name.partition(".")[0] not in ("planner", "plant") or "." not in name:
            raise ValueError(f"parameter name must be 'planner.<var>' or 'plant.<var>', got {name!r}")
    values.update(parameters or {})
    return values


def _from_columns(scenario, engine, estop, cols: Mapping[str, np.ndarray], t0: float) -> CosimResult:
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


_RECORD = ["planner.a_cmd", "planner.braking", "planner.plan_feasible", "planner.stop_time",
           "planner.safety_limit", "planner.residual_swing", "planner.shaper_active", "planner.fallback",
           "planner.n_inputs_active", *(f"plant.{v}" for v in PLANT_OUTPUTS)]


def _run_libcosim(scenario: Scenario, ssp: Path, estop: str, parameters=None) -> CosimResult:
    from .libcosim_engine import LibcosimError, run_ssp_libcosim

    t0 = _time.perf_counter()
    scheduled = estop == "parameter"
    n = scenario.n_steps(latency_steps=0 if scheduled else 1)
    try:
        cols = run_ssp_libcosim(ssp, step=scenario.step, stop_time=n * scenario.step,
                                initial_values=_ssp_initial_values(scenario, scheduled, parameters),
                                e_stop_time=None if scheduled else scenario.estop_time, record=_RECORD)
    except LibcosimError as exc:
        raise CosimError(f"libcosim: {exc}") from exc
    return _from_columns(scenario, "libcosim", estop, cols, t0)


def _run_fmpy_ssp(scenario: Scenario, ssp: Path, parameters=None) -> CosimResult:
    from fmpy.fmi1 import FMICallException

    from .fmpy_engine import run_ssp_fmpy

    t0 = _time.perf_counter()
    n = scenario.n_steps()
    try:
        res = run_ssp_fmpy(ssp, step=scenario.step, stop_time=n * scenario.step,
                           initial_values=_ssp_initial_values(scenario, True, parameters))
    except FMICallException as exc:
        raise CosimError(f"FMPy simulate_ssp: {exc} (simulate_ssp does not pass on the FMU's log)") from exc
    cols = {name: res[name] for name in res.dtype.names}
    # simulate_ssp accumulates `time += step`; put the rows back on the exact grid t_k = k·h, k = 1..n
    grid = np.arange(1, len(res) + 1) * scenario.step
    if len(res) != n or np.max(np.abs(cols["time"] - grid)) > 1e-6 * scenario.step:
        raise CosimError(f"FMPy simulate_ssp returned {len(res)} rows off the {n}-step grid")
    cols["time"] = grid
    return _from_columns(scenario, "fmpy-ssp", "parameter", cols, t0)


def run_cosim(scenario: Scenario, engine: str = "fmpy", build_dir="build", *,
              estop: Optional[str] = None, parameters: Optional[Mapping[str, object]] = None) -> CosimResult:
    """Run one scenario with ``engine`` (``fmpy`` = our master, ``libcosim``, ``fmpy-ssp``).

    ``estop``: ``"input"`` (the planner's e_stop input; default for fmpy and libcosim) or
    ``"parameter"`` (the planner's e_stop_time parameter; the only choice for fmpy-ssp). For many
    scenarios with the fmpy engine use one :class:`CosimSession` (loading costs about a second).
    ``parameters`` ({"plant.damping": 0.1}) override FMU variables after the scenario's values.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if estop is None:
        estop = "parameter" if engine == "fmpy-ssp" else "input"
    if estop not in ESTOP_MODES:
        raise ValueError(f"estop must be one of {', '.join(ESTOP_MODES)}, got {estop!r}")
    build_dir = Path(build_dir)
    if engine == "fmpy":
        with CosimSession(build_dir) as session:
            return session.run(scenario, parameters, estop)
    ssp = build_dir / SSP_FILE
    if not ssp.exists():
        raise FileNotFoundError(f"{ssp} not found (build it with build_fmu.py)")
    if engine == "libcosim":
        return _run_libcosim(scenario, ssp, estop, parameters)
    if estop != "parameter":
        raise ValueError("engine fmpy-ssp cannot change inputs at run time: estop must be 'parameter', "
                         f"got {estop!r}")
    return _run_fmpy_ssp(scenario, ssp, parameters)

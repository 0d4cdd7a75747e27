"""Run the CraneBrake SSP with FMPy's ``simulate_ssp`` (fmpy 0.3.x).

What ``fmpy.ssp.simulation.simulate_ssp`` does (read from its source):

* reads and schema-validates ``SystemStructure.ssd``; parses but **ignores**
  the SSD ``ParameterBindings``; start values only come from its
  ``parameter_set`` argument (an ``fmpy.ssp.ssd.ParameterSet`` whose
  parameter names are ``"component.variable"``), applied after
  ``fmi2SetupExperiment`` and before ``fmi2EnterInitializationMode``;
  a Boolean given as the *string* ``"false"`` would be set to True
  (``value != 0.0``), so values must be real Python types;
* every *declared* input connector of a component must be connected (an
  unconnected one raises or silently picks up a wrong source) and is written
  from its connection before every step; all connector values start at 0.0,
  so on the first step the inputs see 0, not the other FMU's initial
  outputs.  Undeclared FMU inputs keep their start value for the whole run
  (this is how ``planner.a_ref`` is handled: the SSD does not declare it;
  there is no way to change it during the run).  ``planner.e_stop`` is
  wired to the SSP's e-stop schedule (``estop.e_stop``, true from
  ``estop.e_stop_time`` on);
* Jacobi stepping in SSD component order with fixed ``step_size``;
  ``while time < stop_time: time += step_size`` (float accumulation, so it
  can take one step too many: stop 0.1 / step 0.01 gives 11 steps);
* each result row is labelled with the time at the *start* of the step but
  holds the values *after* it; there is no t = 0 row.  :func:`run_ssp_fmpy`
  relabels rows with the end-of-step time.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Dict, Mapping, Optional

import numpy as np
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

from .hosting import CosimError
from .master import SSP_FILE, CosimSession, planner_stop_time, qualified_values, packed_ssp
from .results import CosimResult, from_columns
from .scenario import Scenario

__all__ = ["run_ssp_fmpy", "parameter_set_from_ssd", "ssp_default_experiment", "horizon_steps",
           "FmpySspEngine", "FmpySspSession", "ENGINE"]


def _typed(ptype: str, value):
    if ptype == "Real":
        return float(value)
    if ptype in ("Integer", "Enumeration"):
        return int(value)
    if ptype == "Boolean":
        if isinstance(value, str):
            if value.strip().lower() in ("true", "1"):
                return True
            if value.strip().lower() in ("false", "0"):
                return False
            raise ValueError(f"not a Boolean literal: {value!r}")
        return bool(value)
    return value


OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def ssp_default_experiment(ssp_path) -> Dict[str, float]:
    """{"startTime", "stopTime", "stepSize"} of an SSP (.ssp zip or .ssd file): the SSD's DefaultExperiment
    and the step of its OSP annotation (osp:Algorithm/osp:FixedStepAlgorithm baseStepSize, what libcosim
    reads). FMPy's simulate_ssp reads neither, so pass them to it (:func:`run_ssp_fmpy`)."""
    import zipfile
    from xml.etree import ElementTree as ET

    path = os.fspath(ssp_path)
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("SystemStructure.ssd"))
    else:
        root = ET.parse(path).getroot()
    de = root.find(f"{{{SSD_NS}}}DefaultExperiment")
    if de is None:
        raise ValueError(f"{path}: no DefaultExperiment")
    step = de.find(f".//{{{OSP_NS}}}FixedStepAlgorithm")
    if step is None or step.get("baseStepSize") is None:
        raise ValueError(f"{path}: the DefaultExperiment states no step (OSP FixedStepAlgorithm baseStepSize)")
    return {"startTime": float(de.get("startTime", 0.0)), "stopTime": float(de.get("stopTime")),
            "stepSize": float(step.get("baseStepSize"))}


def parameter_set_from_ssd(ssp_path, overrides: Optional[Mapping[str, object]] = None) -> ParameterSet:
    """Flatten the SSD's component parameter bindings into one FMPy ParameterSet.

    ``overrides`` (``{"plant.v0": 0.3}``) replace or extend the bound values.
    """
    ssd = read_ssd(str(ssp_path))
    values: Dict[str, object] = {}
    for comp in find_components(ssd.system):
        for binding in comp.parameterBindings:
            prefix = binding.prefix or ""
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    values[f"{comp.name}.{prefix}{p.name}"] = _typed(p.type, p.value)
    for name, value in (overrides or {}).items():
        values[name] = value
    pset = ParameterSet(name="cranebrake")
    for name, value in values.items():
        pset.parameters.append(Parameter(name=name, value=value))
    return pset


def run_ssp_fmpy(
    ssp_path: os.PathLike | str,
    step: float = 1e-3,
    stop_time: float = 10.0,
    initial_values: Optional[Mapping[str, object]] = None,
) -> np.ndarray:
    """``simulate_ssp`` with the SSD bindings (+ ``initial_values``) applied.

    Returns FMPy's structured array (fields ``time`` and
    ``"component.connector"``) with ``time`` relabelled to the end of each
    step (the values were always end-of-step values) and trimmed to
    ``round(stop_time / step)`` rows (no t = 0 row).
    """
    pset = parameter_set_from_ssd(ssp_path, initial_values)
    result = simulate_ssp(str(ssp_path), start_time=0.0, stop_time=stop_time,
                          step_size=step, parameter_set=pset)
    result["time"] = result["time"] + step
    # simulate_ssp accumulates time in floating point and may take one step
    # too many (e.g. stop 0.1, step 0.01 -> 11 steps); keep the n requested.
    n = int(round(stop_time / step))
    return result[:n]


def horizon_steps(scenario: Scenario, source, parameters=None) -> int:
    """Communication steps of a ``simulate_ssp`` run, which needs its end before it starts: ``sim_end``,
    else e-stop + the planner FMU's stop_time + 1 s (:func:`~cranebrake_fmi.master.planner_stop_time`
    on ``source``: an open :class:`~cranebrake_fmi.master.CosimSession` or the build folder)."""
    if scenario.sim_end is not None:
        return scenario.n_steps()
    return scenario.n_steps(predicted=planner_stop_time(source, scenario, parameters))


class FmpySspEngine:
    """The ``fmpy-ssp`` engine: the packed SSP with FMPy's ``simulate_ssp`` (:func:`run_ssp_fmpy`). Its
    inputs cannot change at run time, so the e-stop is always scheduled (``estop="parameter"``: the
    planner's e_stop_time, the SSP's e-stop schedule set to never, :func:`qualified_values`). Also a
    Jacobi master; the rows start at t = h (FMPy records no t = 0 row). Without ``sim_end`` our master
    finds the horizon first (:func:`horizon_steps`), on the ``probe`` session or on one opened for it."""

    name = "fmpy-ssp"
    estop_modes = ("parameter",)
    files = (SSP_FILE,)

    def open(self, build_dir) -> "FmpySspSession":
        return FmpySspSession(self, build_dir)

    def run(self, scenario: Scenario, build_dir, estop: str, parameters=None,
            probe: Optional[CosimSession] = None) -> CosimResult:
        from fmpy.fmi1 import FMICallException

        t0 = time.perf_counter()
        ssp = packed_ssp(build_dir)
        if estop != "parameter":
            raise ValueError("engine fmpy-ssp cannot change inputs at run time: estop must be 'parameter', "
                             f"got {estop!r}")
        n = horizon_steps(scenario, probe or build_dir, parameters)
        try:
            res = run_ssp_fmpy(ssp, step=scenario.step, stop_time=n * scenario.step,
                               initial_values=qualified_values(scenario, True, parameters))
        except FMICallException as exc:
            raise CosimError(f"FMPy simulate_ssp: {exc} (simulate_ssp does not pass on the FMU's log)") from exc
        cols = {name: res[name] for name in res.dtype.names}
        # simulate_ssp accumulates `time += step`; put the rows back on the exact grid t_k = k·h, k = 1..n
        grid = np.arange(1, len(res) + 1) * scenario.step
        if len(res) != n or np.max(np.abs(cols["time"] - grid)) > 1e-6 * scenario.step:
            raise CosimError(f"FMPy simulate_ssp returned {len(res)} rows off the {n}-step grid")
        cols["time"] = grid
        return from_columns(scenario, "fmpy-ssp", "parameter", cols, t0)


class FmpySspSession:
    """The engine's session: ``simulate_ssp`` loads the FMUs for every run; the session of our master
    that finds the horizons (opened at the first run without ``sim_end``) stays open until :meth:`close`."""

    engine = "fmpy-ssp"

    def __init__(self, eng: FmpySspEngine, build_dir):
        self._engine, self.build_dir = eng, Path(build_dir)
        packed_ssp(self.build_dir)
        self._probe: Optional[CosimSession] = None
        self._closed = False

    def run(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
            estop: Optional[str] = None) -> CosimResult:
        if self._closed:
            raise RuntimeError("session is closed")
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if scenario.sim_end is None and self._probe is None:
            self._probe = CosimSession(self.build_dir)
        return self._engine.run(scenario, self.build_dir, estop or "parameter", parameters, probe=self._probe)

    def close(self) -> None:
        self._closed = True
        probe, self._probe = self._probe, None
        if probe is not None:
            probe.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


ENGINE = FmpySspEngine()

"""FMI 2.0 and FMI 3.0 pairs of a build, side by side, with FMPy only (no cranebrake, no pytest: it runs
in the isolation venv of tests/system/test_isolation.py). Used by tests/fmu/test_fmi3.py.

    python fmi3_closed_loop.py BUILD_DIR SCENARIOS_JSON OUT_JSON

For each scenario (plant and planner parameters, step h, stop time, e-stop time) and each FMI version
(BUILD_DIR/*.fmu: 2.0, BUILD_DIR/fmi3/*.fmu: 3.0):

* ``loop``: a Gauss-Seidel master through FMPy's low-level API (fmpy.fmi2.FMU2Slave / fmpy.fmi3.FMU3Slave),
  the order of cranebrake_fmi.fmu_build.cross_check.record_closed_loop (an independent baseline of it, written for both versions):
  plant outputs -> planner inputs (e_stop = t >= e_stop_time, a_ref = 0) -> planner outputs -> plant
  a_trolley -> doStep planner, doStep plant; every output of both FMUs recorded at every point;
* ``simulate``: ``fmpy.simulate_fmu`` of each FMU alone with the scenario's parameters as start values
  (the planner with its scheduled e-stop ``e_stop_time`` and a constant measured speed), every output.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

PLANT_OUT = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")
FLOAT = {"Real", "Float64"}


class Slave:
    """One FMU instance of either version, set up to the end of initialization."""

    def __init__(self, fmu: Path, version: int, name: str, params: dict, start_time: float = 0.0):
        from fmpy import extract, read_model_description

        md = read_model_description(str(fmu))
        assert md.fmiVersion.startswith(str(version)), (fmu, md.fmiVersion)
        self.unzipdir = extract(str(fmu))
        self.variables = {v.name: v for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        if version == 2:
            from fmpy.fmi2 import FMU2Slave as Cls
        else:
            from fmpy.fmi3 import FMU3Slave as Cls
        self.fmu = Cls(guid=md.guid, unzipDirectory=self.unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                       instanceName=name)
        f = self.fmu
        f.instantiate()
        if version == 2:
            f.setupExperiment(startTime=start_time)
            f.enterInitializationMode()
            self._get = {"Float": f.getReal, "Int": f.getInteger, "Boolean": f.getBoolean}
            self._set = {"Float": f.setReal, "Int": f.setInteger, "Boolean": f.setBoolean}
        else:
            f.enterInitializationMode(startTime=start_time)
            self._get = {"Float": f.getFloat64, "Int": f.getInt32, "Boolean": f.getBoolean}
            self._set = {"Float": f.setFloat64, "Int": f.setInt32, "Boolean": f.setBoolean}
        for key, value in params.items():
            self.set(key, value)
        f.exitInitializationMode()

    def _kind(self, name: str) -> str:
        t = self.variables[name].type
        return "Float" if t in FLOAT else "Boolean" if t == "Boolean" else "Int"

    def set(self, name: str, value) -> None:
        kind = self._kind(name)
        self._set[kind]([self.variables[name].valueReference], [{"Float": float, "Int": int, "Boolean": bool}[kind](value)])

    def get(self, names) -> list:
        return [float(self._get[self._kind(n)]([self.variables[n].valueReference])[0]) for n in names]

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def closed_loop(folder: Path, version: int, scenario: dict) -> dict:
    plant = Slave(folder / "CranePlant.fmu", version, "plant", scenario["plant"])
    planner = Slave(folder / "CraneBrakePlanner.fmu", version, "planner", scenario["planner"])
    h, n = scenario["h"], int(round(scenario["stop"] / scenario["h"]))
    rec = {name: [] for name in ("time", *PLANT_OUT, *planner.outputs)}
    for k in range(n + 1):
        t = k * h
        measured = plant.get(PLANT_OUT)
        planner.set("e_stop", t >= scenario["e_stop"])
        for name, value in zip(("a_ref", "v_trolley", "theta", "dtheta"), (0.0, *measured[1:4])):
            planner.set(name, value)
        commands = planner.get(planner.outputs)
        plant.set("a_trolley", commands[planner.outputs.index("a_cmd")])
        for name, value in zip(rec, (t, *measured, *commands)):
            rec[name].append(value)
        if k < n:
            step = (k + 1) * h - t
            planner.fmu.doStep(t, step)
            plant.fmu.doStep(t, step)
    plant.close()
    planner.close()
    return rec


def simulate(folder: Path, scenario: dict) -> dict:
    from fmpy import simulate_fmu

    out = {}
    for model, params in (("CranePlant", scenario["plant"]),
                          ("CraneBrakePlanner", {**scenario["planner"], "e_stop_time": scenario["e_stop"],
                                                 "v_trolley": scenario["plant"].get("v0", 0.27)})):
        result = simulate_fmu(str(folder / f"{model}.fmu"), start_time=0.0, stop_time=scenario["stop"],
                              output_interval=scenario["h"], start_values=params)
        out[model] = {name: [float(v) for v in result[name]] for name in result.dtype.names}
    return out


def main(build: str, scenarios_json: str, out_json: str) -> None:
    scenarios = json.loads(Path(scenarios_json).read_text())
    out = {}
    for key, scenario in scenarios.items():
        out[key] = {str(v): dict(loop=closed_loop(Path(build) / folder, v, scenario),
                                 simulate=simulate(Path(build) / folder, scenario))
                    for v, folder in ((2, "."), (3, "fmi3"))}
    Path(out_json).write_text(json.dumps(out))


if __name__ == "__main__":
    main(*sys.argv[1:4])

"""The SSP demonstrates itself (issues 13 item 4, 22 item 1): opened with no overrides it cruises, e-stops at 1 s
through its e-stop schedule component (estop.e_stop wired to planner.e_stop) and ends at rest with no residual
swing at the 1 ms step it states, in FMPy's simulate_ssp and libcosim's from_ssp_file given only the stop time and
step; its DefaultExperiment, parameter bindings and the FMUs' defaults agree with `cranebrake cosim`'s defaults."""
import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cranebrake_fmi.cosim import Scenario, run_cosim
from cranebrake_fmi.fmpy_engine import ssp_default_experiment

from helpers import fmu_script

ROOT = Path(__file__).resolve().parents[2]
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
OMS = "{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}"
DEFAULT = Scenario()


def ssd_bindings(ssp: Path) -> dict:
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    out = {}
    for comp in root.iter(f"{SSD}Component"):
        for p in comp.iter(f"{SSV}Parameter"):
            value = next(iter(p)).get("value")
            out[f"{comp.get('name')}.{p.get('name')}"] = value
    return out


def as_value(text: str):
    return {"true": True, "false": False}.get(text, None) if text in ("true", "false") else float(text)


def test_defaults_agree_with_cosim(fmu_build, tmp_path):
    ssp = fmu_build / "CraneBrake.ssp"
    experiment = ssp_default_experiment(ssp)
    assert experiment == {"startTime": 0.0, "stopTime": pytest.approx(DEFAULT.n_steps() * DEFAULT.step, abs=1e-12),
                          "stepSize": DEFAULT.step}
    bindings = ssd_bindings(ssp)
    # planner.e_stop is wired (from estop.e_stop), so not bound; the planner schedules no e-stop of its own
    expected = {**{f"planner.{k}": v for k, v in DEFAULT.planner_parameters(scheduled_estop=False).items()
                   if k != "e_stop"},
                **{f"plant.{k}": v for k, v in DEFAULT.plant_parameters().items() if k != "a_trolley"},
                **{f"estop.{k}": v for k, v in DEFAULT.schedule_parameters().items()}}
    assert set(bindings) == set(expected)
    for name, value in expected.items():
        assert as_value(bindings[name]) == value, name
    assert expected["planner.e_stop_time"] < 0 and expected["estop.e_stop_time"] == DEFAULT.estop_time == 1.0
    for model, component in (("CraneBrakePlanner", "planner"), ("CranePlant", "plant"), ("EStopSchedule", "estop")):
        script = fmu_script(model, tmp_path)
        assert script.DEFAULT_EXPERIMENT == {"startTime": 0.0, "stopTime": experiment["stopTime"],
                                             "stepSize": experiment["stepSize"]}
        for name, spec in script.VARIABLES.items():   # a tool that ignores the bindings gets the same values
            key = f"{component}.{name}"
            if key in expected:
                assert spec["start"] == expected[key], key


def test_the_ssd_is_one_system_for_every_tool(fmu_build):
    """One e-stop component wired to the planner, every parameter set named "default" (a tool applying one
    named set sets all FMUs), the OMSimulator system annotation in the System and the OSP step annotation."""
    with zipfile.ZipFile(fmu_build / "CraneBrake.ssp") as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        packed = set(z.namelist())
    components = {c.get("name"): c.get("source") for c in root.iter(f"{SSD}Component")}
    assert components == {"planner": "resources/CraneBrakePlanner.fmu", "plant": "resources/CranePlant.fmu",
                          "estop": "resources/EStopSchedule.fmu"}
    assert set(components.values()) <= packed
    wired = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{SSD}Connection")}
    assert ("estop", "e_stop", "planner", "e_stop") in wired
    assert [e for e in wired if e[2:] == ("planner", "e_stop")] == [("estop", "e_stop", "planner", "e_stop")]
    sets = [(c.get("name"), ps.get("name")) for c in root.iter(f"{SSD}Component") for ps in c.iter(f"{SSV}ParameterSet")]
    assert sorted(sets) == [("estop", "default"), ("planner", "default"), ("plant", "default")]
    system = root.find(f"{SSD}System")
    oms = system.find(f"{SSD}Annotations/{SSC}Annotation[@type='org.openmodelica']")
    master = oms.find(f"{OMS}Annotations/{OMS}SimulationInformation/{OMS}FixedStepMaster")
    assert float(master.get("stepSize")) == DEFAULT.step
    osp = root.find(f"{SSD}DefaultExperiment/{SSD}Annotations/{SSC}Annotation[@type='com.opensimulationplatform']")
    assert osp is not None


def test_libcosim_reads_the_step_from_the_ssp(fmu_build):
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(str(fmu_build / "CraneBrake.ssp"))   # no step size given
    assert execution.step(3)
    assert execution.status().current_time == 3_000_000   # ns: 3 steps of the SSP's 1 ms


def _check_demo(t, v, theta, dtheta, braking, a_cmd, x_payload):
    w = math.sqrt(DEFAULT.gravity / DEFAULT.length)
    cruise = t < 1.0 - 1e-9
    assert np.all(v[cruise] == pytest.approx(0.27, abs=1e-15)) and not np.any(braking[cruise])
    assert np.all(braking[(t >= 1.0 + 1e-9) & (t < 2.5)])            # the e-stop at 1 s, the plan 1.58 s long
    assert np.max(np.abs(a_cmd)) <= 0.9 * (1 + 1e-12)
    assert not braking[-1] and abs(v[-1]) < 1e-9
    assert math.hypot(theta[-1], dtheta[-1] / w) < 1e-9                # no residual swing
    return float(x_payload[-1])


def test_both_engines_demonstrate_the_estop_with_no_overrides(fmu_build):
    from cranebrake_fmi.fmpy_engine import run_ssp_fmpy
    from cranebrake_fmi.libcosim_engine import run_ssp_libcosim

    ssp = fmu_build / "CraneBrake.ssp"
    de = ssp_default_experiment(ssp)
    lc = run_ssp_libcosim(ssp, step=de["stepSize"], stop_time=de["stopTime"])          # no initial values, no events
    fp = run_ssp_fmpy(ssp, step=de["stepSize"], stop_time=de["stopTime"])              # the SSD bindings only
    ends = []
    for r, t in ((lc, lc["time"]), (fp, fp["time"])):
        ends.append(_check_demo(np.asarray(t), *(np.asarray(r[k]) for k in (
            "plant.v_trolley", "plant.theta", "plant.dtheta", "planner.braking", "planner.a_cmd", "plant.x_payload"))))
    # the same stop as `cranebrake cosim` with its defaults (our Gauss-Seidel master, e-stop at 1 s), one step
    # later: in these Jacobi masters the schedule's e_stop reaches the planner through the connection after the
    # step that ends at 1 s, so the plant cruises one more step (0.27 m/s * 1 ms) and the same stop follows
    ours = run_cosim(DEFAULT, "fmpy", fmu_build)
    assert ends == pytest.approx([float(ours.x_payload[-1]) + DEFAULT.speed * DEFAULT.step] * 2, abs=1e-9)
    # ... which is `cranebrake cosim --engine libcosim` with its default e-stop (the planner's e_stop input)
    assert run_cosim(DEFAULT, "libcosim", fmu_build).x_payload[-1] == pytest.approx(ends[0], abs=1e-12)


def _at_rest(v: float, theta: float, dtheta: float) -> tuple[float, float]:
    """|v_trolley| (m/s) and the residual swing amplitude hypot(theta, dtheta/w) (rad) at the end."""
    return abs(v), math.hypot(theta, dtheta / math.sqrt(DEFAULT.gravity / DEFAULT.length))


def test_simulate_ssp_alone_ends_at_rest(fmu_build):
    """FMPy's simulate_ssp ignores the SSD's bindings: given only the stop time and step, the FMUs' start
    values and the wired schedule make the demonstration (issue 22: "ends at rest with no other argument")."""
    from fmpy.ssp.simulation import simulate_ssp

    de = ssp_default_experiment(fmu_build / "CraneBrake.ssp")
    r = simulate_ssp(str(fmu_build / "CraneBrake.ssp"), stop_time=de["stopTime"], step_size=de["stepSize"])
    t = r["time"] + de["stepSize"]            # FMPy labels each row with the start of its step
    assert not np.any(r["planner.braking"][t < 1.0 - 1e-9]) and np.all(r["planner.braking"][(t > 1.0 + 1e-9) & (t < 2.5)])
    # the row that ends at the stop time (FMPy's `time += step` may add one step after it, kept here: at rest too)
    end = int(round(de["stopTime"] / de["stepSize"])) - 1
    assert t[end] == pytest.approx(de["stopTime"], abs=1e-9) and len(t) - end in (1, 2)
    for k in range(end, len(t)):
        speed, residual = _at_rest(r["plant.v_trolley"][k], r["plant.theta"][k], r["plant.dtheta"][k])
        assert speed < 1e-6 and residual < 1e-6, t[k]


def test_libcosim_from_ssp_file_alone_ends_at_rest(fmu_build):
    """libcosim's from_ssp_file with no step (the SSP's OSP annotation gives it) run to the stop time."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    de = ssp_default_experiment(fmu_build / "CraneBrake.ssp")
    execution = CosimExecution.from_ssp_file(str(fmu_build / "CraneBrake.ssp"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index["plant"])}
    planner = {v.name.decode(): v.reference for v in execution.slave_variables(index["planner"])}
    stop_ns = round(de["stopTime"] * 1e9)
    assert execution.simulate_until(round(1.5e9))
    assert observer.last_boolean_values(index["planner"], [planner["braking"]]) == [True]   # stopped by the schedule
    assert execution.simulate_until(stop_ns) and execution.status().current_time == stop_ns
    v, theta, dtheta = observer.last_real_values(index["plant"], [refs["v_trolley"], refs["theta"], refs["dtheta"]])
    speed, residual = _at_rest(v, theta, dtheta)
    assert speed < 1e-6 and residual < 1e-6

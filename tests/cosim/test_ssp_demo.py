"""The SSP demonstrates itself (issue 13 item 4): opened with no overrides it cruises, e-stops at 1 s through the
planner's e_stop_time and ends at rest with no residual swing at the 1 ms step it states; its DefaultExperiment,
parameter bindings and the FMUs' defaults agree with `cranebrake cosim`'s defaults."""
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
    expected = {**{f"planner.{k}": v for k, v in DEFAULT.planner_parameters(scheduled_estop=True).items()},
                **{f"plant.{k}": v for k, v in DEFAULT.plant_parameters().items() if k != "a_trolley"}}
    assert set(bindings) == set(expected)
    for name, value in expected.items():
        assert as_value(bindings[name]) == value, name
    for model, component in (("CraneBrakePlanner", "planner"), ("CranePlant", "plant")):
        script = fmu_script(model, tmp_path)
        assert script.DEFAULT_EXPERIMENT == {"startTime": 0.0, "stopTime": experiment["stopTime"],
                                             "stepSize": experiment["stepSize"]}
        for name, spec in script.VARIABLES.items():
            key = f"{component}.{name}"
            if key in expected and name != "e_stop_time":   # the FMU schedules no e-stop unless told
                assert spec["start"] == expected[key], key
        if model == "CraneBrakePlanner":
            assert script.VARIABLES["e_stop_time"]["start"] < 0 and expected["planner.e_stop_time"] == 1.0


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
    # the same stop as `cranebrake cosim` with its defaults (our Gauss-Seidel master, e-stop at 1 s)
    ours = run_cosim(DEFAULT, "fmpy", fmu_build)
    assert ends == pytest.approx([float(ours.x_payload[-1])] * 2, abs=1e-9)

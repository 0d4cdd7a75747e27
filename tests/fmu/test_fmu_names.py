"""The schema's FMU names drive the mappings (issue 19 item 2): every planner FMU parameter of the built FMUs is a
schema quantity and a StopRequest / Scenario field; the FMU builds its request through that map; the SSD binds
exactly the parameters the schema lists. Adding an FMU parameter is its schema entry plus the model code."""
from __future__ import annotations

import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from helpers import fmu_script

from cranebrake.fmu_request import fields_from_fmu, fields_to_fmu, planner_variables
from cranebrake.request import FIELDS, StopRequest
from cranebrake.schema import QUANTITIES, fmu_variables
from cranebrake_fmi.scenario import NOT_IN_COSIM, UNCONNECTED_INPUTS, Scenario

SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SCENARIO_FIELDS = set(FIELDS) | {"estop_time", "step", "sim_end", "nonlinear"}
#: a request in which every field the planner FMU has differs from its default
ASKED = StopRequest(length=0.8, a_max=0.6, gravity=9.7, v_max=0.5, rear_limit=0.2, speed=0.0, family="poly",
                    inputs=5, cycle_time=0.002, robust=0.1)


def values(request) -> dict:
    """The request's fields (the FMU's bundled StopRequest is another class than the library's)."""
    return {name: getattr(request, name) for name in FIELDS}


def model_variables(fmu: Path) -> dict[str, dict]:
    """{name: attributes (with the type tag of FMI 2.0 or 3.0)} of the FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.iter("ScalarVariable"):                       # FMI 2.0
        out[sv.get("name")] = {**sv.attrib, **next(iter(sv)).attrib}
    for node in root.find("ModelVariables") if root.get("fmiVersion", "").startswith("3") else ():
        out[node.get("name")] = dict(node.attrib)                 # FMI 3.0: <Float64 name=...>
    return out


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    return fmu_script("CraneBrakePlanner", tmp_path_factory.mktemp("planner_names"))


@pytest.mark.parametrize("folder", ["", "fmi3"])
def test_every_planner_fmu_parameter_is_a_schema_quantity_and_a_request_field(fmu_build, folder):
    variables = model_variables(fmu_build / folder / "CraneBrakePlanner.fmu")
    parameters = {name for name, a in variables.items() if a.get("causality") == "parameter"}
    assert parameters == {"L", "g", "a_max", "v_max", "shaper", "n_inputs", "cycle_time", "robust_tolerance",
                          "e_stop_time", "rear_limit"}        # the published interface, unchanged
    quantity = fmu_variables("Planner")
    for name in parameters:
        q = QUANTITIES[quantity[name]]                         # KeyError: a parameter the schema lacks
        assert q.name in SCENARIO_FIELDS, name
        assert q.name in FIELDS or q.name == "estop_time", name    # the request's, or the scheduled e-stop
        if q.type == "Float64":
            assert variables[name].get("unit") == q.unit, name
    # the request fields the planner FMU has no parameter for: measured at the e-stop, or searched
    assert set(FIELDS) - set(planner_variables(FIELDS).values()) == {"speed", *NOT_IN_COSIM}


def test_the_fmu_builds_its_request_by_the_schemas_names(planner):
    """Parameters written through the schema's map (fields_to_fmu) give the FMU the request asked for."""
    slave = planner.CraneBrakePlanner(instance_name="names")
    written = fields_to_fmu({name: getattr(ASKED, name) for name in FIELDS})
    assert set(written) == set(planner_variables(FIELDS))
    for variable, value in written.items():
        assert variable in planner.VARIABLES and planner.VARIABLES[variable]["causality"] == "parameter"
        setattr(slave, variable, value)
    assert values(slave.request()) == values(ASKED)
    slave.exit_initialization_mode()
    c = slave._controller
    assert (c.rig.length, c.rig.a_max, c.rig.gravity, c.rig.v_max, c.rig.rear_limit, c.family, c.inputs,
            c.cycle_time, c.robust) == (ASKED.length, ASKED.a_max, ASKED.gravity, ASKED.v_max, ASKED.rear_limit,
                                        ASKED.family, ASKED.inputs, ASKED.cycle_time, ASKED.robust)
    slave.terminate()
    # the FMU's "no value": v_max 0, rear_limit < 0, cycle_time 0 are None in the request
    fresh = planner.CraneBrakePlanner(instance_name="defaults")
    assert values(fresh.request()) == values(StopRequest(length=0.5, a_max=0.9, speed=0.0))
    none = ("v_max", "rear_limit", "cycle_time")
    assert fields_from_fmu({"v_max": 0.0, "rear_limit": -3.0, "cycle_time": 0.0}, none) == dict.fromkeys(none)


def test_planner_parameters_are_the_schemas_map_of_the_scenario():
    s = Scenario(**{name: getattr(ASKED, name) for name in ("length", "a_max", "gravity", "v_max", "rear_limit",
                                                             "family", "inputs", "cycle_time", "robust")})
    params = s.planner_parameters(scheduled_estop=True)
    assert params == {**fields_to_fmu({name: getattr(ASKED, name) for name in FIELDS}), "e_stop_time": 1.0,
                      "e_stop": False, "a_ref": 0.0}
    assert s.planner_parameters()["e_stop_time"] == -1.0
    held = planner_variables(FIELDS).values()
    assert fields_from_fmu(params, FIELDS) == {name: getattr(ASKED, name) for name in held}
    assert replace(ASKED, speed=s.speed) == StopRequest(**{name: getattr(s, name) for name in FIELDS})


def ssd_bindings(ssp: Path) -> dict[str, dict[str, str]]:
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    return {comp.get("name"): {p.get("name"): next(iter(p)).get("value") for p in comp.iter(f"{SSV}Parameter")}
            for comp in root.iter(f"{SSD}Component")}


def test_the_ssd_binds_exactly_the_parameters_the_schema_lists(fmu_build):
    bound = ssd_bindings(fmu_build / "CraneBrake.ssp")
    planner = model_variables(fmu_build / "CraneBrakePlanner.fmu")
    parameters = {name for name, a in planner.items() if a.get("causality") == "parameter"}
    # planner.e_stop is wired to the e-stop schedule (estop.e_stop), so bound are the parameters and a_ref
    listed = set(planner_variables([*SCENARIO_FIELDS, *UNCONNECTED_INPUTS])) - {"e_stop"}
    assert set(bound["planner"]) == listed == parameters | set(planner_variables(UNCONNECTED_INPUTS)) - {"e_stop"}
    default = Scenario().planner_parameters(scheduled_estop=False)     # the planner schedules no e-stop
    assert default["e_stop_time"] < 0
    for name, text in bound["planner"].items():
        value = default[name]
        assert text == (str(value).lower() if isinstance(value, bool) else f"{value:g}"), name
    plant = model_variables(fmu_build / "CranePlant.fmu")
    plant_parameters = {name for name, a in plant.items() if a.get("causality") == "parameter"}
    assert set(bound["plant"]) == plant_parameters <= set(fmu_variables("Plant"))
    schedule = model_variables(fmu_build / "EStopSchedule.fmu")
    schedule_parameters = {name for name, a in schedule.items() if a.get("causality") == "parameter"}
    assert set(bound["estop"]) == schedule_parameters == set(fmu_variables("EStopSchedule")) == {"e_stop_time"}
    assert QUANTITIES[fmu_variables("EStopSchedule")["e_stop_time"]].unit == "s"
    assert float(bound["estop"]["e_stop_time"]) == Scenario().estop_time

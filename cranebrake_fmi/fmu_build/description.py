"""modelDescription.xml of an FMU, FMI 2.0 and 3.0, from its script's ``VARIABLES`` table and ``DEFAULT_EXPERIMENT``.

The table is the single place where unit, description, min/max live (value reference = position in the
table); the start values are those of a fresh slave. Written: ``unit`` on every Real, ``<UnitDefinitions>``
with SI ``BaseUnit`` exponents, ``min``/``max``, ``description`` on every variable, ``<DefaultExperiment>``,
Boolean inputs/outputs ``variability="discrete"``, outputs ``initial="exact"``, the package version, author,
copyright and license.
"""
from __future__ import annotations

import math
from xml.etree import ElementTree as ET

from .sources import BuildError, package_version

FMU_AUTHOR = "cranebrake"
FMU_COPYRIGHT = "Copyright (c) 2026 the cranebrake authors"
FMU_LICENSE = "MIT"
#: <LogCategories> (fmu_src/runtime/fmi2_python.c knows them by name)
LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status (always logged).",
    "logStatusFatal": "Log messages with fmi2Fatal status (always logged).",
    "logAll": "Log all messages.",
}

#: Known units and their SI base-unit exponents (FMI 2.0 <BaseUnit>).
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1": {},  # dimensionless
}

#: The FMI 2.0 type of each neutral type of the VARIABLES tables (fmu_src/fmi_table.KINDS).
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}

DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.001}


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.16g}"
    return str(value)



def _check_variable(name: str, spec: dict, start) -> str:
    """The variable's description, after checking what both FMI versions need of a table row: a
    description, a known unit on every Float64, finite bounds, a start value inside them."""
    desc = spec.get("description")
    if not desc:
        raise BuildError(f"{name}: missing description in VARIABLES")
    if spec["type"] == "Float64" and spec.get("unit") not in UNITS:
        raise BuildError(f"{name}: unit {spec.get('unit')!r} not in build_fmu.UNITS")
    for bound in ("min", "max"):
        value = spec.get(bound)
        if isinstance(value, float) and not math.isfinite(value):
            raise BuildError(f"{name}: {bound} must be finite")
    if spec["type"] in ("Float64", "Int32") and (
            (spec.get("min") is not None and start < spec["min"]) or
            (spec.get("max") is not None and start > spec["max"])):
        raise BuildError(f"{name}: start {start} outside [{spec.get('min')}, {spec.get('max')}]")
    return desc


def _variable_attributes(spec: dict, start) -> tuple[dict, dict]:
    """The attributes both FMI versions write for one table row: (variability, initial) and (start, unit,
    min, max); FMI 2.0 puts the second on the type element, FMI 3.0 all on the variable."""
    causality = spec["causality"]
    kind = {}
    if spec["type"] == "Boolean" and causality in ("input", "output", "local"):
        kind["variability"] = "discrete"
    elif spec.get("variability"):
        kind["variability"] = spec["variability"]
    if causality == "output":
        kind["initial"] = "exact"
    value = {"start": _fmt(start)} if causality in ("input", "parameter", "output") else {}
    if spec["type"] == "Float64":
        value["unit"] = spec["unit"]
    value.update({bound: _fmt(spec[bound]) for bound in ("min", "max") if spec.get(bound) is not None})
    return kind, value


def _unit_definitions(units_el, table: dict, extra=()) -> None:
    """<Unit name=...><BaseUnit .../></Unit> per unit the table uses, in order (the same element in FMI 2.0
    and 3.0), after the `extra` units."""
    used_units = dict.fromkeys([*extra, *(spec["unit"] for spec in table.values() if spec["type"] == "Float64")])
    for unit in used_units:
        u = ET.SubElement(units_el, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})


def _description_head(model: str, slave_class, experiment: dict, version: str, token: dict,
                      co_simulation: dict):
    """<fmiModelDescription> with its <CoSimulation>, <UnitDefinitions> (returned, filled later),
    <LogCategories> and <DefaultExperiment>: what both versions write but for the version, the token
    attribute (guid / instantiationToken) and the capabilities."""
    fmi = f"fmi{version[0]}"
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": version, "modelName": model, **token,
        "description": getattr(slave_class, "description", model), "author": FMU_AUTHOR,
        "version": package_version(), "copyright": FMU_COPYRIGHT, "license": FMU_LICENSE,
        "generationTool": "cranebrake build_fmu.py", "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": model, **co_simulation})
    units_el = ET.SubElement(root, "UnitDefinitions")
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", name=name, description=text.replace("fmi2", fmi))
    ET.SubElement(root, "DefaultExperiment", {k: _fmt(float(v)) for k, v in experiment.items()})
    return root, units_el


# ------------------------------------------------------------- modelDescription
def model_description(model: str, slave_class, experiment: dict, guid: str) -> bytes:
    """modelDescription.xml of `model` from the slave class's VARIABLES table (value reference = position
    in the table): units with SI BaseUnit exponents, min/max, descriptions, start values (those of a
    fresh slave), DefaultExperiment, Boolean inputs/outputs discrete, outputs initial="exact", output
    dependencies where the table declares them."""
    table = slave_class.VARIABLES
    starts = slave_class().start_values()
    root, units_el = _description_head(model, slave_class, experiment, "2.0", {"guid": guid}, {
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false"})
    model_vars = ET.SubElement(root, "ModelVariables")
    for vr, (name, spec) in enumerate(table.items()):
        desc = _check_variable(name, spec, starts[name])
        kind, value = _variable_attributes(spec, starts[name])
        sv = ET.SubElement(model_vars, "ScalarVariable", name=name, valueReference=str(vr), description=desc,
                           causality=spec["causality"], **kind)
        ET.SubElement(sv, FMI2_TYPES[spec["type"]], value)
    _unit_definitions(units_el, table)
    # Output dependencies from the table (e.g. [] for outputs with no direct feedthrough, which breaks
    # the algebraic loop importers would otherwise assume): indices are 1-based ScalarVariable positions.
    index = {name: i + 1 for i, name in enumerate(table)}
    outputs = ET.SubElement(ET.SubElement(root, "ModelStructure"), "Outputs")
    for name, spec in table.items():
        if spec["causality"] == "output":
            unknown = ET.SubElement(outputs, "Unknown", index=str(index[name]))
            if "dependencies" in spec:
                unknown.set("dependencies", " ".join(str(index[d]) for d in spec["dependencies"]))
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def model_description_fmi3(model: str, slave_class, experiment: dict, guid: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of `model`, from the same table as :func:`model_description`:
    the same names, value references (table positions), units, ranges, start values and dependencies, with
    FMI 3.0's element per type (Float64, Int32, Boolean: the table's neutral names), the `instantiationToken`,
    the co-simulation capabilities fmu_src/runtime/fmi3_python.c implements, and the independent variable
    `time` FMI 3.0 requires, at the value reference after the table's (fmu_src/fmi3_runtime.py)."""
    table = slave_class.VARIABLES
    starts = slave_class().start_values()
    root, units_el = _description_head(model, slave_class, experiment, "3.0", {"instantiationToken": guid}, {
        "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "false", "canSerializeFMUState": "false", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    model_vars = ET.SubElement(root, "ModelVariables")
    time_vr = len(table)
    ET.SubElement(model_vars, "Float64", name="time", valueReference=str(time_vr), causality="independent",
                  variability="continuous", description="Simulation time", unit="s")
    for vr, (name, spec) in enumerate(table.items()):
        desc = _check_variable(name, spec, starts[name])
        kind, value = _variable_attributes(spec, starts[name])
        ET.SubElement(model_vars, spec["type"], name=name, valueReference=str(vr), description=desc,
                      causality=spec["causality"], **kind, **value)
    _unit_definitions(units_el, table, extra=("s",))
    vrs = {name: vr for vr, name in enumerate(table)}
    structure = ET.SubElement(root, "ModelStructure")
    for name, spec in table.items():
        if spec["causality"] == "output":
            output = ET.SubElement(structure, "Output", valueReference=str(vrs[name]))
            if "dependencies" in spec:       # FMI 3.0: value references, not indices
                output.set("dependencies", " ".join(str(vrs[d]) for d in spec["dependencies"]))
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


#: per FMI version: the modelDescription writer, the folder under the build directory, the standard's type names
DESCRIPTIONS = {2: model_description, 3: model_description_fmi3}
VERSION_DIRS = {2: ".", 3: "fmi3"}
TYPE_NAMES = {2: FMI2_TYPES, 3: {kind: kind for kind in FMI2_TYPES}}


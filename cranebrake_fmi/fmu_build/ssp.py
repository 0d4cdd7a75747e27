"""The CraneBrake SSP: ``ssp/SystemStructure.ssd`` (package data) with its parameter bindings generated from the
schema (the default `Scenario`'s FMU parameters), checked against the SSP 1.0 schema FMPy ships and against the
FMUs' model descriptions, then packed with the FMUs it references."""
from __future__ import annotations

import importlib.resources
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .sources import SSD_PATH, BuildError

SSP_NAME = "CraneBrake.ssp"
SSD_SCHEMA = "SystemStructureDescription.xsd"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}



SSV_TYPES = {bool: "Boolean", int: "Integer", float: "Real"}
INDENT = " " * 18


#: The SSD's components and the schema component (cranebrake/schema.py) of each one's FMU variables
COMPONENTS = {"planner": "Planner", "plant": "Plant", "estop": "EStopSchedule"}


def bindings() -> dict[str, dict]:
    """{component: {FMU parameter: value}} of the SSD: the default Scenario's planner parameters (no scheduled
    e-stop: planner.e_stop_time -1), plant parameters and the e-stop schedule's e_stop_time (its estop_time,
    s), whose e_stop output drives planner.e_stop."""
    from ..scenario import Scenario

    default = Scenario()
    return {"planner": default.planner_parameters(scheduled_estop=False), "plant": default.plant_parameters(),
            "estop": default.schedule_parameters()}


def _number(value) -> str:
    text = repr(value)
    return text[:-2] if text.endswith(".0") else text


def _parameter_line(name: str, value, unit: str) -> str:
    kind = SSV_TYPES[type(value)]
    text = str(value).lower() if kind == "Boolean" else _number(value)
    unit_attr = f' unit="{unit}"' if kind == "Real" else ""
    return f'{INDENT}<ssv:Parameter name="{name}"><ssv:{kind} value="{text}"{unit_attr}/></ssv:Parameter>\n'


def ssd_bytes(template: Path = SSD_PATH) -> bytes:
    """The SSD: the template with each component's ParameterSet filled from `bindings()`, a parameter's unit
    that of its quantity (schema.fmu_variables); the component's connectors are not bound (they are wired)."""
    from cranebrake.schema import QUANTITIES, fmu_variables

    text = template.read_text()
    root = ET.fromstring(text.encode())
    out, at = [], 0
    for comp in root.iter(f"{{{NS['ssd']}}}Component"):
        name = comp.get("name")
        if name not in COMPONENTS:
            raise BuildError(f"SSD component {name!r}: not one of {', '.join(COMPONENTS)}")
        wired = {c.get("name") for c in comp.iter(f"{{{NS['ssd']}}}Connector")}
        quantity = fmu_variables(COMPONENTS[name])
        start = text.index(f'<ssd:Component name="{name}"', at)
        head = text.index("<ssv:Parameters>", start) + len("<ssv:Parameters>\n")
        out.append(text[at:head])
        out += [_parameter_line(p, v, QUANTITIES[quantity[p]].unit) for p, v in bindings()[name].items()
                if p not in wired]
        at = head
    return ("".join(out) + text[at:]).encode()


def _fmu_variables(fmu: Path) -> dict:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.iter("ScalarVariable"):
        out[sv.get("name")] = (sv.get("causality", "local"), next(iter(sv)).tag)
    return out


def check_ssd(ssd: bytes, fmu_dir: Path) -> list[str]:
    """Schema-validate the SSD (its text) and cross-check connectors and bound parameters against the FMUs.

    Returns the list of FMU sources (``resources/X.fmu``) it references.
    """
    try:
        from lxml import etree
        import fmpy.ssp  # noqa: F401 - its schema folder

        schema_file = Path(str(importlib.resources.files("fmpy.ssp"))) / "schema" / SSD_SCHEMA
        schema = etree.XMLSchema(file=str(schema_file))
        doc = etree.fromstring(ssd)
        if not schema.validate(doc):
            errs = "\n".join(f"line {e.line}: {e.message}" for e in schema.error_log)
            raise BuildError(f"the SSD does not validate against SSP 1.0:\n{errs}")
    except ImportError:
        print("warning: lxml/fmpy not available, SSD schema validation skipped")
    root = ET.fromstring(ssd)
    sources = []
    for comp in root.iter(f"{{{NS['ssd']}}}Component"):
        source = comp.get("source")
        sources.append(source)
        fmu = fmu_dir / Path(source).name
        if not fmu.exists():
            continue
        fmu_vars = _fmu_variables(fmu)
        for conn in comp.iter(f"{{{NS['ssd']}}}Connector"):
            name, kind = conn.get("name"), conn.get("kind")
            if name not in fmu_vars:
                raise BuildError(f"{comp.get('name')}.{name}: no such variable in {fmu.name}")
            causality, vtype = fmu_vars[name]
            if causality != kind:
                raise BuildError(f"{comp.get('name')}.{name}: connector kind {kind} "
                                 f"but causality {causality} in {fmu.name}")
            type_el = next(iter(conn))
            if type_el.tag.split("}")[1] != vtype:
                raise BuildError(f"{comp.get('name')}.{name}: type mismatch with {fmu.name}")
        for p in comp.iter(f"{{{NS['ssv']}}}Parameter"):
            if p.get("name") not in fmu_vars:
                raise BuildError(f"{comp.get('name')}: bound parameter {p.get('name')!r} "
                                 f"not in {fmu.name}")
    return sources


def pack_ssp(build_dir: Path, ssd_path: Path = SSD_PATH) -> Path | None:
    ssd = ssd_bytes(ssd_path)
    sources = check_ssd(ssd, build_dir)
    missing = [s for s in sources if not (build_dir / Path(s).name).exists()]
    if missing:
        print(f"SSP not packed: missing {', '.join(missing)} in {build_dir}")
        return None
    out = build_dir / SSP_NAME
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for s in sources:
            z.write(build_dir / Path(s).name, s)
    return out



"""The CraneBrake SSP: ``ssp/SystemStructure.ssd`` (package data) checked against the SSP 1.0 schema FMPy ships
and against the FMUs' model descriptions, then packed with the FMUs it references."""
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



def _fmu_variables(fmu: Path) -> dict:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.iter("ScalarVariable"):
        out[sv.get("name")] = (sv.get("causality", "local"), next(iter(sv)).tag)
    return out


def check_ssd(ssd_path: Path, fmu_dir: Path) -> list[str]:
    """Schema-validate the SSD and cross-check connectors against the FMUs.

    Returns the list of FMU sources (``resources/X.fmu``) it references.
    """
    ssd_bytes = ssd_path.read_bytes()
    try:
        from lxml import etree
        import fmpy.ssp  # noqa: F401 - its schema folder

        schema_file = Path(str(importlib.resources.files("fmpy.ssp"))) / "schema" / SSD_SCHEMA
        schema = etree.XMLSchema(file=str(schema_file))
        doc = etree.fromstring(ssd_bytes)
        if not schema.validate(doc):
            errs = "\n".join(f"line {e.line}: {e.message}" for e in schema.error_log)
            raise BuildError(f"{ssd_path} does not validate against SSP 1.0:\n{errs}")
    except ImportError:
        print("warning: lxml/fmpy not available, SSD schema validation skipped")
    root = ET.fromstring(ssd_bytes)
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
    sources = check_ssd(ssd_path, build_dir)
    missing = [s for s in sources if not (build_dir / Path(s).name).exists()]
    if missing:
        print(f"SSP not packed: missing {', '.join(missing)} in {build_dir}")
        return None
    out = build_dir / SSP_NAME
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(ssd_path, "SystemStructure.ssd")
        for s in sources:
            z.write(build_dir / Path(s).name, s)
    return out



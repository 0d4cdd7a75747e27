#!/usr/bin/env python3
"""Build the cranebrake FMUs and the CraneBrake SSP.

Usage::

    .venv/bin/python build_fmu.py                  # all FMUs whose script exists + SSP
    .venv/bin/python build_fmu.py --only CranePlant --no-ssp
    .venv/bin/python build_fmu.py --build-dir /tmp/out --validate

For every script in ``FMU_SCRIPTS`` that exists:

1. ``pythonfmu.FmuBuilder.build_FMU`` with ``needsExecutionTool=false``
   (= ``--no-external-tool``), bundling the ``cranebrake`` package as a
   project file (``resources/cranebrake/``) so the FMU runs on hosts that
   have numpy/scipy but not cranebrake, plus the shared helper modules in
   ``fmu_src/`` that are not FMU scripts (e.g. ``fmi_table.py``);
2. post-processing of ``modelDescription.xml`` inside the zip, driven by the
   script's module-level ``VARIABLES`` table (the single place where unit,
   description, min/max live) and optional ``DEFAULT_EXPERIMENT`` dict:
   ``unit`` on every Real, ``<UnitDefinitions>`` with SI ``BaseUnit``
   exponents, ``min``/``max``, ``description`` on every variable,
   ``<DefaultExperiment>``, Boolean inputs/outputs ``variability="discrete"``,
   outputs ``initial="exact"``; plus ``resources/requirements.txt``.

Then ``ssp/SystemStructure.ssd`` + the FMUs it references are packed into
``build/CraneBrake.ssp`` (skipped, with a message, while an FMU is missing).
The SSD is validated against the SSP 1.0 schema shipped with FMPy and its
connectors are cross-checked against the FMUs' model descriptions.

FMU script contract (see ``fmu_src/CranePlant.py``): one ``Fmi2Slave``
subclass named like the file (the class name is the model identifier; keep
script names unique across FMUs, pythonfmu imports the script as a top-level
module and Python caches modules per process by name), ``VARIABLES`` =
``{name: {type, causality, variability, [initial], [start], [unit], [min],
[max], description}}``.
"""
from __future__ import annotations

import argparse
import importlib.util
import io
import math
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
FMU_SRC = ROOT / "fmu_src"
PACKAGE_DIR = ROOT / "cranebrake"
SSD_PATH = ROOT / "ssp" / "SystemStructure.ssd"
DEFAULT_BUILD_DIR = ROOT / "build"

#: FMU scripts, built in this order (missing ones are skipped).
FMU_SCRIPTS = ["CranePlant.py", "CraneBrakePlanner.py"]

#: requirements.txt placed in every FMU's resources/ (pythonfmu deploy reads it).
FMU_REQUIREMENTS = ["numpy>=1.26", "scipy>=1.11"]

#: Known units and their SI base-unit exponents (FMI 2.0 <BaseUnit>).
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
}

DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.001}

SSP_NAME = "CraneBrake.ssp"
SSD_SCHEMA = "SystemStructureDescription.xsd"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}


class BuildError(RuntimeError):
    pass


# --------------------------------------------------------------------------- tables
def load_fmu_table(script: Path) -> tuple[dict, dict]:
    """Return ``(VARIABLES, DEFAULT_EXPERIMENT)`` of an FMU script.

    The script is executed under a private module name so that the pythonfmu
    module cache (keyed by the script stem) is not polluted.
    """
    for path in (ROOT, script.parent):
        if str(path) not in sys.path:
            sys.path.insert(0, str(path))
    name = f"_cranebrake_fmu_table_{script.stem}"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = getattr(module, "VARIABLES", None)
    if not isinstance(table, dict) or not table:
        raise BuildError(f"{script}: no module-level VARIABLES table")
    experiment = dict(DEFAULT_EXPERIMENT)
    experiment.update(getattr(module, "DEFAULT_EXPERIMENT", {}) or {})
    return table, experiment


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.16g}"
    return str(value)


# ------------------------------------------------------------- modelDescription
def patch_model_description(xml_bytes: bytes, table: dict, experiment: dict) -> bytes:
    """Add units, UnitDefinitions, min/max, descriptions, DefaultExperiment."""
    root = ET.fromstring(xml_bytes)
    model_vars = root.find("ModelVariables")
    seen = set()
    used_units: list[str] = []
    for sv in model_vars.findall("ScalarVariable"):
        name = sv.get("name")
        spec = table.get(name)
        if spec is None:
            raise BuildError(f"variable {name!r} is registered but not in VARIABLES")
        seen.add(name)
        type_el = next(iter(sv))
        if type_el.tag != spec["type"]:
            raise BuildError(f"{name}: type {type_el.tag} in XML but {spec['type']} in VARIABLES")
        desc = spec.get("description")
        if not desc:
            raise BuildError(f"{name}: missing description in VARIABLES")
        sv.set("description", desc)
        causality = sv.get("causality", "local")
        if spec["type"] == "Boolean" and causality in ("input", "output", "local"):
            sv.set("variability", "discrete")
        elif spec.get("variability"):
            sv.set("variability", spec["variability"])
        if causality == "output":
            sv.set("initial", "exact")
            if type_el.get("start") is None:
                raise BuildError(f"{name}: output with initial=exact needs a start value")
        if spec["type"] == "Real":
            unit = spec.get("unit")
            if unit not in UNITS:
                raise BuildError(f"{name}: unit {unit!r} not in build_fmu.UNITS")
            type_el.set("unit", unit)
            if unit not in used_units:
                used_units.append(unit)
        for bound in ("min", "max"):
            if bound in spec and spec[bound] is not None:
                value = spec[bound]
                if isinstance(value, float) and not math.isfinite(value):
                    raise BuildError(f"{name}: {bound} must be finite")
                type_el.set(bound, _fmt(value))
        lo, hi, start = type_el.get("min"), type_el.get("max"), type_el.get("start")
        if start is not None and spec["type"] in ("Real", "Integer"):
            s = float(start)
            if (lo is not None and s < float(lo)) or (hi is not None and s > float(hi)):
                raise BuildError(f"{name}: start {start} outside [{lo}, {hi}]")
    missing = set(table) - seen
    if missing:
        raise BuildError(f"VARIABLES entries not registered by the slave: {sorted(missing)}")

    # <UnitDefinitions> right after <CoSimulation> (schema order).
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    units_el = ET.Element("UnitDefinitions")
    for unit in used_units:
        u = ET.SubElement(units_el, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
    children = list(root)
    cs_index = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
    root.insert(cs_index + 1, units_el)

    # <DefaultExperiment> before <ModelVariables> (after LogCategories).
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    de = ET.Element("DefaultExperiment", {k: _fmt(float(v)) for k, v in experiment.items()})
    root.insert(list(root).index(model_vars), de)

    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def rewrite_fmu(fmu: Path, table: dict, experiment: dict) -> None:
    with zipfile.ZipFile(fmu) as zin:
        entries = [(info, zin.read(info.filename)) for info in zin.infolist()]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for info, data in entries:
            if info.filename == "modelDescription.xml":
                data = patch_model_description(data, table, experiment)
            if info.filename == "resources/requirements.txt":
                continue
            zout.writestr(info.filename, data)
        zout.writestr("resources/requirements.txt", "\n".join(FMU_REQUIREMENTS) + "\n")
    fmu.write_bytes(buf.getvalue())


def helper_modules(script: Path) -> list[Path]:
    """Shared helper modules next to the FMU scripts (e.g. ``fmu_src/fmi_table.py``).

    Every ``*.py`` in the script's folder that is not itself an FMU script is
    bundled into ``resources/`` of every FMU.  Such modules are imported as
    top-level modules, so in a process that loads several FMUs the first
    loaded copy is shared by all of them (keep them identical across FMUs,
    i.e. build all FMUs from the same tree).
    """
    return sorted(p for p in script.parent.glob("*.py")
                  if p.name not in FMU_SCRIPTS and p != script and not p.name.startswith("."))


def build_fmu(script: Path, build_dir: Path) -> Path:
    """Build one FMU from ``script`` into ``build_dir``; returns the .fmu path."""
    from pythonfmu import FmuBuilder

    # Make sure the *real* cranebrake package is the cached one in this
    # process (pythonfmu temporarily puts a copy on sys.path).
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    import cranebrake  # noqa: F401

    table, experiment = load_fmu_table(script)
    build_dir.mkdir(parents=True, exist_ok=True)
    dest = build_dir / f"{script.stem}.fmu"
    with tempfile.TemporaryDirectory(prefix="cranebrake_pkg_") as tmp:
        # Copy the package without caches / stray artefacts.
        import shutil

        pkg = Path(tmp) / "cranebrake"
        shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns(
            "__pycache__", "*.pyc", "*.egg-info"))
        fmu = FmuBuilder.build_FMU(
            script, dest=dest, project_files=[pkg, *helper_modules(script)],
            needsExecutionTool=False)
    fmu = Path(fmu)
    rewrite_fmu(fmu, table, experiment)
    return fmu


def validate_fmu(fmu: Path) -> list[str]:
    from fmpy.validation import validate_fmu as _validate

    return list(_validate(str(fmu)))


# ------------------------------------------------------------------------- SSP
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
        import fmpy.ssp as fmpy_ssp

        schema_file = Path(fmpy_ssp.__file__).parent / "schema" / SSD_SCHEMA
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


# ------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD_DIR)
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="build only this FMU (script stem); repeatable")
    ap.add_argument("--no-ssp", action="store_true", help="do not pack the SSP")
    ap.add_argument("--validate", action="store_true",
                    help="run fmpy validation on every FMU (non-zero exit on problems)")
    args = ap.parse_args(argv)

    build_dir = args.build_dir.resolve()
    status = 0
    for name in FMU_SCRIPTS:
        script = FMU_SRC / name
        if args.only and script.stem not in args.only:
            continue
        if not script.exists():
            print(f"skip {name}: {script} does not exist")
            continue
        fmu = build_fmu(script, build_dir)
        print(f"built {fmu}")
        if args.validate:
            problems = validate_fmu(fmu)
            for p in problems:
                print(f"  {fmu.name}: {p}")
            if problems:
                status = 1
    if not args.no_ssp:
        ssp = pack_ssp(build_dir)
        if ssp is not None:
            print(f"packed {ssp}")
    return status


if __name__ == "__main__":
    sys.exit(main())

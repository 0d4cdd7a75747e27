#!/usr/bin/env python3
"""Build the cranebrake FMUs and the CraneBrake SSP.

Usage::

    .venv/bin/python build_fmu.py                  # all FMUs whose script exists + SSP
    .venv/bin/python build_fmu.py --only CranePlant --no-ssp
    .venv/bin/python build_fmu.py --build-dir /tmp/out --validate

For every script in ``FMU_SCRIPTS`` that exists (see ``fmu_packaging.py``):

1. the bundle ``resources/cranebrake_fmu/``: the glue script, the runtime (``fmu_src/fmi2_runtime.py``,
   ``fmu_src/fmi_table.py``), ``fmu_src/bundle_init.py`` as ``__init__.py`` and the modules of the
   ``cranebrake`` package the glue imports (relative imports), so the FMU runs on hosts that have
   numpy/scipy but not cranebrake; plus ``resources/requirements.txt`` (:func:`extra_fmu_files`);
2. ``modelDescription.xml`` written from the script's module-level ``VARIABLES`` table (the single
   place where unit, description, min/max live; value reference = position in the table) and optional
   ``DEFAULT_EXPERIMENT`` dict, with the start values of a fresh slave: ``unit`` on every Real,
   ``<UnitDefinitions>`` with SI ``BaseUnit`` exponents, ``min``/``max``, ``description`` on every
   variable, ``<DefaultExperiment>``, Boolean inputs/outputs ``variability="discrete"``, outputs
   ``initial="exact"``, the package version, author, copyright and license; the GUID is a hash of the
   description and the code (reproducible builds);
3. ``binaries/linux64/<Model>.so`` compiled from ``fmu_src/runtime/*.c`` with the system C compiler.

Then ``ssp/SystemStructure.ssd`` + the FMUs it references are packed into
``build/CraneBrake.ssp`` (skipped, with a message, while an FMU is missing).
The SSD is validated against the SSP 1.0 schema shipped with FMPy and its
connectors are cross-checked against the FMUs' model descriptions.

Every FMU is built twice from the same table and bundle: FMI 2.0 into ``build/`` and FMI 3.0 into
``build/fmi3/`` (``fmu_src/runtime/fmi3_python.c``, :func:`model_description_fmi3`).

Finally (unless ``--no-cross-check`` or ``--only``) FMI cross-check artefacts
are written to ``build/cross-check/<Model>/`` (and ``build/fmi3/cross-check/<Model>/``): ``<Model>.fmu``,
``<Model>_in.csv`` (input signal), ``<Model>_ref.csv`` (reference outputs,
from ``fmpy.simulate_fmu``) and ``<Model>_ref.opt`` (StartTime, StopTime,
StepSize, RelTol); see :func:`write_cross_check`.

FMU script contract (see ``fmu_src/CranePlant.py``): one ``fmi_table.TableSlave`` subclass named
like the file (the class name is the model identifier), importing the library relatively
(``from .cranebrake.plant import ...``), ``VARIABLES`` = ``{name: {type, causality, variability,
[initial], [start], [unit], [min], [max], description}}``.
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys
import re
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

if str(Path(__file__).resolve().parent) not in sys.path:  # also when loaded by path (cranebrake cosim)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_packaging  # noqa: E402

ROOT = Path(__file__).resolve().parent
FMU_SRC = ROOT / "fmu_src"
PACKAGE_DIR = ROOT / "cranebrake"
SSD_PATH = ROOT / "ssp" / "SystemStructure.ssd"
DEFAULT_BUILD_DIR = ROOT / "build"

#: FMU scripts, built in this order (missing ones are skipped).
FMU_SCRIPTS = ["CranePlant.py", "CraneBrakePlanner.py"]

#: requirements.txt placed in every FMU's resources/: what the host's Python needs (not bundled).
FMU_REQUIREMENTS = ["numpy>=1.26", "scipy>=1.11"]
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

SSP_NAME = "CraneBrake.ssp"
SSD_SCHEMA = "SystemStructureDescription.xsd"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}


class BuildError(RuntimeError):
    pass


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.16g}"
    return str(value)


def package_version() -> str:
    """cranebrake.__version__ (pyproject's dynamic version), read from the source without importing it."""
    text = (ROOT / "cranebrake" / "__init__.py").read_text()
    return re.search(r'^__version__ = "([^"]+)"', text, re.M).group(1)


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


def extra_fmu_files(model: str) -> dict[str, bytes]:
    """{path in the zip: contents} of files added to every FMU besides the model description, the
    binary and resources/cranebrake_fmu/ (the place for e.g. a documentation/ folder)."""
    return {"resources/requirements.txt": ("\n".join(FMU_REQUIREMENTS) + "\n").encode()}


def build_fmu(script: Path, build_dir: Path, fmi_version: int = 2) -> Path:
    """Build the FMI `fmi_version` (2 or 3) FMU of ``script`` into ``build_dir``; returns the .fmu path."""
    model = script.stem
    build_dir.mkdir(parents=True, exist_ok=True)
    dest = build_dir / f"{model}.fmu"
    describe = DESCRIPTIONS[fmi_version]
    with tempfile.TemporaryDirectory(prefix=f"cranebrake_{model}_") as tmp:
        staged = Path(tmp) / "fmu"
        bundle = fmu_packaging.stage_bundle(script, staged / "resources", fmi_version)
        slave_class, module = fmu_packaging.load_model(bundle, model)
        experiment = dict(DEFAULT_EXPERIMENT)
        experiment.update(getattr(module, "DEFAULT_EXPERIMENT", {}) or {})
        draft = describe(model, slave_class, experiment, guid="")
        guid = fmu_packaging.content_guid(draft, fmu_packaging.tree_digest(bundle),
                                          *(p.read_bytes() for p in sorted(fmu_packaging.RUNTIME_C.glob("*.[ch]"))))
        (staged / "modelDescription.xml").write_bytes(describe(model, slave_class, experiment, guid))
        platform = fmu_packaging.PLATFORM_DIRS[fmi_version]
        fmu_packaging.compile_binary(model, guid, staged / "binaries" / platform / f"{model}.so", fmi_version)
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(p for p in staged.rglob("*") if p.is_file()):
                z.write(path, path.relative_to(staged).as_posix())
            for name, data in extra_fmu_files(model).items():
                z.writestr(name, data)
    # documentation/index.html and documentation/licenses/, generated from the variable table
    from cranebrake_fmi.fmu_docs import add_documentation
    licences = {f"fmi{fmi_version}-headers": fmu_packaging.header_licence(fmi_version)}
    add_documentation(dest, module.VARIABLES, experiment, package_version(), type_names=TYPE_NAMES[fmi_version],
                      fmi_version=fmi_version, licences=licences)
    return dest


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


# ----------------------------------------------------------------- cross-check
#: Default closed-loop scenario the cross-check signals are recorded from (FMU
#: default parameters: plant L = 0.5 m, v0 = 0.27 m/s; planner L = 0.5 m,
#: a_max = 0.9 m/s2, steps N = 4), e-stop requested from E_STOP_TIME on.
CROSS_CHECK_OPTIONS = {"StartTime": 0.0, "StopTime": 4.0, "StepSize": 0.001, "RelTol": 1e-6}
CROSS_CHECK_E_STOP_TIME = 1.0
CROSS_CHECK_DIR = "cross-check"
PLANNER_INPUTS = ["e_stop", "a_ref", "v_trolley", "theta", "dtheta"]


def write_cross_check_csv(path: Path, time, columns: dict, booleans=()) -> None:
    """FMI cross-check CSV: quoted header, ``time`` first, one row per sample.

    Reals are written with ``repr`` (shortest literal that round-trips), the
    columns named in ``booleans`` as 0/1.
    """
    def real(v):
        return repr(float(v))

    def boolean(v):
        return "1" if v else "0"

    fmts = [real] + [boolean if name in booleans else real for name in columns]
    with open(path, "w", newline="\n") as f:
        f.write(",".join(f'"{n}"' for n in ["time", *columns]) + "\n")
        for row in zip(time, *columns.values()):
            f.write(",".join(fmt(v) for fmt, v in zip(fmts, row)) + "\n")


def write_ref_opt(path: Path, options: dict) -> None:
    with open(path, "w", newline="\n") as f:
        for key in ("StartTime", "StopTime", "StepSize", "RelTol"):
            f.write(f"{key}, {options[key]!r}\n")


def record_closed_loop(plant_fmu: Path, planner_fmu: Path, options: dict = CROSS_CHECK_OPTIONS,
                       e_stop_time: float = CROSS_CHECK_E_STOP_TIME) -> dict:
    """Run the default e-stop scenario with our master (``cranebrake_fmi.loop.MasterLoop`` on FMPy's
    ``FMU2Slave``), FMU default parameters.

    Master order at every communication point t_k = StartTime + k*StepSize:
    get plant outputs -> set planner inputs (e_stop = t_k >= e_stop_time; a_ref
    keeps its start value 0) -> get planner a_cmd -> set plant a_trolley ->
    doStep planner, doStep plant (step t_{k+1} - t_k, as fmpy.simulate_fmu computes it).
    Returns ``{"time": [...], <planner input>: [...], "a_trolley": [...]}``,
    i.e. exactly what each FMU saw at every communication point.
    """
    from cranebrake_fmi.hosting import HostedFmu
    from cranebrake_fmi.master import Clock, MasterLoop, first_point, initialise

    t0, t1, h = options["StartTime"], options["StopTime"], options["StepSize"]
    fmus = []
    try:
        for fmu, name in ((plant_fmu, "plant"), (planner_fmu, "planner")):
            fmus.append(HostedFmu(fmu, name, logging=False))
        plant, planner = fmus
        initialise(fmus, {}, t0, t1)
        n = int(round((t1 - t0) / h))
        clock = Clock(h, t0, accumulate=False, grid_steps=True)
        k_e = first_point(lambda k: t0 + k * h >= e_stop_time)
        loop = MasterLoop(planner, plant, clock, n, k_e)
        loop.advance()
        rows, _ = loop.series()
        for fmu in fmus:
            fmu.slave.terminate()
        return {"time": clock.times[:n + 1], "e_stop": [k >= k_e for k in range(n + 1)], "a_ref": [0.0] * (n + 1),
                "v_trolley": rows[:, 2].tolist(), "theta": rows[:, 3].tolist(), "dtheta": rows[:, 4].tolist(),
                "a_trolley": rows[:, 0].tolist()}
    finally:
        for fmu in fmus:
            fmu.close()


def _names(fmu: Path, causality: str, vtype: str | None = None) -> list[str]:
    """The names of the FMU's variables of `causality` (and type `vtype`), FMI 2.0 or 3.0."""
    from fmpy import read_model_description

    return [v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == causality and (vtype is None or v.type == vtype)]


def write_cross_check(build_dir: Path, options: dict = CROSS_CHECK_OPTIONS) -> list[Path]:
    """Write ``build_dir/cross-check/<Model>/`` for CranePlant and CraneBrakePlanner, and
    ``build_dir/fmi3/cross-check/<Model>/`` for their FMI 3.0 variants when built (same inputs).

    Inputs are the signals each FMU saw in the default closed loop
    (:func:`record_closed_loop`), sampled at every communication point, so
    that FMPy's linear interpolation of Real inputs and its zero-order hold of
    the discrete ``e_stop`` both reproduce them exactly on the grid.  The
    references are ``fmpy.simulate_fmu`` runs of each FMU alone, fed from the
    ``_in.csv`` as read back by ``fmpy.util.read_csv`` (what a cross-check
    importer reads), with ``output_interval = StepSize`` (for co-simulation
    FMPy ignores ``step_size`` and, left alone, would coarsen the
    communication step to at most 1000 steps).

    FMPy applies the inputs at t_k, calls doStep(t_k), and records the outputs
    at t_{k+1} *before* setting the inputs of t_{k+1}: the planner's
    direct-feedthrough ``a_cmd`` in ``_ref.csv`` therefore reacts to the e-stop
    one sample later than in the closed loop (0 at t = 1 s, then the plan made
    at 1.001 s from the predicted state), which is the documented latency of a
    get-before-set master.
    """
    plant_fmu, planner_fmu = build_dir / "CranePlant.fmu", build_dir / "CraneBrakePlanner.fmu"
    missing = [f.name for f in (plant_fmu, planner_fmu) if not f.exists()]
    if missing:
        print(f"cross-check not written: missing {', '.join(missing)} in {build_dir}")
        return []
    rec = record_closed_loop(plant_fmu, planner_fmu, options)
    written = write_references(build_dir, rec, options)
    fmi3 = build_dir / VERSION_DIRS[3]
    if all((fmi3 / f.name).exists() for f in (plant_fmu, planner_fmu)):
        # the FMI 3.0 pair runs the same closed loop to 1e-12 (tests/test_fmi3.py): its references are
        # recorded from the same inputs, so the two versions' files can be compared sample by sample
        written += write_references(fmi3, rec, options)
    return written


def write_references(folder: Path, rec: dict, options: dict = CROSS_CHECK_OPTIONS) -> list[Path]:
    """``folder/cross-check/<Model>/`` of the FMUs in ``folder`` (FMI 2.0 or 3.0) from the closed-loop
    recording ``rec``: the FMU, ``_in.csv``, ``_ref.opt`` and ``_ref.csv`` (see :func:`write_cross_check`)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    inputs = {"CranePlant": {"a_trolley": rec["a_trolley"]},
              "CraneBrakePlanner": {name: rec[name] for name in PLANNER_INPUTS}}
    written = []
    for model in ("CranePlant", "CraneBrakePlanner"):
        fmu = folder / f"{model}.fmu"
        out = folder / CROSS_CHECK_DIR / model
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, out / fmu.name)
        write_cross_check_csv(out / f"{model}_in.csv", rec["time"], inputs[model],
                              booleans=_names(fmu, "input", "Boolean"))
        write_ref_opt(out / f"{model}_ref.opt", options)
        signals = read_csv(out / f"{model}_in.csv")
        outputs = _names(fmu, "output")
        result = simulate_fmu(str(out / fmu.name), start_time=options["StartTime"],
                              stop_time=options["StopTime"], output_interval=options["StepSize"],
                              relative_tolerance=options["RelTol"], input=signals, output=outputs)
        n = int(round((options["StopTime"] - options["StartTime"]) / options["StepSize"])) + 1
        if len(result) != n:
            raise BuildError(f"{model}: simulate_fmu returned {len(result)} samples, expected {n}")
        write_cross_check_csv(out / f"{model}_ref.csv", result["time"],
                              {name: result[name] for name in outputs},
                              booleans=_names(fmu, "output", "Boolean"))
        written.append(out)
    return written


# ------------------------------------------------------------------------- main
def main(argv=None) -> int:
    """Build; a missing tool or a failed step ends in one line on stderr and status 2, no traceback."""
    try:
        return _main(argv)
    except (BuildError, fmu_packaging.PackagingError) as exc:
        print(f"build_fmu.py: error: {exc}", file=sys.stderr)
        return 2


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD_DIR)
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="build only this FMU (script stem); repeatable")
    ap.add_argument("--no-ssp", action="store_true", help="do not pack the SSP")
    ap.add_argument("--no-cross-check", action="store_true",
                    help="do not write the FMI cross-check artefacts (build/cross-check/)")
    ap.add_argument("--fmi", action="append", type=int, choices=sorted(VERSION_DIRS), metavar="VERSION",
                    help="build only this FMI version (2: build dir, 3: build dir/fmi3); repeatable; default: both")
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
        for version, folder in VERSION_DIRS.items():
            if args.fmi and version not in args.fmi:
                continue
            fmu = build_fmu(script, build_dir / folder, fmi_version=version)
            print(f"built {fmu}")
            if args.validate:
                problems = validate_fmu(fmu)
                for p in problems:
                    print(f"  {fmu}: {p}")
                if problems:
                    status = 1
    if not args.no_ssp:
        ssp = pack_ssp(build_dir)
        if ssp is not None:
            print(f"packed {ssp}")
    if not args.no_cross_check:
        status = max(status, cross_check_step(build_dir, only=args.only))
    return status


def cross_check_step(build_dir: Path, only=None) -> int:
    """The cross-check step of :func:`main` (needs FMPy; skipped with a message otherwise)."""
    if only:
        print("cross-check not written: --only given (it needs both FMUs from this build)")
        return 0
    try:
        import fmpy  # noqa: F401
    except ImportError:
        print("cross-check not written: fmpy is not installed")
        return 0
    for folder in write_cross_check(build_dir):
        print(f"cross-check {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

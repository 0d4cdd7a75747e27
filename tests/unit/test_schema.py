"""The one schema (issue 14 item 1): every range edge gives the same verdict in plan, cosim, TOML and the FMU;
the family codes come from the family table; the library has no import cycle; docs/reference.md is current."""
from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

from helpers import fmu_script

from cranebrake import cli, schema
from cranebrake.families import FAMILIES, FAMILY_CODES, FULL_DECELERATION_CODE, family_of_code
from cranebrake.reference import render
from cranebrake.rig import EStopState, Rig
from cranebrake_fmi import cli as fmi_cli
from cranebrake_fmi.scenario import SHAPER_CODES, SWEEP_KEYS, Scenario
from cranebrake_fmi.sweep import expand, parse_config

ROOT = Path(__file__).resolve().parents[2]
RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]
#: quantity -> planner FMU parameter
FMU_NAMES = {"length": "L", "gravity": "g", "a_max": "a_max", "v_max": "v_max", "rear_limit": "rear_limit",
             "robust": "robust_tolerance", "inputs": "n_inputs", "cycle_time": "cycle_time",
             "estop_time": "e_stop_time"}
EDGED = ("length", "gravity", "a_max", "v_max", "rear_limit", "robust", "inputs", "cycle_time", "speed", "angle",
         "rate", "step", "estop_time")


def edges(q: schema.Quantity, fmu: bool = False) -> list:
    """Each finite end of the range and the nearest values on either side of it."""
    r = q.fmu_range if fmu and q.fmu_range is not None else q.range
    values = []
    for end in (r.low, r.high):
        if math.isfinite(end):
            values += [int(end) - 1, int(end), int(end) + 1] if q.type == "Int32" else \
                [math.nextafter(end, -math.inf), end, math.nextafter(end, math.inf)]
    return values


def allowed(name: str, value, fmu: bool = False) -> bool:
    if name == "v_max" and value == 0.0:
        return True                       # 0 = no limit wherever None cannot be written
    try:
        schema.check(name, value, fmu=fmu)
    except ValueError:
        return False
    return True


def verdict(call) -> bool:
    try:
        call()
    except (ValueError, cli.UsageError):
        return False
    return True


def plan_verdict(name: str, value) -> bool:
    """`cranebrake plan` with the option set: the argument checks it makes before planning."""
    flag = schema.QUANTITIES[name].flag
    args = cli.build_parser().parse_args(["plan", *RIG, f"{flag}={value!r}"])

    def run():
        cli.check_options(args)
        rig = cli.stop_request(args).rig
        EStopState(args.speed, args.angle, args.rate)
        cli._check_plan_ranges(args, rig)
    return verdict(run)


def cosim_verdict(name: str, value) -> bool:
    flag = schema.QUANTITIES[name].flag
    args = cli.build_parser().parse_args(["cosim", f"{flag}={value!r}"])
    return verdict(lambda: (cli.check_options(args), fmi_cli._scenario(args)))


def toml_verdict(name: str, value) -> bool:
    key = schema.QUANTITIES[name].toml

    def run():
        fixed, axes = parse_config({"scenario": {key: value}})
        for row in expand(fixed, axes):
            Scenario(**row)
    return verdict(run)


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    return fmu_script("CraneBrakePlanner", tmp_path_factory.mktemp("planner"))


def fmu_verdict(planner, name: str, value) -> bool:
    """Set the planner FMU parameter as the runtime does (the table's check) and leave initialization."""
    slave = planner.CraneBrakePlanner(instance_name="edge")
    variable = FMU_NAMES[name]
    vr = list(planner.VARIABLES).index(variable)
    check = next(writer[vr][1] for writer in slave.fmi_tables()[1] if vr in writer)
    if check(value, False) is not None:
        return False
    setattr(slave, variable, value)
    try:
        slave.exit_initialization_mode()
    except ValueError:
        return False
    finally:
        slave.terminate()
    return True


@pytest.mark.parametrize("name", EDGED)
def test_every_range_edge_has_one_verdict(name, planner):
    """Each end of each range, and the nearest value beyond it: plan, cosim, TOML and the FMU agree with the
    schema (the FMU's range where it has its own: inputs 3..12, rear_limit < 0 = none; cosim and TOML run the
    FMU and take its range of inputs)."""
    q = schema.QUANTITIES[name]
    values = sorted(set(edges(q) + edges(q, fmu=True)) | ({0.0} if name == "v_max" else set()))
    assert values
    for value in values:
        library = allowed(name, value)
        fmu = allowed(name, value, fmu=True)
        scenario = fmu if name == "inputs" else library
        if name not in ("step", "estop_time"):          # co-simulation quantities: no plan option
            assert plan_verdict(name, value) == library, (name, value, "plan")
        if q.toml:
            assert cosim_verdict(name, value) == scenario, (name, value, "cosim")
            assert toml_verdict(name, value) == scenario, (name, value, "TOML")
        if name in FMU_NAMES:
            assert fmu_verdict(planner, name, value) == fmu, (name, value, "FMU")


def test_ranges_changed_only_beyond_the_old_common_range():
    """Values valid in both plan and cosim before keep their verdict; the edges of the unified ranges."""
    assert allowed("length", 1e-3) and allowed("length", 1e3) and not allowed("length", 1e4)
    assert allowed("inputs", 64) and not allowed("inputs", 13, fmu=True)
    assert allowed("v_max", 0.0) and Rig(0.5, 0.9, v_max=None).v_max is None
    with pytest.raises(ValueError, match="v_max"):
        Rig(0.5, 0.9, v_max=0.0)          # Python writes "no limit" as None


def test_errors_name_the_parameter_and_the_value():
    for name, value in (("length", 0.0), ("inputs", 65), ("robust", 0.5), ("angle", 2.0), ("nonlinear", "yes"),
                        ("length", "abc"), ("a_max", math.nan)):
        with pytest.raises(ValueError) as info:
            schema.check(name, value)
        assert name in str(info.value) and (repr(value) in str(info.value) or str(value) in str(info.value))


def test_family_codes_come_from_the_family_table(planner):
    assert FAMILY_CODES == {"steps": 1, "poly": 2, "time-optimal": 3}   # contract: never renumbered
    assert FULL_DECELERATION_CODE == 0 and FULL_DECELERATION_CODE not in FAMILY_CODES.values()
    assert SHAPER_CODES == FAMILY_CODES
    assert all(family_of_code(f.code) is f for f in FAMILIES.values())
    shaper = planner.VARIABLES["shaper"]
    assert (shaper["min"], shaper["max"], shaper["start"]) == (1, 3, 1)
    with pytest.raises(ValueError, match="7"):
        family_of_code(7)


def test_fmu_rows_take_their_fields_from_the_schema(planner):
    plant = fmu_script("CranePlant", Path(planner.__file__).parent.parent / "plant")
    for module, quantity_of in ((planner, {v: k for k, v in FMU_NAMES.items()}),
                                (plant, {"L": "length", "g": "gravity", "damping": "damping", "theta0": "theta0"})):
        for variable, name in quantity_of.items():
            spec, q = module.VARIABLES[variable], schema.QUANTITIES[name]
            r = q.fmu_range if q.fmu_range is not None else q.range
            assert spec["type"] == q.type and spec.get("unit", "") == (q.unit if q.type == "Float64" else "")
            assert spec.get("min", -math.inf) == r.low and spec.get("max", math.inf) == r.high, variable


def test_scenario_fields_are_schema_quantities():
    import dataclasses
    fields = [f.name for f in dataclasses.fields(Scenario)]
    assert set(fields) <= set(schema.QUANTITIES)
    assert set(SWEEP_KEYS) == {q.name for q in schema.QUANTITIES.values() if q.toml} <= set(fields)


def _module_imports(path: Path, package: str) -> set[str]:
    """The package modules a module imports at its top level (not inside functions)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in tree.body:
        for sub in ast.walk(node) if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) else ():
            if isinstance(sub, ast.ImportFrom) and sub.level == 1:
                if sub.module:
                    found.add(sub.module.split(".")[0])
                else:
                    found.update(alias.name for alias in sub.names)
            elif isinstance(sub, ast.ImportFrom) and (sub.module or "").startswith(package + "."):
                found.add(sub.module.split(".")[1])
    return found


def test_library_has_no_import_cycle_and_the_table_sits_above_its_solvers():
    lib = ROOT / "cranebrake"
    graph = {p.stem: _module_imports(p, "cranebrake") for p in lib.glob("*.py") if p.stem != "__init__"}
    assert "optimal" in graph["families"]                         # the table imports its solver at the top
    for low in ("bases", "conditions", "feasibility", "optimal", "robust", "schema"):
        assert "families" not in graph[low], low
    state = {}

    def visit(module, path):
        if state.get(module) == "done":
            return
        assert state.get(module) != "open", " -> ".join(path + [module])
        state[module] = "open"
        for dep in sorted(graph.get(module, ())):
            visit(dep, path + [module])
        state[module] = "done"
    for module in graph:
        visit(module, [])
    families = (lib / "families.py").read_text()
    assert "import" not in "".join(line for line in families.splitlines() if line.startswith("    "))


def test_reference_is_up_to_date():
    assert (ROOT / "docs" / "reference.md").read_text() == render(), \
        "docs/reference.md is out of date: run .venv/bin/python docs/scripts/reference.py"

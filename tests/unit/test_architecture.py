"""The import graph: no import circles in cranebrake/ and cranebrake_fmi/, the library imports nothing of
the FMI layer, our master does not ask the host's library for the horizon, and no module loads code by file
path (an installed package needs no checkout).

A static check of every import statement, the ones inside functions too (a lazy import still makes a
circle, it only hides it at import time), read with `ast` from the source files.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("cranebrake", "cranebrake_fmi")
# Circles tolerated for now: none (the library's conditions -> families -> optimal -> feasibility circle went
# when the family table moved above its solvers, issue 14).
KNOWN_CIRCLES: list[set] = []


def _importable(path: Path) -> bool:
    """A module of its package: every folder from the package root down has an __init__.py."""
    return all((folder / "__init__.py").is_file() for folder in path.parents if folder != ROOT and ROOT in folder.parents)


def _modules() -> dict:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if not _importable(path):
                continue
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def import_graph() -> dict:
    """{module: set of the project modules it imports}, relative imports resolved."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                # `from p import m` imports the submodule p.m; `from p import name` imports p
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            else:
                continue
            edges.update(t for t in targets if t in modules and t != name)
        graph[name] = edges
    return graph


def circles(graph: dict) -> list:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(component)

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_checker_finds_a_circle():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert "cranebrake_fmi.master" in graph["cranebrake_fmi.engines"]          # from .master import ...
    assert "cranebrake_fmi.engines" in graph["cranebrake_fmi.sweep"]           # inside a function


def test_no_import_circles():
    found = [c for c in circles(import_graph()) if c not in KNOWN_CIRCLES]
    assert not found, f"import circles: {found}"


def test_the_library_does_not_import_the_fmi_layer():
    graph = import_graph()
    offenders = {m: sorted(e for e in edges if e.startswith("cranebrake_fmi"))
                 for m, edges in graph.items() if m.split(".")[0] == "cranebrake"}
    assert not {m: e for m, e in offenders.items() if e}


@pytest.mark.parametrize("module", ["cranebrake_fmi.master", "cranebrake_fmi.hosting", "cranebrake_fmi.engines",
                                    "cranebrake_fmi.libcosim_engine", "cranebrake_fmi.fmpy_engine"])
def test_the_masters_do_not_import_the_planner(module):
    """The horizon comes from the planner FMU's outputs: no master module reaches the library's planner
    (its controller, plan, families), directly or through the modules it imports (the scenario's
    `predicted_stop_time`, a check for tests, is not called by any master)."""
    graph = import_graph()
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(e for e in graph[m] if e.startswith("cranebrake_fmi") and e != "cranebrake_fmi.scenario")
    planners = {"cranebrake.controller", "cranebrake.plan", "cranebrake.families", "cranebrake.background"}
    reached = {m: sorted(graph[m] & planners) for m in seen}
    # results.py names the running plan from the planner's outputs (cranebrake.plan.plan_name): a name, not a plan
    reached.pop("cranebrake_fmi.results", None)
    assert not {m: p for m, p in reached.items() if p}, reached


#: calls that load code from a file path, and the one module function allowed to: the FMU build imports the
#: bundle it has just staged into a temporary folder under a private name, as the FMU binary does
BY_PATH_LOADS = {"spec_from_file_location", "SourceFileLoader", "SourcelessFileLoader", "run_path", "load_source"}
ALLOWED_BY_PATH = {("cranebrake_fmi.fmu_build.packaging", "load_model", "spec_from_file_location")}


def by_path_loads() -> set:
    """{(module, enclosing function, what)}: by-path loads, sys.path edits and uses of __file__ in the packages."""
    found = set()
    for name, path in _modules().items():
        todo = [(ast.parse(path.read_text(), str(path)), "<module>")]
        while todo:
            node, where = todo.pop()
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                where = node.name                     # the innermost enclosing function
            word = node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None
            if word in BY_PATH_LOADS or word == "__file__":
                found.add((name, where, word))
            if isinstance(node, ast.Attribute) and word == "path" and getattr(node.value, "id", None) == "sys":
                found.add((name, where, "sys.path"))
            todo.extend((child, where) for child in ast.iter_child_nodes(node))
    return found


def test_the_by_path_checker_sees_the_build_loading_its_staged_bundle():
    assert ALLOWED_BY_PATH <= by_path_loads()


def test_no_module_loads_code_by_file_path():
    """No module loads another by path, edits sys.path or locates files through __file__: package data is found
    with importlib.resources, the library with importlib.util.find_spec (cranebrake_fmi.fmu_build.sources)."""
    assert by_path_loads() - ALLOWED_BY_PATH == set()


#: the packages pyproject maps from root folders: the FMUs' sources and the SSD, package data of cranebrake_fmi
DATA_PACKAGES = {"cranebrake_fmi.fmu_src": "fmu_src", "cranebrake_fmi.ssp": "ssp"}


def test_pyproject_installs_every_package_and_maps_the_data_from_the_root():
    """pyproject lists its packages by name: every package folder of cranebrake/ and cranebrake_fmi/, and the
    root's fmu_src/ (with its runtime/) and ssp/ under cranebrake_fmi by package-dir."""
    import tomllib
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {".".join(p.parent.relative_to(ROOT).parts) for package in PACKAGES
               for p in (ROOT / package).rglob("__init__.py")}
    assert config["package-dir"] == DATA_PACKAGES
    assert sorted(config["packages"]) == sorted(folders | set(DATA_PACKAGES) | {"cranebrake_fmi.fmu_src.runtime"})
    assert all((ROOT / folder / "__init__.py").is_file() for folder in DATA_PACKAGES.values())
    assert not (ROOT / "cranebrake_fmi" / "fmu_src").exists() and not (ROOT / "cranebrake_fmi" / "ssp").exists()


@pytest.mark.parametrize("package", sorted(DATA_PACKAGES))
def test_the_data_packages_are_the_roots_folders(package):
    """In this (editable) install importlib.resources finds the data in the checkout's root folders."""
    import importlib.resources
    assert Path(str(importlib.resources.files(package))) == ROOT / DATA_PACKAGES[package]


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("model", ["CranePlant", "CraneBrakePlanner"])
def test_the_data_packages_init_is_not_bundled(model, fmi_version):
    """fmu_src/__init__.py only makes the folder a package: no FMU bundles it (the bundle's __init__.py is
    bundle_init.py), and none of the FMUs' modules is a module of the packages."""
    from cranebrake_fmi.fmu_build import packaging
    from cranebrake_fmi.fmu_build.sources import FMU_SRC

    files = packaging.bundled_files(FMU_SRC / f"{model}.py", fmi_version)
    assert files["__init__.py"] == FMU_SRC / "bundle_init.py"
    assert FMU_SRC / "__init__.py" not in files.values()
    assert not any(m.startswith("cranebrake_fmi.fmu_src") for m in _modules())

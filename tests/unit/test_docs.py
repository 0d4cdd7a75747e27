"""The repository documents itself (issue 13 items 1, 2): the licence, docs/method.md linked from the README,
and no README or doc pointing to a path outside the repository (a clone has nothing there)."""
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: locations on the development machine, not in a clone
MACHINE_PATHS = re.compile(r"(?<![\w.])(/work/|/root/|/home/|/tmp/|/mnt/|/opt/|~/)")
LINK = re.compile(r"\]\(([^)\s]+)\)")
PATHISH = re.compile(r"(?:\.\./)+[\w./-]+")


def documents():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "examples").glob("*"))]
    return [f for f in files if f.is_file() and f.suffix in (".md", ".py", ".toml", ".txt")]


def test_no_document_points_outside_the_repository():
    problems = []
    for doc in documents():
        text = doc.read_text()
        for m in MACHINE_PATHS.finditer(text):
            problems.append(f"{doc.relative_to(ROOT)}: machine path {text[m.start():m.start() + 40]!r}")
        for m in PATHISH.finditer(text):
            target = (doc.parent / m.group(0)).resolve()
            if ROOT not in target.parents and target != ROOT:
                problems.append(f"{doc.relative_to(ROOT)}: {m.group(0)!r} leaves the repository")
        for m in LINK.finditer(text):
            target = m.group(1).split("#")[0]
            if not target or re.match(r"[a-z]+:", target):
                continue
            path = (doc.parent / target).resolve()
            if ROOT not in path.parents or not path.exists():
                problems.append(f"{doc.relative_to(ROOT)}: link {target!r} is not a file of the repository")
    assert not problems, "\n".join(problems)


def test_the_check_catches_a_path_outside(tmp_path):
    assert MACHINE_PATHS.search("see `/work/shared/docs/method.md`")
    assert PATHISH.search("`../shared/docs/method.md`")


def test_licence_and_method_are_in_the_repository():
    licence = (ROOT / "LICENSE").read_text()
    assert licence.startswith("MIT License") and "Copyright (c) 2026 the cranebrake developers" in licence
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    readme = (ROOT / "README.md").read_text()
    assert "(docs/method.md)" in readme and "(LICENSE)" in readme
    method = (ROOT / "docs" / "method.md").read_text()
    assert "doi:10.24425/ame.2025.153739" in method
    for section in range(1, 9):   # the code's docstrings cite method.md §1-§7
        assert re.search(rf"^## {section}\. ", method, re.M), section
    # every planner parameter of the FMU and of `cranebrake plan` has a row in the parameter table
    for name in ("`L`", "`g`", "`a_max`", "`v_max`", "`shaper`", "`n_inputs`", "`cycle_time`", "`robust_tolerance`",
                 "`e_stop_time`", "`--length`", "`--gravity`", "`--a-max`", "`--v-max`", "`--speed`", "`--inputs`",
                 "`--shaping-time`", "`--max-shaping-time`", "`--cycle-time`", "`--robust`", "`--initial-angle`"):
        assert name in method.split("## 8. Parameters")[1], name


def test_readme_starts_with_what_it_needs():
    """Right after the two commands: the platform, pyproject's Python and numpy/scipy pins, the C compiler,
    and the pointer to docs/importing.md (before the first section)."""
    top = " ".join((ROOT / "README.md").read_text().split("\n## ")[0].split())
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert top.index("make test") < top.index("**Needs** Linux x86-64")
    assert f"Python {project['requires-python'].removeprefix('>=')} or later" in top
    for dep in project["dependencies"]:
        name, least = dep.replace(" ", "").split(">=")
        if name in ("numpy", "scipy"):
            assert f"{name} ≥ {least}" in top, name
    assert "a C compiler" in top and "[docs/importing.md](docs/importing.md)" in top

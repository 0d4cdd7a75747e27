"""Each FMU documents itself: documentation/index.html generated from its VARIABLES table and
documentation/licenses/ with our licence and the notices of everything bundled (issue 13 items 1, 3)."""
import importlib.util
import sys
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from cranebrake import __version__
from conftest import fmu_script

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("CranePlant", "CraneBrakePlanner")


def load(path: Path, name: str):
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Tables(HTMLParser):
    """Rows of every <table>, as lists of cell texts."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tables, self._cell = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.tables[-1][-1].append(" ".join(self._cell.split()))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.mark.parametrize("model", MODELS)
def test_documentation_folder(fmu_build, model, tmp_path):
    with zipfile.ZipFile(fmu_build / f"{model}.fmu") as z:
        names = set(z.namelist())
        index = z.read("documentation/index.html").decode()
        ours = z.read("documentation/licenses/LICENSE.txt")
        notice = z.read("documentation/licenses/NOTICE.txt").decode()
        licences = {n for n in names if n.startswith("documentation/licenses/")}
    assert ours == (ROOT / "LICENSE").read_bytes() and b"MIT License" in ours
    # every bundled third-party component has its licence file, and the host requirements are named as such
    if any(n.startswith("resources/pythonfmu/") for n in names):
        assert any("pythonfmu" in n and n.endswith("-LICENSE.txt") for n in licences)
        assert "pythonfmu" in notice
    for requirement in ("numpy", "scipy"):
        assert requirement in notice.split("Not bundled")[1]
    script = fmu_script(model, tmp_path)
    parser = Tables()
    parser.feed(index)
    variables = next(t for t in parser.tables if t[0][0] == "name")
    assert variables[0] == ["name", "causality", "variability", "type", "unit", "range", "default", "meaning"]
    documented = {row[0]: row for row in variables[1:]}
    assert list(documented) == list(script.VARIABLES)
    for name, spec in script.VARIABLES.items():
        row = documented[name]
        fmi2_type = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}[spec["type"]]
        assert row[1] == spec["causality"] and row[3] == fmi2_type and row[4] == spec.get("unit", "-")
        assert row[7] == " ".join(spec["description"].split())
        if "start" in spec and spec["type"] == "Float64":
            assert float(row[6]) == spec["start"]
        for bound in ("min", "max"):
            if bound in spec:
                assert f"{spec[bound]:.10g}" in row[5]
    status = load(ROOT / "fmu_src" / "fmi_status.py", "_doc_test_status")
    codes = next(t for t in parser.tables if t[0] == list(status.HEADER))
    assert [tuple(r) for r in codes[1:]] == [tuple(" ".join(c.split()) for c in row) for row in status.STATUS_CODES]
    assert f"cranebrake {__version__}" in index
    step = script.DEFAULT_EXPERIMENT["stepSize"]
    assert f"communication step size {step:g} s" in index
    assert "How to import" in index and "requirements.txt" in index
    if model == "CraneBrakePlanner":
        assert "E-stop semantics" in index and "Timing per master pattern" in index
        assert "Jacobi" in index and "Gauss-Seidel" in index

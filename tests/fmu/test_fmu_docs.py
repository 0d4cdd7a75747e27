"""Each FMU documents itself: documentation/index.html generated from its VARIABLES table and
documentation/licenses/ with our licence and the notices of everything bundled (issue 13 items 1, 3)."""
import html
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from html.parser import HTMLParser
from xml.etree import ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from cranebrake import __version__
from cranebrake_fmi import fmi_status as status
from cranebrake_fmi import fmu_docs
from helpers import fmu_pins, fmu_script, pip_line

ROOT = Path(__file__).resolve().parents[2]
MODELS = ("CranePlant", "CraneBrakePlanner")
NATIVE = ("CranePlant",)    # native C FMUs (cranebrake_fmi/fmu_build/native.py)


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
    # the FMI 2.0 headers the binary is compiled with (BSD-2-Clause) have their notice, and the host
    # requirements are named as such
    headers = zipfile.ZipFile(fmu_build / f"{model}.fmu").read("documentation/licenses/fmi2-headers-LICENSE.txt").decode()
    assert "documentation/licenses/fmi2-headers-LICENSE.txt" in licences
    assert "2-Clause BSD License" in headers and "fmi2TypesPlatform.h" in headers
    assert "fmi2-headers" in notice.split("Not bundled")[0]
    for requirement in ("numpy", "scipy"):
        assert requirement in notice.split("Not bundled")[1]
    script = fmu_script(model, tmp_path)
    parser = Tables()
    parser.feed(index)
    variables = next(t for t in parser.tables if t[0][0] == "name")
    assert variables[0] == ["name", "value reference", "causality", "variability", "type", "unit", "range",
                            "default", "meaning"]
    documented = {row[0]: row for row in variables[1:]}
    assert sorted(documented) == sorted(script.VARIABLES)
    # grouped by causality (parameters, inputs, outputs), each group in value-reference order; the value
    # references are modelDescription.xml's
    groups = [row[2] for row in variables[1:]]
    assert groups == sorted(groups, key=("parameter", "input", "output").index)
    for group in ("parameter", "input", "output"):
        vrs = [int(row[1]) for row in variables[1:] if row[2] == group]
        assert vrs == sorted(vrs), group
    with zipfile.ZipFile(fmu_build / f"{model}.fmu") as z:
        declared = {v.get("name"): v.get("valueReference")
                    for v in ET.fromstring(z.read("modelDescription.xml")).iter("ScalarVariable")}
    assert {name: row[1] for name, row in documented.items()} == declared
    for name, spec in script.VARIABLES.items():
        row = documented[name]
        fmi2_type = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}[spec["type"]]
        assert row[2] == spec["causality"] and row[4] == fmi2_type and row[5] == spec.get("unit", "-")
        assert row[8] == " ".join(spec["description"].split())
        if "start" in spec and spec["type"] == "Float64":
            assert float(row[7]) == spec["start"]
        lo, hi = (f"{spec[b]:.10g}" if b in spec else None for b in ("min", "max"))
        if lo or hi:   # an infinite end is open
            assert row[6] == f"{'(-∞' if lo is None else '[' + lo}, {'∞)' if hi is None else hi + ']'}", row
    assert "[-&infin;" not in index and "&infin;]" not in index
    codes = next(t for t in parser.tables if t[0] == list(status.HEADER))
    # Markdown's `code` is rendered as <code>: no backtick on the page
    assert [tuple(r) for r in codes[1:]] == [tuple(" ".join(c.replace("`", "").split()) for c in row)
                                             for row in status.STATUS_CODES]
    assert "<code>e_stop</code>)</td>" in index and "`" not in _text(index)
    assert f"cranebrake {__version__}" in index
    step = script.DEFAULT_EXPERIMENT["stepSize"]
    assert f"communication step size {step:g} s" in index
    assert "How to import" in index and "requirements.txt" not in index   # a file inside the zip: no advice
    if model == "CraneBrakePlanner":
        assert "E-stop semantics" in index and "Timing per master pattern" in index
        assert "Jacobi" in index and "Gauss-Seidel" in index and "planner first" in index


def _example(page: str) -> tuple[str, str]:
    """(the page's Python example, as a reader copies it; the output the page says it prints)."""
    code = re.findall(r'<pre><code class="language-python">(.*?)</code></pre>', page, re.S)
    said = re.search(r"it prints <code>(.*?)</code>", page, re.S)
    assert len(code) == 1 and said, "one example, and what it prints"
    return html.unescape(code[0]), html.unescape(" ".join(said.group(1).split()))


@pytest.mark.parametrize("folder", ["", "fmi3"])
def test_the_pages_example_brakes(fmu_build, folder, tmp_path):
    """The closed-loop example of the FMU pages, run exactly as printed in the folder of the FMUs: a_cmd is
    the drive's 0 until the e-stop, -a_max from the e-stop on, and the stop ends at rest within X."""
    pages = []
    for model in MODELS:
        with zipfile.ZipFile(fmu_build / folder / f"{model}.fmu") as z:
            pages.append(z.read("documentation/index.html").decode())
    (code, said), other = _example(pages[1]), _example(pages[0])
    assert other == (code, said)                      # the plant's page shows the same loop
    assert ("FMU3Slave" in code) == (folder == "fmi3")
    script, data = tmp_path / "example.py", tmp_path / "rows.json"
    script.write_text(code)
    dump = "import json, runpy, sys; g = runpy.run_path(sys.argv[1]); json.dump(g['rows'], open(sys.argv[2], 'w'))"
    proc = subprocess.run([sys.executable, "-c", dump, str(script), str(data)], cwd=fmu_build / folder,
                          capture_output=True, text=True, timeout=600, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == said, proc.stdout
    t, a_cmd, braking, v, x_payload = map(np.array, zip(*json.loads(data.read_text())))
    k_e = int(np.searchsorted(t, 1.0 - 1e-12))                 # the example's e-stop: 1 s
    assert np.all(a_cmd[:k_e] == 0.0) and not braking[:k_e].any()
    assert a_cmd[k_e] == -0.9 and braking[k_e] and np.all(np.abs(a_cmd) <= 0.9)
    assert not braking[-1] and abs(v[-1]) <= 1e-9 and a_cmd[-1] == 0.0
    X = float(re.search(r"X = ([0-9.]+) m", proc.stdout).group(1))
    assert X > 0 and np.max(x_payload) - x_payload[k_e] <= X + 1e-4   # X as printed, to its 4 decimals


def _text(page: str) -> str:
    """The page's text, tags dropped, whitespace collapsed."""
    class Text(HTMLParser):
        parts = []

        def handle_data(self, data):
            self.parts.append(data)
    parser = Text(convert_charrefs=True)
    parser.parts = []
    parser.feed(page)
    return " ".join("".join(parser.parts).split())


def _objdump_glibc(binary: Path) -> str | None:
    """The newest GLIBC_x.y symbol version `objdump -T` lists for the binary (None without objdump)."""
    objdump = shutil.which("objdump")
    if objdump is None:
        return None
    out = subprocess.run([objdump, "-T", str(binary)], capture_output=True, text=True, check=True).stdout
    return max(re.findall(r"GLIBC_(\d+\.\d+)", out), key=lambda v: tuple(map(int, v.split("."))))


@pytest.mark.parametrize("folder, platform", [("", "linux64"), ("fmi3", "x86_64-linux")])
@pytest.mark.parametrize("model", MODELS)
def test_page_is_enough_to_host_the_fmu(fmu_build, model, folder, platform, tmp_path):
    """documentation/index.html states where the FMU runs and the Python it needs as the build and the
    runtime have them: the binary's glibc, pyproject's Python and numpy/scipy versions, how the Python is
    found in Python and native hosts, a venv recipe with those pins, and (the planner) its thread."""
    fmu = fmu_build / folder / f"{model}.fmu"
    with zipfile.ZipFile(fmu) as z:
        text = _text(z.read("documentation/index.html").decode())
        z.extract(f"binaries/{platform}/{model}.so", tmp_path)
    binary = tmp_path / "binaries" / platform / f"{model}.so"
    glibc = fmu_docs.required_glibc(binary.read_bytes())
    measured = _objdump_glibc(binary)
    if measured is not None:
        assert glibc == measured
    if model in NATIVE:      # a C FMU: no Python; its binaries and how to compile sources/
        assert f"binaries/{platform}/{model}.so, needing only libc and libm (glibc {glibc} or later" in text
        assert "nothing to install, no Python" in text and "compile sources/" in text
        assert "CRANEBRAKE_FMU_PYTHON" not in text and "cranebrake-planner" not in text
        return
    assert f"Linux x86-64 only (binaries/{platform}/{model}.so), with glibc {glibc} or later" in text
    newer = lambda v: tuple(map(int, v.split("."))) >= tuple(map(int, glibc.split(".")))  # noqa: E731
    ok = ", ".join(d for d, v in fmu_docs.DISTRIBUTION_GLIBC if newer(v))
    too_old = ", ".join(f"{d} ({v})" for d, v in fmu_docs.DISTRIBUTION_GLIBC if not newer(v))
    assert f"e.g. {ok}" + (f"; not {too_old}, whose loader refuses the binary" if too_old else ".") in text
    with open(ROOT / "pyproject.toml", "rb") as f:
        import tomllib
        least = tomllib.load(f)["project"]["requires-python"].removeprefix(">=")
    assert f"embeds CPython {least} or later, built as a shared library" in text
    assert f"with {' and '.join(fmu_pins())} (not bundled" in text
    assert "CRANEBRAKE_FMU_PYTHON has no effect" in text                      # the Python host's row
    assert ("the executable named by CRANEBRAKE_FMU_PYTHON (a path; a name without / is looked up on PATH), "
            "else the first python3 on PATH (/usr/bin:/bin when PATH is unset)") in text
    assert f"PYTHON -m pip install {' '.join(repr(p) for p in fmu_pins())}" in text
    assert f"{pip_line('$HOME/cranebrake-fmu/bin/python')} export CRANEBRAKE_FMU_PYTHON=$HOME/cranebrake-fmu/bin/python" in text
    assert ("cranebrake-planner" in text and "CRANEBRAKE_PLAN_IN_BACKGROUND=0" in text) == (model == "CraneBrakePlanner")


def test_importing_md_says_what_the_fmus_need(fmu_build, tmp_path):
    """docs/importing.md states the glibc the built binaries need and pyproject's pins in its venv recipe,
    and sends the reader to the FMU's own page."""
    needed = set()
    for folder, platform in (("", "linux64"), ("fmi3", "x86_64-linux")):
        for model in (m for m in MODELS if m not in NATIVE):     # the FMUs that embed Python
            with zipfile.ZipFile(fmu_build / folder / f"{model}.fmu") as z:
                needed.add(fmu_docs.required_glibc(z.read(f"binaries/{platform}/{model}.so")))
    text = " ".join((ROOT / "docs" / "importing.md").read_text().split())
    glibc = needed.pop()
    assert not needed and f"**Linux x86-64, glibc {glibc} or later**" in text
    readme_top = (ROOT / "README.md").read_text().split("\n## ")[0]
    assert f"Linux x86-64 with glibc {glibc} or later" in " ".join(readme_top.split())
    assert pip_line("$HOME/cranebrake-fmu/bin/python") in text
    assert "documentation/index.html`, \"Where it runs\"" in text and "requirements.txt >" not in text

"""The FMI 3.0 FMUs (build/fmi3/, issue 14 item 3) against their FMI 2.0 twins (build/).

* `fmpy validate` finds no problem; the model descriptions declare the same variables (names, value
  references, causality, variability, units, ranges, start values, descriptions) with each standard's
  types, plus FMI 3.0's independent `time`; the binary carries the instantiationToken.
* Co-simulated by FMPy's FMI 3 API (fmpy.fmi3.FMU3Slave in a Gauss-Seidel loop, and fmpy.simulate_fmu),
  in the isolation venv of tests/system/test_isolation.py (fmpy, numpy, scipy only), the FMI 3.0 pair equals
  the FMI 2.0 pair to 1e-12 in every output at every communication point: the default scenario and
  non-default families, steps, cable lengths and the nonlinear plant (tests/fmi3_closed_loop.py).
* build/fmi3/cross-check/ mirrors build/cross-check/; documentation/ and licenses/ are there.
"""
from __future__ import annotations

import csv
import html
import json
import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")

from helpers import SIMULATE_ROUNDS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MODELS = ("CranePlant", "CraneBrakePlanner")
FMI2_NAME = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
TOLERANCE = 1e-12

#: the closed-loop scenarios (plant, planner parameters; communication step h; e-stop time)
SCENARIOS = {
    "default": dict(plant={}, planner={}, h=0.001, stop=4.0, e_stop=1.0),
    "poly5_2ms": dict(plant={"L": 0.7, "v0": 0.4}, planner={"L": 0.7, "shaper": 2, "n_inputs": 5, "a_max": 0.8},
                      h=0.002, stop=5.0, e_stop=0.5),
    "time_optimal_nonlinear_5ms": dict(plant={"L": 1.2, "v0": 0.3, "nonlinear": True},
                                       planner={"L": 1.2, "shaper": 3, "cycle_time": 0.005},
                                       h=0.005, stop=6.0, e_stop=0.2),
}


def _md(fmu: Path):
    from fmpy import read_model_description

    return read_model_description(str(fmu))


def _root(fmu: Path):
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _units(fmu: Path) -> dict:
    """{unit: BaseUnit attributes} of the model description's UnitDefinitions."""
    return {u.get("name"): dict(u.find("BaseUnit").attrib) for u in _root(fmu).iter("Unit")}


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validate_is_clean(fmu_build, model):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu_build / "fmi3" / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", MODELS)
def test_same_variables_as_fmi2(fmu_build, model):
    md2, md3 = _md(fmu_build / f"{model}.fmu"), _md(fmu_build / "fmi3" / f"{model}.fmu")
    assert (md2.fmiVersion, md3.fmiVersion) == ("2.0", "3.0")
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    time = v3.pop("time")
    assert (time.causality, time.variability, time.type, time.unit, time.start) == \
        ("independent", "continuous", "Float64", "s", None)
    assert time.valueReference == len(v2)                 # after the table's value references
    assert list(v3) == list(v2)
    for name, a in v2.items():
        b = v3[name]
        assert FMI2_NAME[b.type] == a.type, name
        for attribute in ("valueReference", "causality", "variability", "initial", "unit", "min", "max",
                          "description"):
            assert getattr(a, attribute) == getattr(b, attribute), (name, attribute)
        assert str(a.start) == str(b.start), name
    units2, units3 = _units(fmu_build / f"{model}.fmu"), _units(fmu_build / "fmi3" / f"{model}.fmu")
    assert units3 == units2 | {"s": {"s": "1"}}
    outputs2 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md2.outputs}
    outputs3 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md3.outputs}
    assert outputs3 == outputs2
    cs = _root(fmu_build / "fmi3" / f"{model}.fmu").find("CoSimulation").attrib
    assert cs["modelIdentifier"] == model and cs["canHandleVariableCommunicationStepSize"] == "true"
    for capability in ("canGetAndSetFMUState", "canSerializeFMUState", "providesDirectionalDerivatives",
                       "providesAdjointDerivatives", "hasEventMode", "providesIntermediateUpdate",
                       "mightReturnEarlyFromDoStep"):
        assert cs[capability] == "false", capability      # fmi3_python.c refuses them (tests/fmu/test_status.py)
    # the binary checks the token it was built with: it is the one the model description declares
    with zipfile.ZipFile(fmu_build / "fmi3" / f"{model}.fmu") as z:
        assert md3.guid.encode() in z.read(f"binaries/x86_64-linux/{model}.so")
        assert not any(n.startswith("binaries/linux64/") for n in z.namelist())


@pytest.fixture(scope="module")
def runs(isolation_python, fmu_build, tmp_path_factory) -> dict:
    """tests/fmi3_closed_loop.py in the clean venv: every scenario through both versions."""
    tmp = tmp_path_factory.mktemp("fmi3_runs")
    (tmp / "scenarios.json").write_text(json.dumps(SCENARIOS))
    proc = subprocess.run([str(isolation_python), str(ROOT / "tests" / "fmi3_closed_loop.py"), str(fmu_build),
                           str(tmp / "scenarios.json"), str(tmp / "out.json")],
                          capture_output=True, text=True, timeout=1800, cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((tmp / "out.json").read_text())


def _max_difference(a: dict, b: dict) -> float:
    assert list(a) == list(b)
    assert all(len(a[n]) == len(b[n]) for n in a)
    return max(float(np.max(np.abs(np.asarray(a[n]) - np.asarray(b[n])))) for n in a)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_gauss_seidel_loop_fmi3_equals_fmi2(runs, scenario):
    fmi2, fmi3 = runs[scenario]["2"]["loop"], runs[scenario]["3"]["loop"]
    assert _max_difference(fmi2, fmi3) <= TOLERANCE
    # and it is a stop, not two equal idle runs: braking from the e-stop to rest, the trolley standing
    s = SCENARIOS[scenario]
    n = int(round(s["stop"] / s["h"])) + 1
    assert len(fmi3["time"]) == n
    k = int(round(s["e_stop"] / s["h"]))
    assert fmi3["braking"][k] == 1.0 and fmi3["braking"][k - 1] == 0.0 and fmi3["braking"][-1] == 0.0
    assert fmi3["v_trolley"][0] == s["plant"].get("v0", 0.27) and abs(fmi3["v_trolley"][-1]) < 1e-9
    assert fmi3["plan_feasible"][-1] == 1.0 and fmi3["stop_time"][-1] > 0.5
    assert fmi3["shaper_active"][-1] == s["planner"].get("shaper", 1)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_simulate_fmu_fmi3_equals_fmi2(runs, scenario):
    for model in MODELS:
        fmi2, fmi3 = runs[scenario]["2"]["simulate"][model], runs[scenario]["3"]["simulate"][model]
        assert _max_difference(fmi2, fmi3) <= TOLERANCE, model
    planner = runs[scenario]["3"]["simulate"]["CraneBrakePlanner"]
    assert max(planner["braking"]) == 1.0            # the scheduled e-stop happened


def test_simulate_fmu_rounds_in_one_clean_process(isolation_python, fmu_build):
    """As tests/system/test_isolation.py for FMI 2.0: the FMI 3.0 FMUs straight from the .fmu files, three
    rounds in one process, each equal to its cross-check reference bit for bit."""
    proc = subprocess.run([str(isolation_python), "-c", SIMULATE_ROUNDS, str(fmu_build / "fmi3"), "3"],
                          capture_output=True, text=True, timeout=1800, cwd=fmu_build)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = json.loads(proc.stdout)
    assert len(runs) == 6 and all(r["equal"] and r["samples"] == 4001 for r in runs), runs


def _csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("model", MODELS)
def test_cross_check_files_mirror_fmi2(fmu_build, model):
    two, three = fmu_build / "cross-check" / model, fmu_build / "fmi3" / "cross-check" / model
    assert sorted(p.name for p in three.iterdir()) == sorted(p.name for p in two.iterdir())
    assert (three / f"{model}.fmu").read_bytes() == (fmu_build / "fmi3" / f"{model}.fmu").read_bytes()
    assert _md(three / f"{model}.fmu").fmiVersion == "3.0"
    for name in (f"{model}_in.csv", f"{model}_ref.opt"):
        assert (three / name).read_text() == (two / name).read_text()
    head2, ref2 = _csv(two / f"{model}_ref.csv")
    head3, ref3 = _csv(three / f"{model}_ref.csv")
    assert head3 == head2 and ref3.shape == ref2.shape == (4001, len(head2))
    assert float(np.max(np.abs(ref3 - ref2))) <= TOLERANCE


@pytest.mark.parametrize("model", MODELS)
def test_documentation_and_licences(fmu_build, model):
    with zipfile.ZipFile(fmu_build / "fmi3" / f"{model}.fmu") as z:
        names = set(z.namelist())
        index = z.read("documentation/index.html").decode()
        notice = z.read("documentation/licenses/NOTICE.txt").decode()
        headers = z.read("documentation/licenses/fmi3-headers-LICENSE.txt").decode()
        ours = z.read("documentation/licenses/LICENSE.txt")
    assert ours == (ROOT / "LICENSE").read_bytes()
    assert "2-Clause BSD License" in headers and "Modelica Association" in headers
    assert "fmi3-headers" in notice.split("Not bundled")[0]
    assert "FMI 3.0 co-simulation FMU" in index and "fmi3ExitInitializationMode" in index
    assert "fmi2" not in index
    for kind in ("Float64", "Boolean"):
        assert f"<td>{kind}</td>" in index
    from cranebrake_fmi import fmi_status as status
    code = lambda text: re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))  # noqa: E731 (Markdown's `x`)
    for case, returns, logged in status.status_codes(3):
        assert f"<td>{code(case)}</td><td>{code(returns)}</td>" in index, case
    # the Python-runtime FMU says what the host's Python needs; the native C plant needs nothing
    assert ("resources/requirements.txt" in names) == ("sources/fmu_native.c" not in names)


# ------------------------------------------------------------------------------- a plain-C FMI 3.0 host
@pytest.fixture(scope="module")
def c_hosts(fmu_build, tmp_path_factory):
    """tests/chost/chost.c (FMI 2.0) and chost3.c (FMI 3.0), compiled, with the FMUs unzipped."""
    import shutil

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    from fmpy import __file__ as fmpy_init

    tmp = tmp_path_factory.mktemp("c_hosts")
    include = Path(fmpy_init).parent / "c-code"
    hosts = {}
    for version, source, folder in ((2, "chost.c", fmu_build), (3, "chost3.c", fmu_build / "fmi3")):
        exe = tmp / source[:-2]
        proc = subprocess.run([cc, "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{include}", "-o", str(exe),
                               str(ROOT / "tests" / "chost" / source), "-ldl", "-lm"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        dirs = []
        for model in MODELS:
            d = tmp / f"fmi{version}" / model
            with zipfile.ZipFile(folder / f"{model}.fmu") as z:
                z.extractall(d)
            dirs.append(str(d))
        hosts[version] = [str(exe), *dirs]
    return hosts


def _stripped_env() -> dict:
    import sys

    return {"PATH": "/usr/bin:/bin", "CRANEBRAKE_FMU_PYTHON": sys.executable}


def test_c_host_fmi3_prints_what_the_fmi2_host_prints(c_hosts):
    """The same scenario through the FMI 3.0 C API (dlopen, fmi3InstantiateCoSimulation, nValues, C bool,
    fmi3DoStep's out arguments checked every step) and the FMI 2.0 one: byte-identical output (%.17g)."""
    out = {}
    for version, (exe, plant, planner) in c_hosts.items():
        proc = subprocess.run([exe, plant, planner], capture_output=True, text=True, env=_stripped_env(),
                              timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[version] = proc.stdout
    assert out[3] == out[2]
    lines = out[3].splitlines()
    assert len(lines) == 1 + 4001 + 7 and "# plan_feasible=1" in lines
    assert float(next(line for line in lines if line.startswith("# stop_time=")).split("=")[1]) > 1.5


@pytest.mark.long
def test_c_host_fmi3_under_valgrind(c_hosts, tmp_path):
    """memcheck over one short FMI 3.0 run (make test-long, first shard): no invalid read/write/free, the
    run exits 0 (CPython's allocator noise suppressed by tests/chost/python.supp)."""
    import re
    import shutil

    from helpers import first_shard, record_long

    if not first_shard():
        pytest.skip("runs in the first shard of make test-long only")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed")
    exe, plant, planner = c_hosts[3]
    log = tmp_path / "valgrind.log"
    proc = subprocess.run([valgrind, f"--log-file={log}", "--num-callers=40",
                           f"--suppressions={ROOT / 'tests' / 'chost' / 'python.supp'}", exe, "--t-stop", "0.2",
                           "--t-estop", "0.1", plant, planner], capture_output=True, text=True,
                          env=_stripped_env(), timeout=3600)
    text = log.read_text()
    invalid = re.findall(r"Invalid (?:read|write|free)", text)
    summary = next((line.split("ERROR SUMMARY:")[1].strip() for line in text.splitlines()
                    if "ERROR SUMMARY" in line), "?")
    record_long("valgrind_fmi3", dict(exit=proc.returncode, error_summary=summary, invalid_accesses=len(invalid)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert invalid == [], summary

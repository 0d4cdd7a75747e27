"""Several of our FMUs in one process, the way users run them, each instance on its own bundled code.

* A second venv with only fmpy, numpy and scipy (no cranebrake install; created once per session in
  pytest's temporary folder by tests/conftest.py's isolation_python): in ONE process `fmpy.simulate_fmu`
  straight from the .fmu files — plant, planner, plant, planner, three rounds (simulate_fmu extracts to a
  temporary folder and deletes it after each run) — every run equals its cross-check reference bit for bit.
* Two CranePlant FMUs (native C) built from different copies of the tree (the second one's model.c adds 1 m to
  x_trolley), alternately in the same process: each gives its own result.
* In this project's venv, where `cranebrake` is installed (editable) and imported before the FMU: the running
  instance of the FMU that embeds Python (CraneBrakePlanner) runs the library modules in the FMU's extraction
  folder, under the FMU's private package name; `sys.modules["cranebrake"]` is untouched, and freeing the
  instance forgets them.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import SIMULATE_ROUNDS, fmu_pins, pip_line

pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[2]
MODELS = ("CranePlant", "CraneBrakePlanner")
PY = "CraneBrakePlanner"      # the FMU on the Python runtime (CranePlant is native C)
ROUNDS = 3


def test_simulate_fmu_rounds_in_one_process(isolation_python, fmu_build):
    proc = subprocess.run([str(isolation_python), "-c", SIMULATE_ROUNDS, str(fmu_build), str(ROUNDS)],
                          capture_output=True, text=True, timeout=1800, cwd=fmu_build)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = json.loads(proc.stdout)
    assert [(r["round"], r["model"]) for r in runs] == [(k, m) for k in range(ROUNDS) for m in MODELS]
    assert all(r["equal"] and r["samples"] == 4001 for r in runs), runs


@pytest.fixture(scope="module")
def other_plant(tmp_path_factory) -> Path:
    """CranePlant.fmu from a copy of the tree whose model.c reports x_trolley + 1 m (a detectable difference).
    The copy is laid out as installed (fmu_src/ and ssp/ inside cranebrake_fmi/, as pyproject's package-dir
    maps them), so its build_fmu.py, which imports the copy's cranebrake_fmi first, reads the copy's sources."""
    tree = tmp_path_factory.mktemp("other_tree")
    for item, dest in (("build_fmu.py", "build_fmu.py"), ("pyproject.toml", "pyproject.toml"),
                       ("cranebrake", "cranebrake"), ("cranebrake_fmi", "cranebrake_fmi"),
                       ("fmu_src", "cranebrake_fmi/fmu_src"), ("ssp", "cranebrake_fmi/ssp")):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copyfile)(src, tree / dest)
    model = tree / "cranebrake_fmi" / "fmu_src" / "models" / "CranePlant" / "model.c"
    text = model.read_text()
    marker = "    v->real[VR_x_trolley] = out[0];\n"
    assert marker in text
    model.write_text(text.replace(marker, "    v->real[VR_x_trolley] = out[0] + 1.0;\n"))
    out = tree / "out"
    proc = subprocess.run([sys.executable, str(tree / "build_fmu.py"), "--build-dir", str(out), "--only",
                           "CranePlant", "--no-ssp"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "CranePlant.fmu"


TWO_BUILDS = r'''
import json, sys
from fmpy import simulate_fmu
from fmpy.util import read_csv
ours, other, folder, rounds = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
signals = read_csv(f"{folder}/CranePlant_in.csv")
ref = read_csv(f"{folder}/CranePlant_ref.csv")
out = []
for r in range(rounds):
    for name, fmu, offset in (("ours", ours, 0.0), ("other", other, 1.0)):
        res = simulate_fmu(fmu, stop_time=4.0, output_interval=0.001, input=signals, output=["x_trolley", "v_trolley"])
        out.append(dict(name=name, x=bool((res["x_trolley"] == ref["x_trolley"] + offset).all()),
                        v=bool((res["v_trolley"] == ref["v_trolley"]).all())))
print(json.dumps(out))
'''


def test_two_builds_in_one_process(isolation_python, fmu_build, other_plant):
    folder = fmu_build / "cross-check" / "CranePlant"
    proc = subprocess.run([str(isolation_python), "-c", TWO_BUILDS, str(fmu_build / "CranePlant.fmu"),
                           str(other_plant), str(folder), "2"], capture_output=True, text=True, timeout=1800,
                          cwd=fmu_build)   # not the source tree: nothing named cranebrake on sys.path
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = json.loads(proc.stdout)
    assert [r["name"] for r in runs] == ["ours", "other"] * 2
    assert all(r["x"] and r["v"] for r in runs), runs


BUNDLED_MODULES = r'''
import json, sys
import cranebrake.schema as installed            # the project's own install, imported first
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
unzipdir = extract(fmu)
slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="planner")
before = {k for k in sys.modules if k == "cranebrake" or k.startswith("cranebrake.")}
slave.instantiate()
private = {k: getattr(m, "__file__", None) for k, m in sys.modules.items() if k.startswith("_cranebrake_fmu_")}
after = {k for k in sys.modules if k == "cranebrake" or k.startswith("cranebrake.")}
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode(); slave.exitInitializationMode(); slave.doStep(0.0, 0.01)
slave.terminate(); slave.freeInstance()
left = [k for k in sys.modules if k.startswith("_cranebrake_fmu_")]
print(json.dumps(dict(unzipdir=str(unzipdir), private=private, same_installed=sys.modules["cranebrake.schema"] is installed,
                      installed_file=installed.__file__, before=sorted(before), after=sorted(after), left=left)))
'''


def test_bundled_library_is_the_running_one(fmu_build):
    proc = subprocess.run([sys.executable, "-c", BUNDLED_MODULES, str(fmu_build / f"{PY}.fmu")],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout)
    unzipdir = Path(r["unzipdir"]).resolve()
    schema = [f for k, f in r["private"].items() if k.endswith(".cranebrake.schema")]
    assert len(schema) == 1 and Path(schema[0]).resolve().is_relative_to(unzipdir), r["private"]
    assert all(Path(f).resolve().is_relative_to(unzipdir) for f in r["private"].values() if f), r["private"]
    assert Path(r["installed_file"]).resolve() == (ROOT / "cranebrake" / "schema.py").resolve()
    assert r["same_installed"] and r["before"] == r["after"], (r["before"], r["after"])
    assert r["left"] == []


SHARING = r'''
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
folders = [extract(fmu), extract(fmu)]
def packages():
    return sorted(k for k in sys.modules if k.startswith("_cranebrake_fmu_") and "." not in k)
def new(folder, name):
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    return s
a, b = new(folders[0], "a"), new(folders[0], "b")
same_folder = packages()
c = new(folders[1], "c")
two_folders = packages()
a.freeInstance()
after_a = packages()
b.freeInstance()
after_b = packages()
c.freeInstance()
print(json.dumps(dict(same_folder=same_folder, two_folders=two_folders, after_a=after_a, after_b=after_b,
                      end=packages())))
'''


def test_instances_of_one_folder_share_its_modules_until_the_last_is_freed(fmu_build, tmp_path):
    proc = subprocess.run([sys.executable, "-c", SHARING, str(fmu_build / f"{PY}.fmu")],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout)
    assert len(r["same_folder"]) == 1 and len(r["two_folders"]) == 2
    assert r["after_a"] == r["two_folders"] and len(r["after_b"]) == 1 and r["end"] == []
    assert r["after_b"][0] in r["two_folders"] and r["after_b"][0] not in r["same_folder"]


BLOCK_AND_INSTANTIATE = r'''
import sys
class Block:                      # this host's Python "has no scipy"
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "scipy":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Block())
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
folder = extract(sys.argv[1])
md = read_model_description(folder)
slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="p")
try:
    slave.instantiate(loggingOn=False)
except Exception as exc:
    print(exc)
    sys.exit(0)
sys.exit("instantiated without scipy")
'''


def test_missing_scipy_in_a_python_host_names_that_python(isolation_python, fmu_build):
    """FMPy's process lacks scipy: the message names that interpreter and a pip line for it, not
    CRANEBRAKE_FMU_PYTHON (no effect in a Python host) nor a file inside the zip."""
    proc = subprocess.run([str(isolation_python), "-c", BLOCK_AND_INSTANTIATE, str(fmu_build / f"{PY}.fmu")],
                          capture_output=True, text=True, timeout=600, cwd=fmu_build)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    message = proc.stdout
    assert "No module named 'scipy'" in message, message
    assert (f"the FMU runs in this process's Python, {isolation_python} (Python {sys.version.split()[0]}), which "
            f"needs {' and '.join(fmu_pins())}; install them there: {pip_line(isolation_python)}") in message, message
    assert "CRANEBRAKE_FMU_PYTHON" not in message and "requirements.txt" not in message

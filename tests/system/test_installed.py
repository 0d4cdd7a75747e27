"""The installed package stands alone: a non-editable `pip install` of a copy of the project into a fresh venv,
then `cranebrake cosim --build --json` in an empty folder builds the FMUs from the package's own data (no
checkout on any path) into that folder's build/ and runs: the same result as this (editable) install's run on the FMUs
built from the checkout, and the same FMUs, byte for byte.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[2]
#: what a source distribution of the project leaves out (build output, venvs, caches, the editable install's metadata)
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "build", "__pycache__", "*.egg-info", ".pytest_cache",
                                     ".hypothesis", "dask-worker-space")
MODELS = ("CranePlant.fmu", "CraneBrakePlanner.fmu", "fmi3/CranePlant.fmu", "fmi3/CraneBrakePlanner.fmu")


def _env() -> dict:
    """The environment without anything that would put the checkout on the fresh venv's path."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with a non-editable install of a copy of this project (and this venv's FMPy): its bin/."""
    work = tmp_path_factory.mktemp("installed")
    source = work / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCES)
    env_dir = work / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    python = env_dir / "bin" / "python"
    import fmpy
    proc = subprocess.run([str(python), "-m", "pip", "install", "--quiet", str(source), f"fmpy=={fmpy.__version__}"],
                          capture_output=True, text=True, timeout=1800, env=_env(), cwd=work)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    shutil.rmtree(source)                  # nothing of the project is left outside the venv
    where = subprocess.run([str(python), "-c", "import cranebrake, cranebrake_fmi; print(cranebrake.__file__); "
                            "print(cranebrake_fmi.__file__)"], capture_output=True, text=True, env=_env(), cwd=work)
    assert where.returncode == 0, where.stderr
    assert all(Path(f).is_relative_to(env_dir) for f in where.stdout.split()), where.stdout
    return env_dir / "bin"


@pytest.fixture(scope="module")
def installed_run(installed, tmp_path_factory):
    """`cranebrake cosim --json` of the installed package in an empty folder: (the folder, the process)."""
    empty = tmp_path_factory.mktemp("empty")
    proc = subprocess.run([str(installed / "cranebrake"), "cosim", "--json"], capture_output=True, text=True,
                          timeout=1800, env=_env(), cwd=empty)
    return empty, proc


def test_cosim_in_an_empty_folder_builds_and_runs(installed_run, fmu_build):
    folder, proc = installed_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert result["stop_time"] > 0
    assert "building the FMUs into build" in proc.stderr
    editable = subprocess.run([str(Path(sys.executable).parent / "cranebrake"), "cosim", "--json", "--build-dir",
                               str(fmu_build)], capture_output=True, text=True, timeout=900, cwd=fmu_build)
    assert editable.returncode == 0, editable.stderr[-3000:]
    assert result == json.loads(editable.stdout)


@pytest.mark.parametrize("model", MODELS)
def test_the_installed_package_builds_the_checkouts_fmus(installed_run, fmu_build, model):
    """The build is reproducible: the same members with the same bytes (description, GUID, bytecode, binary)."""
    folder, proc = installed_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    ours, theirs = zipfile.ZipFile(folder / "build" / model), zipfile.ZipFile(fmu_build / model)
    assert ours.namelist() == theirs.namelist()
    assert ours.read("modelDescription.xml") == theirs.read("modelDescription.xml")
    assert [n for n in ours.namelist() if ours.read(n) != theirs.read(n)] == []

"""A non-Python importer: tests/chost/chost.c (FMI 2.0 C API via dlopen) against FMPy on the same FMUs.

The C host and tests/chost/fmpy_master.py run the default e-stop scenario with the same master order;
every value at every communication point must agree to 1e-12 (in practice they are bit-identical: the
same Python code computes them, only the host differs).  Also pins down how a non-Python process has
to provide libpython to a pythonfmu FMU on Linux (docs/importing.md).
"""
from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[1]
CHOST = ROOT / "tests" / "chost"
MODELS = ("CranePlant", "CraneBrakePlanner")
TOL = 1e-12

if not sys.platform.startswith("linux"):
    pytest.skip("the C host uses dlopen and binaries/linux64", allow_module_level=True)
CC = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
if CC is None:
    pytest.skip("no C compiler (gcc/cc) on PATH: cannot build tests/chost/chost.c", allow_module_level=True)
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not LIBPYTHON.is_file():
    pytest.skip(f"{sys.executable} is not a shared-libpython build (no {LIBPYTHON}): a non-Python host "
                "has no libpython to give the FMUs", allow_module_level=True)


def _clean_env(**extra) -> dict:
    """The test's environment without anything that would pick an interpreter for the FMUs."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "PYTHONVERBOSE", "PYTHONEXECUTABLE")}
    env.update(extra)
    return env


def _explicit_python_env(**extra) -> dict:
    """PYTHONHOME = this interpreter's base prefix (its stdlib), PYTHONPATH = its site-packages."""
    return _clean_env(PYTHONHOME=sys.base_prefix, PYTHONPATH=os.pathsep.join(site.getsitepackages()),
                      PYTHONNOUSERSITE="1", **extra)


@pytest.fixture(scope="module")
def chost_setup(fmu_build, tmp_path_factory):
    out = fmu_build
    unzipped = tmp_path_factory.mktemp("chost")
    dirs = {}
    for model in MODELS:
        d = unzipped / model
        with zipfile.ZipFile(out / f"{model}.fmu") as z:
            z.extractall(d)
        dirs[model] = d
    include = Path(fmpy.__file__).parent / "c-code"
    assert (include / "fmi2FunctionTypes.h").is_file(), "FMPy no longer ships the FMI 2.0 headers"
    exe = unzipped / "chost"
    proc = subprocess.run([CC, "-std=c11", "-O2", "-Wall", "-Wextra", f"-I{include}",
                           "-o", str(exe), str(CHOST / "chost.c"), "-ldl", "-lm"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return out, exe, dirs


def _parse(text: str):
    lines = text.splitlines()
    assert lines[0] == "t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking"
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:] if not line.startswith("#")])
    summary = {}
    for line in lines:
        if line.startswith("# "):
            key, value = line[2:].split("=")
            summary[key] = float(value)
    return rows, summary


def _run_chost(exe, dirs, env, *options):
    return subprocess.run([str(exe), *options, str(dirs["CranePlant"]), str(dirs["CraneBrakePlanner"])],
                          capture_output=True, text=True, env=env, timeout=600)


@pytest.fixture(scope="module")
def fmpy_result(chost_setup):
    out, _, _ = chost_setup
    proc = subprocess.run([sys.executable, str(CHOST / "fmpy_master.py"), str(out / "CranePlant.fmu"),
                           str(out / "CraneBrakePlanner.fmu")], capture_output=True, text=True,
                          env=_clean_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr
    return _parse(proc.stdout)


@pytest.fixture(scope="module")
def chost_result(chost_setup):
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, _explicit_python_env(), "--libpython", str(LIBPYTHON), "--logging", "1")
    assert proc.returncode == 0, proc.stderr
    return proc, _parse(proc.stdout)


def test_chost_equals_fmpy(chost_result, fmpy_result):
    proc, (rows, summary) = chost_result
    ref_rows, ref_summary = fmpy_result
    assert rows.shape == ref_rows.shape == (4001, 8)
    np.testing.assert_array_equal(rows[:, 0], np.arange(4001) * 1e-3)
    diff = np.abs(rows - ref_rows).max(axis=0)
    assert diff.max() <= TOL, dict(zip(["t", "a_cmd", "x", "v", "theta", "dtheta", "x_p", "braking"], diff))
    assert summary.keys() == ref_summary.keys()
    for key in summary:
        assert abs(summary[key] - ref_summary[key]) <= TOL, key


def test_chost_scenario_is_the_default_stop(chost_result):
    """Sanity of what the C host saw: same-step reaction at 1 s, stop to rest, payload never beyond X."""
    proc, (rows, summary) = chost_result
    t, a_cmd, v, braking = rows[:, 0], rows[:, 1], rows[:, 3], rows[:, 7]
    k = 1000                                   # t = 1.0 s: e_stop set before a_cmd is read
    assert np.all(a_cmd[:k] == 0.0) and a_cmd[k] == pytest.approx(-0.9) and braking[k] == 1
    assert np.all(v[:k] == pytest.approx(0.27))
    assert summary["plan_feasible"] == 1
    assert 1.0 < summary["stop_time"] < 2.5
    rest = t >= 1.0 + summary["stop_time"] + 1e-9
    assert rest.any() and np.all(braking[rest] == 0) and np.all(np.abs(v[rest]) < 1e-9)
    assert summary["payload_excursion"] <= summary["safety_limit"] + 1e-9
    assert "e-stop latched at t = 1 s" in proc.stderr     # --logging 1: the FMU's own log reached C


def test_ld_preload_and_venv_on_path_give_the_same_result(chost_setup, chost_result):
    """The other way to provide libpython (LD_PRELOAD), and getpath finding the venv via PATH."""
    _, exe, dirs = chost_setup
    venv_bin = str(Path(sys.executable).parent)
    env = _clean_env(LD_PRELOAD=str(LIBPYTHON), PATH=venv_bin + os.pathsep + os.environ.get("PATH", ""),
                     PYTHONVERBOSE="1")
    proc = _run_chost(exe, dirs, env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout == chost_result[0].stdout
    # the embedded interpreter imported numpy from *this* environment's site-packages
    numpy_init = str(Path(np.__file__))
    assert f"matches {numpy_init}" in proc.stderr or f"code object from '{numpy_init}'" in proc.stderr


def test_without_libpython_the_fmu_does_not_load(chost_setup):
    """pythonfmu's .so is not linked against libpython: a plain dlopen fails on the first Py* data symbol."""
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, _explicit_python_env())
    assert proc.returncode == 2
    assert "undefined symbol" in proc.stderr and "_Py" in proc.stderr

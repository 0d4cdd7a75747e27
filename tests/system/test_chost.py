"""A non-Python importer: tests/chost/chost.c (FMI 2.0 C API via dlopen) against FMPy on the same FMUs.

The C host runs with a stripped environment (`env -i PATH=/usr/bin:/bin CRANEBRAKE_FMU_PYTHON=<this
venv's python>`: no LD_PRELOAD, PYTHONHOME, PYTHONPATH) and the FMUs find their Python themselves. The C
host and tests/chost/fmpy_master.py run the default e-stop scenario with the same master order; every
value at every communication point must agree to 1e-12 (in practice they are bit-identical: the same
Python code computes them, only the host differs), and bit for bit equal to the same host with the
plan made synchronously in the e-stop step (CRANEBRAKE_PLAN_IN_BACKGROUND=0), the C host planning on
the FMU's background thread otherwise. Then: many consecutive short runs, each a process that
instantiates, initializes, steps, terminates, frees, dlcloses and exits while the slowest family's plan
is still being made on the worker (all must exit 0), the same for a host that exits without
terminating or freeing, and the instantiate failures a user with the wrong Python sees (on stderr,
with logging off).

`make test-long` (marker `long`, first shard only) runs 1000 short runs and one under valgrind, and
writes the counts to <records>/chost-long.json (helpers.records_dir; `make test-long`: build/).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers import first_shard, fmu_pins, pip_line, record_long

fmpy = pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[2]
CHOST = ROOT / "tests" / "chost"
MODELS = ("CranePlant", "CraneBrakePlanner")
TOL = 1e-12
SHORT = ("--t-stop", "0.2", "--t-estop", "0.1")
# the host leaves 20 ms after the e-stop: the time-optimal plan (~0.2 s at the default rig) is still in
# the making on the FMU's worker thread when fmi2Terminate/fmi2FreeInstance/exit come
MID_PLAN = ("--t-stop", "0.12", "--t-estop", "0.1", "--shaper", "3")
RUNS = 50
EXIT_RUNS = 20
LONG_RUNS = 1000

if not sys.platform.startswith("linux"):
    pytest.skip("the C host uses dlopen and binaries/linux64", allow_module_level=True)
CC = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
if CC is None:
    pytest.skip("no C compiler (gcc/cc) on PATH: cannot build tests/chost/chost.c", allow_module_level=True)


def stripped_env(python=sys.executable, path="/usr/bin:/bin") -> dict:
    """What `env -i PATH=... CRANEBRAKE_FMU_PYTHON=...` gives the C host."""
    env = {"PATH": path}
    if python is not None:
        env["CRANEBRAKE_FMU_PYTHON"] = str(python)
    return env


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
    proc = subprocess.run([CC, "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{include}",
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


def _run_chost(exe, dirs, env, *options, timeout=600, wrapper=()):
    return subprocess.run([*wrapper, str(exe), *options, str(dirs["CranePlant"]), str(dirs["CraneBrakePlanner"])],
                          capture_output=True, text=True, env=env, timeout=timeout)


@pytest.fixture(scope="module")
def fmpy_result(chost_setup):
    out, _, _ = chost_setup
    proc = subprocess.run([sys.executable, str(CHOST / "fmpy_master.py"), str(out / "CranePlant.fmu"),
                           str(out / "CraneBrakePlanner.fmu")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return _parse(proc.stdout)


@pytest.fixture(scope="module")
def chost_result(chost_setup):
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, stripped_env(), "--logging", "1")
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


@pytest.mark.parametrize("family", [(), ("--shaper", "3")], ids=["steps-4", "time-optimal"])
def test_background_plan_equals_the_synchronous_plan_bit_for_bit(chost_setup, chost_result, family):
    """The C host gets the plan from the FMU's worker thread (the e-stop step only brakes) and exactly
    the trajectory of the plan made in the e-stop step (CRANEBRAKE_PLAN_IN_BACKGROUND=0)."""
    _, exe, dirs = chost_setup
    runs = {}
    for mode in ("1", "0"):
        if mode == "1" and not family:
            runs[mode] = chost_result[0]
            continue
        proc = _run_chost(exe, dirs, {**stripped_env(), "CRANEBRAKE_PLAN_IN_BACKGROUND": mode}, "--logging", "1",
                          *family)
        assert proc.returncode == 0, proc.stderr[-3000:]
        runs[mode] = proc
    assert "shaping stage in the background" in runs["1"].stderr
    assert "planning in the foreground" in runs["0"].stderr and "in the background" not in runs["0"].stderr
    assert runs["1"].stdout == runs["0"].stdout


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


def test_first_python3_on_path_is_used(chost_setup, chost_result):
    """Without CRANEBRAKE_FMU_PYTHON the FMU takes the first python3 on PATH: this venv's bin/ first."""
    _, exe, dirs = chost_setup
    venv_bin = Path(sys.executable).parent
    if not (venv_bin / "python3").exists():
        pytest.skip(f"no python3 in {venv_bin}")
    proc = _run_chost(exe, dirs, stripped_env(None, f"{venv_bin}:/usr/bin:/bin"), "--logging", "1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout == chost_result[0].stdout


def test_a_name_in_cranebrake_fmu_python_is_looked_up_on_path(chost_setup):
    """CRANEBRAKE_FMU_PYTHON without a "/" is a command name, found on PATH (as the FMU's page says)."""
    _, exe, dirs = chost_setup
    venv_bin = Path(sys.executable).parent
    proc = _run_chost(exe, dirs, stripped_env(Path(sys.executable).name, f"{venv_bin}:/usr/bin:/bin"), *SHORT)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_consecutive_short_runs_exit_cleanly(chost_setup):
    """RUNS processes, each: instantiate both FMUs, initialize, 0.12 s of steps with an e-stop at 0.1 s,
    terminate, free, dlclose, exit while the time-optimal plan runs on the worker. Every one must exit 0
    (the old wrapper crashed in ~4 % at exit; with the plan on the worker and no wait at free, 2 of 60
    segfaulted in numpy's dgemm while OpenBLAS's finalizer ran)."""
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, stripped_env(), "--runs", str(RUNS), *MID_PLAN, timeout=3600)
    assert proc.stdout.strip() == f"runs={RUNS} exit0={RUNS} failed=0", proc.stdout + proc.stderr[-3000:]


def test_a_host_that_exits_mid_plan_without_freeing_exits_cleanly(chost_setup):
    """EXIT_RUNS processes that call exit(0) right after the loop (no fmi2Terminate, no fmi2FreeInstance,
    no dlclose) while the plan runs: the runtime stops the worker at exit (Python's exit functions)."""
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, stripped_env(), "--runs", str(EXIT_RUNS), *MID_PLAN, "--end", "exit",
                      timeout=3600)
    assert proc.stdout.strip() == f"runs={EXIT_RUNS} exit0={EXIT_RUNS} failed=0", proc.stdout + proc.stderr[-3000:]


# --------------------------------------------------------------------- the Python the user points at
def _instantiate_failure(chost_setup, env):
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, env, "--logging", "0", *SHORT)
    assert proc.returncode == 1, proc.stderr
    # the FMU's own line on stderr, and the same reason through the logger callback (chost prints it); the
    # planner embeds Python (the plant is native C and instantiates whatever the Python)
    fmu_line = next(line for line in proc.stderr.splitlines()
                    if line.startswith("CraneBrakePlanner: fmi2Instantiate(planner) failed: "))
    logged = next(line for line in proc.stderr.splitlines()
                  if line.startswith("[planner] status=3 category=logStatusError: fmi2Instantiate failed: "))
    assert not any(line.startswith("CranePlant: fmi2Instantiate") for line in proc.stderr.splitlines())
    reason = fmu_line.split(" failed: ", 1)[1]
    assert logged.endswith(reason)
    return reason


def test_no_such_python(chost_setup):
    reason = _instantiate_failure(chost_setup, stripped_env("/nonexistent/python3"))
    assert "CRANEBRAKE_FMU_PYTHON=/nonexistent/python3 is not an executable file" in reason


def test_python_without_numpy_and_scipy(chost_setup, tmp_path):
    """A venv with nothing installed: the reason names the missing module and what to do."""
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True, timeout=120)
    # a venv of this venv's base: its site-packages has no numpy/scipy
    python = bare / "bin" / "python"
    reason = _instantiate_failure(chost_setup, stripped_env(python))
    assert "No module named 'numpy'" in reason or "No module named 'scipy'" in reason, reason
    assert f"the FMU needs {' and '.join(fmu_pins())} in the Python it embeds: {python}" in reason, reason
    # a venv named by CRANEBRAKE_FMU_PYTHON: the fix is to install into it (not a file inside the zip)
    assert "named by CRANEBRAKE_FMU_PYTHON" in reason and f"install them into that venv: {pip_line(python)}" in reason
    assert "requirements.txt" not in reason


def _fake_python(tmp_path, version: str, libpython: str) -> Path:
    """An executable that answers the FMU's configuration query like a Python `version` whose
    libpython is `libpython` ("" = a static build), without running any Python."""
    fake = tmp_path / "python3"
    fields = [version, libpython, "/base", "/prefix", "/prefix", str(fake), "/lib"]
    fake.write_text("#!/bin/sh\nprintf '" + "\\0".join(fields) + "'\n")
    fake.chmod(0o755)
    return fake


def test_static_python_is_named(chost_setup, tmp_path):
    reason = _instantiate_failure(chost_setup, stripped_env(_fake_python(tmp_path, "3.11.7", "")))
    assert "is not a shared-library build (no libpython)" in reason and str(tmp_path / "python3") in reason


def test_shared_python_without_its_libpython_is_named(chost_setup, tmp_path):
    """Debian's python3 is a shared build, but libpython3.11 is a package of its own: say to install it."""
    lib = "/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0"
    reason = _instantiate_failure(chost_setup, stripped_env(_fake_python(tmp_path, "3.11.2", "!" + lib)))
    assert f"is a shared-library build but its libpython {lib} is not installed" in reason, reason
    assert "apt install libpython3.11" in reason


def test_too_old_python_is_named(chost_setup, tmp_path):
    reason = _instantiate_failure(chost_setup, stripped_env(_fake_python(tmp_path, "3.10.12", "/x/libpython3.10.so")))
    assert "is Python 3.10.12; the FMU needs Python >= 3.11" in reason, reason


def test_system_python_without_numpy(chost_setup):
    """PATH=/usr/bin:/bin and no CRANEBRAKE_FMU_PYTHON: the system python3, here without numpy."""
    system = Path("/usr/bin/python3")
    if not system.exists() or subprocess.run([str(system), "-c", "import numpy, scipy"],
                                             capture_output=True).returncode == 0:
        pytest.skip("needs a /usr/bin/python3 without numpy/scipy")
    reason = _instantiate_failure(chost_setup, stripped_env(None))
    assert f"the FMU needs {' and '.join(fmu_pins())} in the Python it embeds: /usr/bin/python3" in reason, reason
    # not a venv (pip may refuse it, PEP 668): a venv with the packages, named in CRANEBRAKE_FMU_PYTHON
    assert "the first python3 on PATH, CRANEBRAKE_FMU_PYTHON not set" in reason
    assert f"/usr/bin/python3 -m venv DIR && {pip_line('DIR/bin/python')}" in reason
    assert "CRANEBRAKE_FMU_PYTHON=DIR/bin/python" in reason and "requirements.txt" not in reason


# -------------------------------------------------------------------------------- make test-long
@pytest.mark.long
def test_thousand_short_runs(chost_setup):
    if not first_shard():
        pytest.skip("runs in the first shard of make test-long only")
    _, exe, dirs = chost_setup
    proc = _run_chost(exe, dirs, stripped_env(), "--runs", str(LONG_RUNS), *MID_PLAN, timeout=4 * 3600)
    record_long("short_runs", dict(stdout=proc.stdout.strip(), failures=proc.stderr.splitlines()[:20]))
    assert proc.stdout.strip() == f"runs={LONG_RUNS} exit0={LONG_RUNS} failed=0", proc.stderr[-3000:]


@pytest.mark.long
def test_valgrind_no_invalid_access_in_the_fmu_binaries(chost_setup, tmp_path):
    """memcheck over one short run: no invalid read/write whose stack is in an FMU binary (CPython's own
    allocator noise is suppressed by tests/chost/python.supp), and the run itself exits 0."""
    if not first_shard():
        pytest.skip("runs in the first shard of make test-long only")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind not installed")
    _, exe, dirs = chost_setup
    log = tmp_path / "valgrind.log"
    proc = _run_chost(exe, dirs, stripped_env(), *MID_PLAN, timeout=3600,
                      wrapper=(valgrind, f"--log-file={log}", "--num-callers=40",
                               f"--suppressions={CHOST / 'python.supp'}"))
    text = log.read_text()
    blocks = re.split(r"\n==\d+== *\n", text)        # valgrind separates its reports by empty lines
    errors = [block for block in blocks if re.search(r"Invalid (read|write|free)", block)]
    in_fmu = [b for b in errors if any(f"{m}.so" in b for m in MODELS)]
    summary = next((line.split("ERROR SUMMARY:")[1].strip() for line in text.splitlines()
                    if "ERROR SUMMARY" in line), "?")
    record_long("valgrind", dict(exit=proc.returncode, error_summary=summary, invalid_accesses=len(errors),
                                 invalid_in_fmu_binaries=len(in_fmu)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert in_fmu == [], in_fmu[:3]

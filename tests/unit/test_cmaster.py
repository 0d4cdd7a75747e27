"""The master loop's points in C (cranebrake_fmi/cmaster/cb_master.c): tests/core/test_master.c on two fake
FMI 2.0 instances (the order of calls, the values, the horizon and its resume, failed calls, argument errors),
compiled with the core's strict flags, and under valgrind. The C loop against the Python loop on the real
FMUs: tests/cosim/test_native_loop.py."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MASTER = ROOT / "cranebrake_fmi" / "cmaster"
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]


def build_c_test(tmp_path) -> Path:
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    exe = tmp_path / "test_master"
    proc = subprocess.run(["gcc", *FLAGS, f"-I{MASTER}", "-o", str(exe), str(ROOT / "tests" / "core" / "test_master.c"),
                           str(MASTER / "cb_master.c")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def test_c_unit_tests(tmp_path):
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 200


def test_c_unit_tests_under_valgrind(tmp_path):
    if shutil.which("valgrind") is None:
        pytest.skip("no valgrind")
    proc = subprocess.run(["valgrind", "-q", "--error-exitcode=1", "--leak-check=full", str(build_c_test(tmp_path))],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr

"""The master loop's points in C (cranebrake_fmi/cmaster/cb_master.c): tests/core/test_master.c on two fake
FMI 2.0 instances (the order of calls, the values, the horizon and its resume, failed calls, argument errors),
compiled with the core's strict flags, and under valgrind. The C loop against the Python loop on the real
FMUs: tests/cosim/test_native_loop.py."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

from helpers import build_core_test, run_under_valgrind

ROOT = Path(__file__).resolve().parents[2]
MASTER = ROOT / "cranebrake_fmi" / "cmaster"


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_master", [str(MASTER / "cb_master.c")], include=MASTER)


def test_c_unit_tests(tmp_path):
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 200


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

"""The Windows binaries of the native FMUs, run here: tests/chost/nativehost.c built with mingw-w64 runs the win64 /
x86_64-windows CranePlant (linear and nonlinear, a fixed acceleration sequence) and EStopSchedule under wine; the
outputs equal the Linux binary's (the same host built with cc) within 1e-12 relative to each output's scale.

The plant's linear step is + - * / only (bit-identical in practice); the nonlinear one calls sin/cos, which
differ between glibc and mingw's libm by a few ulp (../shared/docs/native-toolchain.md §6), hence the tolerance.
One wine prefix serves every run (build/wineprefix, made on the first run: ~10 s, ~700 MB). Without mingw-w64 or
wine the tests fail when CI is set and skip otherwise.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from helpers import ROOT

pytest.importorskip("fmpy")
sys.path.insert(0, str(ROOT / "tests" / "fmu"))
from test_native_fmu import ESTOP_ARGS, HOST, LAYOUT, NONLINEAR_ARGS, PLANT_ARGS, headers, need, token  # noqa: E402

TOL = 1e-12
CASES = [("CranePlant", "linear", PLANT_ARGS), ("CranePlant", "nonlinear", NONLINEAR_ARGS),
         ("EStopSchedule", "schedule", ESTOP_ARGS)]


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    need("x86_64-w64-mingw32-gcc")
    need("wine")
    folder = tmp_path_factory.mktemp("wine_hosts")
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{headers()}"]
    subprocess.run(["cc", *flags, "-o", str(folder / "nativehost"), str(HOST), "-ldl"], check=True)
    subprocess.run(["x86_64-w64-mingw32-gcc", *flags, "-static", "-o", str(folder / "nativehost.exe"), str(HOST)],
                   check=True)
    return folder


def wine_env() -> dict:
    prefix = ROOT / "build" / "wineprefix"
    prefix.parent.mkdir(exist_ok=True)
    return {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}


def run(command, cwd, env=None) -> np.ndarray:
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=cwd, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [line.split(",") for line in proc.stdout.replace("\r", "").splitlines() if line]
    return rows


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model,case,args", CASES, ids=[c[1] for c in CASES])
def test_windows_binary_equals_the_linux_one_under_wine(fmu_build, hosts, tmp_path, model, case, args, version):
    folder, linux, windows = LAYOUT[version]
    fmu = fmu_build / folder / f"{model}.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
    dll = tmp_path / "binaries" / windows / f"{model}.dll"
    so = tmp_path / "binaries" / linux / f"{model}.so"
    shutil.copy(hosts / "nativehost.exe", tmp_path)
    lin = run([str(hosts / "nativehost"), str(version), str(so), token(fmu), *args], tmp_path)
    win = run(["wine", "nativehost.exe", str(version), str(dll.relative_to(tmp_path)), token(fmu), *args], tmp_path,
              wine_env())
    assert len(lin) == len(win) == int(args[1]) + 1
    n_out = sum(1 for a in args[args.index("--") + 1:] if a != "--")
    lin_values = np.array([[float(v) for v in row[1:2 + n_out]] for row in lin])
    win_values = np.array([[float(v) for v in row[1:2 + n_out]] for row in win])
    assert np.array_equal(lin_values[:, 0], win_values[:, 0])          # the same communication points
    scale = np.maximum(np.max(np.abs(lin_values), axis=0), 1e-3)
    worst = np.max(np.abs(lin_values - win_values) / scale)
    assert worst <= TOL, (case, worst)
    if case != "nonlinear":       # + - * / and the matrix exponential only: the same bits
        assert lin == win

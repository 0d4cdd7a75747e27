"""The native (C) CranePlant in closed loop with the Python CraneBrakePlanner FMU under FMPy (`cranebrake cosim`):
the default e-stop reproduces the run with the Python-runtime CranePlant (built here from fmu_src/CranePlant.py)
to 1e-12 of each quantity's scale, sample by sample and in the --json metrics.

The two plants are different code (the C core's Pade expm vs scipy's), so they agree to rounding, not bit for bit:
quantities that end near zero (the residual swing, the final velocity: ~1e-14) are compared against their
column's scale (m, m/s, rad), not relatively.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")

TOL = 1e-12
#: the scale of each --json metric that can end near zero
SCALES = {"residual_swing_amplitude": 0.1, "final_trolley_velocity": 0.27}


@pytest.fixture(scope="module")
def python_plant(tmp_path_factory):
    """The Python-runtime CranePlant FMU (FMI 2.0), what build/CranePlant.fmu was before the native one."""
    from cranebrake_fmi.fmu_build import build, native
    from cranebrake_fmi.fmu_build.sources import FMU_SRC

    saved = native.NATIVE_MODELS
    native.NATIVE_MODELS = {k: v for k, v in saved.items() if k != "CranePlant"}
    try:
        return build.build_fmu(FMU_SRC / "CranePlant.py", tmp_path_factory.mktemp("python_plant"), 2)
    finally:
        native.NATIVE_MODELS = saved


def cosim(build, tmp_path, name, *args):
    out = tmp_path / f"{name}.csv"
    proc = subprocess.run([str(Path(sys.executable).parent / "cranebrake"), "cosim", "--json", "--build-dir", str(build),
                           "--csv", str(out), *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), np.genfromtxt(out, delimiter=",", names=True)


def test_native_plant_reproduces_the_default_cosim(fmu_build, python_plant, tmp_path):
    import zipfile
    assert "sources/cb_plant.c" in zipfile.ZipFile(fmu_build / "CranePlant.fmu").namelist()   # the native one
    native_json, native_rows = cosim(fmu_build, tmp_path, "native")
    python_json, python_rows = cosim(fmu_build, tmp_path, "python", "--plant", str(python_plant))
    assert native_rows.dtype.names == python_rows.dtype.names and len(native_rows) == len(python_rows) > 3000
    for name in native_rows.dtype.names:
        a, b = native_rows[name], python_rows[name]
        scale = max(np.max(np.abs(b)), 1e-3)
        assert np.max(np.abs(a - b)) <= TOL * scale, (name, np.max(np.abs(a - b)), scale)
    assert native_json.keys() == python_json.keys()
    for key, value in python_json.items():
        if isinstance(value, float):
            scale = max(abs(value), SCALES.get(key, 0.0))
            assert abs(native_json[key] - value) <= TOL * scale, (key, native_json[key], value)
        else:
            assert native_json[key] == value, key
    assert native_json["plan_feasible"] and native_json["stop_time"] == python_json["stop_time"]

"""The native C FMUs (cranebrake_fmi/fmu_build/native.py; CranePlant and EStopSchedule, FMI 2.0 and 3.0): fmpy
validate, the Linux binary's dependencies and glibc symbol versions, the Windows binary's imports, sources/ inside
(compiled alone with cc: the same outputs as the shipped binary), the CranePlant description equal to the Python
CranePlant's, the e-stop schedule, fmusim where installed.

Tests that need mingw-w64 fail when the environment variable CI is set and it is missing, and skip otherwise.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from helpers import ROOT

fmpy = pytest.importorskip("fmpy")

NATIVE = ("CranePlant", "EStopSchedule")
#: FMI version -> (folder under the build, Linux platform, Windows platform)
LAYOUT = {2: (".", "linux64", "win64"), 3: ("fmi3", "x86_64-linux", "x86_64-windows")}
MINGW = "x86_64-w64-mingw32-gcc"
HOST = ROOT / "tests" / "chost" / "nativehost.c"
GLIBC_MAX = (2, 28)


def need(tool: str) -> str:
    """The tool's path; missing: fail under CI (it installs mingw-w64 and wine), skip elsewhere."""
    path = shutil.which(tool)
    if path is None:
        message = f"{tool} is not installed (Debian: apt-get install gcc-mingw-w64-x86-64 wine64 wine)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


def fmu_path(build: Path, model: str, version: int) -> Path:
    return build / LAYOUT[version][0] / f"{model}.fmu"


def token(fmu: Path) -> str:
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    return root.get("guid") or root.get("instantiationToken")


def headers() -> str:
    from cranebrake_fmi.fmu_build.packaging import fmi_headers
    return str(fmi_headers(2))


@pytest.fixture(scope="module")
def linux_host(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("nativehost") / "nativehost"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{headers()}", "-o", str(out),
                    str(HOST), "-ldl"], check=True)
    return out


PLANT_ARGS = ["0.001", "3000", "0", "1=0.5", "4=0.27", "--", "9", "10", "11", "12", "13", "14"]
NONLINEAR_ARGS = ["0.001", "3000", "0", "1=0.5", "4=0.27", "5=0.3", "b7=1", "8=0.05", "--", "9", "10", "11", "12",
                  "13", "14"]
ESTOP_ARGS = ["0.001", "1500", "-1", "--", "--", "1"]


def run_host(host, version: int, library: Path, fmu: Path, args: list[str], runner=()) -> str:
    proc = subprocess.run([*runner, str(host), str(version), str(library), token(fmu), *args], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.replace("\r", "")


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", NATIVE)
def test_fmpy_validate_is_clean(fmu_build, model, version):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu_path(fmu_build, model, version))) == []


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", NATIVE)
def test_contents_sources_no_python(fmu_build, model, version):
    names = zipfile.ZipFile(fmu_path(fmu_build, model, version)).namelist()
    assert not [n for n in names if n.startswith("resources/") or n.endswith((".py", ".pyc"))], names
    sources = {n.split("/", 1)[1] for n in names if n.startswith("sources/")}
    assert {"config.h", "variables.c", "model.c", "fmu_native.c", f"fmi{version}_native.c"} <= sources
    if model == "CranePlant":
        assert {"cb_plant.c", "cb_plant.h", "cb_status.c"} <= sources
    if version == 3:
        build = ET.fromstring(zipfile.ZipFile(fmu_path(fmu_build, model, version)).read("sources/buildDescription.xml"))
        listed = {f.get("name") for f in build.iter("SourceFile")}
        assert listed == {s for s in sources if s.endswith(".c")}
    _, linux, windows = LAYOUT[version]
    assert f"binaries/{linux}/{model}.so" in names
    if shutil.which(MINGW) or os.environ.get("CI"):
        assert f"binaries/{windows}/{model}.dll" in names


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", NATIVE)
def test_linux_binary_needs_libc_libm_glibc_2_28(fmu_build, model, version, tmp_path):
    _, linux, _ = LAYOUT[version]
    so = tmp_path / f"{model}.so"
    so.write_bytes(zipfile.ZipFile(fmu_path(fmu_build, model, version)).read(f"binaries/{linux}/{model}.so"))
    dynamic = subprocess.run(["objdump", "-p", str(so)], capture_output=True, text=True, check=True).stdout
    needed = set(re.findall(r"NEEDED\s+(\S+)", dynamic))
    assert needed <= {"libc.so.6", "libm.so.6"}, needed
    symbols = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
    versions = {tuple(int(p) for p in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", symbols)}
    assert versions and max(versions) <= GLIBC_MAX, sorted(versions)
    exported = [line.split()[-1] for line in symbols.splitlines() if " .text" in line and "DF" in line]
    assert exported and all(name.startswith(f"fmi{version}") for name in exported), exported


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", NATIVE)
def test_windows_binary_imports_system_dlls_only(fmu_build, model, version, tmp_path):
    need(MINGW)
    _, _, windows = LAYOUT[version]
    dll = tmp_path / f"{model}.dll"
    dll.write_bytes(zipfile.ZipFile(fmu_path(fmu_build, model, version)).read(f"binaries/{windows}/{model}.dll"))
    dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout
    imports = set(re.findall(r"DLL Name: (\S+)", dump))
    assert imports == {"KERNEL32.dll", "msvcrt.dll"}, imports
    exports = re.findall(r"^\s*\[\s*\d+\]\s+(\w+)", dump.split("[Ordinal/Name Pointer] Table", 1)[1], re.M)
    assert exports and all(name.startswith(f"fmi{version}") for name in exports), exports


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", NATIVE)
def test_sources_alone_compile_to_the_same_outputs(fmu_build, model, version, linux_host, tmp_path):
    """sources/ unzipped alone (no project tree), compiled with a plain cc line, gives the shipped binary's outputs
    bit for bit on the host's fixed input sequence."""
    fmu = fmu_path(fmu_build, model, version)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
    sources = tmp_path / "fmu" / "sources"
    own = tmp_path / f"own_{model}.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-o", str(own),
                    *map(str, sorted(sources.glob("*.c"))), "-lm"], check=True, cwd=tmp_path)
    shipped = tmp_path / "fmu" / "binaries" / LAYOUT[version][1] / f"{model}.so"
    runs = [PLANT_ARGS, NONLINEAR_ARGS] if model == "CranePlant" else [ESTOP_ARGS]
    for args in runs:
        assert run_host(linux_host, version, own, fmu, args) == run_host(linux_host, version, shipped, fmu, args)


@pytest.mark.parametrize("version", [2, 3])
def test_plant_description_equals_the_python_plants(fmu_build, version, tmp_path, monkeypatch):
    """Names, value references, types, units, ranges, starts, dependencies, capabilities: the native
    CranePlant's modelDescription.xml is the Python-runtime CranePlant's but for the GUID/token."""
    from cranebrake_fmi.fmu_build import build, native
    from cranebrake_fmi.fmu_build.sources import FMU_SRC

    monkeypatch.setattr(native, "NATIVE_MODELS", {k: v for k, v in native.NATIVE_MODELS.items() if k != "CranePlant"})
    python_fmu = build.build_fmu(FMU_SRC / "CranePlant.py", tmp_path, version)
    assert "resources/cranebrake_fmu/CranePlant.py" in zipfile.ZipFile(python_fmu).namelist()

    def description(fmu):
        text = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
        return re.sub(r'(guid|instantiationToken)="[^"]*"', r'\1=""', text)
    assert description(fmu_path(fmu_build, "CranePlant", version)) == description(python_fmu)


def test_estop_schedule_default_is_the_default_scenarios(tmp_path):
    from cranebrake_fmi.fmu_build.packaging import load_model, stage_bundle
    from cranebrake_fmi.fmu_build.sources import FMU_SRC
    from cranebrake_fmi.scenario import Scenario

    _, module = load_model(stage_bundle(FMU_SRC / "EStopSchedule.py", tmp_path), "EStopSchedule")
    assert module.VARIABLES["e_stop_time"]["start"] == Scenario().estop_time == 1.0


@pytest.mark.parametrize("version", [2, 3])
def test_estop_schedule_turns_true_at_e_stop_time(fmu_build, version):
    fmu = str(fmu_path(fmu_build, "EStopSchedule", version))
    md = fmpy.read_model_description(fmu)
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type in ("Real", "Float64"):
            assert v.unit == "s", v.name
    for e_stop_time in (1.0, 0.2505, 0.0):
        start = {} if e_stop_time == 1.0 else {"e_stop_time": e_stop_time}
        r = fmpy.simulate_fmu(fmu, stop_time=1.5, output_interval=1e-3, output=["e_stop"], start_values=start)
        expected = [k * 1e-3 >= e_stop_time - 1e-12 for k in range(len(r))]
        assert list(r["e_stop"]) == expected, e_stop_time


@pytest.mark.parametrize("version", [2, 3])
def test_fmusim_runs_the_native_plant(fmu_build, version, tmp_path):
    fmusim = shutil.which("fmusim")
    if fmusim is None:
        pytest.skip("fmusim (Reference-FMUs) is not installed")
    out = tmp_path / "out.csv"
    proc = subprocess.run([fmusim, "--interface-type", "cs", "--output-interval", "0.001", "--stop-time", "1",
                           "--output-file", str(out), str(fmu_path(fmu_build, "CranePlant", version))],
                          capture_output=True, text=True, timeout=120, env={"PATH": "/nonexistent"})
    assert proc.returncode == 0, proc.stderr
    assert len(out.read_text().splitlines()) > 1000


@pytest.mark.parametrize("version", [2, 3])
def test_native_plant_is_valgrind_clean_and_steps_allocate_nothing(fmu_build, version, linux_host, tmp_path):
    """The host runs the nonlinear plant (DOP853) through instantiate .. free under memcheck: no error, no leak;
    and 2000 steps make as many heap allocations as 200 (none in doStep)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    fmu = fmu_path(fmu_build, "CranePlant", version)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
    so = tmp_path / "binaries" / LAYOUT[version][1] / "CranePlant.so"
    allocations = []
    for steps in ("200", "2000"):
        args = ["0.001", steps, *NONLINEAR_ARGS[2:]]
        proc = subprocess.run([valgrind, "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite",
                               str(linux_host), str(version), str(so), token(fmu), *args], capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "ERROR SUMMARY: 0 errors" in proc.stderr
        allocations.append(int(re.search(r"total heap usage: ([\d,]+) allocs", proc.stderr).group(1).replace(",", "")))
    assert allocations[0] == allocations[1], allocations

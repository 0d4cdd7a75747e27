"""What an FMU's bundle checks of the Python it runs in, and the fix its message gives per host
(fmu_src/bundle_init.py); the messages in real hosts: tests/system/test_chost.py (native) and
tests/system/test_isolation.py (FMPy)."""
import importlib.util
import sys
import types

import pytest

from helpers import fmu_pins, pip_line
from cranebrake_fmi.fmu_build.build import FMU_REQUIREMENTS
from cranebrake_fmi.fmu_build.sources import FMU_SRC


@pytest.fixture
def bundle():
    spec = importlib.util.spec_from_file_location("_test_bundle_init", FMU_SRC / "bundle_init.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_requirements_are_pyprojects(bundle):
    assert bundle.REQUIREMENTS == fmu_pins() == tuple(FMU_REQUIREMENTS)


@pytest.mark.parametrize("text, expected", [("1.26.4", (1, 26, 4)), ("2.1.0rc1", (2, 1, 0)),
                                            ("1.10", (1, 10)), ("dev", ())])
def test_version(bundle, text, expected):
    assert bundle._version(text) == expected


def test_too_old_package_is_named(bundle, monkeypatch):
    """Debian 12's python3-scipy is 1.10.1: it imports, but is older than the FMU needs."""
    monkeypatch.setitem(sys.modules, "scipy", types.SimpleNamespace(__version__="1.10.1"))
    least = dict(r.split(">=") for r in fmu_pins())["scipy"]
    with pytest.raises(ImportError, match=f"scipy 1.10.1 is older than {least}"):
        bundle._check_requirements()
    monkeypatch.setitem(sys.modules, "scipy", types.SimpleNamespace(__version__=least + ".0"))
    bundle._check_requirements()


def _system_python(monkeypatch, tmp_path, managed: bool):
    """Pretend this interpreter is a distribution's Python outside a venv (PEP 668 marker or not)."""
    stdlib = tmp_path / "stdlib"
    stdlib.mkdir(parents=True)
    if managed:
        (stdlib / "EXTERNALLY-MANAGED").write_text("[externally-managed]\n")
    monkeypatch.setattr(sys, "prefix", sys.base_prefix)
    monkeypatch.setattr(sys, "executable", "/usr/bin/python3")
    monkeypatch.setattr("sysconfig.get_path", lambda name, *a, **k: str(stdlib))


def test_python_host_system_python(bundle, monkeypatch, tmp_path):
    """In a Python host on a PEP 668 Python, pip is refused: the advice is a venv for the host."""
    _system_python(monkeypatch, tmp_path, managed=True)
    text = bundle.requirements_advice(native=False)
    assert "externally managed" in text and f"/usr/bin/python3 -m venv DIR && {pip_line('DIR/bin/python')}" in text
    assert "CRANEBRAKE_FMU_PYTHON" not in text
    _system_python(monkeypatch, tmp_path / "b", managed=False)
    text = bundle.requirements_advice(native=False)
    assert text.endswith(f"install them there: {pip_line('/usr/bin/python3')}")


def test_native_host(bundle, monkeypatch, tmp_path):
    """In a native host the fix is a venv named in CRANEBRAKE_FMU_PYTHON (or installing into the venv it names)."""
    monkeypatch.setenv("CRANEBRAKE_FMU_PYTHON", sys.executable)
    in_venv = bundle.requirements_advice(native=True)
    assert "named by CRANEBRAKE_FMU_PYTHON" in in_venv
    if sys.prefix != sys.base_prefix:
        assert in_venv.endswith(f"install them into that venv: {pip_line(sys.executable)}")
    monkeypatch.delenv("CRANEBRAKE_FMU_PYTHON")
    _system_python(monkeypatch, tmp_path, managed=True)
    text = bundle.requirements_advice(native=True)
    assert "the first python3 on PATH, CRANEBRAKE_FMU_PYTHON not set" in text
    assert f"/usr/bin/python3 -m venv DIR && {pip_line('DIR/bin/python')}" in text
    assert "then CRANEBRAKE_FMU_PYTHON=DIR/bin/python" in text


def test_native_host_is_told_apart(bundle, monkeypatch):
    """The C runtime marks an interpreter it started (fmu_src/runtime/python_loader.c); a Python host's is not."""
    assert bundle.native_host() is False
    monkeypatch.setattr(sys, "_cranebrake_fmu_embedded", True, raising=False)
    assert bundle.native_host() is True

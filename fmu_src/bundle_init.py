"""An FMU's bundled Python code (resources/cranebrake_fmu/__init__.py, copied from fmu_src/bundle_init.py).

The FMU binary loads this package once per resource folder under a unique module name
(`_cranebrake_fmu_<model>_<uuid>`, never `cranebrake`), so FMUs of different builds run side by side
in one interpreter, each with its own code, and an installed `cranebrake` neither shadows nor is
shadowed by the bundled copy (the glue imports the library relatively: `.cranebrake`). `load` imports
every bundled module at once: nothing is read from the (possibly deleted) folder afterwards. The live
instances of one folder share the modules; `forget` drops them when the last one is freed.
"""
from __future__ import annotations

import importlib
import os
import re
import sys
import sysconfig
from pathlib import Path

#: What the FMU needs of the Python it runs in and does not bundle (pyproject's numpy and scipy pins).
REQUIREMENTS = ("numpy>=1.26", "scipy>=1.11")


def _version(text: str) -> tuple[int, ...]:
    """The leading release numbers of a version string: "1.26.4" -> (1, 26, 4), "2.1.0rc1" -> (2, 1, 0)."""
    match = re.match(r"\d+(?:\.\d+)*", text)
    return tuple(int(n) for n in match.group().split(".")) if match else ()


def _check_requirements() -> None:
    """ImportError naming the first of REQUIREMENTS that is missing or older than required."""
    for requirement in REQUIREMENTS:
        name, least = requirement.split(">=")
        module = importlib.import_module(name)
        version = getattr(module, "__version__", "")
        if _version(version) < _version(least):
            raise ImportError(f"{name} {version} is older than {least}")


def _import_all() -> None:
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts:
            importlib.import_module(".".join((__name__, *parts)))


def native_host() -> bool:
    """True when an FMU runtime started this interpreter (a host that is not Python: the C runtime's
    configuration step marks it), False in a Python host (FMPy, libcosimpy, ...)."""
    return bool(getattr(sys, "_cranebrake_fmu_embedded", False))


def _externally_managed() -> bool:
    """pip refuses to install into this Python (PEP 668: a distribution's Python outside a venv)."""
    stdlib = sysconfig.get_path("stdlib")
    return sys.prefix == sys.base_prefix and bool(stdlib) and os.path.isfile(os.path.join(stdlib, "EXTERNALLY-MANAGED"))


def requirements_advice(native: bool) -> str:
    """What the FMU needs and the fix that works in this host: `native` (the FMU runtime embedded this
    Python in a host that is not Python) or not (the FMU runs in the host's own Python)."""
    python = sys.executable or "python3"
    packages = " ".join(f"'{r}'" for r in REQUIREMENTS)
    venv = f"{python} -m venv DIR && DIR/bin/python -m pip install {packages}"
    needs = " and ".join(REQUIREMENTS)
    version = sys.version.split()[0]
    in_venv = sys.prefix != sys.base_prefix
    if native:
        found = ("named by CRANEBRAKE_FMU_PYTHON" if os.environ.get("CRANEBRAKE_FMU_PYTHON")
                 else "the first python3 on PATH, CRANEBRAKE_FMU_PYTHON not set")
        head = f"the FMU needs {needs} in the Python it embeds: {python} (Python {version}, {found})"
        if in_venv:
            return f"{head}; install them into that venv: {python} -m pip install {packages}"
        return (f"{head}; make a venv that has them and name its python in CRANEBRAKE_FMU_PYTHON: {venv}; "
                "then CRANEBRAKE_FMU_PYTHON=DIR/bin/python (Debian/Ubuntu: apt install python3-venv first)")
    head = f"the FMU runs in this process's Python, {python} (Python {version}), which needs {needs}"
    if in_venv or not _externally_managed():
        return f"{head}; install them there: {python} -m pip install {packages}"
    return (f"{head}; pip does not install into this Python (PEP 668, externally managed) and the "
            f"distribution's packages may be older: run the host from a venv that has them: {venv} "
            "(plus the host's own packages, e.g. fmpy)")


def load() -> None:
    """Import every bundled module now: nothing is read from the (possibly deleted) folder afterwards."""
    try:
        _check_requirements()
        _import_all()
    except ImportError as exc:
        raise ImportError(f"{exc}: {requirements_advice(native_host())}") from None


def forget() -> None:
    """Drop this package's modules from sys.modules (the last instance that used them is freed)."""
    for key in [k for k in sys.modules if k == __name__ or k.startswith(__name__ + ".")]:
        del sys.modules[key]


def instantiate(model: str, instance_name: str, log_address: int, instance_address: int, on_free,
                fmi_version: int = 2):
    """The runtime object of one instance of `model` (the class of that name in module `model`) for FMI
    version `fmi_version` (fmi2_runtime / fmi3_runtime); `on_free` is called when the instance is freed."""
    runtime = importlib.import_module(f"{__name__}.fmi{int(fmi_version)}_runtime")
    slave_class = getattr(importlib.import_module(f"{__name__}.{model}"), model)
    return runtime.Runtime(slave_class, instance_name, log_address, instance_address, on_free=on_free)

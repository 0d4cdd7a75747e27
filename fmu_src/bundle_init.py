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
import sys
from pathlib import Path

REQUIREMENTS = "numpy>=1.26 and scipy>=1.11"


def _import_all() -> None:
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts:
            importlib.import_module(".".join((__name__, *parts)))


def load() -> None:
    """Import every bundled module now: nothing is read from the (possibly deleted) folder afterwards."""
    try:
        _import_all()
    except ImportError as exc:
        raise ImportError(f"{exc}: the FMU needs {REQUIREMENTS} in the Python it runs in ({sys.executable}, "
                          f"Python {sys.version.split()[0]}); install them there (pip install -r "
                          f"resources/requirements.txt) or set CRANEBRAKE_FMU_PYTHON to a python that has "
                          f"them") from None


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

"""Where the FMU build reads its inputs, in a checkout and in an installed package alike.

The FMU sources (``fmu_src/``: glue, runtime, C runtime) and the SSD (``ssp/``) are package data,
the packages ``cranebrake_fmi.fmu_src`` and ``cranebrake_fmi.ssp`` (pyproject's package-dir); the library the FMUs bundle is the
``cranebrake`` package this Python imports (found, not imported); the licence is the one the
``cranebrake`` distribution is installed with (its ``licenses/LICENSE``).
"""
from __future__ import annotations

import importlib.metadata
import importlib.resources
import importlib.util
import re
from pathlib import Path

FMU_SRC = Path(str(importlib.resources.files("cranebrake_fmi.fmu_src")))
RUNTIME_C = FMU_SRC / "runtime"
SSD_PATH = Path(str(importlib.resources.files("cranebrake_fmi.ssp"))) / "SystemStructure.ssd"
DISTRIBUTION = "cranebrake"
LICENSE_NAME = "licenses/LICENSE"


class BuildError(RuntimeError):
    """A build step failed or an input is missing (build_fmu.py prints it in one line, status 2)."""


def library_dir() -> Path:
    """The folder of the ``cranebrake`` package this Python imports (not executed)."""
    spec = importlib.util.find_spec("cranebrake")
    if spec is None or spec.origin is None:
        raise BuildError("the cranebrake library is not importable: the FMUs bundle it (pip install cranebrake)")
    return Path(spec.origin).parent


def package_version() -> str:
    """cranebrake.__version__ (pyproject's dynamic version), read from the library's source without importing it."""
    text = (library_dir() / "__init__.py").read_text()
    return re.search(r'^__version__ = "([^"]+)"', text, re.M).group(1)


def license_bytes() -> bytes:
    """The text of the cranebrake distribution's LICENSE, from the first installed distribution that carries it
    (a checkout's ``cranebrake.egg-info``, a by-product of the editable install, carries none)."""
    for dist in importlib.metadata.distributions(name=DISTRIBUTION):
        text = dist.read_text(LICENSE_NAME)
        if text is not None:
            return text.encode()
    raise BuildError(f"no {LICENSE_NAME} in the metadata of an installed {DISTRIBUTION} distribution: the FMUs "
                     f"carry its licence (pip install cranebrake, or pip install -e . in a checkout)")

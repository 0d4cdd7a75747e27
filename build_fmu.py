#!/usr/bin/env python3
"""Build the cranebrake FMUs and the CraneBrake SSP (into this checkout's build/ unless --build-dir).

Usage::

    .venv/bin/python build_fmu.py                  # all FMUs whose script exists + SSP
    .venv/bin/python build_fmu.py --only CranePlant --no-ssp
    .venv/bin/python build_fmu.py --build-dir /tmp/out --validate

The build itself is :mod:`cranebrake_fmi.fmu_build` (what goes into each FMU, and where from).
"""
import sys
from pathlib import Path

from cranebrake_fmi.fmu_build.build import main

if __name__ == "__main__":
    sys.exit(main(default_build_dir=Path(__file__).resolve().parent / "build"))

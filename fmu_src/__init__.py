"""The FMUs' sources, installed as package data ``cranebrake_fmi.fmu_src`` (pyproject's package-dir) and read by
``cranebrake_fmi.fmu_build``; never imported as modules: each file runs inside an FMU's bundle. This file is
not bundled."""

"""The CraneBrake SSP's SystemStructure.ssd, installed as package data ``cranebrake_fmi.ssp`` (pyproject's
package-dir) and read by ``cranebrake_fmi.fmu_build.ssp``. This file is not packed into the SSP."""

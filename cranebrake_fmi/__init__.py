"""FMI-side helpers for cranebrake (kept out of the pure-numpy ``cranebrake`` library).

* :mod:`cranebrake_fmi.libcosim_engine` -- run the CraneBrake SSP (or any SSP /
  set of FMUs) with libcosim through ``libcosimpy``.
* :mod:`cranebrake_fmi.fmpy_engine` -- run the same SSP with FMPy's
  ``simulate_ssp``, applying the SSD parameter bindings FMPy itself ignores.

The FMUs themselves are built by ``build_fmu.py`` from ``fmu_src/``.
"""

__all__ = ["libcosim_engine", "fmpy_engine"]

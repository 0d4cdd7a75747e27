"""FMI-side helpers for cranebrake (kept out of the pure-numpy ``cranebrake`` library), one job a module.

* :mod:`cranebrake_fmi.cosim` -- the front: every public name of the co-simulation, re-exported.
* :mod:`cranebrake_fmi.scenario` -- one e-stop experiment (:class:`Scenario`) and its FMU parameter names.
* :mod:`cranebrake_fmi.hosting` -- FMU loading on FMPy (FMI 2.0 and 3.0), the one logger callback, the
  per-step calls.
* :mod:`cranebrake_fmi.loop` -- the one master loop (its orderings, step sequences, real-time pacing).
* :mod:`cranebrake_fmi.master` -- our master: :class:`CosimSession` on that loop.
* :mod:`cranebrake_fmi.results` / :mod:`cranebrake_fmi.metrics` -- results, metrics, CSV, plot.
* :mod:`cranebrake_fmi.engines` -- the engine registry (``fmpy``, ``libcosim``, ``fmpy-ssp``).
* :mod:`cranebrake_fmi.libcosim_engine` -- run the CraneBrake SSP (or any SSP /
  set of FMUs) with libcosim through ``libcosimpy``.
* :mod:`cranebrake_fmi.fmpy_engine` -- run the same SSP with FMPy's
  ``simulate_ssp``, applying the SSD parameter bindings FMPy itself ignores.
* :mod:`cranebrake_fmi.cli`, :mod:`cranebrake_fmi.sweep` -- the ``cosim`` and ``sweep`` commands, which
  ``cranebrake`` composes through the entry point group ``cranebrake.commands``.
* :mod:`cranebrake_fmi.fmu_build` -- the FMU build (``build_fmu.py`` is its command line), from the package
  data ``fmu_src/`` (the FMUs' sources) and ``ssp/``; :mod:`cranebrake_fmi.fmu_docs` the FMUs' documentation,
  :mod:`cranebrake_fmi.fmi_status` their status-code contract.
"""

__all__ = ["libcosim_engine", "fmpy_engine"]

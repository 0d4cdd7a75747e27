"""Co-simulate an e-stop: the CraneBrakePlanner FMU in closed loop with the CranePlant FMU.

Three ways to run one :class:`Scenario` (:func:`run_cosim`), all returning a :class:`CosimResult`:

``engine="fmpy"`` -- our own master on FMPy's low-level API (:class:`CosimSession`, ``FMU2Slave``
    on FMUs extracted once). Gauss-Seidel order at every communication point t_k::

        read plant outputs -> set planner inputs (e_stop = t_k >= estop_time, v, θ, θ')
        -> read planner a_cmd -> set plant a_trolley -> doStep(planner), doStep(plant)

    ``a_cmd`` is a direct-feedthrough output, so the e-stop latches at t_e and the plan starts at t_e
    from the state measured there: the command applied over [t_e, t_e + h) is already the plan's.

``engine="libcosim"`` -- the packed SSP (``build/CraneBrake.ssp``) with libcosim's fixed-step master
    (:func:`cranebrake_fmi.libcosim_engine.run_ssp_libcosim`), every SSD parameter binding overridden
    by the scenario's values. libcosim is a Jacobi master: it reads ``a_cmd`` right after the step
    that ends at t_e, before the e-stop input is set, so over [t_e, t_e + h) the plant still gets the
    pre-e-stop command and the planner's plan starts at t_e + h from the state it predicts there
    (``estop="input"``, the default; the result's ``plan_start_delay`` is then h). With ``estop="parameter"`` the planner's ``e_stop_time``
    parameter schedules the e-stop instead; the getter then sees it at t_e and the plan starts at
    t_e (planned from the inputs of t_e - h, which equal those of t_e while the trolley cruises).

``engine="fmpy-ssp"`` -- the same SSP with FMPy's ``simulate_ssp`` (:func:`run_ssp_fmpy`); its inputs
    cannot change at run time, so the e-stop is always scheduled (``estop="parameter"``). Also a
    Jacobi master; the rows start at t = h (FMPy records no t = 0 row).

What agrees (linear plant, fixed step; measured ~1e-13, tested to 1e-9): ``fmpy``, ``fmpy-ssp`` and
``libcosim`` with ``estop="parameter"`` give the same trajectory; ``libcosim`` with ``estop="input"``
gives the same trajectory one step later (velocities, angles and ``a_cmd`` shifted by h, positions
additionally offset by v·h, measured stop time longer by h).

Default horizon (``Scenario.sim_end=None``): e-stop time + the planner FMU's own ``stop_time`` output
(its predicted e-stop-to-rest time, published during the braking stage and counted from the e-stop it
latched, so a plan that starts one step late has it one step longer; our master and libcosim read it
as the run goes, FMPy's simulate_ssp, which needs its end up front, gets it from a short run of our
master up to that point, :func:`cranebrake_fmi.master.planner_stop_time`) + 1 s to watch the payload
settle, rounded up to a whole number of steps. The host's copy of the
library is not asked. With ``sim_end`` the run ends there, whatever the planner says.

This module is the front: each job has its module -- :mod:`~cranebrake_fmi.scenario` (the experiment),
:mod:`~cranebrake_fmi.hosting` (FMU loading, the logger), :mod:`~cranebrake_fmi.master` (our master),
:mod:`~cranebrake_fmi.results` (results, metrics, CSV, plot), :mod:`~cranebrake_fmi.engines` (the
engine registry, :func:`run_cosim`); the names are re-exported here.
"""

from __future__ import annotations

from .engines import ENGINES, Engine, engine_named, open_session, run_cosim
from .hosting import CosimError
from .master import ESTOP_MODES, PLANNER_FMU, PLANT_FMU, SSP_FILE, MasterLoop
from .results import METRIC_KEYS, PLANNER_SUMMARY, PLANT_OUTPUTS, SERIES, CosimResult, active_name
from .scenario import (MAX_STEPS, SETTLE_TIME, SHAPER_CODES, Scenario,
                       predicted_stop_time)

__all__ = ["Scenario", "CosimResult", "CosimSession", "CosimError", "run_cosim", "ENGINES",
           "PLANNER_FMU", "PLANT_FMU", "SSP_FILE", "predicted_stop_time", "Engine", "engine_named",
           "open_session", "MasterLoop", "METRIC_KEYS", "PLANNER_SUMMARY", "PLANT_OUTPUTS", "SERIES",
           "active_name", "ESTOP_MODES", "SHAPER_CODES", "SETTLE_TIME", "MAX_STEPS"]


def CosimSession(build_dir="build", engine: str = "fmpy"):  # noqa: N802 - the session's public name
    """A session of ``engine`` on the FMUs in ``build_dir`` (:func:`cranebrake_fmi.engines.open_session`):
    for ``fmpy`` our :class:`cranebrake_fmi.master.CosimSession` (FMUs loaded once; ``start`` for stepwise
    runs), for ``libcosim`` / ``fmpy-ssp`` the same ``run()`` interface over the SSP engines, which load
    the FMUs anew for every run."""
    return open_session(build_dir, engine)

"""FMI cross-check artefacts: ``<build>/cross-check/<Model>/`` (and ``<build>/fmi3/cross-check/<Model>/``):
``<Model>.fmu``, ``<Model>_in.csv`` (input signal), ``<Model>_ref.csv`` (reference outputs, from
``fmpy.simulate_fmu``) and ``<Model>_ref.opt`` (StartTime, StopTime, StepSize, RelTol); see
:func:`write_cross_check`."""
from __future__ import annotations

import shutil
from pathlib import Path

from .description import VERSION_DIRS
from .sources import BuildError

#: Default closed-loop scenario the cross-check signals are recorded from (FMU
#: default parameters: plant L = 0.5 m, v0 = 0.27 m/s; planner L = 0.5 m,
#: a_max = 0.9 m/s2, steps N = 4), e-stop requested from E_STOP_TIME on.
CROSS_CHECK_OPTIONS = {"StartTime": 0.0, "StopTime": 4.0, "StepSize": 0.001, "RelTol": 1e-6}
CROSS_CHECK_E_STOP_TIME = 1.0
CROSS_CHECK_DIR = "cross-check"
PLANNER_INPUTS = ["e_stop", "a_ref", "v_trolley", "theta", "dtheta"]


def write_cross_check_csv(path: Path, time, columns: dict, booleans=()) -> None:
    """FMI cross-check CSV: quoted header, ``time`` first, one row per sample.

    Reals are written with ``repr`` (shortest literal that round-trips), the
    columns named in ``booleans`` as 0/1.
    """
    def real(v):
        return repr(float(v))

    def boolean(v):
        return "1" if v else "0"

    fmts = [real] + [boolean if name in booleans else real for name in columns]
    with open(path, "w", newline="\n") as f:
        f.write(",".join(f'"{n}"' for n in ["time", *columns]) + "\n")
        for row in zip(time, *columns.values()):
            f.write(",".join(fmt(v) for fmt, v in zip(fmts, row)) + "\n")


def write_ref_opt(path: Path, options: dict) -> None:
    with open(path, "w", newline="\n") as f:
        for key in ("StartTime", "StopTime", "StepSize", "RelTol"):
            f.write(f"{key}, {options[key]!r}\n")


def record_closed_loop(plant_fmu: Path, planner_fmu: Path, options: dict = CROSS_CHECK_OPTIONS,
                       e_stop_time: float = CROSS_CHECK_E_STOP_TIME) -> dict:
    """Run the default e-stop scenario with our master (``cranebrake_fmi.loop.MasterLoop`` on FMPy's
    ``FMU2Slave``), FMU default parameters.

    Master order at every communication point t_k = StartTime + k*StepSize:
    get plant outputs -> set planner inputs (e_stop = t_k >= e_stop_time; a_ref
    keeps its start value 0) -> get planner a_cmd -> set plant a_trolley ->
    doStep planner, doStep plant (step t_{k+1} - t_k, as fmpy.simulate_fmu computes it).
    Returns ``{"time": [...], <planner input>: [...], "a_trolley": [...]}``,
    i.e. exactly what each FMU saw at every communication point.
    """
    from cranebrake_fmi.hosting import HostedFmu
    from cranebrake_fmi.master import Clock, MasterLoop, first_point, initialise

    t0, t1, h = options["StartTime"], options["StopTime"], options["StepSize"]
    fmus = []
    try:
        for fmu, name in ((plant_fmu, "plant"), (planner_fmu, "planner")):
            fmus.append(HostedFmu(fmu, name, logging=False))
        plant, planner = fmus
        initialise(fmus, {}, t0, t1)
        n = int(round((t1 - t0) / h))
        clock = Clock(h, t0, accumulate=False, grid_steps=True)
        k_e = first_point(lambda k: t0 + k * h >= e_stop_time)
        loop = MasterLoop(planner, plant, clock, n, k_e)
        loop.advance()
        rows, _ = loop.series()
        for fmu in fmus:
            fmu.slave.terminate()
        return {"time": clock.times[:n + 1], "e_stop": [k >= k_e for k in range(n + 1)], "a_ref": [0.0] * (n + 1),
                "v_trolley": rows[:, 2].tolist(), "theta": rows[:, 3].tolist(), "dtheta": rows[:, 4].tolist(),
                "a_trolley": rows[:, 0].tolist()}
    finally:
        for fmu in fmus:
            fmu.close()


def _names(fmu: Path, causality: str, vtype: str | None = None) -> list[str]:
    """The names of the FMU's variables of `causality` (and type `vtype`), FMI 2.0 or 3.0."""
    from fmpy import read_model_description

    return [v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == causality and (vtype is None or v.type == vtype)]


def write_cross_check(build_dir: Path, options: dict = CROSS_CHECK_OPTIONS) -> list[Path]:
    """Write ``build_dir/cross-check/<Model>/`` for CranePlant and CraneBrakePlanner, and
    ``build_dir/fmi3/cross-check/<Model>/`` for their FMI 3.0 variants when built (same inputs).

    Inputs are the signals each FMU saw in the default closed loop
    (:func:`record_closed_loop`), sampled at every communication point, so
    that FMPy's linear interpolation of Real inputs and its zero-order hold of
    the discrete ``e_stop`` both reproduce them exactly on the grid.  The
    references are ``fmpy.simulate_fmu`` runs of each FMU alone, fed from the
    ``_in.csv`` as read back by ``fmpy.util.read_csv`` (what a cross-check
    importer reads), with ``output_interval = StepSize`` (for co-simulation
    FMPy ignores ``step_size`` and, left alone, would coarsen the
    communication step to at most 1000 steps).

    FMPy applies the inputs at t_k, calls doStep(t_k), and records the outputs
    at t_{k+1} *before* setting the inputs of t_{k+1}: the planner's
    direct-feedthrough ``a_cmd`` in ``_ref.csv`` therefore reacts to the e-stop
    one sample later than in the closed loop (0 at t = 1 s, then the plan made
    at 1.001 s from the predicted state), which is the documented latency of a
    get-before-set master.
    """
    plant_fmu, planner_fmu = build_dir / "CranePlant.fmu", build_dir / "CraneBrakePlanner.fmu"
    missing = [f.name for f in (plant_fmu, planner_fmu) if not f.exists()]
    if missing:
        print(f"cross-check not written: missing {', '.join(missing)} in {build_dir}")
        return []
    rec = record_closed_loop(plant_fmu, planner_fmu, options)
    written = write_references(build_dir, rec, options)
    fmi3 = build_dir / VERSION_DIRS[3]
    if all((fmi3 / f.name).exists() for f in (plant_fmu, planner_fmu)):
        # the FMI 3.0 pair runs the same closed loop to 1e-12 (tests/fmu/test_fmi3.py): its references are
        # recorded from the same inputs, so the two versions' files can be compared sample by sample
        written += write_references(fmi3, rec, options)
    return written


def write_references(folder: Path, rec: dict, options: dict = CROSS_CHECK_OPTIONS) -> list[Path]:
    """``folder/cross-check/<Model>/`` of the FMUs in ``folder`` (FMI 2.0 or 3.0) from the closed-loop
    recording ``rec``: the FMU, ``_in.csv``, ``_ref.opt`` and ``_ref.csv`` (see :func:`write_cross_check`)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    inputs = {"CranePlant": {"a_trolley": rec["a_trolley"]},
              "CraneBrakePlanner": {name: rec[name] for name in PLANNER_INPUTS}}
    written = []
    for model in ("CranePlant", "CraneBrakePlanner"):
        fmu = folder / f"{model}.fmu"
        out = folder / CROSS_CHECK_DIR / model
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, out / fmu.name)
        write_cross_check_csv(out / f"{model}_in.csv", rec["time"], inputs[model],
                              booleans=_names(fmu, "input", "Boolean"))
        write_ref_opt(out / f"{model}_ref.opt", options)
        signals = read_csv(out / f"{model}_in.csv")
        outputs = _names(fmu, "output")
        result = simulate_fmu(str(out / fmu.name), start_time=options["StartTime"],
                              stop_time=options["StopTime"], output_interval=options["StepSize"],
                              relative_tolerance=options["RelTol"], input=signals, output=outputs)
        n = int(round((options["StopTime"] - options["StartTime"]) / options["StepSize"])) + 1
        if len(result) != n:
            raise BuildError(f"{model}: simulate_fmu returned {len(result)} samples, expected {n}")
        write_cross_check_csv(out / f"{model}_ref.csv", result["time"],
                              {name: result[name] for name in outputs},
                              booleans=_names(fmu, "output", "Boolean"))
        written.append(out)
    return written



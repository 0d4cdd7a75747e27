"""`cranebrake cosim`: co-simulate the default (or a given) e-stop with the FMUs.

Registered, with `sweep`, by :func:`add_commands`, the entry point (group ``cranebrake.commands``) through
which `cranebrake.cli.build_parser()` composes the FMI layer's commands with the library's: the library
names no FMI module. With no --build-dir, builds the FMUs and the SSP into build/ first when it lacks
them (so an installed package runs in an empty folder); a --build-dir that is given is used as it is (a
mistyped one is exit 2, not a fresh build) unless --build is given. Exit status: 0 done, 1 the requested family fell back (the planner runs another family,
or full deceleration: see shaper_active), 2 invalid arguments (the message names the value), 3 the
co-simulation failed (an FMU refused a call or a step; the message carries its log).
"""
from __future__ import annotations

import math
import sys
from dataclasses import fields
from pathlib import Path

from cranebrake.cli import (UsageError, add_flag, fast_reversal_text, option_warnings, print_warnings,
                            reversal_text)
from cranebrake.output import emit_json
from cranebrake.schema import FAMILY_NAMES, flag_help

from .engines import ENGINES, build_fmus, missing_files, run_cosim
from .given_fmus import fmu_folder
from .hosting import CosimError
from .scenario import MAX_STEPS, SWEEP_KEYS, Scenario
from .sweep import add_sweep_command

DEFAULTS = {f.name: f.default for f in fields(Scenario)}   # (an instance would load the solvers)
DEFAULT_BUILD_DIR = "build"   # cosim's folder of the FMUs when --build-dir is not given


def add_commands(sub, rig_args=None) -> None:
    """Add the `cosim` and `sweep` subcommands to the `cranebrake` subparsers (`rig_args` is not used:
    the rig arguments of `plan` are required, here they have the default scenario's values)."""
    add_cosim_command(sub)
    add_sweep_command(sub)


def add_cosim_command(sub) -> None:
    """Add the `cosim` subcommand."""
    d = DEFAULTS
    p = sub.add_parser(
        "cosim", help="co-simulate an e-stop: planner FMU + crane plant FMU",
        description="The trolley cruises until the e-stop, then the planner FMU brings it to rest. "
                    "Engines: fmpy = our Gauss-Seidel master on FMPy (the plan starts at the e-stop); "
                    "libcosim = the SSP in libcosim (Jacobi: the plan starts one step later); fmpy-ssp = "
                    "the SSP in FMPy's simulate_ssp (e-stop scheduled by the planner's e_stop_time).",
        epilog="Exit status: 0 done, 1 the requested family fell back (another family or full deceleration "
               "ran: see shaper_active), 2 invalid arguments, 3 co-simulation failed.")
    for name in ("length", "speed", "a_max", "gravity"):          # flags, help and ranges: cranebrake/schema.py
        add_flag(p, name, default=d[name])
    add_flag(p, "v_max", default=0.0)
    add_flag(p, "rear_limit", default=d["rear_limit"], metavar="R")
    add_flag(p, "family", choices=FAMILY_NAMES, default=d["family"])
    add_flag(p, "robust", default=d["robust"], metavar="E")
    add_flag(p, "inputs", default=d["inputs"], fmu=True)
    add_flag(p, "estop_time", default=d["estop_time"])
    add_flag(p, "step", default=d["step"])
    add_flag(p, "sim_end", default=None)
    p.add_argument("--nonlinear", action="store_true", help=flag_help("nonlinear") + " (default linear)")
    p.add_argument("--engine", choices=ENGINES, default="fmpy", help="co-simulation master (default fmpy)")
    p.add_argument("--build-dir", default=None, help="folder of the FMUs and the SSP; when given it must hold "
                   "what --engine needs (else exit 2) unless --build is given; when not given, build/, where "
                   "missing FMUs are built first (default: build)")
    p.add_argument("--build", action="store_true", help="build the FMUs and the SSP into --build-dir first "
                   "(build_fmu.py)")
    p.add_argument("--planner", metavar="FILE.fmu", help="run this planner FMU as it is (never rebuilt) instead "
                   "of --build-dir's CraneBrakePlanner.fmu; the SSP engines pack a temporary SSP of the two FMUs "
                   "with ssp/SystemStructure.ssd (default: none)")
    p.add_argument("--plant", metavar="FILE.fmu", help="run this plant FMU as it is instead of --build-dir's "
                   "CranePlant.fmu (default: none)")
    p.add_argument("--json", action="store_true", help="print only the metrics JSON object (and its "
                   "`warnings` list) on stdout")
    p.add_argument("--plot", metavar="FILE.png", help="write command, positions with the safety limit, swing")
    p.add_argument("--csv", metavar="FILE", help="write the time series")
    p.set_defaults(run=cmd_cosim)


def _scenario(args) -> Scenario:
    """The scenario of the options; exit 2 naming them when --sim-end is not after --estop-time or
    gives more than MAX_STEPS steps of --step (the single values: cranebrake.cli.check_options)."""
    sim_end, end = args.sim_end, "--sim-end"
    if sim_end is not None:
        if not sim_end > args.estop_time:
            raise UsageError(f"cranebrake: {end} {sim_end!r} must be > --estop-time {args.estop_time!r}")
        steps = math.ceil(sim_end / args.step - 1e-9)
        if steps > MAX_STEPS:
            raise UsageError(f"cranebrake: {end} {sim_end!r} / --step {args.step!r} gives {steps} steps "
                             f"(at most {MAX_STEPS})")
    return Scenario(**{name: getattr(args, name) for name in SWEEP_KEYS})


def summary_text(result, plot=None, csv=None) -> str:
    s, m = result.scenario, result.metrics()
    fmt = lambda v, spec: "—" if v is None else format(v, spec)  # noqa: E731
    master = {"fmpy": "our FMPy master, Gauss-Seidel", "libcosim": "libcosim SSP, Jacobi",
              "fmpy-ssp": "FMPy simulate_ssp, Jacobi"}[result.engine]
    lines = [
        f"co-simulation ({master}, e-stop as {result.estop}): L = {s.length:g} m, v = {s.speed:g} m/s, "
        f"a_max = {s.a_max:g} m/s², {s.family} N = {s.inputs}, h = {s.step * 1e3:g} ms, "
        f"{'nonlinear' if s.nonlinear else 'linear'} plant",
        f"  e-stop          at {result.t[result.estop_index]:g} s, plan starts at "
        f"{result.t[result.plan_start_index]:g} s, running {m['shaper_active']}{_fallback_note(result)}",
        *([f"  plan start      {m['plan_start_delay']:g} s after the e-stop (plan_start_delay): the plant kept the "
           "cruise command until then; X and the payload excursion are measured from the trolley there"]
          if m["plan_start_delay"] else []),
        f"  stop time       {fmt(m['stop_time'], '.6f')} s measured, {m['predicted_stop_time']:.6f} s predicted",
        f"  safety limit    X = {m['safety_limit']:.6f} m   payload max excursion {m['payload_max_excursion']:.6f} m"
        + (" (within steps)" if m["excursion_within_steps"] else " (at communication points)")
        + (f"  ABOVE X by {m['payload_max_excursion'] - m['safety_limit']:.3e} m" if m["excursion_above_limit"] else ""),
        f"  at the end      residual swing {m['residual_swing_amplitude']:.3e} rad, "
        f"trolley velocity {m['final_trolley_velocity']:.3e} m/s",
        f"  peak |a_cmd|    {m['peak_acceleration']:.6f} m/s² (limit {s.a_max:g})",
        "  reversal        " + reversal_text(m["peak_reverse_speed"], m["trolley_min_position"],
                                             m["payload_min_position"], result.trolley_final_position),
        f"  run             {len(result.t) - 1} steps to t = {result.t[-1]:g} s in {result.wall_time:.2f} s",
    ]
    if m["excursion_between_steps_unchecked"]:
        lines.append(f"  warning         the step {s.step:g} s exceeds a tenth of the swing period: the payload may "
                     "go farther between communication points than reported")
    if m["reverses_faster_than_travel"]:
        lines.append("  warning         " + fast_reversal_text(m["peak_reverse_speed"],
                                                            float(result.v_trolley[result.estop_index])))
    if plot:
        lines.append(f"  plot written to {plot}")
    if csv:
        lines.append(f"  time series written to {csv}")
    return "\n".join(lines)


def _fallback_note(result) -> str:
    from cranebrake.plan import FULL_DECELERATION

    if not result.fallback:
        return " (the requested family, feasible)"
    s = result.scenario
    asked = f"{s.family} N = {s.inputs}" + (f", robust {s.robust:g}" if s.robust else "")
    what = "no shaping family meets the limits: no swing control" if result.shaper_active == FULL_DECELERATION \
        else "fell back"
    return f" (FALLBACK: the requested {asked} is infeasible; {what})"


def _check_fmu_options(args) -> None:
    """Exit 2 naming the option: a --planner / --plant that is no file, --build with both given (nothing
    to build), or a --build-dir given that lacks what the run needs (without --build). Without --build-dir,
    build/ is the folder, and what it lacks is built first (args.build set)."""
    from .master import PLANNER_FMU, PLANT_FMU

    for option, given in (("--planner", args.planner), ("--plant", args.plant)):
        if given is not None and not Path(given).is_file():
            raise UsageError(f"cranebrake: {option} {given}: no such file")
    given = [name for name, file in ((PLANNER_FMU, args.planner), (PLANT_FMU, args.plant)) if file is not None]
    if args.build and len(given) == 2:
        raise UsageError("cranebrake: --build has nothing to build: --planner and --plant are given (they run "
                         "as they are)")
    if args.build:
        return
    missing = missing_files(args.build_dir or DEFAULT_BUILD_DIR, args.engine, given)
    if missing and args.build_dir is None:
        args.build = True
    elif missing:
        where = "no such folder" if not Path(args.build_dir).is_dir() else f"lacks {', '.join(missing)}"
        raise UsageError(f"cranebrake: --build-dir {args.build_dir}: {where} (give --build to build the FMUs "
                         "there first, or --planner / --plant FILE.fmu)")


def cmd_cosim(args) -> int:
    scenario = _scenario(args)          # ValueError, UsageError -> exit 2 (cranebrake.cli.main)
    _check_fmu_options(args)
    args.build_dir = args.build_dir or DEFAULT_BUILD_DIR
    warnings = option_warnings(args)
    print_warnings("cranebrake cosim", warnings)
    try:
        if args.build:
            build_fmus(args.build_dir, args.engine)
        with fmu_folder(args.build_dir, args.engine, args.planner, args.plant) as folder:
            result = run_cosim(scenario, args.engine, folder)
    except (CosimError, FileNotFoundError) as exc:
        print(f"cranebrake cosim: {exc}", file=sys.stderr)
        return 3
    if args.plot:
        result.plot(args.plot)
    if args.csv:
        result.to_csv(args.csv)
    if args.json:
        emit_json({**result.metrics(), "warnings": warnings})
    else:
        print(summary_text(result, args.plot, args.csv))
    return 1 if result.fallback else 0

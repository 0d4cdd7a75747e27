"""The `cranebrake` command line: plan, compare, singular-times (and, with the FMU extras, cosim, sweep,
which the FMI layer adds through the entry point group ``cranebrake.commands``).

With --json, stdout holds only the JSON object; warnings and progress go to stderr. Exit status:
0 feasible / done, 1 the limits cannot be met, 2 invalid arguments.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from typing import TYPE_CHECKING

from . import __version__
from .output import emit_json, json_safe  # noqa: F401 (json_safe: re-exported)
from .plausibility import plausibility_warnings
from .progress import Progress

if TYPE_CHECKING:
    from .request import StopRequest
from .rig import EStopState, Rig
from .schema import (DEFAULT_MAX_PERIODS, FAMILY_NAMES, MAX_SEARCH_PERIODS, QUANTITIES, check, flag_help,
                     speed_limit_from)


class UsageError(Exception):
    pass


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in --help: appended as "(default: X)" unless the help already says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.required or action.default is argparse.SUPPRESS \
                or isinstance(action, (argparse._StoreTrueAction, argparse._VersionAction)) \
                or not action.option_strings:
            return text
        return text + (" (default: none)" if action.default is None else " (default: %(default)s)")


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def out_of_range(option: str, value, allowed: str) -> UsageError:
    """Exit 2 with a message naming the option, its value and the allowed range."""
    return UsageError(f"cranebrake: {option} {value!r} is out of range: {allowed}")


def add_flag(p, name: str, extra: str = "", fmu: bool = False, **kwargs):
    """The option of the schema quantity `name`: its flag, type and help (meaning, unit, range) from
    cranebrake/schema.py, its argparse attribute the quantity's name; `kwargs` (default, required, ...) as
    for add_argument. Its value is range-checked (`fmu`: the FMU's range) by `check_options` before the
    command runs."""
    q = QUANTITIES[name]
    kind = {"Float64": float, "Int32": int, "String": str}[q.type]
    kwargs.setdefault("dest", name)
    if "choices" not in kwargs:
        kwargs.setdefault("metavar", q.flag.lstrip("-").replace("-", "_").upper())
    action = p.add_argument(q.flag, type=kind, help=flag_help(name, extra, fmu).replace("%", "%%"), **kwargs)
    checked_as(p, name, action.dest, q.flag, fmu)
    return action


def checked_as(p, name: str, dest: str, flag: str, fmu: bool = False) -> None:
    """Register the option `flag` (attribute `dest`) of the (sub)parser `p` as holding the schema
    quantity `name`: `check_options` checks it against the schema's range (`fmu`: the FMU's)."""
    p.set_defaults(checked_options=(*(p.get_default("checked_options") or ()), (name, dest, flag, fmu)))


def check_options(args) -> None:
    """The one mapping of schema ranges to options, for every subcommand: exit 2 naming the option (the
    flag), its value and the allowed range when a value given is outside its range."""
    for name, dest, flag, fmu in getattr(args, "checked_options", ()):
        value = getattr(args, dest, None)
        if name == "v_max":
            value = speed_limit_from(value)
        if value is None:
            continue
        try:
            check(name, value, fmu=fmu)
        except ValueError:
            q = QUANTITIES[name]
            raise out_of_range(flag, value,
                               f"{q.range_text(fmu)} ({name.replace('_', ' ')})") from None


def option_warnings(args) -> list[str]:
    """The plausibility warnings (cranebrake/plausibility.py) of the subcommand's options, each naming
    the flag: the JSON's `warnings` list, printed on stderr by `print_warnings`."""
    values, labels = {}, {}
    for name, dest, flag, _ in getattr(args, "checked_options", ()):
        value = getattr(args, dest, None)
        values[name] = speed_limit_from(value) if name == "v_max" else value
        labels[name] = flag
    return plausibility_warnings(values, labels)


def print_warnings(prog: str, warnings: list[str]) -> None:
    """Each warning on stderr as `prog: warning: ...` (text and --json mode alike)."""
    for line in warnings:
        print(f"{prog}: warning: {line}", file=sys.stderr)


def _rig_args(p, with_vmax=True):
    add_flag(p, "length", required=True)
    add_flag(p, "speed", required=True)
    add_flag(p, "a_max", required=True)
    add_flag(p, "gravity", default=QUANTITIES["gravity"].default)
    if with_vmax:
        add_flag(p, "v_max", default=None)
        add_flag(p, "rear_limit", default=None, metavar="R")


def build_parser() -> Parser:
    parser = Parser(prog="cranebrake", description="Shaped-input emergency braking for overhead cranes "
                    "(Al-Fadhli, Alghanim, Khorshid 2025). SI units; x forward in the direction of travel.")
    parser.add_argument("--version", action="version", version=f"cranebrake {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)

    p = sub.add_parser("plan", help="plan an emergency stop and verify its limits",
                       description="Braking stage (eq. 11) then the shortest feasible shaping stage.")
    _rig_args(p)
    add_flag(p, "family", "; time-optimal ignores --inputs", choices=list(FAMILY_NAMES), default="steps")
    add_flag(p, "inputs", default=QUANTITIES["inputs"].default)
    add_flag(p, "shaping_time", default=None, extra=" (default: the shortest feasible)")
    add_flag(p, "max_shaping_time", default=None, extra=f" (default {QUANTITIES['max_shaping_time'].default})")
    add_flag(p, "cycle_time", default=None)
    add_flag(p, "robust", default=QUANTITIES["robust"].default, metavar="E")
    add_flag(p, "angle", default=QUANTITIES["angle"].default)
    add_flag(p, "rate", default=QUANTITIES["rate"].default)
    p.add_argument("--plot", metavar="FILE.png", help="write acceleration, velocity, swing and position plots")
    p.add_argument("--csv", metavar="FILE", help="write the stop for a PLC or drive: time, acceleration, velocity, "
                   "position, theta, dtheta, payload_position (SI, from the e-stop); with --cycle-time one row "
                   "per cycle, the acceleration held over it, else a 1 ms sampling")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(run=cmd_plan)

    c = sub.add_parser("compare", help="compare the proposed stops with TORB, ZV, ZVD, EI, time-optimal ZV",
                       description="One row per method: stop time, payload excursion, residual swing, peak |u''|.")
    _rig_args(c)
    c.add_argument("--plot", metavar="FILE.png", help="write the Fig. 7 comparison")
    c.add_argument("--json", action="store_true", help='print {"rows": [...], "warnings": [...]} on stdout')
    c.set_defaults(run=cmd_compare)

    s = sub.add_parser("singular-times", help="shaping durations where the N = 3 conditions are singular",
                       description="Roots of eq. 17 (steps) or eq. 25 (poly), T being the shaping duration.")
    add_flag(s, "length", required=True)
    add_flag(s, "gravity", default=QUANTITIES["gravity"].default)
    add_flag(s, "family", choices=["steps", "poly"], default="steps")
    s.add_argument("--inputs", type=int, choices=[3], default=3, help="N, must be 3 (a square system)")
    s.add_argument("--max-time", type=float, required=True,
                   help=f"largest shaping duration [s], at most {MAX_SEARCH_PERIODS} swing periods")
    s.add_argument("--json", action="store_true", help='print {"singular_times": [...]}')
    s.set_defaults(run=cmd_singular)
    for add_commands in command_plugins():
        add_commands(sub, _rig_args)
    return parser


COMMANDS_GROUP = "cranebrake.commands"


def command_plugins():
    """The functions ``(subparsers, rig_args)`` that add other packages' commands (the FMI layer's cosim
    and sweep): the entry points of group ``cranebrake.commands``, by name; one whose package cannot
    be imported (its extras not installed) is skipped. The library names none of them."""
    from importlib.metadata import entry_points

    plugins = []
    for point in sorted(entry_points(group=COMMANDS_GROUP), key=lambda p: p.name):
        try:
            plugins.append(point.load())
        except ImportError:
            continue
    return plugins


def _check_plan_ranges(args, rig: Rig) -> None:
    """Shaping times longer than a plan may search: exit 2 naming them (instead of an infeasibility report)."""
    longest = MAX_SEARCH_PERIODS * rig.period
    for option, value in (("--shaping-time", args.shaping_time), ("--max-shaping-time", args.max_shaping_time)):
        if value is not None and not 0.0 < value <= longest:
            raise out_of_range(option, value, f"0 < T ≤ {MAX_SEARCH_PERIODS} swing periods = {longest:.6g} s "
                                              f"at L = {rig.length:g} m (default {DEFAULT_MAX_PERIODS} periods)")


def stop_request(args) -> StopRequest:
    """The StopRequest of the parsed flags: each field from its quantity's option (the argparse attribute
    of the same name), where the command has one, else the request's default; v_max 0 = no limit."""
    from .request import FIELDS, StopRequest

    values = {name: getattr(args, name) for name in FIELDS if hasattr(args, name)}
    if "v_max" in values:
        values["v_max"] = speed_limit_from(values["v_max"])
    return StopRequest(**values)


def cmd_plan(args) -> int:
    from .plan import Planner

    _check_plan_ranges(args, Rig(args.length, args.a_max, args.gravity))
    warnings = option_warnings(args)
    print_warnings("cranebrake plan", warnings)
    request = stop_request(args)
    with Progress("cranebrake plan") as progress:
        plan = Planner().calculate(request, progress)
    out = {**plan.summary(), "warnings": warnings}
    if args.plot:
        from .plots import plot_plan
        plot_plan(plan, args.plot)
    csv_note = None
    if args.csv:
        from .export import write_plan_csv
        if plan.feasible:
            rows = write_plan_csv(plan, args.csv, args.cycle_time)
            csv_note = f"  csv written to {args.csv} ({rows} rows)"
        else:
            print(f"cranebrake plan: no feasible stop, {args.csv} not written", file=sys.stderr)
    if args.json:
        emit_json(out)
    else:
        print(_plan_text(out, args.plot) + ("\n" + csv_note if csv_note else ""))
    return 0 if plan.feasible else 1


def _plan_text(o: dict, plot: str | None) -> str:
    lines = [f"{o['name']}: {'feasible' if o['feasible'] else 'INFEASIBLE'}",
             f"  braking stage   α = {o['alpha']:.6f} rad, t_d = {o['braking_time']:.6f} s",
             f"  safety limit    X = {o['safety_limit']:.6f} m (payload's farthest point)"]
    if o["feasible"]:
        lines += [f"  shaping time    T = {o['shaping_time']:.6f} s, total {o['stop_time']:.6f} s",
                  f"  payload max     {o['payload_max_excursion']:.6f} m   trolley max {o['trolley_max_position']:.6f} m"
                  f"   trolley final {o['trolley_final_position']:.6f} m",
                  f"  residual swing  {o['residual_swing_amplitude']:.3e} rad   peak |u''| {o['peak_acceleration']:.6f} m/s²",
                  "  reversal        " + reversal_text(o["peak_reverse_speed"], o["trolley_min_position"],
                                                       o["payload_min_position"], o["trolley_final_position"]),
                  "  inputs          " + ", ".join(f"{x:.6g}" for x in o["inputs"])]
        if o["reverses_faster_than_travel"]:
            lines.append("  warning         " + fast_reversal_text(o["peak_reverse_speed"]))
    else:
        lines.append(f"  reason: {o['reason']}")
    if plot:
        lines.append(f"  plot written to {plot}")
    return "\n".join(lines)


def _behind(position: float) -> str:
    return f"{-position:.2f} m behind" if position < 0 else f"{position:.2f} m ahead of"


def reversal_text(peak_reverse_speed: float, trolley_min: float, payload_min: float,
                  trolley_final: float | None = None) -> str:
    """One line on how the stop reverses, e.g. 'trolley reverses to 0.48 m/s, ends 0.49 m behind the
    e-stop point; payload rearmost 0.49 m behind the e-stop point' (relative to the trolley at the e-stop)."""
    if peak_reverse_speed <= 1e-9 and trolley_min >= -1e-9:
        text = "trolley never reverses"
    else:
        end = trolley_min if trolley_final is None else trolley_final
        text = f"trolley reverses to {peak_reverse_speed:.2f} m/s, ends {_behind(end)} the e-stop point"
        if trolley_final is not None and trolley_min < trolley_final - 5e-3:
            text += f" (rearmost {_behind(trolley_min)} it)"
    if payload_min >= -1e-9:
        return text + "; payload never behind the e-stop point"
    return text + f"; payload rearmost {_behind(payload_min)} the e-stop point"


def fast_reversal_text(peak_reverse_speed: float, speed: float | None = None) -> str:
    """The warning of a stop whose trolley reverses faster than its speed at the e-stop (`speed`, m/s)."""
    than = "its speed at the e-stop" if speed is None else f"its {abs(speed):.2f} m/s at the e-stop"
    return f"the trolley reverses at {peak_reverse_speed:.2f} m/s, faster than {than}"


COMPARED = [("steps", 3, 0.0), ("steps", 4, 0.0), ("steps", 5, 0.0), ("poly", 4, 0.0), ("poly", 5, 0.0)]
COMPARED_BEYOND = [("time-optimal", 0, 0.0), ("steps", 10, 0.1)]  # the physical limit, and a robust stop


def compare_plans(rig: Rig, state: EStopState, progress=None):
    """The proposed plans of the comparison and the baselines, in the contract's order, then the
    time-optimal stop (the physical limit) and a robust one (±10 % cable length)."""
    from .baselines import all_baselines
    from .plan import Planner
    from .request import StopRequest

    planner, request = Planner(), StopRequest.of(rig, state)

    def planned(rows):
        return [planner.calculate(replace(request, family=family, inputs=max(n, 3), robust=e), progress)
                for family, n, e in rows]

    return planned(COMPARED) + all_baselines(rig, state) + planned(COMPARED_BEYOND)


def compare_row(plan) -> dict:
    """One row of `compare`: a method that never brings the crane to rest has at_rest false and no stop_time."""
    ok = plan.feasible
    val = (lambda v: float(v)) if ok else (lambda v: None)
    at_rest = bool(ok and plan.at_rest)
    return {"name": plan.name, "feasible": ok, "reason": plan.reason or None, "at_rest": at_rest if ok else None,
            "stop_time": val(plan.duration) if at_rest else None, "payload_max_excursion": val(plan.payload_max_excursion),
            "residual_swing_amplitude": val(plan.residual_swing_amplitude),
            "peak_acceleration": val(plan.peak_acceleration), "safety_limit": plan.safety_limit,
            "peak_reverse_speed": val(plan.peak_reverse_speed), "trolley_min_position": val(plan.trolley_min_position),
            "payload_min_position": val(plan.payload_min_position),
            "reverses_faster_than_travel": plan.reverses_faster_than_travel if ok else None}


def cmd_compare(args) -> int:
    warnings = option_warnings(args)
    print_warnings("cranebrake compare", warnings)
    request = stop_request(args)
    with Progress("cranebrake compare") as progress:
        plans = compare_plans(request.rig, request.state, progress)
    rows = [compare_row(p) for p in plans]
    limit = next((r["stop_time"] for r in rows if r["name"] == "time-optimal"), None)
    for r in rows:  # how much slower than the physical limit (time-optimal stop within X)
        r["slower_than_limit"] = (r["stop_time"] / limit - 1.0) if limit and r["stop_time"] is not None else None
    if args.plot:
        from .plots import plot_compare
        plot_compare([p for p in plans if p.feasible], args.plot)
    if args.json:
        emit_json({"rows": rows, "warnings": warnings})
    else:
        print(f"{'method':30s} {'stop [s]':>9s} {'excursion [m]':>14s} {'residual [rad]':>15s} {'peak [m/s²]':>12s}"
              f" {'reverse [m/s]':>14s} {'rear [m]':>9s}")
        for r in rows:
            if r["feasible"]:
                stop = f"{r['stop_time']:9.4f}" if r["at_rest"] else f"{'no rest':>9s}"
                print(f"{r['name']:30s} {stop} {r['payload_max_excursion']:14.6f} "
                      f"{r['residual_swing_amplitude']:15.3e} {r['peak_acceleration']:12.4f} "
                      f"{r['peak_reverse_speed']:14.4f} {max(0.0, -min(r['trolley_min_position'], r['payload_min_position'])) + 0.0:9.4f}")
            else:
                print(f"{r['name']:30s} infeasible: {r['reason']}")
        for r in rows:
            if r["reverses_faster_than_travel"]:
                print(f"warning: {r['name']}: " + fast_reversal_text(r["peak_reverse_speed"], args.speed))
        print(compare_footer(rows, args.plot))
    return 0


def compare_footer(rows: list[dict], plot: str | None) -> str:
    """The lines under the compare table: the safety limit X (the same braking stage for every planned
    stop) and where the plot went."""
    limit = next((r["safety_limit"] for r in rows if r["safety_limit"] is not None), None)
    lines = [f"safety limit X = {limit:.6f} m (payload's farthest point)" if limit is not None
             else "safety limit X: none (no braking stage)"]
    if plot:
        lines.append(f"plot written to {plot}")
    return "\n".join(lines)


def cmd_singular(args) -> int:
    from .singular import singular_times

    rig = Rig(args.length, 1.0, args.gravity)
    if not 0.0 < args.max_time <= MAX_SEARCH_PERIODS * rig.period:
        raise out_of_range("--max-time", args.max_time, f"0 < T ≤ {MAX_SEARCH_PERIODS} swing periods = "
                                                        f"{MAX_SEARCH_PERIODS * rig.period:.6g} s at L = {rig.length:g} m")
    times = singular_times(Rig(args.length, 1.0, args.gravity), args.family, args.max_time, args.inputs)
    if args.json:
        emit_json({"singular_times": times})
    else:
        print("singular shaping times [s]: " + ", ".join(f"{t:.4f}" for t in times))
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:   # a bare `cranebrake`: the help
            parser.print_help()
            return 0
        check_options(args)
        return args.run(args)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"cranebrake: invalid argument: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

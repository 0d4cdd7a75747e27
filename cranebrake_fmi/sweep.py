"""`cranebrake sweep CONFIG.toml`: run many co-simulated e-stops in parallel on Dask, one row each.

The config (TOML, read with tomllib):

    [scenario]            # fixed values for every scenario
    a_max = 0.9
    sim_end = 8.0
    [sweep]               # lists; their cartesian product is run
    length = [0.3, 0.5, 1.0]
    speed = [0.2, 0.4]
    family = ["steps", "poly"]

Keys are the quantities' names (docs/reference.md), the `Scenario` fields and the table's columns:
length, gravity, a_max, v_max, rear_limit, speed, family, inputs, robust, estop_time, step, sim_end,
nonlinear; anything else is a ValueError naming it and the known names close to it (sweep_config.py).
``sim_end`` is the end of the simulation; ``stop_time`` is the metric (e-stop to rest), as in every output.

Execution (sweep_run.py): a Dask ``LocalCluster`` of single-threaded worker processes or an existing
scheduler (``--scheduler tcp://HOST:PORT``); ``--workers 0`` runs in this process. Ctrl-C cancels what is
still queued and writes the rows that finished. Exit status: 0 all rows ok, 1 some error rows, 2 invalid config/arguments, 3 the sweep could not
run (FMUs missing and not buildable, scheduler unreachable), 130 interrupted.

Rows, columns, the table and the summary: sweep_table.py.

The config is validated whole before anything runs (no FMU build, no cluster): every key, every fixed
value and every value of every list gets the check a `Scenario` gives that field, and every combination
the checks between fields (sim_end > estop_time, the number of steps). A bad one is exit 2 naming the key
as written and the value; no table or plot is written. A scenario that fails when it runs — a failed
co-simulation, a default horizon of too many steps, a worker that died — is an error row; the sweep goes
on. The summary counts each status; the exit status counts only errors.

``--library-only`` plans each scenario with `cranebrake.Planner` (cycle_time = step, cruise
state at the e-stop) instead of co-simulating: same columns, metrics from the plan, engine "library".

This module imports only the standard library at import time (the CLI loads it for every command);
dask, tqdm, pyarrow, matplotlib and the FMI master are imported when a sweep runs.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cranebrake.output import emit_json

from .sweep_config import expand, load_config, parse_config, scenario_warnings  # noqa: F401 (the sweep API)
from .sweep_run import DEFAULT_BUILD_DIR, library_metrics, run_scenario, run_sweep  # noqa: F401
from .sweep_table import (FALLBACK, NO_SHAPED_STOP, OK, columns, read_table, summary_text,  # noqa: F401
                          write_table)


def add_sweep_command(sub) -> argparse.ArgumentParser:
    """Register `sweep` on the `cranebrake` subparsers object."""
    p = sub.add_parser(
        "sweep", help="run a TOML-defined sweep of co-simulated e-stops in parallel (Dask)",
        description="Cartesian product of the [sweep] lists over the [scenario] values, one co-simulation "
                    "(planner + plant FMUs, FMPy) per scenario on a Dask cluster; one table row per scenario. "
                    "Exit status: 0 every scenario ok, 1 some scenarios are error rows, 2 invalid config or "
                    "arguments, 3 the sweep could not run (FMUs missing and not buildable, no scheduler), "
                    "130 interrupted (the finished rows are still written).")
    p.add_argument("config", metavar="CONFIG.toml", help="sweep definition ([scenario] fixed values, [sweep] lists)")
    p.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes (default: CPU count; 0 = run in this process, no Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="use an existing Dask scheduler instead of a local cluster")
    p.add_argument("--out", metavar="FILE.csv|FILE.parquet", default=None, help="write the table (by extension)")
    p.add_argument("--plot", metavar="DIR", default=None, help="write the sweep figures into DIR")
    p.add_argument("--library-only", action="store_true",
                   help="plan with the cranebrake library only (no FMU): same columns, much faster")
    p.add_argument("--build-dir", default=DEFAULT_BUILD_DIR, help="folder holding the FMUs (default build)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object (summary and rows) on stdout")
    p.set_defaults(run=cmd_sweep)
    return p


def cmd_sweep(args) -> int:
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    if args.scheduler and args.workers:
        raise ValueError("--workers and --scheduler exclude each other")
    if args.out and Path(args.out).suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise ValueError(f"--out {args.out}: the extension must be .csv or .parquet")
    fixed, axes = load_config(args.config)
    scenarios = expand(fixed, axes)
    warnings = scenario_warnings(scenarios)
    from cranebrake.cli import print_warnings
    print_warnings("cranebrake sweep", warnings)
    try:
        if not args.library_only:
            from .engines import ensure_built
            ensure_built(args.build_dir)  # like `cosim`: build the FMUs when the folder lacks them
        result = run_sweep(scenarios, workers=args.workers, scheduler=args.scheduler, build_dir=args.build_dir,
                           library_only=args.library_only, progress=not args.no_progress)
    except (RuntimeError, FileNotFoundError, OSError) as exc:  # CosimError is a RuntimeError
        print(f"cranebrake sweep: {exc}", file=sys.stderr)
        return 3
    out = write_table(result.rows, args.out) if args.out else None
    plots = []
    if args.plot and result.rows:
        from .sweep_plots import plot_sweep
        plots = plot_sweep(result.rows, args.plot, swept=list(axes))
    if result.interrupted:
        print(f"cranebrake sweep: interrupted: {len(result.rows)} of {result.total} scenarios finished"
              + (f" and written to {out}" if out else ""), file=sys.stderr)
    counts = result.counts()
    summary = {"scenarios": result.total, "finished": len(result.rows), "ok": counts[OK],
               "fallback": counts[FALLBACK], "no_shaped_stop": counts[NO_SHAPED_STOP], "errors": result.errors,
               "status_counts": counts, "interrupted": result.interrupted, "workers": result.workers,
               "library_only": bool(args.library_only), "wall_time_s": result.wall_time_s,
               "out": str(out) if out else None, "plots": [str(p) for p in plots], "warnings": warnings}
    if args.json:
        summary["rows"] = result.rows
        emit_json(summary)
    else:
        print(summary_text(summary, result.rows, show_rows=out is None))
    if result.interrupted:
        return 130
    return 1 if result.errors else 0


def main(argv=None) -> int:
    """Stand-alone entry point (`python -m cranebrake_fmi.sweep`), same as `cranebrake sweep`."""
    parser = argparse.ArgumentParser(prog="cranebrake")
    sub = parser.add_subparsers(dest="command", required=True)
    add_sweep_command(sub)
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.run(args)
    except ValueError as exc:
        print(f"cranebrake: invalid argument: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

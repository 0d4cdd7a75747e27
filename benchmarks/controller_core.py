#!/usr/bin/env python3
"""Per-call wall time of the e-stop controller: cranebrake.controller.EStopController (the C core's
cb_controller through ctypes) against the frozen Python controller (tests/oracle/controller.py), in the same
run, as the planner FMU calls it: one `command(t, m)` and one `step(t, h, m)` per communication step.

The measurement stream is recorded once, closed loop with the exact linear plant (default rig, L 0.5 m, v0
0.27 m/s, steps-4, e-stop at 0.2 s; the two controllers command the same bit for bit, so one stream serves
both), then replayed open loop into fresh controllers; the plan is made before the timed part (the latching
call is not timed: it is the planner's cost). Phases: drive (a_ref passed through), braking replayed on a
1 ms grid, braking with variable steps (tracking the plan's speed, 0.5-5 ms). For each phase each
implementation runs --repeats times, the two alternating; its time per call pair is the median. The JSON holds
both, their ratio (oracle / C: the speed-up), the load averages before and after and the git commit. "native":
the same calls from C (benchmarks/controller_native.c, built with the core's flags; no Python, the plan the
provider returns is the recorded one, the commands checked bit for bit): what a native planner FMU pays.

  .venv/bin/python benchmarks/controller_core.py [--repeats 7] [--out benchmarks/results/controller_core.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers import CORE, CORE_FLAGS  # noqa: E402
from oracle import controller as oracle  # noqa: E402

from cranebrake import controller as core  # noqa: E402
from cranebrake.plant import CranePlantModel  # noqa: E402
from cranebrake.rig import Rig  # noqa: E402

RIG = Rig(0.5, 0.9)


def stream(steps, estop_at=0.2):
    """[(t, h, Measurement, command)] of one closed-loop run (the core controller commanding the linear plant),
    and the plan that ran."""
    ctl = core.EStopController(RIG, log=lambda *_: None)
    plant = CranePlantModel(L=RIG.length, g=RIG.gravity, x0=0.0, v0=0.27, nonlinear=False, damping=0.0)
    out, t = [], 0.0
    for h in steps:
        o = plant.outputs()
        m = core.Measurement(t >= estop_at - 1e-12, 0.0, o["v_trolley"], o["theta"], o["dtheta"])
        a = ctl.command(t, m)
        ctl.step(t, h, m)
        plant.step(a, h)
        out.append((t, h, m, a))
        t += h
    return out, ctl.plan


def timed(module, calls, start, stop):
    """Seconds per command + step pair over calls[start:stop], after calls[:start] untimed."""
    ctl = module.EStopController(RIG, log=lambda *_: None)
    command, step = ctl.command, ctl.step
    for t, h, m, _ in calls[:start]:
        command(t, m)
        step(t, h, m)
    t0 = time.perf_counter()
    for t, h, m, _ in calls[start:stop]:
        command(t, m)
        step(t, h, m)
    return (time.perf_counter() - t0) / (stop - start)


def native(calls, plan, phases, repeats, folder: Path) -> list[float]:
    """Seconds per call pair of each (start, stop) phase from benchmarks/controller_native.c."""
    exe = folder / "controller_native"
    subprocess.run(["gcc", *CORE_FLAGS, f"-I{CORE}", "-o", str(exe), str(ROOT / "benchmarks" / "controller_native.c"),
                    *map(str, sorted(CORE.glob("*.c"))), "-lm"], check=True)
    r = plan.response
    lines = [f"{RIG.length!r} {RIG.a_max!r} {RIG.gravity!r}",
             f"{plan.direction} {len(r.coefficients)} {r.coefficients.shape[1]} {plan.cycle_time or 0.0!r} "
             f"{int(plan.stage is not None)} {plan.safety_limit or 0.0!r}",
             " ".join(repr(float(b)) for b in r.breaks), " ".join(repr(float(c)) for c in r.coefficients.ravel()),
             str(len(calls))]
    lines += [f"{t!r} {h!r} {int(m.e_stop)} {m.a_ref!r} {m.v_trolley!r} {m.theta!r} {m.dtheta!r} {a!r}"
              for t, h, m, a in calls]
    lines += [str(len(phases))] + [f"{start} {stop}" for start, stop in phases]
    proc = subprocess.run([str(exe), str(repeats)], input="\n".join(lines) + "\n", capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"controller_native exit {proc.returncode} (1: a command differs): {proc.stderr}")
    return [float(x) for x in proc.stdout.split()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "controller_core.json")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    fixed, fixed_plan = stream([1e-3] * 2000)
    rng = np.random.default_rng(3)
    variable, variable_plan = stream([float(h) for h in rng.uniform(5e-4, 5e-3, 800)])
    first = next(k for k, (t, _, m, _) in enumerate(fixed) if m.e_stop)
    first_v = next(k for k, (t, _, m, _) in enumerate(variable) if m.e_stop)
    phases = {  # name: (calls, untimed prefix, end)
        "drive": (fixed, 0, first),
        "braking, 1 ms grid (replay)": (fixed, first + 1, len(fixed)),
        "braking, variable steps (tracking)": (variable, first_v + 1, len(variable)),
    }
    with tempfile.TemporaryDirectory() as folder:
        natives = native(fixed, fixed_plan, [(0, first), (first + 1, len(fixed))], args.repeats, Path(folder))
        natives += native(variable, variable_plan, [(first_v + 1, len(variable))], args.repeats, Path(folder))
    cases = {}
    for (name, (calls, start, stop)), c_native in zip(phases.items(), natives):
        runs = {"c": [], "oracle": []}
        for _ in range(args.repeats):
            for key, module in (("c", core), ("oracle", oracle)):
                runs[key].append(timed(module, calls, start, stop))
        c, o = float(np.median(runs["c"])), float(np.median(runs["oracle"]))
        cases[name] = {"calls": stop - start, "c_s_per_call_pair": c, "oracle_s_per_call_pair": o, "speedup": o / c,
                       "native_s_per_call_pair": c_native}
    result = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(),
              "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": load_before, "load_after": os.getloadavg(), "repeats": args.repeats, "cases": cases}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for name, item in cases.items():
        print(f"{name:36s} C {item['c_s_per_call_pair'] * 1e6:8.2f} µs  oracle "
              f"{item['oracle_s_per_call_pair'] * 1e6:8.2f} µs  speed-up {item['speedup']:6.2f}x  native "
              f"{item['native_s_per_call_pair'] * 1e9:7.0f} ns")
    print(f"load {load_before[0]:.2f} -> {result['load_after'][0]:.2f}")


if __name__ == "__main__":
    main()

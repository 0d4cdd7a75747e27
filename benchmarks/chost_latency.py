#!/usr/bin/env python3
"""The planner + plant FMUs in a plain-C host (tests/chost) in a real-time-paced 1 ms loop: the wall
time of every communication point, measured from C.

The C host (no Python in the host process: the FMUs start their own interpreter) runs each e-stop in
its own process with a stripped environment, `--realtime 1` (each point starts at its wall-clock
tick, 1 ms apart) and `--timing FILE` (per point: the wall time of the planner's calls — set inputs,
get a_cmd and braking, doStep — and of all the point's FMI calls, both FMUs). Rigs are random
(seeded; L ~ U[0.2, 2] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise), the default rig
(L 0.5, v 0.27, a 0.9) first; the e-stop comes at ESTOP_AT and the run lasts until the predicted
rest plus 0.1 s. Per family: every point (cruise, e-stop, stop), the e-stop point over the rigs, and
the points of the stop after it: p50/p99/max of the planner's calls and of the whole point, points
above 1 ms, missed deadlines (a point ending after the next tick). Then the same e-stops with
CRANEBRAKE_PLAN_IN_BACKGROUND=0 (the plan made in the e-stop step, as C hosts got before): the
e-stop point only. And a third run per rig that ends 20 ms after the e-stop: how long fmi2Terminate +
fmi2FreeInstance take when they cancel a plan in the making and wait for the worker to let go.

  .venv/bin/python benchmarks/chost_latency.py [--rigs 8] [--out benchmarks/results/chost_latency.json]

Speed is not asserted anywhere.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from fmu_build import build_fmus, percentile, run_record

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
STEP = 1e-3
ESTOP_AT = 0.2
FAMILIES = {"steps-3": (1, 3), "steps-4": (1, 4), "poly-4": (2, 4), "poly-5": (2, 5), "time-optimal": (3, 3)}
NAMES = {1: "steps", 2: "poly", 3: "time-optimal"}
RANGES = {"length": (0.2, 2.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}
DEFAULT_RIG = (0.5, 0.27, 0.9)
EXIT_AFTER = 0.02  # s after the e-stop: the host terminates and frees, the plan still in the making
MAX_STOP = 15.0   # s: runs are cut here (a plan whose fallback chain ends in full deceleration is shorter)


def build_chost(dest: Path) -> tuple[Path, Path, Path]:
    """(chost executable, CranePlant folder, CraneBrakePlanner folder) in `dest`."""
    fmus = build_fmus(dest / "fmus", "--no-cross-check")
    dirs = []
    for model in ("CranePlant", "CraneBrakePlanner"):
        with zipfile.ZipFile(fmus / f"{model}.fmu") as z:
            z.extractall(dest / model)
        dirs.append(dest / model)
    subprocess.run(["make", "-s", "-C", str(ROOT / "tests" / "chost"), "chost", f"PYTHON={sys.executable}"],
                   check=True)
    return ROOT / "tests" / "chost" / "chost", dirs[0], dirs[1]


def stop_duration(shaper: int, n: int, rig: tuple) -> float:
    """Predicted e-stop to rest on the 1 ms grid (the requested family; MAX_STOP if it is infeasible)."""
    from cranebrake.plan import plan_stop
    from cranebrake.rig import EStopState, Rig
    length, speed, a_max = rig
    plan = plan_stop(Rig(length, a_max), EStopState(speed), NAMES[shaper], n, cycle_time=STEP)
    return min(plan.duration, MAX_STOP) if plan.feasible else MAX_STOP


def run_once(chost, plant, planner, shaper, n, rig, t_stop, timing: Path, background: bool) -> dict:
    length, speed, a_max = rig
    env = {"PATH": "/usr/bin:/bin", "CRANEBRAKE_FMU_PYTHON": sys.executable}
    if not background:
        env["CRANEBRAKE_PLAN_IN_BACKGROUND"] = "0"
    cmd = [str(chost), "--realtime", "1", "--timing", str(timing), "--t-estop", str(ESTOP_AT), "--t-stop",
           f"{t_stop:.3f}", "--shaper", str(shaper), "--inputs", str(n), "--length", repr(length), "--speed",
           repr(speed), "--a-max", repr(a_max), str(plant), str(planner)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    if proc.returncode:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    summary = dict(line[2:].split("=") for line in proc.stdout.splitlines() if line.startswith("# "))
    data = np.loadtxt(timing, delimiter=",", skiprows=1)
    return {"t": data[:, 1], "planner": data[:, 2], "point": data[:, 3],
            "missed": int(summary["missed_deadlines"]), "estop_index": int(round(ESTOP_AT / STEP)),
            "terminate_free": float(summary["terminate_free_s"])}


def stats(x) -> dict:
    x = np.asarray(x)
    return {"p50_s": percentile(x, 50), "p99_s": percentile(x, 99), "max_s": float(x.max()) if len(x) else None,
            "above_1ms": int(np.sum(x > 1e-3)), "count": int(len(x))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rigs", type=int, default=8, help="rigs per family, the default rig included (default 8)")
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "chost_latency.json")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    random_rigs = np.column_stack([rng.uniform(*RANGES[k], max(args.rigs - 1, 0)) for k in ("length", "speed", "a_max")])
    rigs = [DEFAULT_RIG] + [tuple(float(v) for v in r) for r in random_rigs]
    load_before = list(os.getloadavg())
    started = _dt.datetime.now(_dt.timezone.utc)
    families = {}
    with tempfile.TemporaryDirectory() as tmp:
        chost, plant, planner = build_chost(Path(tmp))
        timing = Path(tmp) / "timing.csv"
        for name, (shaper, n) in FAMILIES.items():
            every, every_planner, estop, estop_planner, during, during_planner, sync_estop = [], [], [], [], [], [], []
            end_mid_plan = []
            missed = points = 0
            for rig in rigs:
                t_stop = ESTOP_AT + stop_duration(shaper, n, rig) + 0.1
                r = run_once(chost, plant, planner, shaper, n, rig, t_stop, timing, background=True)
                k = r["estop_index"]
                every += list(r["point"]); every_planner += list(r["planner"])
                estop.append(r["point"][k]); estop_planner.append(r["planner"][k])
                during += list(r["point"][k + 1:]); during_planner += list(r["planner"][k + 1:])
                missed += r["missed"]; points += len(r["point"])
                s = run_once(chost, plant, planner, shaper, n, rig, ESTOP_AT + 0.01, timing, background=False)
                sync_estop.append(s["point"][s["estop_index"]])
                quit = run_once(chost, plant, planner, shaper, n, rig, ESTOP_AT + EXIT_AFTER, timing, background=True)
                end_mid_plan.append(quit["terminate_free"])
                print(f"{name:12s} L {rig[0]:.3f} v {rig[1]:.3f} a {rig[2]:.3f}: e-stop point "
                      f"{r['point'][k] * 1e3:.3f} ms (synchronous {sync_estop[-1] * 1e3:.1f} ms), worst point "
                      f"{r['point'].max() * 1e3:.3f} ms, missed {r['missed']}", file=sys.stderr, flush=True)
            families[name] = {
                "rigs": len(rigs), "points": points, "missed_deadlines": missed,
                "every_point": stats(every), "every_point_planner_calls": stats(every_planner),
                "estop_point": stats(estop), "estop_point_planner_calls": stats(estop_planner),
                "stop_points": stats(during), "stop_points_planner_calls": stats(during_planner),
                "estop_point_synchronous": stats(sync_estop),
                "terminate_free_mid_plan": stats(end_mid_plan),
            }
    doc = {
        "families": families,
        "host": "tests/chost/chost.c (plain C, FMI 2.0 via dlopen; env -i PATH=/usr/bin:/bin "
                "CRANEBRAKE_FMU_PYTHON=<this python>), plant-first Gauss-Seidel, --realtime 1",
        "measured": "wall time (CLOCK_MONOTONIC, from C) per communication point: point_* = every FMI call "
                    "of the point (both FMUs), *_planner_calls = the planner's (set inputs, get a_cmd and "
                    "braking, doStep); every_point = cruise + e-stop + stop; estop_point = the point where "
                    "e_stop turns true, one per rig; stop_points = after it until rest + 0.1 s; "
                    "estop_point_synchronous = the e-stop point with CRANEBRAKE_PLAN_IN_BACKGROUND=0; "
                    "terminate_free_mid_plan = fmi2Terminate + fmi2FreeInstance of both FMUs when the host "
                    "ends EXIT_AFTER s after the e-stop (the cancelled plan is waited for)",
        "step_size_s": STEP, "estop_at_s": ESTOP_AT, "rigs": rigs, "seed": args.seed, "rig_ranges": RANGES,
        **run_record(started, load_before),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    ms = lambda v: f"{v * 1e3:7.3f}"  # noqa: E731
    for name, f in families.items():
        e, a, d, s = f["estop_point"], f["every_point"], f["stop_points"], f["estop_point_synchronous"]
        print(f"{name:12s} every point p50 {ms(a['p50_s'])} p99 {ms(a['p99_s'])} max {ms(a['max_s'])} ms | e-stop "
              f"point p50 {ms(e['p50_s'])} max {ms(e['max_s'])} ms (synchronous p50 {ms(s['p50_s'])} max "
              f"{ms(s['max_s'])}) | stop p99 {ms(d['p99_s'])} max {ms(d['max_s'])} ms | > 1 ms "
              f"{a['above_1ms']} of {a['count']} | missed {f['missed_deadlines']} | terminate+free mid-plan max "
              f"{ms(f['terminate_free_mid_plan']['max_s'])} ms")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

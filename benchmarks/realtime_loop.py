#!/usr/bin/env python3
"""The planner + plant FMUs in a real-time-paced 1 ms loop: missed deadlines over many e-stops.

A real-time host's view. Our master (`CosimSession.run` with `pace=True`: the one master loop,
plant-first Gauss-Seidel) starts every communication point at its wall-clock tick (it sleeps to the
tick), runs the point's FMI calls (plant outputs, planner inputs, a_cmd, doStep planner, doStep
plant) and records their wall time and their end measured from the tick. A point misses its
deadline when its calls end after the next tick (1 ms); it overruns when its calls alone take
longer than 1 ms (a miss without an overrun is the host thread waking late from its sleep: the OS,
not the FMUs). Each e-stop is a fresh run on random rigs
(seeded; L ~ U[0.2, 2] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise), the families taking turns,
the e-stop at 0.05 s, each run ending when the planner reports rest. The shaping plan is made on the
planner's background thread while the trolley brakes (issue 11); this measures whether the host's
steps stay within the cycle meanwhile.

  .venv/bin/python benchmarks/realtime_loop.py [--estops 100] [--out benchmarks/results/realtime_loop.json]

Writes per family: e-stops, points, missed deadlines, p50/p99/max of the point's wall time, the
e-stop point's p99/max, and the worst points; and a baseline: the same paced loop for --baseline
seconds with no e-stop (no planning), which shows what the machine alone costs. Speed is not asserted
anywhere.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from fmu_build import build_fmus, percentile, run_record

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
STEP = 1e-3
ESTOP_AT = 0.05
FAMILIES = {"steps-3": ("steps", 3), "steps-4": ("steps", 4), "steps-5": ("steps", 5), "poly-4": ("poly", 4),
            "poly-5": ("poly", 5), "time-optimal": ("time-optimal", 3)}
RANGES = {"length": (0.2, 2.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--estops", type=int, default=100, help="e-stops in all, families taking turns (default 100)")
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--baseline", type=float, default=10.0, help="seconds of paced loop with no e-stop (default 10)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "realtime_loop.json")
    args = ap.parse_args(argv)
    from cranebrake_fmi.cosim import CosimSession, Scenario, predicted_stop_time

    rng = np.random.default_rng(args.seed)
    rigs = np.column_stack([rng.uniform(*RANGES[k], args.estops) for k in ("length", "speed", "a_max")])
    names = list(FAMILIES)
    load_before = list(os.getloadavg())
    started = _dt.datetime.now(_dt.timezone.utc)
    per = {name: {"estops": 0, "points": 0, "missed": 0, "overruns": 0, "durations": [], "wake": [],
                  "estop_points": [], "worst": [], "fallbacks": 0} for name in names}
    with tempfile.TemporaryDirectory() as tmp, CosimSession(build_fmus(Path(tmp), "--no-cross-check")) as session:
        quiet: list = []
        never = Scenario(estop_time=args.baseline + 1.0, sim_end=args.baseline + 2.0)   # after the run's end
        session.run(never, steps=[STEP] * int(args.baseline / STEP), pace=True, step_times=quiet)
        baseline = {"points": len(quiet), "missed_deadlines": int(sum(e > STEP for _, e in quiet)),
                    "overruns": int(sum(d > STEP for d, _ in quiet)),
                    "point_p50_s": percentile([d for d, _ in quiet], 50),
                    "point_p99_s": percentile([d for d, _ in quiet], 99), "point_max_s": max(d for d, _ in quiet),
                    "wake_late_p99_s": percentile([e - d for d, e in quiet], 99)}
        print(f"baseline (no e-stop): {baseline}", file=sys.stderr, flush=True)
        for i, (L, v, a) in enumerate(rigs):
            name = names[i % len(names)]
            family, n = FAMILIES[name]
            scenario = Scenario(length=float(L), speed=float(v), a_max=float(a), family=family, inputs=n,
                                estop_time=ESTOP_AT, step=STEP)
            horizon = ESTOP_AT + 3.0 * predicted_stop_time(scenario) + 1.0   # generous: the run ends at rest
            times: list = []
            result = session.run(scenario, steps=[STEP] * int(horizon / STEP), pace=True, step_times=times,
                                 until_rest=True)
            durations = [d for d, _ in times]
            ends = [e for _, e in times]
            k_e = result.estop_index
            f = per[name]
            f["estops"] += 1
            f["points"] += len(times)
            f["missed"] += int(sum(e > STEP for e in ends))
            f["overruns"] += int(sum(d > STEP for d in durations))
            f["durations"] += durations
            f["wake"] += [e - d for d, e in times]
            f["estop_points"].append(durations[k_e])
            f["fallbacks"] += bool(result.fallback)
            k_worst = int(np.argmax(durations))
            f["worst"].append({"length": float(L), "speed": float(v), "a_max": float(a), "seconds": durations[k_worst],
                               "point": k_worst, "after_estop_s": (k_worst - k_e) * STEP,
                               "end_after_tick_s": ends[k_worst]})
            print(f"{i + 1:3d}/{len(rigs)} {name:12s} L {L:.2f} v {v:.2f} a {a:.2f}: {len(times)} points, "
                  f"missed {sum(e > STEP for e in ends)}, e-stop point {durations[k_e] * 1e3:.3f} ms, worst "
                  f"{max(durations) * 1e3:.3f} ms at +{(k_worst - k_e) * STEP:.3f} s", file=sys.stderr, flush=True)
    families = {}
    for name, f in per.items():
        if not f["estops"]:
            continue
        families[name] = {
            "estops": f["estops"], "points": f["points"], "missed_deadlines": f["missed"],
            "overruns": f["overruns"], "fallbacks": f["fallbacks"],
            "wake_late_p50_s": percentile(f["wake"], 50), "wake_late_p99_s": percentile(f["wake"], 99),
            "point_p50_s": percentile(f["durations"], 50), "point_p99_s": percentile(f["durations"], 99),
            "point_max_s": max(f["durations"]),
            "estop_point_p99_s": percentile(f["estop_points"], 99), "estop_point_max_s": max(f["estop_points"]),
            "worst_points": sorted(f["worst"], key=lambda w: -w["seconds"])[:3],
        }
    doc = {
        "families": families,
        "baseline_no_estop": baseline,
        "missed_deadlines": sum(f["missed_deadlines"] for f in families.values()),
        "overruns": sum(f["overruns"] for f in families.values()),
        "points": sum(f["points"] for f in families.values()),
        "estops": args.estops,
        "step_size_s": STEP,
        "seed": args.seed,
        "rig_ranges": RANGES,
        "measured": "plant-first Gauss-Seidel (our master loop on the FMUs' fmi2 functions), each point "
                    "started at its wall-clock tick; a deadline is missed when the point's calls end after "
                    "the next tick",
        "switch_interval_s": sys.getswitchinterval(),
        **run_record(started, load_before),
        "wall_time_s": (_dt.datetime.now(_dt.timezone.utc) - started).total_seconds(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    for name, f in families.items():
        print(f"{name:12s} {f['estops']:3d} e-stops {f['points']:6d} points: missed {f['missed_deadlines']:4d} "
              f"(overruns {f['overruns']}, woke late p99 {f['wake_late_p99_s'] * 1e3:.3f} ms), "
              f"point p50 {f['point_p50_s'] * 1e3:.3f} ms p99 {f['point_p99_s'] * 1e3:.3f} ms max "
              f"{f['point_max_s'] * 1e3:.3f} ms, e-stop point max {f['estop_point_max_s'] * 1e3:.3f} ms")
    print(f"baseline without e-stops: missed {baseline['missed_deadlines']} (overruns {baseline['overruns']}) of "
          f"{baseline['points']} points, point p99 {baseline['point_p99_s'] * 1e3:.3f} ms")
    print(f"missed deadlines {doc['missed_deadlines']} (overruns {doc['overruns']}) of {doc['points']} points; "
          f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

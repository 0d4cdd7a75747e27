#!/usr/bin/env python3
"""Run the benchmarks and write benchmarks/results/summary.json (`make bench`).

Runs, each in its own process, writing its own JSON under benchmarks/results/:
  plan_latency     benchmarks/plan_latency.py      -> plan_latency.json     (p99 per family)
  cosim_throughput benchmarks/cosim_throughput.py  -> cosim_throughput.json (ratio target ≥ 0.7)
  sweep_scaling    benchmarks/sweep_scaling.py     -> sweep_scaling.json    (speed-up target ≥ 1.8)
  sweep_throughput benchmarks/sweep_throughput.py  -> sweep_throughput.json (10^3 co-simulated e-stops on
                                                      2 workers: scenarios/s, worker RSS, ratio to the bare
                                                      trivial-FMU loop, target ≥ 1.0; sweep_profile.json)
  estop_latency    benchmarks/estop_latency.py     -> estop_latency.json    (the FMU's e-stop point, and
                                                      the worst point during the stop)
  realtime_loop    benchmarks/realtime_loop.py     -> realtime_loop.json    (1 ms loop paced to wall-clock
                                                      ticks, 100 e-stops: missed deadlines)
  chost_latency    benchmarks/chost_latency.py     -> chost_latency.json    (the same in the plain-C host
                                                      tests/chost, timed from C)
then collects the headline numbers into summary.json:
  cosim_throughput_ratio, sweep_speedup_2_workers, sweep_throughput, plan_latency_p99_s ({family: p99 s}),
  estop_latency_s ({family: {p50_s, p99_s, worst_point_p99_s, worst_point_max_s}}: the planner FMU's
  e-stop point and its slowest point during the stop), realtime_loop ({missed_deadlines, overruns,
  points, per family: missed, overruns, point p99/max; baseline_no_estop}), chost_latency ({family:
  every point p99/max, e-stop point max, with the plan in the e-stop step max, points above 1 ms,
  missed deadlines, terminate+free mid-plan max}: the C host), targets,
  whether each is met, and where every number came from. A benchmark that is skipped (--skip) or
  fails leaves its previous JSON in use if there is one (NAME.json, else the newest archived
  NAME.*.json; "sources" names the file and its date), else null.

  .venv/bin/python benchmarks/run_all.py [--skip plan_latency,...] [--summary-only]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
BENCHMARKS = ("plan_latency", "cosim_throughput", "sweep_scaling", "sweep_throughput", "estop_latency",
              "realtime_loop", "chost_latency")
TARGETS = {"cosim_throughput_ratio": 0.7, "sweep_speedup_2_workers": 1.8}


def run(name: str) -> dict:
    script = HERE / f"{name}.py"
    if not script.exists():
        return {"ran": False, "reason": f"{script.name} does not exist"}
    t0 = time.perf_counter()
    print(f"== {name}", file=sys.stderr, flush=True)
    proc = subprocess.run([sys.executable, str(script)], cwd=HERE.parent)
    return {"ran": True, "returncode": proc.returncode, "wall_time_s": time.perf_counter() - t0}


def _load(name: str):
    """The benchmark's JSON; if it is missing, the newest archived copy (e.g. plan_latency.<commit>.json)."""
    path = RESULTS / f"{name}.json"
    if not path.exists():
        archived = sorted(RESULTS.glob(f"{name}.*.json"), key=lambda p: p.stat().st_mtime)
        if not archived:
            return None, None
        path = archived[-1]
    doc = json.loads(path.read_text())
    return doc, {"file": str(path.relative_to(HERE.parent)), "date": doc.get("date"),
                 "modified": _dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.timezone.utc)
                 .isoformat(timespec="seconds")}


def summarize(runs: dict) -> dict:
    latency, latency_src = _load("plan_latency")
    throughput, throughput_src = _load("cosim_throughput")
    scaling, scaling_src = _load("sweep_scaling")
    sweep_tp, sweep_tp_src = _load("sweep_throughput")
    estop, estop_src = _load("estop_latency")
    realtime, realtime_src = _load("realtime_loop")
    chost, chost_src = _load("chost_latency")
    p99 = None
    if latency:
        p99 = {name: fam.get("p99_s") for name, fam in latency.get("families", {}).items()}
    summary = {
        "cosim_throughput_ratio": throughput.get("cosim_throughput_ratio") if throughput else None,
        "sweep_speedup_2_workers": scaling.get("sweep_speedup_2_workers") if scaling else None,
        "sweep_throughput": {k: sweep_tp.get(k) for k in ("scenarios_per_s", "wall_time_s", "peak_worker_rss_mb",
                                                          "cosim_vs_bare_ratio", "meets_ratio_target",
                                                          "meets_1000_target", "load_average_before")}
        if sweep_tp else None,
        "plan_latency_p99_s": p99,
        "estop_latency_s": {name: {k: fam.get(k) for k in ("p50_s", "p99_s", "worst_point_p99_s",
                                                            "worst_point_max_s")}
                            for name, fam in estop.get("families", {}).items()} if estop else None,
        "realtime_loop": {
            **{k: realtime.get(k) for k in ("missed_deadlines", "overruns", "points", "estops", "baseline_no_estop",
                                            "load_average_before")},
            "families": {name: {k: fam.get(k) for k in ("estops", "missed_deadlines", "overruns", "point_p99_s",
                                                        "point_max_s", "estop_point_max_s")}
                         for name, fam in realtime.get("families", {}).items()}} if realtime else None,
        "chost_latency": {name: {"every_point_p99_s": fam["every_point"]["p99_s"],
                                 "every_point_max_s": fam["every_point"]["max_s"],
                                 "estop_point_max_s": fam["estop_point"]["max_s"],
                                 "estop_point_synchronous_max_s": fam["estop_point_synchronous"]["max_s"],
                                 "points_above_1ms": fam["every_point"]["above_1ms"], "points": fam["points"],
                                 "missed_deadlines": fam["missed_deadlines"],
                                 "terminate_free_mid_plan_max_s": fam["terminate_free_mid_plan"]["max_s"]}
                          for name, fam in chost.get("families", {}).items()} if chost else None,
        "plan_latency_groups": {g: {k: v.get(k) for k in ("p99_s", "p99_target_s", "pooled_p99_meets_target",
                                                         "every_family_p99_meets_target")}
                                for g, v in latency.get("groups", {}).items()} if latency else None,
        "cosim_steps_per_s": {k: throughput.get(k) for k in ("ours_steps_per_s", "bare_trivial_steps_per_s",
                                                            "bare_real_fmus_steps_per_s", "ours_phases",
                                                            "master_overhead_ratio_ours_vs_bare_real",
                                                            "load_average_before")}
        if throughput else None,
        "sweep_scaling_detail": {k: scaling.get(k) for k in ("best_wall_time_s", "cores_obtained_in_best_run",
                                                            "scheduling_efficiency_in_best_run",
                                                            "load_average_before")}
        if scaling else None,
        "targets": TARGETS,
        "meets_targets": {},
        "sources": {"plan_latency": latency_src, "cosim_throughput": throughput_src,
                    "sweep_scaling": scaling_src, "sweep_throughput": sweep_tp_src, "estop_latency": estop_src, "realtime_loop": realtime_src,
                    "chost_latency": chost_src},
        "runs": runs,
        "logical_cpus": os.cpu_count(),
        "load_average_at_summary": list(os.getloadavg()),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    for key, target in TARGETS.items():
        value = summary[key]
        summary["meets_targets"][key] = None if value is None else value >= target
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip", default="", help=f"comma list of benchmarks not to run ({', '.join(BENCHMARKS)})")
    ap.add_argument("--summary-only", action="store_true", help="run nothing, summarize the existing JSON files")
    args = ap.parse_args(argv)
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    unknown = skip - set(BENCHMARKS)
    if unknown:
        ap.error(f"unknown benchmark(s) {sorted(unknown)}")
    runs = {}
    for name in BENCHMARKS:
        if args.summary_only or name in skip:
            runs[name] = {"ran": False, "reason": "skipped"}
        else:
            runs[name] = run(name)
    summary = summarize(runs)
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "summary.json"
    out.write_text(json.dumps(summary, indent=2) + "\n")
    fmt = lambda v: "n/a" if v is None else f"{v:.3g}"  # noqa: E731
    print(f"cosim throughput ratio   {fmt(summary['cosim_throughput_ratio'])} (target ≥ 0.7)")
    print(f"sweep speed-up 2 workers {fmt(summary['sweep_speedup_2_workers'])} (target ≥ 1.8)")
    for name, v in (summary["plan_latency_p99_s"] or {}).items():
        print(f"plan latency p99 {name:22s} {fmt(v)} s")
    for name, v in (summary["estop_latency_s"] or {}).items():
        print(f"FMU e-stop point {name:22s} p50 {fmt(v['p50_s'])} s  p99 {fmt(v['p99_s'])} s  worst point "
              f"of the stop p99 {fmt(v.get('worst_point_p99_s'))} s")
    rt = summary["realtime_loop"]
    if rt:
        print(f"real-time 1 ms loop: {rt['missed_deadlines']} missed deadlines ({rt['overruns']} overruns) in "
              f"{rt['points']} points over {rt['estops']} e-stops")
    for name, v in (summary["chost_latency"] or {}).items():
        print(f"C host 1 ms loop {name:22s} every point p99 {fmt(v['every_point_p99_s'])} s  max "
              f"{fmt(v['every_point_max_s'])} s  e-stop point max {fmt(v['estop_point_max_s'])} s (plan in it: "
              f"{fmt(v['estop_point_synchronous_max_s'])} s)")
    if summary["plan_latency_p99_s"] is None:
        print("plan latency: benchmarks/results/plan_latency.json not found")
    print(f"wrote {out}")
    failed = [n for n, r in runs.items() if r.get("ran") and r.get("returncode")]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Sweep throughput: co-simulated e-stops per second on Dask workers, with memory, against a bare loop.

One run measures, on the same machine in the same minutes:

  profile    one scenario's cost split, in this process on one CosimSession (what a worker does):
             FMU extraction + load + instantiation (once per worker), initialisation (reset, every
             parameter), the stepping (the master loop, C and Python loops compared; on a few scenarios a
             replay of its calls splits a step's CPU into the planner FMU's calls and the plant FMU's),
             result + metrics, the row; the Dask share is the sweep's non_scenario_share (workers x wall -
             the scenarios' own time: cluster start, FMU loading, scheduling);
  bare       the bare trivial-FMU loop of benchmarks/cosim_throughput.py (FMPy's FMU2Slave over two
             trivial pythonfmu FMUs, the same FMI calls per communication point), in --workers processes
             at once (the sweep's share of the cores), steps/s per process;
  sweep      `run_sweep` (the code path of `cranebrake sweep`, its own LocalCluster of --workers
             single-threaded processes, cluster start included) over --scenarios co-simulated e-stops,
             the RSS of every worker process sampled every 0.5 s (peak and the samples at 10 / 50 /
             100 % of the rows: flat memory), every row checked (status ok, excursion within X).

cosim_vs_bare_ratio = (communication steps the sweep co-simulated per second per worker) / (steps per
second of the bare trivial loop, the mean of its runs right before and right after the sweep); target
≥ 1.0. On a loaded machine compare `scenarios_per_worker_cpu_s` too (the workers' CPU seconds). Scenarios: a grid of cable length x speed x a_max x
family (steps-4, poly-4), e-stop at 0.5 s, 1 ms steps, the default horizon (e-stop + the planner's
stop_time + 1 s, as `cranebrake cosim`): about 2000-4500 steps each. Other load on the 2-core machine
matters: the load average is recorded before and after.

  .venv/bin/python benchmarks/sweep_throughput.py [--scenarios 1000] [--workers 2] [--build-dir build]
      [--large]   # also 10^4 scenarios (ten times the 10^3 run)
      [--profile-only]
      [--out benchmarks/results/sweep_throughput.json] [--profile-out benchmarks/results/sweep_profile.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

FIXED = dict(inputs=4, estop_time=0.5, step=0.001)
TARGET_RATIO = 1.0
TARGET_1000_S = 60.0


def grid(n: int) -> list[dict]:
    """n scenarios: 1000 = 10 lengths x 10 speeds x 5 a_max x 2 families, 10^4 = 25 x 20 x 10 x 2; other
    n: every k-th of the 1000 (n < 1000) or of the 10^4."""
    def axes(nl, nv, na):
        return itertools.product(np.linspace(0.3, 2.0, nl), np.linspace(0.2, 1.0, nv), np.linspace(0.5, 0.9, na),
                                 ("steps", "poly"))
    full = list(axes(10, 10, 5)) if n <= 1000 else list(axes(25, 20, 10))
    pick = full[:: max(1, len(full) // n)][:n]
    return [dict(FIXED, length=round(float(L), 6), speed=round(float(v), 6), a_max=round(float(a), 6), family=f)
            for L, v, a, f in pick]


def steps_of(row: dict) -> int:
    """Communication steps of a finished row's run (the default horizon: e-stop + stop_time + 1 s)."""
    from cranebrake_fmi.scenario import Scenario
    s = Scenario(**{k: row[k] for k in ("length", "speed", "a_max", "family", "inputs", "estop_time", "step")})
    return s.n_steps(predicted=row["predicted_stop_time"])


def git_head() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


# ----------------------------------------------------------------------------------------- profile
def profile(build_dir: str, scenarios: list[dict], replicas: int = 4) -> dict:
    """One worker's cost split per scenario, in this process (see the module docstring)."""
    from cranebrake_fmi.master import CosimSession
    from cranebrake_fmi.scenario import Scenario
    from cranebrake_fmi.sweep_run import row_status
    from cranebrake_fmi.sweep_table import row

    pc = time.perf_counter
    t0 = pc()
    session = CosimSession(build_dir)
    open_s = pc() - t0
    session.run(Scenario(**scenarios[0]))            # warm: imports, caches
    parts = {"initialise": [], "stepping": [], "result_metrics": [], "row": [], "steps": []}
    for values in scenarios:
        a = pc()
        scenario = Scenario(**values)
        run = session.start(scenario)
        b = pc()
        run.advance()
        c = pc()
        metrics = run.result().metrics()
        d = pc()
        row(values, metrics, d - a, row_status(metrics), "")
        e = pc()
        for key, value in zip(parts, (b - a, c - b, d - c, e - d, run.n)):
            parts[key].append(value)
    split = _replica_split(session, [Scenario(**v) for v in scenarios[:replicas]])
    python_loop = _python_loop_stepping(session, [Scenario(**v) for v in scenarios[:2 * replicas]])
    session.close()
    mean = {k: float(np.mean(v)) for k, v in parts.items()}
    per_scenario = mean["initialise"] + mean["stepping"] + mean["result_metrics"] + mean["row"]
    return {"scenarios": len(scenarios), "session_open_s": open_s,
            "per_scenario_s": {k: v for k, v in mean.items() if k != "steps"}, "per_scenario_total_s": per_scenario,
            "steps_per_scenario": mean["steps"], "stepping_us_per_step": 1e6 * mean["stepping"] / mean["steps"],
            "stepping_us_per_step_by_loop": python_loop,
            "stepping_split_us_per_step": split}


def _python_loop_stepping(session, scenarios) -> dict:
    """µs per communication step of the same runs with the C loop and with the Python loop
    (CRANEBRAKE_MASTER_LOOP=python), alternating, the best of each; wall and CPU time of this process."""
    try:
        from cranebrake_fmi import native_loop
    except ImportError:                    # a revision before the C loop (the --baseline comparison)
        return {"c_loop_available": False}
    out = {}
    for loop in ("c", "python"):
        for key in (f"{loop}_wall", f"{loop}_cpu"):
            out[key] = 0.0
    steps = 0
    for scenario in scenarios:
        best = {}
        for _ in range(2):
            for loop in ("c", "python"):
                if loop == "python":
                    os.environ[native_loop.ENVIRONMENT] = "python"
                else:
                    os.environ.pop(native_loop.ENVIRONMENT, None)
                w, c = time.perf_counter(), time.process_time()
                r = session.run(scenario)
                w, c = time.perf_counter() - w, time.process_time() - c
                best[loop] = min(best.get(loop, (w, c)), (w, c))
        os.environ.pop(native_loop.ENVIRONMENT, None)
        steps += len(r.t) - 1
        for loop, (w, c) in best.items():
            out[f"{loop}_wall"] += w
            out[f"{loop}_cpu"] += c
    return {k: 1e6 * v / steps for k, v in out.items()} | {"c_loop_available": native_loop.available()}


def _replica_split(session, scenarios) -> dict:
    """Where a communication step's CPU goes, by subtraction (CPU time of this process, so other load on
    the machine does not count): the master loop's calls (plant-first) replayed from Python three times
    over the points of each scenario: every call (A), only the plant's calls (B), none (C, the replay's
    own loop). planner = (A - B) / steps, plant = (B - C) / steps, each with the Python ctypes dispatch of
    its calls (5 planner, 3 plant calls per step; `ctypes_dispatch_us_per_call`: a call returning at once),
    which the C loop does not have; `c_loop` is the real loop's CPU per step (the C loop where built)."""
    from cranebrake_fmi.hosting import refs

    cpu = time.process_time
    totals = {"A": 0.0, "B": 0.0, "C": 0.0, "real": 0.0}
    steps = 0
    for scenario in scenarios:
        c0 = cpu()
        ref = session.run(scenario)
        totals["real"] += cpu() - c0
        n = len(ref.t) - 1
        for mode in ("A", "B", "C"):
            run = session.start(scenario, steps=[scenario.step] * n)   # the same points, the end given
            lp = run.loop
            cp, ct = lp._calls
            rows, braking = lp.rows, lp.braking
            r0, rs, b0, bs = rows.ctypes.data, rows.strides[0], braking.ctypes.data, braking.strides[0]
            on, off, times, hs = lp._on.ctypes.data, lp._off.ctypes.data, lp.clock.times, lp.clock.steps
            planner, plant = mode == "A", mode != "C"
            c0 = cpu()
            for k in range(n + 1):
                row = r0 + k * rs
                if plant:
                    ct.get_real(lp._y, 6, row + 8)
                if planner:
                    cp.set_boolean(lp._e, 1, on if k >= lp.k_e else off)
                    cp.set_real(lp._u, 3, row + 16)
                    cp.get_real(lp._a, 1, row)
                    cp.get_boolean(lp._b, 1, b0 + k * bs)
                if k < n:
                    if plant:
                        ct.set_real(lp._at, 1, row)
                    if planner:
                        cp.do_step(times[k], hs[k])
                    if plant:
                        ct.do_step(times[k], hs[k])
            totals[mode] += cpu() - c0
            run.abort()
        steps += n
    plant = session.plant
    calls, vr, buf = plant.calls(), refs([plant.vr("x_trolley")]), np.zeros(1)
    get, address = calls.get_real, buf.ctypes.data
    c0 = cpu()
    for _ in range(20000):
        get(vr, 0, address)
    dispatch = 1e6 * (cpu() - c0) / 20000
    us = {k: 1e6 * v / steps for k, v in totals.items()}
    return {"planner_fmu_calls_cpu": us["A"] - us["B"], "plant_fmu_calls_cpu": us["B"] - us["C"],
            "replay_loop_cpu": us["C"], "ctypes_dispatch_us_per_call": dispatch,
            "planner_fmu_inside_cpu": us["A"] - us["B"] - 5 * dispatch,
            "plant_fmu_inside_cpu": us["B"] - us["C"] - 3 * dispatch, "c_loop": us["real"]}


# -------------------------------------------------------------------------------------------- bare
def _bare_rate(folder: str, steps: int, repeats: int) -> float:
    from cosim_throughput import Bare, best_rate
    folder = Path(folder)
    bare = Bare(folder / "BenchTrivialController.fmu", folder / "BenchTrivialPlant.fmu", {}, {"v0": 0.27})
    return best_rate(lambda: bare.run(steps), steps, repeats)[0]


def bare_trivial(tmp: Path, workers: int, steps: int = 5000, repeats: int = 5) -> float:
    """Steps/s of the bare trivial loop, run in `workers` processes at once (the sweep's parallelism, so
    that both see the same share of the cores): the mean over the processes of each one's best."""
    import multiprocessing as mp

    from cosim_throughput import build_trivial
    trivial = build_trivial(tmp / "trivial")
    folder = str(Path(trivial["BenchTrivialController"]).parent)
    with mp.get_context("spawn").Pool(workers) as pool:
        rates = pool.starmap(_bare_rate, [(folder, steps, repeats)] * workers)
    return float(np.mean(rates))


# ------------------------------------------------------------------------------------------- sweep
class RssSampler:
    """RSS of the LocalCluster's worker processes (multiprocessing spawn children) every `period` s."""

    def __init__(self, period: float = 0.5):
        import psutil
        self._me, self.period, self.samples = psutil.Process(), period, []   # (t, {pid: rss, ...})
        self.cpu = {}                                                          # pid: CPU s at the last sample
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self):
        import psutil
        t0 = time.perf_counter()
        while not self._stop.wait(self.period):
            rss = {}
            for p in self._me.children(recursive=True):
                try:
                    if "spawn_main" in " ".join(p.cmdline()):      # the workers (the nannies live here)
                        rss[p.pid] = p.memory_info().rss
                        cpu = p.cpu_times()
                        self.cpu[p.pid] = cpu.user + cpu.system
                except psutil.Error:
                    pass
            self.samples.append((time.perf_counter() - t0, rss, self._me.memory_info().rss))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def sweep(build_dir: str, scenarios: list[dict], workers: int) -> dict:
    from cranebrake_fmi.sweep_run import run_sweep

    load0 = os.getloadavg()[0]
    with RssSampler() as rss:
        t0 = time.perf_counter()
        result = run_sweep(scenarios, workers=workers, build_dir=build_dir, progress=False)
        wall = time.perf_counter() - t0
    rows = result.rows
    bad = [r for r in rows if r["status"] != "ok"]
    above = [r for r in rows if r["excursion_above_limit"]]
    busy = sum(r["wall_time_s"] for r in rows)
    steps = sum(steps_of(r) for r in rows if r["status"] != "error")
    worker_samples = [max(s[1].values()) for s in rss.samples if s[1]]
    mb = 1 / 2**20

    def at(frac):
        if not worker_samples:
            return None
        return worker_samples[min(len(worker_samples) - 1, int(frac * (len(worker_samples) - 1)))] * mb
    return {"scenarios": len(scenarios), "finished": len(rows), "interrupted": result.interrupted,
            "workers": workers, "wall_time_s": wall,
            "sweep_wall_time_s": result.wall_time_s, "scenarios_per_s": len(rows) / wall,
            "rows_not_ok": len(bad), "rows_above_limit": len(above), "first_bad_row": bad[0] if bad else None,
            "scenario_time_sum_s": busy, "scenario_time_mean_s": busy / max(1, len(rows)),
            # what the workers spent on anything but their scenarios: cluster start, FMU loading, Dask
            "non_scenario_share": 1 - busy / (workers * wall),
            "communication_steps": steps, "steps_per_s_per_worker": steps / (workers * wall),
            # CPU seconds the workers got (their whole life, at the last sample): on a loaded machine the
            # wall time says how much of the cores the sweep got, this what its work costs
            "worker_cpu_s": sum(rss.cpu.values()), "scenarios_per_worker_cpu_s": len(rows) / max(1e-9, sum(rss.cpu.values())),
            "peak_worker_rss_mb": max(worker_samples) * mb if worker_samples else None,
            "worker_rss_mb_at_10_50_100_percent": [at(0.1), at(0.5), at(1.0)],
            "client_rss_mb_peak": max(s[2] for s in rss.samples) * mb if rss.samples else None,
            "load_average_1min_before": load0, "load_average_1min_after": os.getloadavg()[0]}


def _meta(load_before) -> dict:
    return {"commit": git_head(), "machine": {"platform": platform.platform(), "logical_cpus": os.cpu_count(),
                                              "python": sys.version.split()[0]},
            "load_average_before": list(load_before), "load_average_after": list(os.getloadavg()),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--large", action="store_true", help="also 10^4 scenarios")
    ap.add_argument("--profile-scenarios", type=int, default=40, help="0: no profile")
    ap.add_argument("--profile-only", action="store_true", help="only the profile (to --profile-out)")
    ap.add_argument("--build-dir", type=Path, default=None, help="FMUs to use (default: built fresh)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "sweep_throughput.json")
    ap.add_argument("--profile-out", type=Path, default=HERE / "results" / "sweep_profile.json")
    args = ap.parse_args(argv)
    from fmu_build import build_fmus

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="cranebrake_sweep_tp_") as tmp:
        tmp = Path(tmp)
        build_dir = args.build_dir or tmp / "real"
        if args.build_dir is None:
            build_fmus(build_dir)
        prof = profile(str(build_dir), grid(1000)[:: 1000 // args.profile_scenarios][:args.profile_scenarios]) \
            if args.profile_scenarios else {}
        print(f"profile: {json.dumps(prof)}", file=sys.stderr)
        if args.profile_only:
            args.profile_out.write_text(json.dumps({"profile_scenarios": args.profile_scenarios, **prof,
                                                    **_meta(load_before)}, indent=2) + "\n")
            print(f"wrote {args.profile_out}")
            return 0
        runs, bares = {}, [bare_trivial(tmp, args.workers)]
        for n in ([args.scenarios] + ([10000] if args.large and args.scenarios != 10000 else [])):
            r = sweep(str(build_dir), grid(n), args.workers)
            bares.append(bare_trivial(tmp, args.workers))     # the bare loop right before and after each sweep
            bare = r["bare_trivial_steps_per_s"] = (bares[-2] + bares[-1]) / 2
            r["bare_trivial_steps_per_s_before_after"] = bares[-2:]
            r["cosim_vs_bare_ratio"] = r["steps_per_s_per_worker"] / bare
            runs[str(n)] = r
            print(f"{n} scenarios on {args.workers} workers: {r['wall_time_s']:.1f} s, "
                  f"{r['scenarios_per_s']:.2f} scenarios/s, peak worker RSS {r['peak_worker_rss_mb']:.0f} MB, "
                  f"ratio to the bare loop {r['cosim_vs_bare_ratio']:.2f}, not ok {r['rows_not_ok']}, "
                  f"above X {r['rows_above_limit']}", file=sys.stderr)
    disk = {"profile_scenarios": args.profile_scenarios, **prof}
    meta = _meta(load_before)
    first = runs[str(args.scenarios)]
    doc = {"scenarios_per_s": {n: r["scenarios_per_s"] for n, r in runs.items()},
           "wall_time_s": {n: r["wall_time_s"] for n, r in runs.items()},
           "peak_worker_rss_mb": {n: r["peak_worker_rss_mb"] for n, r in runs.items()},
           "bare_trivial_steps_per_s": first["bare_trivial_steps_per_s"],
           "cosim_vs_bare_ratio": first["cosim_vs_bare_ratio"], "target_ratio": TARGET_RATIO,
           "meets_ratio_target": first["cosim_vs_bare_ratio"] >= TARGET_RATIO,
           "target_1000_scenarios_s": TARGET_1000_S,
           "meets_1000_target": "1000" in runs and runs["1000"]["wall_time_s"] <= TARGET_1000_S,
           "runs": runs, "profile": disk, "grid": {"fixed": FIXED, "note": grid.__doc__}, **meta}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    args.profile_out.write_text(json.dumps({**disk, **meta}, indent=2) + "\n")
    print(f"wrote {args.out} and {args.profile_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

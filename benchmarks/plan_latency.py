#!/usr/bin/env python3
"""Wall-time latency of `cranebrake.plan_stop`, per family, over random rigs.

Families
  closed-form:steps-3, closed-form:poly-3   N = 3 at a fixed shaping time T = 1.3 swing periods
                                            (direct 3×3 solve + exact limit check; may be infeasible)
  shortest:steps-3/4/5, shortest:poly-4/5   shortest feasible shaping time (shaping_time=None)
  shortest:time-optimal                     the time-optimal stage (bang-bang; its own shortest-T search)

Rigs (seeded numpy RNG): L ~ U[0.2, 5] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise state.
Each call is timed with time.perf_counter around `plan_stop` only (the plan's lazy metrics are not
queried); the process CPU time of the call (time.process_time) is recorded too (cpu_p50_s, cpu_p99_s),
as it is less sensitive to other processes competing for the cores. Every family is warmed up on a few
rigs from a different seed first. The summary (--out, committed) records the statistics, counts and
slowest cases per family, the git commit and uncommitted cranebrake/ files at the start (the code that
is timed), whether they changed during the run, the 1/5/15-min load averages before and after, and the
rigs' seed, ranges and generator (make_rigs regenerates them); the rig list and every call's wall and
CPU time ("raw") go to --raw, under build/ (not committed).

Targets: closed-form p99 ≤ 1 ms (issue 2); shortest-time p99 ≤ 20 ms (issue 11, item 2; was ≤ 1 s).

  .venv/bin/python benchmarks/plan_latency.py [--rigs 1000] [--out benchmarks/results/plan_latency.json]
                                              [--raw build/benchmarks/plan_latency.raw.json]
                                              [--families closed-form,shortest | FAMILY,...] [--jobs 1]
                                              [--baseline REV [--chunk 50]]

With --baseline REV (a git revision, e.g. HEAD~3 or main) the same rigs are also timed on REV's cranebrake/
(exported with `git archive` into a temporary directory), in the same run: two worker processes, one per
code version, take turns on chunks of --chunk rigs (the order alternating per chunk), so that both see the
same machine state; only one of them runs at a time. The JSON then holds "baseline" (REV's statistics
per family) and "ratios" (this code / REV for p50, p99 and max, wall and CPU time), and, per family,
"max_shaping_time_change_s" and the counts of changed feasibility between the two versions.

With --jobs > 1 the (family, rig) calls are spread over worker processes (one call at a time per
process); each call is still timed on its own, but concurrent processes share caches and memory
bandwidth, so per-call latencies can be a little higher than with --jobs 1. The JSON records --jobs.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHAPING_PERIODS = 1.3  # closed-form families: T = 1.3 swing periods
FAMILIES = {
    # name: (family, N, fixed shaping time?)
    "closed-form:steps-3": ("steps", 3, True),
    "closed-form:poly-3": ("poly", 3, True),
    "shortest:steps-3": ("steps", 3, False),
    "shortest:steps-4": ("steps", 4, False),
    "shortest:steps-5": ("steps", 5, False),
    "shortest:poly-4": ("poly", 4, False),
    "shortest:poly-5": ("poly", 5, False),
    "shortest:time-optimal": ("time-optimal", 0, False),  # N is ignored
}
GROUPS = {"closed-form": 1e-3, "shortest": 20e-3}  # group -> p99 target (s)
RANGES = {"length": (0.2, 5.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}
RIG_GENERATOR = ("numpy.random.default_rng(seed).uniform(lo, hi, rigs) per column of rig_ranges, in the order "
                 "length, speed, a_max; rig i is row i (benchmarks/plan_latency.py make_rigs)")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rigs", type=int, default=1000, help="number of random rigs (default 1000)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "plan_latency.json",
                   help="JSON output (default benchmarks/results/plan_latency.json)")
    p.add_argument("--raw", type=Path, default=ROOT / "build" / "benchmarks" / "plan_latency.raw.json",
                   help="the summary plus the rig list and every call's timings (default "
                        "build/benchmarks/plan_latency.raw.json)")
    p.add_argument("--seed", type=int, default=20250101, help="numpy RNG seed for the rigs")
    p.add_argument("--families", default="closed-form,shortest",
                   help="comma list of groups (closed-form, shortest) and/or family names "
                        f"({', '.join(FAMILIES)})")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--warmup", type=int, default=3, help="warm-up rigs per family (default 3)")
    p.add_argument("--slowest", type=int, default=5, help="slowest cases kept per family (default 5)")
    p.add_argument("--baseline", default=None,
                   help="git revision to time on the same rigs in the same run, alternating chunks (default none)")
    p.add_argument("--chunk", type=int, default=50, help="rigs per chunk with --baseline (default 50)")
    args = p.parse_args(argv)
    chosen = []
    for item in (s.strip() for s in args.families.split(",") if s.strip()):
        names = [f for f in FAMILIES if f.split(":")[0] == item] if item in GROUPS else [item]
        for name in names:
            if name not in FAMILIES:
                p.error(f"unknown family {item!r}")
            if name not in chosen:
                chosen.append(name)
    args.family_names = chosen
    if args.rigs < 1 or args.jobs < 1 or args.chunk < 1:
        p.error("--rigs, --jobs and --chunk must be ≥ 1")
    if args.baseline is not None and args.jobs != 1:
        p.error("--baseline runs one process at a time; it needs --jobs 1")
    return args


def make_rigs(n: int, seed: int):
    import numpy as np
    rng = np.random.default_rng(seed)
    cols = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in RANGES.items()}
    return [(float(cols["length"][i]), float(cols["speed"][i]), float(cols["a_max"][i])) for i in range(n)]


def time_one(task):
    """(family name, rig index, (L, v, a)) -> (name, index, wall s, feasible, reason, process CPU s, shaping T)."""
    from cranebrake import EStopState, Rig, plan_stop
    name, index, (length, speed, a_max) = task
    family, n, fixed = FAMILIES[name]
    rig, state = Rig(length, a_max), EStopState(speed)
    T = SHAPING_PERIODS * rig.period if fixed else None
    c0, t0 = time.process_time(), time.perf_counter()
    plan = plan_stop(rig, state, family, n, shaping_time=T)
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    shaping = plan.shaping_time if plan.feasible else None
    return name, index, dt, bool(plan.feasible), plan.reason or "", dc, shaping


def time_chunk(tasks):
    return [time_one(task) for task in tasks]


def _baseline_init(source_dir, names, rigs_per_family, seed):
    """Worker of the baseline code: its cranebrake/ first on sys.path, then the same warm-up."""
    sys.path.insert(0, source_dir)
    import cranebrake
    if not Path(cranebrake.__file__).resolve().is_relative_to(Path(source_dir).resolve()):
        raise RuntimeError(f"baseline worker imported {cranebrake.__file__}, not the copy in {source_dir}")
    warm_up(names, rigs_per_family, seed)


def export_revision(rev: str, into: Path) -> str:
    """`git archive` of REV's cranebrake/ into the directory `into`; returns the full commit hash."""
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", rev + "^{commit}"],
                            capture_output=True, text=True)
    if commit.returncode != 0:
        raise SystemExit(f"--baseline: unknown git revision {rev!r}: {commit.stderr.strip()}")
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit.stdout.strip(), "cranebrake"],
                             capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    build_core(into / "cranebrake")
    return commit.stdout.strip()


def build_core(package: Path) -> None:
    """Builds REV's own C core (cranebrake/core/*.c, when it has one) next to its _core.py, with setup.py's flags,
    as the install would."""
    sources = sorted(map(str, (package / "core").glob("*.c")))
    if sources:
        import ast
        import importlib.machinery
        setup = (ROOT / "setup.py").read_text()
        flags = ast.literal_eval(re.search(r"^FLAGS = (\[.*?\])", setup, re.M | re.S).group(1))  # may span lines
        out = package / f"_cbcore{importlib.machinery.EXTENSION_SUFFIXES[0]}"
        subprocess.run(["gcc", *flags, "-shared", "-o", str(out), *sources, "-lm"], check=True)


def run_with_baseline(args, tasks, bar, into: Path):
    """(results of this code, results of the baseline), timed in alternating chunks by two processes."""
    import multiprocessing as mp
    ctx = mp.get_context("spawn")
    names, per_chunk = args.family_names, args.chunk * len(args.family_names)
    chunks = [tasks[i:i + per_chunk] for i in range(0, len(tasks), per_chunk)]
    mine, theirs = [], []
    with ctx.Pool(1, initializer=_worker_init, initargs=(names, args.warmup, args.seed)) as current, \
            ctx.Pool(1, initializer=_baseline_init, initargs=(str(into), names, args.warmup, args.seed)) as base:
        for k, chunk in enumerate(chunks):
            order = [(current, mine), (base, theirs)]
            for pool, out in (order if k % 2 == 0 else order[::-1]):
                out += pool.apply(time_chunk, (chunk,))
                bar.update(len(chunk))
    return mine, theirs


def warm_up(names, rigs_per_family: int, seed: int):
    for rig in make_rigs(rigs_per_family, seed + 1):
        for name in names:
            time_one((name, -1, rig))


def _worker_init(names, rigs_per_family, seed):
    warm_up(names, rigs_per_family, seed)


def git_state() -> dict:
    """HEAD commit and whether cranebrake/ has uncommitted changes (the code this process imports)."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "cranebrake"],
                               capture_output=True, text=True)
        return {"git_commit": head.stdout.strip() or None, "cranebrake_dirty_files": dirty.stdout.split("\n")[:-1]}
    except OSError:
        return {"git_commit": None, "cranebrake_dirty_files": None}


def machine_info(jobs: int) -> dict:
    import numpy
    import scipy
    info = {
        "platform": platform.platform(),
        "processor": platform.processor() or None,
        "cpu_model": None,
        "logical_cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "jobs": jobs,
    }
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu_model"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version
        info["cranebrake"] = version("cranebrake")
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "cranebrake"],
                               capture_output=True, text=True)
        info["git_commit"] = head.stdout.strip() or None
        info["cranebrake_dirty"] = bool(dirty.stdout.strip())
    except OSError:
        pass
    return info


def load_average():
    try:
        return list(os.getloadavg())
    except OSError:
        return None


def stats(times, feasible, cpu=None) -> dict:
    import numpy as np
    t = np.asarray(times, float)
    extra = {} if cpu is None else {"cpu_p50_s": float(np.percentile(cpu, 50)),
                                    "cpu_p99_s": float(np.percentile(cpu, 99))}
    return {
        "p50_s": float(np.percentile(t, 50)),
        "p99_s": float(np.percentile(t, 99)),
        "max_s": float(t.max()),
        "mean_s": float(t.mean()),
        "n": int(len(t)),
        "feasible_fraction": float(np.mean(feasible)),
        **extra,
    }


def family_stats(names, results, rigs, slowest: int) -> dict:
    """Per family: the latency statistics, slowest cases, infeasible reasons and raw timings."""
    out = {}
    by_name = {name: [r for r in results if r[0] == name] for name in names}
    for name, rows in by_name.items():
        family, n, fixed = FAMILIES[name]
        entry = stats([r[2] for r in rows], [r[3] for r in rows], [r[5] for r in rows])
        entry.update(family=family, inputs=n,
                     shaping_time=f"{SHAPING_PERIODS} swing periods" if fixed else "shortest feasible")
        slow = sorted(rows, key=lambda r: -r[2])[:slowest]
        entry["slowest"] = [{"rig_index": r[1], "length": rigs[r[1]][0], "speed": rigs[r[1]][1],
                             "a_max": rigs[r[1]][2], "seconds": r[2], "cpu_seconds": r[5], "feasible": r[3],
                             "reason": r[4] or None} for r in slow]
        reasons = {}
        for r in rows:
            if not r[3]:
                key = re.sub(r"[-+]?\d[\d.e+-]*", "#", r[4])
                reasons[key] = reasons.get(key, 0) + 1
        entry["infeasible_reasons"] = dict(sorted(reasons.items(), key=lambda kv: -kv[1]))
        ordered = sorted(rows, key=lambda r: r[1])
        entry["raw"] = {"rig_index": [r[1] for r in ordered], "wall_s": [r[2] for r in ordered],
                        "cpu_s": [r[5] for r in ordered], "feasible": [r[3] for r in ordered],
                        "shaping_time_s": [r[6] for r in ordered]}
        out[name] = entry
    return out


def summarize(document: dict) -> dict:
    """The committed form of a run: no per-call arrays ("raw") and no rig list, the rigs' generator instead."""
    def families(fams):
        return {name: {k: v for k, v in e.items() if k != "raw"} for name, e in fams.items()}
    out = {}
    for key, value in document.items():
        if key == "rig_list":
            continue
        out[key] = families(value) if key == "families" else value
        if key == "seed":
            out["rig_generator"] = RIG_GENERATOR
    if "baseline" in document:
        out["baseline"] = {**document["baseline"], "families": families(document["baseline"]["families"])}
    return out


def compare(out: dict, base: dict) -> dict:
    """This code / baseline per family (latency ratios) and how the results moved."""
    ratios = {}
    for name, e in out.items():
        b = base[name]
        mine, theirs = e["raw"]["shaping_time_s"], b["raw"]["shaping_time_s"]
        moved = [abs(x - y) for x, y in zip(mine, theirs) if x is not None and y is not None]
        ratios[name] = {**{k: e[k] / b[k] for k in ("p50_s", "p99_s", "max_s", "cpu_p50_s", "cpu_p99_s")},
                        "max_shaping_time_change_s": max(moved, default=0.0),
                        "shaping_time_changes_above_1e-10_s": sum(d > 1e-10 for d in moved),
                        "feasible_here_only": sum(x is not None and y is None for x, y in zip(mine, theirs)),
                        "feasible_in_baseline_only": sum(x is None and y is not None for x, y in zip(mine, theirs))}
    return ratios


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.jobs > 1:  # keep each worker single-threaded so that jobs do not oversubscribe the cores
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
    from tqdm import tqdm

    rigs = make_rigs(args.rigs, args.seed)
    names = args.family_names
    tasks = [(name, i, rig) for i, rig in enumerate(rigs) for name in names]
    load_before = load_average()
    code_start = git_state()  # before the first import of cranebrake: the code the timings are of
    started = _dt.datetime.now(_dt.timezone.utc)
    wall0 = time.perf_counter()
    results, baseline = [], None
    bar = tqdm(total=len(tasks) * (2 if args.baseline else 1), desc="plan_stop", unit="plan", file=sys.stderr,
               smoothing=0.05)
    if args.baseline:
        import tempfile
        with tempfile.TemporaryDirectory(prefix="plan_latency_baseline_") as tmp:
            baseline_commit = export_revision(args.baseline, Path(tmp))
            results, baseline_results = run_with_baseline(args, tasks, bar, Path(tmp))
    elif args.jobs == 1:
        warm_up(names, args.warmup, args.seed)
        for task in tasks:
            results.append(time_one(task))
            bar.update()
    else:
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        with ctx.Pool(args.jobs, initializer=_worker_init, initargs=(names, args.warmup, args.seed)) as pool:
            for r in pool.imap_unordered(time_one, tasks, chunksize=1):
                results.append(r)
                bar.update()
    bar.close()
    wall = time.perf_counter() - wall0

    out = family_stats(names, results, rigs, args.slowest)
    by_name = {name: [r for r in results if r[0] == name] for name in names}
    if args.baseline:
        base = family_stats(names, baseline_results, rigs, args.slowest)
        baseline = {"revision": args.baseline, "commit": baseline_commit, "families": base,
                    "ratios": compare(out, base)}
    groups = {}
    for group, target in GROUPS.items():
        rows = [r for name in names if name.startswith(group + ":") for r in by_name[name]]
        if not rows:
            continue
        g = stats([r[2] for r in rows], [r[3] for r in rows], [r[5] for r in rows])
        worst = max(out[name]["p99_s"] for name in names if name.startswith(group + ":"))
        g.update(p99_target_s=target, pooled_p99_meets_target=g["p99_s"] <= target,
                 every_family_p99_meets_target=worst <= target)
        groups[group] = g
    document = {
        "families": out,
        "groups": groups,
        "rig_ranges": {"length_m": RANGES["length"], "speed_m_s": RANGES["speed"],
                       "a_max_m_s2": RANGES["a_max"], "gravity_m_s2": 9.81, "state": "cruise (angle 0, rate 0)"},
        "rigs": args.rigs,
        "rig_list": [{"length": L, "speed": v, "a_max": a} for L, v, a in rigs] if args.rigs <= 10000 else None,
        "seed": args.seed,
        "closed_form_shaping_time": f"{SHAPING_PERIODS} x swing period",
        "machine": machine_info(args.jobs),
        "code": code_start,
        "code_changed_during_run": git_state() != code_start,
        "load_average_before": load_before,
        "load_average_after": load_average(),
        "wall_time_s": wall,
        "date": started.isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        **({"baseline": baseline} if baseline else {}),
    }
    args.raw.parent.mkdir(parents=True, exist_ok=True)
    args.raw.write_text(json.dumps(document, indent=2) + "\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summarize(document), indent=2) + "\n")
    for name, e in out.items():
        print(f"{name:22s} p50 {e['p50_s'] * 1e3:9.3f} ms  p99 {e['p99_s'] * 1e3:9.3f} ms  "
              f"max {e['max_s'] * 1e3:9.3f} ms  cpu p99 {e['cpu_p99_s'] * 1e3:9.3f} ms  feasible {e['feasible_fraction']:.3f}  n {e['n']}")
    if baseline:
        print(f"baseline {args.baseline} ({baseline['commit'][:7]}):")
        for name, e in baseline["families"].items():
            q = baseline["ratios"][name]
            print(f"{name:22s} p50 {e['p50_s'] * 1e3:9.3f} ms  p99 {e['p99_s'] * 1e3:9.3f} ms  "
                  f"max {e['max_s'] * 1e3:9.3f} ms  cpu p99 {e['cpu_p99_s'] * 1e3:9.3f} ms  | this/baseline: "
                  f"p50 {q['p50_s']:.2f} p99 {q['p99_s']:.2f} cpu p50 {q['cpu_p50_s']:.2f} cpu p99 "
                  f"{q['cpu_p99_s']:.2f}; max |ΔT| {q['max_shaping_time_change_s']:.2g} s")
    for group, g in groups.items():
        print(f"{group:22s} pooled p99 {g['p99_s'] * 1e3:.3f} ms (target {g['p99_target_s'] * 1e3:g} ms): "
              f"{'meets' if g['pooled_p99_meets_target'] else 'MISSES'}; every family: "
              f"{'meets' if g['every_family_p99_meets_target'] else 'MISSES'}")
    print(f"wrote {args.out} (raw: {args.raw})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

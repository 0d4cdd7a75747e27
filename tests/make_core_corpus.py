#!/usr/bin/env python3
"""Regenerates tests/data/core_corpus.json: the differential corpus of the planner in C (issue 20, item 4).

Cases are drawn at random (numpy default_rng(SEED)) over rigs: L log-uniform in [0.1, 20] m, v uniform in
[0.05, 2] m/s, a_max log-uniform in [0.1, 3] m/s² (a cruise state); the 6 families of the real-time benchmarks
(steps-3, steps-4, steps-5, poly-4, poly-5, time-optimal); the grid (continuous, 1 ms, 5 ms, 10 ms) and the
limit (none; v_max uniform in [1.02, 2] v; rear limit R uniform in [0, 1] (v²/a + L/10); robust E = 0.1),
each uniformly. Every case is planned by the planner this script imports (`Planner.calculate`) and its answer
stored: the verdict, the stop time (s), on a grid the shaping stage's cycle count, the reason. Case i is the
same for every --cases ≥ i + 1 (each draws from its own SeedSequence(SEED, spawn_key=(i,))), so a shorter
corpus is a prefix of a longer one. The answers are appended one line per case to --work (a JSON-lines
file, build/core_corpus.jsonl) as they come, so that an interrupted run resumes where it stopped; the corpus
(--out) is written from it once every case has its answer. The oracle spends from milliseconds to minutes of
CPU on a case (time-optimal with a robust band on a cycle grid scans up to 64 cycle counts, each an LP over
one input per cycle): a case that takes more than --cpu-budget s of CPU is stored unanswered ("answered":
false, with the CPU time spent), and the tests leave it out.

  .venv/bin/python tests/make_core_corpus.py --revision REV [--cases 10000] [--jobs 2] [--work build/core_corpus.jsonl]
                                             [--out tests/data/core_corpus.json]

The answers are the reference's: run it on the revision whose planner is the oracle (the pure-Python planner
of tests/oracle once the core runs the library), as tests/make_shaping_stop_times.py says how.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import os
import select
import subprocess
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "data" / "core_corpus.json"
SEED = 20261220
FAMILIES = {"steps-3": ("steps", 3), "steps-4": ("steps", 4), "steps-5": ("steps", 5), "poly-4": ("poly", 4),
            "poly-5": ("poly", 5), "time-optimal": ("time-optimal", 3)}
GRIDS = (None, 0.001, 0.005, 0.010)  # s: the controller cycle (None: continuous)
LIMITS = ("none", "v_max", "rear", "robust")
ROBUST = 0.1
RANGES = {"length": [0.1, 20.0, "log-uniform"], "speed": [0.05, 2.0, "uniform"], "a_max": [0.1, 3.0, "log-uniform"],
          "v_max / speed": [1.02, 2.0, "uniform"], "rear_limit / (v^2/a + L/10)": [0.0, 1.0, "uniform"]}


def case(i: int) -> dict:
    """The request of case i (StopRequest's fields), with its kind names."""
    rng = np.random.default_rng(np.random.SeedSequence(SEED, spawn_key=(i,)))  # = SeedSequence(SEED).spawn(i + 1)[i]
    length = float(math.exp(rng.uniform(math.log(0.1), math.log(20.0))))
    speed = float(rng.uniform(0.05, 2.0))
    a_max = float(math.exp(rng.uniform(math.log(0.1), math.log(3.0))))
    kind = list(FAMILIES)[int(rng.integers(len(FAMILIES)))]
    cycle = GRIDS[int(rng.integers(len(GRIDS)))]
    limit = LIMITS[int(rng.integers(len(LIMITS)))]
    family, n = FAMILIES[kind]
    request = dict(length=length, a_max=a_max, speed=speed, family=family, inputs=n, cycle_time=cycle)
    if limit == "v_max":
        request["v_max"] = float(rng.uniform(1.02, 2.0)) * speed
    elif limit == "rear":
        request["rear_limit"] = float(rng.uniform(0.0, 1.0)) * (speed ** 2 / a_max + 0.1 * length)
    elif limit == "robust":
        request["robust"] = ROBUST
    return {"index": i, "kind": kind, "limit": limit, "request": request}


def answer(entry: dict) -> dict:
    """The planner's answer to one case, and the CPU time it took (s)."""
    from cranebrake import Planner, StopRequest
    start = time.process_time()
    plan = Planner().calculate(StopRequest(**entry["request"]))
    cpu = time.process_time() - start
    cycle = entry["request"]["cycle_time"]
    cycles = None
    if plan.feasible and cycle is not None and plan.shaping_time is not None:
        cycles = int(round(plan.shaping_time / cycle))
    return {**entry, "answered": True, "feasible": bool(plan.feasible),
            "stop_time": plan.stop_time if plan.feasible else None, "shaping_time": plan.shaping_time,
            "cycles": cycles, "reason": plan.reason, "cpu_s": cpu}


def serve() -> None:
    """--serve: answer the case indices read from stdin, one JSON line each on stdout."""
    for line in sys.stdin:
        print(json.dumps(answer(case(int(line))), separators=(",", ":")), flush=True)


class Worker:
    """A --serve process; `ask` gives it a case and waits for the answer, killing it (and starting another)
    when the case's CPU time passes the budget (a signal cannot stop the planner inside a long C call)."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, *(["-S"] if sys.flags.no_site else []), __file__, "--serve"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        os.set_blocking(self.proc.stdout.fileno(), False)
        self.buffer = ""

    def cpu(self) -> float:
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def ask(self, i: int, budget: float) -> dict:
        start = self.cpu()
        self.proc.stdin.write(f"{i}\n")
        self.proc.stdin.flush()
        while "\n" not in self.buffer:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                self.buffer += self.proc.stdout.read() or ""
            elif self.cpu() - start > budget:
                spent = self.cpu() - start
                self.close()
                self.__init__()
                return {**case(i), "answered": False, "cpu_s": spent}
        line, self.buffer = self.buffer.split("\n", 1)
        return json.loads(line)

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()


def answer_all(indices, budget: float, jobs: int):
    """(answer, ...) of every case index, `jobs` workers at a time, in order of completion."""
    with ThreadPoolExecutor(jobs) as pool:
        workers = [Worker() for _ in range(jobs)]
        free = list(workers)
        lock = threading.Lock()

        def one(i):
            with lock:
                worker = free.pop()
            try:
                return worker.ask(i, budget)
            finally:
                with lock:
                    free.append(worker)

        try:
            yield from pool.map(one, indices)
        finally:
            for worker in workers:
                worker.close()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10_000, help="number of cases (default 10000)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--out", type=Path, default=OUT, help="JSON output (default tests/data/core_corpus.json)")
    ap.add_argument("--work", type=Path, default=HERE.parent / "build" / "core_corpus.jsonl",
                    help="answers so far, one JSON line per case (default build/core_corpus.jsonl)")
    ap.add_argument("--cpu-budget", type=float, default=2.0,
                    help="CPU seconds the planner may spend on a case; a case over it is stored unanswered "
                         "(default 2)")
    ap.add_argument("--revision", default=None,
                    help="the git revision of the planner this imports (recorded with the answers)")
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.serve:
        return serve()
    if args.revision is None:
        ap.error("--revision REV is required: the git revision of the planner it imports")
    args.work.parent.mkdir(parents=True, exist_ok=True)
    done = {}
    if args.work.exists():
        for line in args.work.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["index"]] = row
    entries = [case(i) for i in range(args.cases) if i not in done]
    started = time.time()
    with args.work.open("a") as work:
        for k, row in enumerate(answer_all([e["index"] for e in entries], args.cpu_budget, args.jobs)):
            done[row["index"]] = row
            work.write(json.dumps(row, separators=(",", ":")) + "\n")
            work.flush()
            if (k + 1) % 20 == 0:
                print(f"{len(done)}/{args.cases} cases, {time.time() - started:.0f} s", file=sys.stderr, flush=True)
    rows = [done[i] for i in range(args.cases)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"seed": SEED, "generator": "tests/make_core_corpus.py", "revision": args.revision,
            "planner": "cranebrake.Planner.calculate", "ranges": RANGES, "cases": args.cases,
            "cpu_budget_s": args.cpu_budget}
    args.out.write_text(json.dumps({"meta": meta, "cases": rows}, separators=(",", ":")) + "\n")
    cpu = np.array([r["cpu_s"] for r in rows])
    answered = [r for r in rows if r["answered"]]
    print(f"{len(rows)} cases, {len(answered)} answered, {sum(r['feasible'] for r in answered)} feasible, CPU {cpu.sum():.0f} s "
          f"(p50 {np.median(cpu) * 1e3:.1f} ms, max {cpu.max():.2f} s), written to {args.out}")


if __name__ == "__main__":
    main()

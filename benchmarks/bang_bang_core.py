#!/usr/bin/env python3
"""CPU time of the time-optimal stage's solves in the C core (cb_bang_bang.c: damped Newton, analytic Jacobian)
against the frozen original (tests/oracle/optimal.py: scipy.optimize.root 'hybr', MINPACK's hybrid Powell method
with a finite-difference Jacobian) in the same run, on the fine-step guesses the planner makes for a few rigs
(captured from plan_stop): the root solve alone (the switches from the guess, the solve, the acceptance tests;
the oracle's _verified stubbed out), the whole _exact_from_guess / _exact_with_holds (with the exact check), and
the whole continuous time-optimal plan. Per item the best and median of --repeats timed calls (process_time),
alternating implementations; ratios oracle / core.

  .venv/bin/python benchmarks/bang_bang_core.py [--repeats 100] [--out benchmarks/results/bang_bang_core.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracle import optimal as oracle_optimal  # noqa: E402

from cranebrake import EStopState, Rig, families, optimal, plan_stop  # noqa: E402

CASES = [  # (label, rig, state)
    ("L 0.5 m, 2 switches", Rig(0.5, 0.9), EStopState(0.27)),
    ("L 2 m, swinging start", Rig(2.0, 0.5), EStopState(1.0, 0.05, -0.1)),
    ("L 15.4 m, holds at v_max", Rig(15.4, 2.59, v_max=1.6792798507092428), EStopState(1.1022540244770687)),
    ("L 14 m, holds at v_max", Rig(14.0, 2.73, v_max=0.7152042310225646), EStopState(0.37383588671354595)),
]


def timed(fn, repeats):
    out = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return out


def compare(name, core, oracle, repeats, result):
    a, b = [], []
    for _ in range(repeats):
        a += timed(core, 1)
        b += timed(oracle, 1)
    result[name] = {"core_best_s": min(a), "core_p50_s": float(np.median(a)), "oracle_best_s": min(b),
                    "oracle_p50_s": float(np.median(b)), "ratio_best": min(b) / min(a),
                    "ratio_p50": float(np.median(b) / np.median(a)), "repeats": repeats}
    print(f"{name}: core {min(a) * 1e6:.1f} us, oracle {min(b) * 1e6:.1f} us (best), ratio {min(b) / min(a):.2f}")


def captured(rig, state):
    """(name, problem, guess) of the exact stage's solves plan_stop makes for this rig, the ones that find one."""
    seen = []
    originals = {name: getattr(optimal, name) for name in ("_exact_from_guess", "_exact_with_holds")}

    def spy(name):
        def call(problem, guess):
            out = originals[name](problem, guess)
            seen.append((name, problem, guess, out is not None))
            return out
        return call
    try:
        for name in originals:
            setattr(optimal, name, spy(name))
        plan_stop(rig, state, "time-optimal")
    finally:
        for name, fn in originals.items():
            setattr(optimal, name, fn)
    return seen


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bang_bang_core.json")
    args = parser.parse_args(argv)
    result = {"git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(), "load_before": os.getloadavg(), "items": {}}
    items = result["items"]
    unverified = lambda problem, breaks, levels, T, note="": (breaks, levels, T)  # noqa: E731
    for label, rig, state in CASES:
        for name, problem, guess, found in captured(rig, state):
            if not found:
                continue
            core_name = "cb_bang_bang_from_guess" if name == "_exact_from_guess" else "cb_hold_arcs_from_guess"
            levels = guess.p if name == "_exact_from_guess" else guess.basis.command(guess.p)[:, 0]
            head = () if name == "_exact_from_guess" else (rig.v_max,)
            saved = oracle_optimal._verified
            oracle_optimal._verified = unverified
            try:
                compare(f"{label}: root solve ({name} without the exact check)",
                        lambda: optimal._from_guess(core_name, problem, levels, guess.T, *head),
                        lambda: getattr(oracle_optimal, name)(problem, guess), args.repeats, items)
            finally:
                oracle_optimal._verified = saved
            compare(f"{label}: {name} with the exact check", lambda: getattr(optimal, name)(problem, guess),
                    lambda: getattr(oracle_optimal, name)(problem, guess), args.repeats, items)
        oracle_family = dataclasses.replace(families.FAMILIES["time-optimal"],
                                            solver=oracle_optimal.shortest_time_optimal)
        library_family = families.FAMILIES["time-optimal"]

        def with_oracle():
            families.FAMILIES["time-optimal"] = oracle_family
            try:
                plan_stop(rig, state, "time-optimal")
            finally:
                families.FAMILIES["time-optimal"] = library_family
        compare(f"{label}: whole continuous time-optimal plan", lambda: plan_stop(rig, state, "time-optimal"),
                with_oracle, max(3, args.repeats // 10), items)
    result["load_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()

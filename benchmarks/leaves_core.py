#!/usr/bin/env python3
"""CPU time of the ported leaves against their frozen originals in the same run: the robust band's rows and worst
ratio (cb_robust.c vs tests/oracle/robust.py), the impossible-stop certificate (the library: C rows and bound,
HiGHS; vs tests/oracle/impossible_stop.py) and the whole certificate in C (cb_proof_certificate). Per item the
best and median of --repeats timed calls (process_time), alternating implementations; ratios oracle / core.

  .venv/bin/python benchmarks/leaves_core.py [--repeats 200] [--out benchmarks/results/leaves_core.json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from oracle import impossible_stop as oracle_proof  # noqa: E402
from oracle import robust as oracle_robust  # noqa: E402

from cranebrake import EStopState, Rig, bases, impossible_stop, robust  # noqa: E402
from cranebrake.braking import apply_braking  # noqa: E402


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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "leaves_core.json")
    args = parser.parse_args(argv)
    result = {"git_commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                                           text=True).stdout.strip(), "load_before": os.getloadavg(), "items": {}}
    items = result["items"]
    band_args = (Rig(2.5, 0.8), 0.1, 1.1, 0.02, -0.01, 1.3, 0.004)
    band, reference = robust.RobustBand(*band_args), oracle_robust.RobustBand(*band_args)
    for label, basis in (("poly 8", bases.polynomial(3.0, 8)), ("steps 40", bases.equal_steps(3.0, 40)),
                         ("poly 8 on 10 ms", bases.polynomial(3.0, 8, 0.01))):
        p = np.linspace(-0.5, 0.5, basis.size)
        compare(f"robust rows, {label}", lambda: band.rows(basis), lambda: reference.rows(basis), args.repeats, items)
        compare(f"robust worst_ratio, {label}", lambda: band.worst_ratio(basis, p),
                lambda: reference.worst_ratio(basis, p), args.repeats, items)
    rig, state = Rig(2.0, 0.9, rear_limit=0.1), EStopState(0.27)
    stage = apply_braking(rig, state.in_travel_frame(state.travel_direction(rig.length)), None)
    for periods, repeats in ((4, 10), (20, 2)):
        a = (rig, stage.end, stage.safety_limit, periods * rig.period)
        compare(f"certificate, {periods} periods (library: all in C, the bounded dual simplex)",
                lambda: impossible_stop.certificate(*a), lambda: oracle_proof.certificate(*a), repeats, items)
    result["load_after"] = os.getloadavg()
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()

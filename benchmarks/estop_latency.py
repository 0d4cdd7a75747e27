#!/usr/bin/env python3
"""Planner time at the e-stop inside the FMU: the communication point where CraneBrakePlanner plans.

For random rigs (seeded; L ~ U[0.2, 5] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise state) and
each family, one planner FMU instance (FMPy FMU2Slave, loaded once) is reset and re-initialised per rig,
stepped once while cruising, and then the e-stop communication point is timed: set e_stop and the
measurements, get a_cmd (the planner plans here: a_cmd is a direct-feedthrough output), doStep —
exactly the calls `cranebrake_fmi.cosim`'s master makes at that point. The plan is on the cycle grid
of the 1 ms communication step (cycle_time = 0), as in every co-simulation. Every timed point must
return fmi2OK with a_cmd = -a_max (the braking stage starts at once), else the run fails.

  .venv/bin/python benchmarks/estop_latency.py [--rigs 200] [--out benchmarks/results/estop_latency.json]

Writes p50/p99/max wall time per family and the slowest rigs. Speed is not asserted anywhere.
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

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
STEP = 1e-3
FAMILIES = {"steps-3": (1, 3), "steps-4": (1, 4), "steps-5": (1, 5), "poly-4": (2, 4), "poly-5": (2, 5)}
RANGES = {"length": (0.2, 5.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}


def build(dest: Path) -> Path:
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(dest), "--no-ssp",
                           "--no-cross-check"], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(proc.stdout + proc.stderr)
    return dest / "CraneBrakePlanner.fmu"


class Planner:
    """One CraneBrakePlanner instance driven through FMPy's low-level API."""

    def __init__(self, fmu: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=tempfile.mkdtemp()),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="planner")
        self.slave.instantiate()
        self.fresh = True

    def estop_point(self, shaper: int, n: int, length: float, speed: float, a_max: float) -> float:
        """Wall time (s) of the e-stop communication point for one rig; checks the reaction."""
        s, vr = self.slave, self.vr
        if not self.fresh:
            s.reset()
        self.fresh = False
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr["L"], vr["a_max"]], [length, a_max])
        s.setInteger([vr["shaper"], vr["n_inputs"]], [shaper, n])
        s.exitInitializationMode()
        inputs = [vr["v_trolley"], vr["theta"], vr["dtheta"]]
        s.setReal(inputs, [speed, 0.0, 0.0])
        s.getReal([vr["a_cmd"]])
        s.doStep(0.0, STEP)
        t0 = time.perf_counter()
        s.setBoolean([vr["e_stop"]], [True])
        s.setReal(inputs, [speed, 0.0, 0.0])
        a = s.getReal([vr["a_cmd"]])[0]
        s.doStep(STEP, STEP)  # FMPy raises on a status other than fmi2OK
        dt = time.perf_counter() - t0
        if not abs(a + a_max) <= 1e-12 * a_max:
            raise RuntimeError(f"a_cmd = {a!r} at the e-stop, expected -a_max = {-a_max!r}")
        return dt


def percentile(x, q):
    return float(np.percentile(np.asarray(x), q))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rigs", type=int, default=200, help="random rigs per family (default 200)")
    ap.add_argument("--seed", type=int, default=20251213)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "estop_latency.json")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    rng = np.random.default_rng(args.seed)
    rigs = np.column_stack([rng.uniform(*RANGES[k], args.rigs) for k in ("length", "speed", "a_max")])
    load_before = list(os.getloadavg())
    started = _dt.datetime.now(_dt.timezone.utc)
    families = {}
    with tempfile.TemporaryDirectory() as tmp:
        planner = Planner(build(Path(tmp)))
        planner.estop_point(1, 4, 0.5, 0.27, 0.9)  # warm-up
        bar = tqdm(total=len(FAMILIES) * args.rigs, desc="e-stop points", unit="rig", file=sys.stderr)
        for name, (shaper, n) in FAMILIES.items():
            times = []
            for L, v, a in rigs:
                times.append(planner.estop_point(shaper, n, float(L), float(v), float(a)))
                bar.update()
            slow = np.argsort(times)[::-1][:5]
            families[name] = {
                "p50_s": percentile(times, 50), "p99_s": percentile(times, 99), "max_s": max(times),
                "mean_s": float(np.mean(times)),
                "slowest": [{"length": float(rigs[i, 0]), "speed": float(rigs[i, 1]), "a_max": float(rigs[i, 2]),
                             "seconds": times[i]} for i in slow],
            }
        bar.close()
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    doc = {
        "families": families,
        "step_size_s": STEP,
        "rigs": args.rigs,
        "seed": args.seed,
        "rig_ranges": RANGES,
        "measured": "set e_stop + measurements, get a_cmd (plans), doStep, through FMPy's FMU2Slave",
        "git_commit": head.stdout.strip() or None,
        "machine": {"platform": platform.platform(), "logical_cpus": os.cpu_count(),
                    "python": platform.python_version()},
        "load_average_before": load_before,
        "load_average_after": list(os.getloadavg()),
        "date": started.isoformat(timespec="seconds"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    for name, f in families.items():
        print(f"{name:8s} p50 {f['p50_s'] * 1e3:8.2f} ms  p99 {f['p99_s'] * 1e3:8.2f} ms  max {f['max_s'] * 1e3:8.2f} ms")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The planner FMU's communication points at and after the e-stop: the e-stop point, and the worst
point during the stop.

For random rigs (seeded; L ~ U[0.2, 5] m, v ~ U[0.05, 1.5] m/s, a ~ U[0.2, 2] m/s², cruise state) and
each family, one planner FMU instance (FMPy FMU2Slave, loaded once) is reset and re-initialised per rig,
stepped once while cruising, and then every communication point from the e-stop until the planner
reports rest is timed: set e_stop and the measurements, get a_cmd, doStep — exactly the calls
`cranebrake_fmi.cosim`'s master makes. The measurements come from the library's exact plant model
(`cranebrake.plant.CranePlantModel`, stepped outside the timed calls). The plan is on the cycle grid
of the 1 ms step (cycle_time = 0). The e-stop point must return fmi2OK with a_cmd = -a_max (the
braking stage starts at once), else the run fails.

Since issue 11 the FMU plans the shaping stage on a background thread while the braking stage runs:
the e-stop point no longer plans (unless t_d = 0), and the loop here runs as fast as it can, so the
point that first needs the plan waits for the rest of it: "worst point during the stop" is that wait
(a real-time host, which gives the planner the braking stage's wall time, is benchmarks/realtime_loop.py;
the same in a plain-C host, timed from C, benchmarks/chost_latency.py).

  .venv/bin/python benchmarks/estop_latency.py [--rigs 200] [--out benchmarks/results/estop_latency.json]

Writes per family p50/p99/max of the e-stop point and of the worst point during the stop, and the
slowest rigs. Speed is not asserted anywhere.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cranebrake.families import FAMILY_CODES
from fmu_build import build_fmus, percentile, run_record

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
STEP = 1e-3
FAMILIES = {name: (FAMILY_CODES[family], n) for name, family, n in (    # (the FMU's shaper code, n_inputs)
    ("steps-3", "steps", 3), ("steps-4", "steps", 4), ("steps-5", "steps", 5), ("poly-4", "poly", 4),
    ("poly-5", "poly", 5), ("time-optimal", "time-optimal", 3))}
MAX_STOP = 60.0   # s: a stop longer than this is cut (none is, in these ranges)
RANGES = {"length": (0.2, 5.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}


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

    def estop_point(self, shaper: int, n: int, length: float, speed: float, a_max: float) -> tuple:
        """(wall time of the e-stop point, of the worst point until rest, that point's index after the
        e-stop) in s / points, for one rig; checks the reaction."""
        from cranebrake.plant import CranePlantModel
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
        plant = CranePlantModel(L=length, g=9.81, x0=0.0, v0=speed, theta0=0.0, dtheta0=0.0, nonlinear=False,
                                damping=0.0)
        s.setReal(inputs, [speed, 0.0, 0.0])
        plant.step(s.getReal([vr["a_cmd"]])[0], STEP)
        s.doStep(0.0, STEP)
        times, k, t = [], 0, STEP
        while k * STEP < MAX_STOP:
            o = plant.outputs()
            t0 = time.perf_counter()
            s.setBoolean([vr["e_stop"]], [True])
            s.setReal(inputs, [o["v_trolley"], o["theta"], o["dtheta"]])
            a = s.getReal([vr["a_cmd"]])[0]
            braking = s.getBoolean([vr["braking"]])[0]
            s.doStep(t, STEP)  # FMPy raises on a status other than fmi2OK
            times.append(time.perf_counter() - t0)
            if k == 0 and not abs(a + a_max) <= 1e-12 * a_max:
                raise RuntimeError(f"a_cmd = {a!r} at the e-stop, expected -a_max = {-a_max!r}")
            if k > 0 and not braking:
                break
            plant.step(a, STEP)
            k += 1
            t += STEP
        worst = int(np.argmax(times))
        return times[0], times[worst], worst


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
        planner = Planner(build_fmus(Path(tmp), "--no-cross-check") / "CraneBrakePlanner.fmu")
        planner.estop_point(1, 4, 0.5, 0.27, 0.9)  # warm-up
        bar = tqdm(total=len(FAMILIES) * args.rigs, desc="e-stop points", unit="rig", file=sys.stderr)
        for name, (shaper, n) in FAMILIES.items():
            times, worst, where = [], [], []
            for L, v, a in rigs:
                at_estop, worst_point, index = planner.estop_point(shaper, n, float(L), float(v), float(a))
                times.append(at_estop)
                worst.append(worst_point)
                where.append(index)
                bar.update()
            slow = np.argsort(times)[::-1][:5]
            slow_stop = np.argsort(worst)[::-1][:5]
            rig_of = lambda i: {"length": float(rigs[i, 0]), "speed": float(rigs[i, 1]),  # noqa: E731
                                "a_max": float(rigs[i, 2])}
            families[name] = {
                "p50_s": percentile(times, 50), "p99_s": percentile(times, 99), "max_s": max(times),
                "mean_s": float(np.mean(times)),
                "worst_point_p50_s": percentile(worst, 50), "worst_point_p99_s": percentile(worst, 99),
                "worst_point_max_s": max(worst),
                "slowest": [{**rig_of(i), "seconds": times[i]} for i in slow],
                "slowest_during_stop": [{**rig_of(i), "seconds": worst[i], "points_after_estop": where[i]}
                                        for i in slow_stop],
            }
        bar.close()
    doc = {
        "families": families,
        "step_size_s": STEP,
        "rigs": args.rigs,
        "seed": args.seed,
        "rig_ranges": RANGES,
        "measured": "per communication point from the e-stop to rest: set e_stop + measurements, get a_cmd "
                    "and braking, doStep, through FMPy's FMU2Slave, as fast as possible (p50_s/p99_s/max_s: "
                    "the e-stop point; worst_point_*: the slowest point of each stop, the wait for the "
                    "background plan)",
        **run_record(started, load_before),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    for name, f in families.items():
        print(f"{name:12s} e-stop point p50 {f['p50_s'] * 1e3:7.3f} ms p99 {f['p99_s'] * 1e3:7.3f} ms max "
              f"{f['max_s'] * 1e3:7.3f} ms | worst point of the stop p50 {f['worst_point_p50_s'] * 1e3:8.2f} ms "
              f"p99 {f['worst_point_p99_s'] * 1e3:8.2f} ms max {f['worst_point_max_s'] * 1e3:8.2f} ms")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

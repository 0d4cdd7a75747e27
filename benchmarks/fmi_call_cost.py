#!/usr/bin/env python3
"""Per-call cost of the FMUs' FMI runtime: the same FMI calls on two builds, interleaved in one process.

For each build directory (CranePlant.fmu + CraneBrakePlanner.fmu), through FMPy's ctypes functions on
preallocated arrays (what cranebrake_fmi.cosim does): plant fmi2GetReal of its 6 outputs, plant
fmi2SetReal of a_trolley, plant fmi2DoStep (1 ms, cruising), planner fmi2SetReal of 3 measurements,
planner fmi2GetReal of a_cmd. Each timing is the best of --repeats blocks of --calls calls, the builds
measured alternately block by block (so load on the machine hits both alike); reported in µs per
call and as the ratio build / baseline.

  .venv/bin/python benchmarks/fmi_call_cost.py BUILD_DIR --baseline BASELINE_DIR [--calls 2000]
                                               [--repeats 15] [--out FILE.json]
"""
from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

PLANT_OUT = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")


class Pair:
    """Plant and planner of one build, initialised, with the call closures to time."""

    def __init__(self, build: Path, tag: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.dirs, self.slaves, vrs = [], [], []
        for model in ("CranePlant", "CraneBrakePlanner"):
            md = read_model_description(str(build / f"{model}.fmu"))
            d = extract(str(build / f"{model}.fmu"), unzipdir=tempfile.mkdtemp(prefix=f"callcost_{tag}_"))
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=model, instanceName=f"{tag}-{model}")
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            self.dirs.append(d)
            self.slaves.append(s)
            vrs.append({v.name: v.valueReference for v in md.modelVariables})
        (plant, planner), (pv, cv) = self.slaves, vrs
        out_vr = (ctypes.c_uint * 6)(*[pv[n] for n in PLANT_OUT])
        out = (ctypes.c_double * 6)()
        a_vr, a = (ctypes.c_uint * 1)(pv["a_trolley"]), (ctypes.c_double * 1)(0.0)
        m_vr = (ctypes.c_uint * 3)(*[cv[n] for n in ("v_trolley", "theta", "dtheta")])
        m = (ctypes.c_double * 3)(0.27, 0.0, 0.0)
        cmd_vr, cmd = (ctypes.c_uint * 1)(cv["a_cmd"]), (ctypes.c_double * 1)()
        pc, cc = plant.component, planner.component
        get_p, set_p, step_p = plant.fmi2GetReal, plant.fmi2SetReal, plant.fmi2DoStep
        set_c, get_c = planner.fmi2SetReal, planner.fmi2GetReal
        self.t = 0.0

        def step():
            step_p(pc, self.t, 1e-3, 1)
            self.t += 1e-3

        self.calls = {
            "plant_getReal_6": lambda: get_p(pc, out_vr, 6, out),
            "plant_setReal_1": lambda: set_p(pc, a_vr, 1, a),
            "plant_doStep": step,
            "planner_setReal_3": lambda: set_c(cc, m_vr, 3, m),
            "planner_getReal_a_cmd": lambda: get_c(cc, cmd_vr, 1, cmd),
        }

    def close(self):
        for s in self.slaves:
            s.terminate()
            s.freeInstance()
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)


def block(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("build", type=Path)
    ap.add_argument("--baseline", type=Path, required=True)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    pairs = {"build": Pair(args.build, "build"), "baseline": Pair(args.baseline, "baseline")}
    best = {k: {c: float("inf") for c in p.calls} for k, p in pairs.items()}
    for _ in range(args.repeats):
        for call in pairs["build"].calls:
            for key, pair in pairs.items():
                best[key][call] = min(best[key][call], block(pair.calls[call], args.calls))
    for pair in pairs.values():
        pair.close()
    result = {"calls_per_block": args.calls, "repeats": args.repeats,
              "us_per_call": {k: {c: v * 1e6 for c, v in d.items()} for k, d in best.items()},
              "ratio_build_over_baseline": {c: best["build"][c] / best["baseline"][c] for c in best["build"]},
              "build": str(args.build), "baseline": str(args.baseline)}
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The FMPy twin of chost.c: same scenario, same master order, same output format.

    python tests/chost/fmpy_master.py PLANT.fmu PLANNER.fmu [--t-stop 4] [--step 0.001] [--t-estop 1]

Loads both FMUs with ``fmpy.fmi2.FMU2Slave`` (in this Python process, so libpython is already
there), sets plant L = 0.5, v0 = 0.27 and planner L = 0.5, a_max = 0.9 in initialization mode,
and at every communication point t_k = k*h (k = 0..N): get plant outputs -> set planner inputs
(e_stop = t_k >= t_estop, a_ref = 0, v_trolley, theta, dtheta) -> get a_cmd, braking -> set plant
a_trolley -> doStep(planner, t_k, h), doStep(plant, t_k, h) (k < N).

Prints the CSV ``t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking`` and the same
``# key=value`` summary lines as chost (reals as repr(), which round-trips like %.17g).
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

COLUMNS = ("t", "a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "braking")


def _slave(fmu: str, name: str):
    md = read_model_description(fmu)
    unzipdir = extract(fmu)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    return slave, {v.name: v.valueReference for v in md.modelVariables}, unzipdir


def run(plant_fmu: str, planner_fmu: str, t_stop: float = 4.0, h: float = 1e-3, t_estop: float = 1.0):
    """Return (rows, summary) of the default scenario."""
    plant, pv, d1 = _slave(plant_fmu, "plant")
    planner, cv, d2 = _slave(planner_fmu, "planner")
    try:
        for s in (plant, planner):
            s.instantiate()
            s.setupExperiment(startTime=0.0, stopTime=t_stop)
        for s in (plant, planner):
            s.enterInitializationMode()
        plant.setReal([pv["L"], pv["v0"]], [0.5, 0.27])
        planner.setReal([cv["L"], cv["a_max"]], [0.5, 0.9])
        for s in (plant, planner):
            s.exitInitializationMode()

        outs = [pv[n] for n in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload")]
        ins = [cv[n] for n in ("a_ref", "v_trolley", "theta", "dtheta")]
        n = round(t_stop / h)
        rows = []
        max_xp, t_max_xp, x_at_estop = -math.inf, 0.0, math.nan
        for k in range(n + 1):
            t = k * h
            x, v, theta, dtheta, xp = plant.getReal(outs)
            e_stop = t >= t_estop
            planner.setBoolean([cv["e_stop"]], [e_stop])
            planner.setReal(ins, [0.0, v, theta, dtheta])
            (a_cmd,) = planner.getReal([cv["a_cmd"]])
            (braking,) = planner.getBoolean([cv["braking"]])
            plant.setReal([pv["a_trolley"]], [a_cmd])
            rows.append((t, a_cmd, x, v, theta, dtheta, xp, int(bool(braking))))
            if e_stop and math.isnan(x_at_estop):
                x_at_estop = x
            if xp > max_xp:
                max_xp, t_max_xp = xp, t
            if k < n:
                planner.doStep(t, h)
                plant.doStep(t, h)
        safety, stop, residual = planner.getReal([cv[n] for n in ("safety_limit", "stop_time", "residual_swing")])
        (feasible,) = planner.getBoolean([cv["plan_feasible"]])
        summary = {"max_x_payload": max_xp, "t_max_x_payload": t_max_xp,
                   "payload_excursion": max_xp - x_at_estop, "safety_limit": safety,
                   "stop_time": stop, "residual_swing": residual, "plan_feasible": int(bool(feasible))}
        for s in (planner, plant):
            s.terminate()
            s.freeInstance()
        return rows, summary
    finally:
        shutil.rmtree(d1, ignore_errors=True)
        shutil.rmtree(d2, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("plant")
    ap.add_argument("planner")
    ap.add_argument("--t-stop", type=float, default=4.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--t-estop", type=float, default=1.0)
    args = ap.parse_args(argv)
    rows, summary = run(args.plant, args.planner, args.t_stop, args.step, args.t_estop)
    out = sys.stdout
    out.write(",".join(COLUMNS) + "\n")
    for row in rows:
        out.write(",".join(repr(float(v)) for v in row[:-1]) + f",{row[-1]}\n")
    for key, value in summary.items():
        out.write(f"# {key}={value if isinstance(value, int) else repr(float(value))}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

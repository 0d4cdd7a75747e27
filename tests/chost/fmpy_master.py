"""The FMPy twin of chost.c: same scenario, same master order, same output format.

    python tests/chost/fmpy_master.py PLANT.fmu PLANNER.fmu [--t-stop 4] [--step 0.001] [--t-estop 1]

Loads both FMUs with FMPy's ``FMU2Slave`` (in this Python process, so libpython is already there), sets
plant L = 0.5, v0 = 0.27 and planner L = 0.5, a_max = 0.9 before initialization mode, and runs our
master (``cranebrake_fmi.loop.MasterLoop``) with chost's clock: at every communication point
t_k = k*h (k = 0..N): get plant outputs -> set planner inputs (e_stop = t_k >= t_estop, v_trolley,
theta, dtheta; a_ref keeps its start value 0) -> get a_cmd, braking -> set plant a_trolley ->
doStep(planner, t_k, h), doStep(plant, t_k, h) (k < N).

Prints the CSV ``t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking`` and the same
``# key=value`` summary lines as chost (reals as repr(), which round-trips like %.17g).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from cranebrake_fmi.hosting import HostedFmu
from cranebrake_fmi.master import Clock, MasterLoop, first_point, initialise

COLUMNS = ("t", "a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "braking")
PARAMETERS = {"plant": {"L": 0.5, "v0": 0.27}, "planner": {"L": 0.5, "a_max": 0.9}}


def run(plant_fmu: str, planner_fmu: str, t_stop: float = 4.0, h: float = 1e-3, t_estop: float = 1.0):
    """Return (rows, summary) of the default scenario."""
    fmus = []
    try:
        for fmu, name in ((plant_fmu, "plant"), (planner_fmu, "planner")):
            fmus.append(HostedFmu(fmu, name, logging=False))
        plant, planner = fmus
        initialise(fmus, PARAMETERS, 0.0, t_stop)
        n = round(t_stop / h)
        loop = MasterLoop(planner, plant, Clock(h, accumulate=False), n, first_point(lambda k: k * h >= t_estop))
        loop.advance()
        out, braking = loop.series()
        t = np.arange(n + 1) * h
        rows = [(t[k], *out[k, :6], int(braking[k])) for k in range(n + 1)]
        k_max = int(np.argmax(out[:, 5]))                     # the first largest payload position
        max_xp, x_at_estop = float(out[k_max, 5]), float(out[loop.k_e, 1])
        safety, stop, residual = planner.slave.getReal([planner.vr(v) for v in
                                                        ("safety_limit", "stop_time", "residual_swing")])
        (feasible,) = planner.slave.getBoolean([planner.vr("plan_feasible")])
        summary = {"max_x_payload": max_xp, "t_max_x_payload": float(t[k_max]),
                   "payload_excursion": max_xp - x_at_estop, "safety_limit": safety,
                   "stop_time": stop, "residual_swing": residual, "plan_feasible": int(bool(feasible))}
        for fmu in (planner, plant):
            fmu.slave.terminate()
        return rows, summary
    finally:
        for fmu in fmus:
            fmu.close()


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

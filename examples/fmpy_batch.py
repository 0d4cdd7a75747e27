#!/usr/bin/env python3
"""Batch e-stops over cable lengths with plain FMPy: one extracted FMU pair, results to CSV.

What an integrator writes without cranebrake's own master: extract CraneBrakePlanner.fmu and CranePlant.fmu
once, instantiate each once, and for every cable length reset both, set the parameters, run the closed loop
(Gauss-Seidel: plant outputs -> planner inputs -> planner a_cmd -> plant input -> step both) at a fixed 1 ms
step, and keep one row of results (the payload excursion as sampled at the communication points). Needs
only fmpy (and numpy/scipy for the FMUs).

    .venv/bin/python build_fmu.py
    .venv/bin/python examples/fmpy_batch.py --build-dir build --lengths 0.3 0.5 1.0 2.0 --out build/batch.csv
"""
from __future__ import annotations

import argparse
import csv
import math
import shutil
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

COLUMNS = ("length", "speed", "stop_time", "predicted_stop_time", "safety_limit", "payload_max_excursion",
           "residual_swing", "final_trolley_velocity", "plan_feasible")


class Loaded:
    """One FMU, extracted and instantiated once; `vr` maps variable names to value references."""

    def __init__(self, path: Path, name: str):
        md = read_model_description(str(path))
        self.unzipdir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()

    def start(self, stop_time: float, reals: dict, integers: dict = None) -> None:
        """fmi2Reset, then the experiment, parameters and initialization of one run."""
        self.slave.reset()
        self.slave.setupExperiment(startTime=0.0, stopTime=stop_time)
        if reals:
            self.slave.setReal([self.vr[n] for n in reals], list(reals.values()))
        if integers:
            self.slave.setInteger([self.vr[n] for n in integers], list(integers.values()))
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def one_stop(planner: Loaded, plant: Loaded, length: float, speed: float, a_max: float, estop_time: float,
             step: float, settle: float = 1.0, horizon: float = 30.0) -> dict:
    """One e-stop at `estop_time`; the run ends `settle` s after the planner reports rest."""
    planner.start(horizon, {"L": length, "a_max": a_max}, {"shaper": 1, "n_inputs": 4})
    plant.start(horizon, {"L": length, "v0": speed})
    p, q = planner.vr, plant.vr
    outputs = [q[n] for n in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload")]
    k, t, x_p0, x_p_max, rest_at = 0, 0.0, None, -math.inf, None
    while True:
        t = k * step
        x, v, theta, dtheta, x_p = plant.slave.getReal(outputs)
        estop = t >= estop_time - 1e-9 * step
        planner.slave.setBoolean([p["e_stop"]], [estop])
        planner.slave.setReal([p["v_trolley"], p["theta"], p["dtheta"]], [v, theta, dtheta])
        (a_cmd,) = planner.slave.getReal([p["a_cmd"]])
        (braking,) = planner.slave.getBoolean([p["braking"]])
        if estop:
            x_p0 = x_p if x_p0 is None else x_p0
            x_p_max = max(x_p_max, x_p - x_p0)
            if not braking and rest_at is None and t > estop_time:
                rest_at = t
        if rest_at is not None and t >= rest_at + settle or t >= horizon:
            break
        plant.slave.setReal([q["a_trolley"]], [a_cmd])
        planner.slave.doStep(t, step)
        plant.slave.doStep(t, step)
        k += 1
    predicted, limit, residual = planner.slave.getReal([p["stop_time"], p["safety_limit"], p["residual_swing"]])
    (feasible,) = planner.slave.getBoolean([p["plan_feasible"]])
    w = math.sqrt(9.81 / length)
    return {"length": length, "speed": speed,
            "stop_time": None if rest_at is None else rest_at - estop_time, "predicted_stop_time": predicted,
            "safety_limit": limit, "payload_max_excursion": x_p_max,
            "residual_swing": math.hypot(theta, dtheta / w), "final_trolley_velocity": v, "plan_feasible": feasible}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build-dir", type=Path, default=Path("build"), help="folder of the two FMUs (default build)")
    ap.add_argument("--lengths", type=float, nargs="+", default=[0.3, 0.5, 1.0, 2.0], help="cable lengths [m]")
    ap.add_argument("--speed", type=float, default=0.27, help="trolley speed at the e-stop [m/s] (default 0.27)")
    ap.add_argument("--a-max", type=float, default=0.9, help="acceleration limit [m/s²] (default 0.9)")
    ap.add_argument("--estop-time", type=float, default=1.0, help="e-stop time [s] (default 1)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 0.001)")
    ap.add_argument("--out", type=Path, default=Path("build/batch.csv"), help="CSV file (default build/batch.csv)")
    args = ap.parse_args(argv)
    planner = Loaded(args.build_dir / "CraneBrakePlanner.fmu", "planner")
    plant = Loaded(args.build_dir / "CranePlant.fmu", "plant")
    try:
        rows = [one_stop(planner, plant, L, args.speed, args.a_max, args.estop_time, args.step) for L in args.lengths]
    finally:
        planner.close()
        plant.close()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    for r in rows:
        print(f"L = {r['length']:g} m: stop {r['stop_time']:.3f} s, excursion {r['payload_max_excursion']:.6f} m "
              f"(X = {r['safety_limit']:.6f} m), residual swing {r['residual_swing']:.1e} rad")
    print(f"{len(rows)} rows written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python3
"""Communication steps per second: our FMPy master on planner + plant vs a bare FMPy master loop.

Three timings of the same number of communication steps (default 5000 steps of 1 ms, e-stop at
0.5 s so the planner plans once and then replays its plan):

  ours          `CosimSession.run(Scenario)` of cranebrake_fmi.cosim — CraneBrakePlanner + CranePlant
                (FMUs loaded once; instantiate, initialise, step, record, metrics each run);
  bare trivial  the plainest FMPy master loop (FMU2Slave; set inputs, doStep, get outputs, store in a
                preallocated array) over two trivial pythonfmu FMUs with the same interface shape
                (benchmarks/trivial_fmus/, built into a temporary folder). `Bare` is a deliberately
                bare, independent baseline: it does not use our master (cranebrake_fmi.master), so it
                measures what a plain FMPy loop costs, not a copy of ours;
  bare real     the same bare loop over our two real FMUs (a diagnostic: it separates the master's
                own cost, ours / bare real, from the work inside the FMUs; bare real / bare trivial
                is what the FMUs' own per-step work and the plan cost).

Both masters make the same FMI calls per communication point (get 6 plant outputs, set e_stop,
set 3 measurements, get a_cmd, get braking, set a_trolley, doStep planner, doStep plant); the bare
loop through FMU2Slave's convenience methods (a ctypes array and a list per call), ours on
preallocated buffers (see cranebrake_fmi.loop.MasterLoop, the one loop of cosim, the cross-check
recording and the C-host twin).

cosim_throughput_ratio = ours / bare trivial over the full run, the plan included (target ≥ 0.7).
Each timing is the best of --repeats runs after one warm-up run. Also recorded: our run split at
the e-stop (steps/s while cruising, the one communication point where the planner plans, steps/s
while it replays the plan; each the best of max(1, repeats // 2 + 1) split runs, taken separately,
since the short cruise window is the most sensitive to a loaded machine), and the steps/s of all
the other communication points, the plan point left out — which shows where the time goes.

  .venv/bin/python benchmarks/cosim_throughput.py [--steps 5000] [--repeats 5]
                                                  [--out benchmarks/results/cosim_throughput.json]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fmu_build import build_fmus

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
TRIVIAL = HERE / "trivial_fmus"
TARGET = 0.7
STEP = 1e-3
ESTOP = 0.5

PLANT_OUT = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")
CTRL_IN = ("v_trolley", "theta", "dtheta")


def build_trivial(dest: Path) -> dict:
    from pythonfmu import FmuBuilder
    out = {}
    for script in sorted(TRIVIAL.glob("*.py")):
        out[script.stem] = Path(FmuBuilder.build_FMU(script, dest=dest, needsExecutionTool=False))
    return out


def build_real(dest: Path) -> dict:
    build_fmus(dest)
    return {"CraneBrakePlanner": dest / "CraneBrakePlanner.fmu", "CranePlant": dest / "CranePlant.fmu"}


class Bare:
    """The plainest FMPy co-simulation master for a controller FMU and a plant FMU: the benchmark's
    deliberately bare baseline, kept independent of our master on purpose."""

    def __init__(self, controller: Path, plant: Path, ctrl_params: dict, plant_params: dict):
        from fmpy import extract, read_model_description
        self.parts = []
        for path, params, name in ((controller, ctrl_params, "controller"), (plant, plant_params, "plant")):
            md = read_model_description(str(path))
            self.parts.append(dict(md=md, dir=extract(str(path), unzipdir=tempfile.mkdtemp(prefix="bare_")),
                                   params=params, name=name,
                                   vr={v.name: v.valueReference for v in md.modelVariables},
                                   types={v.name: v.type for v in md.modelVariables}))

    def run(self, steps: int, h: float = STEP):
        from fmpy.fmi2 import FMU2Slave
        fmus = []
        for p in self.parts:
            fmu = FMU2Slave(guid=p["md"].guid, unzipDirectory=p["dir"],
                            modelIdentifier=p["md"].coSimulation.modelIdentifier, instanceName=p["name"])
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            for k, v in p["params"].items():
                t = p["types"][k]
                setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}[t]
                setter([p["vr"][k]], [v])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmus.append(fmu)
        ctrl, plant = fmus
        cvr, pvr = self.parts[0]["vr"], self.parts[1]["vr"]
        # the same FMI calls per communication point as cranebrake_fmi.loop.MasterLoop:
        # get plant outputs, set e_stop + 3 measurements, get a_cmd and braking, set a_trolley, 2 doSteps
        c_in = [cvr[n] for n in CTRL_IN]
        c_estop, c_out, c_braking = [cvr["e_stop"]], [cvr["a_cmd"]], [cvr["braking"]]
        p_in = [pvr["a_trolley"]]
        p_out = [pvr[n] for n in PLANT_OUT]
        rows = np.zeros((steps + 1, 1 + len(PLANT_OUT)))
        braking = np.zeros(steps + 1, dtype=bool)
        estop = np.arange(steps + 1) * h >= ESTOP - 1e-9 * h
        t = 0.0
        for k in range(steps + 1):
            y = plant.getReal(p_out)
            ctrl.setBoolean(c_estop, [bool(estop[k])])
            ctrl.setReal(c_in, y[1:4])
            a = ctrl.getReal(c_out)[0]
            braking[k] = ctrl.getBoolean(c_braking)[0]
            rows[k, 0] = a
            rows[k, 1:] = y
            if k < steps:
                plant.setReal(p_in, [a])
                ctrl.doStep(t, h)
                plant.doStep(t, h)
                t += h
        for fmu in fmus:
            fmu.terminate()
            fmu.freeInstance()
        return rows


def best_rate(fn, steps: int, repeats: int) -> tuple[float, list]:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return steps / min(times), times


def phases(session, scenario) -> dict:
    """Our master's run split at the e-stop: steps/s while cruising (planner passes a_ref through),
    the communication point where the planner plans, steps/s while it replays the plan."""
    k_e = scenario.estop_index
    run = session.start(scenario)
    t0 = time.perf_counter()
    run.advance(k_e)                      # points 0 .. k_e - 1: before the e-stop
    t1 = time.perf_counter()
    run.advance(1)                        # point k_e: the e-stop latches, the planner plans
    t2 = time.perf_counter()
    run.advance()                         # the rest: replaying the plan, then at rest
    t3 = time.perf_counter()
    run.result()
    rest = run.n - k_e
    return {"cruise_steps_per_s": k_e / (t1 - t0), "plan_point_s": t2 - t1,
            "after_estop_steps_per_s": rest / (t3 - t2),
            "excluding_plan_point_steps_per_s": (run.n - 1) / ((t1 - t0) + (t3 - t2))}


def best_phases(session, scenario, runs: int) -> dict:
    """`phases` over `runs` runs, each figure the best of the runs (rates: max; plan point: min)."""
    splits = [phases(session, scenario) for _ in range(runs)]
    return {key: (min if key == "plan_point_s" else max)(d[key] for d in splits) for key in splits[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="communication steps per run (default 5000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per master, best is kept (default 5)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "cosim_throughput.json")
    args = ap.parse_args(argv)
    from cranebrake_fmi.cosim import CosimSession, Scenario

    stop = args.steps * STEP
    scenario = Scenario(length=0.5, speed=0.27, a_max=0.9, family="steps", inputs=4, estop_time=ESTOP,
                        step=STEP, sim_end=stop)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="cranebrake_tp_") as tmp:
        tmp = Path(tmp)
        real = build_real(tmp / "real")
        trivial = build_trivial(tmp / "trivial")
        session = CosimSession(build_dir=str(tmp / "real"))
        result = session.run(scenario)
        n_ours = _steps_of(result, args.steps)
        ours, ours_times = best_rate(lambda: session.run(scenario), n_ours, args.repeats)
        split = best_phases(session, scenario, max(1, args.repeats // 2 + 1))
        bare_t = Bare(trivial["BenchTrivialController"], trivial["BenchTrivialPlant"], {}, {"v0": 0.27})
        bare_trivial, bare_trivial_times = best_rate(lambda: bare_t.run(args.steps), args.steps, args.repeats)
        bare_r = Bare(real["CraneBrakePlanner"], real["CranePlant"],
                      {"L": 0.5, "a_max": 0.9, "shaper": 1, "n_inputs": 4},
                      {"L": 0.5, "v0": 0.27})
        bare_real, bare_real_times = best_rate(lambda: bare_r.run(args.steps), args.steps, args.repeats)
        metrics = result.metrics()
    ratio = ours / bare_trivial
    doc = {
        "cosim_throughput_ratio": ratio,
        "target": TARGET,
        "meets_target": ratio >= TARGET,
        "ours_steps_per_s": ours,
        "bare_trivial_steps_per_s": bare_trivial,
        "bare_real_fmus_steps_per_s": bare_real,
        "master_overhead_ratio_ours_vs_bare_real": ours / bare_real,
        "ours_phases": split,
        "ours_steady_steps_per_s_vs_bare_trivial": {
            "cruise": split["cruise_steps_per_s"] / bare_trivial,
            "after_estop": split["after_estop_steps_per_s"] / bare_trivial,
            "excluding_plan_point": split["excluding_plan_point_steps_per_s"] / bare_trivial},
        "steps": {"ours": n_ours, "bare": args.steps, "step_size_s": STEP, "estop_time_s": ESTOP},
        "times_s": {"ours": ours_times, "bare_trivial": bare_trivial_times, "bare_real": bare_real_times},
        "scenario_metrics": metrics,
        "machine": {"platform": platform.platform(), "logical_cpus": os.cpu_count(),
                    "python": sys.version.split()[0]},
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2, default=str) + "\n")
    print(f"ours {ours:,.0f} steps/s, bare trivial {bare_trivial:,.0f} steps/s, bare real {bare_real:,.0f} "
          f"steps/s; ratio {ratio:.3f} (target {TARGET}): {'meets' if ratio >= TARGET else 'MISSES'}; "
          f"master overhead ours/bare-real {ours / bare_real:.3f}; ours cruising "
          f"{split['cruise_steps_per_s']:,.0f} steps/s, after the e-stop {split['after_estop_steps_per_s']:,.0f} "
          f"steps/s, planning point {split['plan_point_s'] * 1e3:.0f} ms, all but the planning point "
          f"{split['excluding_plan_point_steps_per_s']:,.0f} steps/s "
          f"({split['excluding_plan_point_steps_per_s'] / bare_trivial:.3f}x); wrote {args.out}")
    return 0


def _steps_of(result, default: int) -> int:
    """Communication steps the session took (from the result's time axis when it exposes one)."""
    for attr in ("steps", "n_steps"):
        if hasattr(result, attr):
            return int(getattr(result, attr))
    time_axis = getattr(result, "time", None)
    if time_axis is not None:
        return max(1, len(time_axis) - 1)
    return default


if __name__ == "__main__":
    sys.exit(main())

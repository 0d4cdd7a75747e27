#!/usr/bin/env python3
"""Fig. 7 of the paper (braking time, payload max displacement, swing amplitude, trolley speed) from the CLI.

Runs `cranebrake compare --json` and `cranebrake plan --json` for L = 0.2 and 0.5 m (v = 0.27 m/s,
a = 0.9 m/s²) and prints one markdown table per length. "End of braking" is t_d for the proposed
method (the braking stage, eq. 11) and the end of the command for TORB and ZV (they have no shaping
stage). Swing amplitude at t_d is 2 (a/g) sin(α/2) from the plan's α (free swing after a -a pulse of
length α/ω, from rest); it is cross-checked against the plan's own response at t_d. Terminal trolley
speed at t_d is v - a t_d. Payload excursion is measured from the trolley's position at the e-stop.

  .venv/bin/python docs/scripts/fig7_table.py [--v-max 0.27]
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

from cranebrake import EStopState, Rig, plan_stop
from cranebrake.baselines import all_baselines

CLI = str(Path(sys.executable).with_name("cranebrake"))
V, A, G = 0.27, 0.9, 9.81


def run(*args):
    """One CLI call with --json (exit status 1 = infeasible plan, still one JSON object on stdout)."""
    proc = subprocess.run([CLI, *args, "--json"], check=False, capture_output=True, text=True)
    if not proc.stdout.strip():
        raise RuntimeError(f"{' '.join([CLI, *args])} printed no JSON:\n{proc.stderr}")
    return json.loads(proc.stdout)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--v-max", type=float, default=None)
    p.add_argument("--lengths", type=float, nargs="+", default=[0.2, 0.5])
    args = p.parse_args()
    extra = ["--v-max", str(args.v_max)] if args.v_max else []
    for L in args.lengths:
        rig_args = ["--length", str(L), "--speed", str(V), "--a-max", str(A), *extra]
        rows = {r["name"]: r for r in run("compare", *rig_args)["rows"]}
        rig, state = Rig(L, A, G, args.v_max), EStopState(V)
        base = {b.name: b for b in all_baselines(rig, state)}
        print(f"\nL = {L} m (w = {rig.omega:.4f} rad/s, period {rig.period:.4f} s)"
              + (f", v_max = {args.v_max}" if args.v_max else ""))
        print("| method | end of braking [s] | time to rest [s] | payload max excursion [m] | "
              "swing amp. at end of braking [rad] | trolley speed at end of braking [m/s] | residual swing [rad] |")
        print("|---|---|---|---|---|---|---|")
        for family, n in [("steps", 3), ("steps", 4), ("steps", 5), ("poly", 3), ("poly", 4), ("poly", 5)]:
            o = run("plan", *rig_args, "--family", family, "--inputs", str(n))
            td = o["braking_time"]
            amp = 2 * A / G * math.sin(o["alpha"] / 2)
            v_td = V - A * td
            plan = plan_stop(rig, state, family, n)
            s = plan.at_time(td)  # cross-check with the planner's exact response
            amp_check = math.hypot(float(s.theta), float(s.dtheta) / rig.omega)
            assert abs(amp - amp_check) < 1e-9 and abs(v_td - float(s.velocity)) < 1e-9, (amp, amp_check)
            if not o["feasible"]:
                print(f"| proposed-{family}-{n} | {td:.4f} | infeasible | – | {amp:.4f} | {v_td:+.4f} | – |")
                continue
            print(f"| proposed-{family}-{n} | {td:.4f} | {o['stop_time']:.4f} | {o['payload_max_excursion']:.6f} | "
                  f"{amp:.4f} | {v_td:+.4f} | {o['residual_swing_amplitude']:.1e} |")
        for name in ("torb", "zv", "time-optimal-zv"):
            r, b = rows[name], base[name]
            print(f"| {name} | {r['stop_time']:.4f} | {r['stop_time']:.4f}{' (swings on)' if name == 'torb' else ''} | "
                  f"{r['payload_max_excursion']:.6f} | {r['residual_swing_amplitude']:.4f} | "
                  f"{b.final_trolley_velocity:+.4f} | {r['residual_swing_amplitude']:.1e} |")
        X = rows["proposed-steps-4"]["payload_max_excursion"]
        for name in ("torb", "zv", "time-optimal-zv"):
            print(f"excursion of the proposed method vs {name}: "
                  f"{100 * (1 - X / rows[name]['payload_max_excursion']):.2f} % less")


if __name__ == "__main__":
    main()

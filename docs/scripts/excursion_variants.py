#!/usr/bin/env python3
"""Payload max excursion of the proposed stop vs TORB and ZV-type stops, on the linear AND nonlinear plant.

Each command (the planner's steps-4 plan, the library's TORB / ZV / time-optimal ZV, and a "full-a ZV":
two -a pulses of v/(2a) at 0 and π/ω) is integrated with cranebrake.verify.simulate for 10 s, and the
largest payload position x_p = u - L sin θ (nonlinear) or u - L θ (linear) is reported, measured from
the trolley's position at the e-stop. Used to test which reading reproduces the paper's 1.4 % / 7.8 %.

  .venv/bin/python docs/scripts/excursion_variants.py
"""
import math

from cranebrake import EStopState, Rig, plan_stop
from cranebrake.baselines import all_baselines
from cranebrake.verify import simulate

V, A = 0.27, 0.9


def excursion(segments, L, nonlinear):
    return float(simulate(segments, L, speed=V, t_end=10.0, dt=1e-4, nonlinear=nonlinear).x_payload.max())


for L in (0.2, 0.5):
    rig, state = Rig(L, A), EStopState(V)
    w = rig.omega
    base = {b.name: [s.as_dict() for s in b.segments] for b in all_baselines(rig, state)}
    h = V / (2 * A)
    commands = {
        "proposed-steps-4": [s.as_dict() for s in plan_stop(rig, state, "steps", 4).segments],
        "torb": base["torb"], "zv (½,½ of the TORB pulse)": base["zv"],
        "zv full-a (two -a pulses of v/2a)": [dict(start=0, end=h, coefficients=[-A]),
                                              dict(start=h, end=math.pi / w, coefficients=[0.0]),
                                              dict(start=math.pi / w, end=math.pi / w + h, coefficients=[-A])],
        "time-optimal-zv": base["time-optimal-zv"],
    }
    ex = {k: (excursion(c, L, False), excursion(c, L, True)) for k, c in commands.items()}
    p_lin, p_nl = ex["proposed-steps-4"]
    print(f"L = {L} m")
    print("| command | excursion linear [m] | excursion nonlinear [m] | proposed less, linear | proposed less, nonlinear |")
    print("|---|---|---|---|---|")
    for k, (lin, nl) in ex.items():
        print(f"| {k} | {lin:.6f} | {nl:.6f} | {100 * (1 - p_lin / lin):.2f} % | {100 * (1 - p_nl / nl):.2f} % |")

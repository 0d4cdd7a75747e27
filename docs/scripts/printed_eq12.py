#!/usr/bin/env python3
"""The paper's eqs. 12a/12b/12c (3-step case, eq. 16) solved exactly as printed, then simulated.

For a shaping time T (Δt = T/3, t_f = t_d + T) the printed system is

    Σ_k A_k β_k = a (1 - cos ω t_f)         β_k = cos(ω(N-k)Δt) - cos(ω(N-k+1)Δt)      (12a)
    Σ_k A_k γ_k = a sin ω t_f               γ_k = -sin(ω(N-k)Δt) + sin(ω(N-k+1)Δt)     (12b)
    Δt Σ_k A_k  = a t_d - v_c                                                          (12c)

and the corrected one (method.md §3) replaces the right-hand sides of 12a/12b by
a (cos ωT - cos ω t_f) and a (sin ω t_f - sin ωT): the printed ones are the response of a braking
deceleration -a that never ends. The command (-a on [0, t_d], then the 3 steps) is integrated with
cranebrake.verify.simulate (scipy DOP853 on the plant ODE, no planner code) and the residual swing
amplitude sqrt(θ² + (θ'/ω)²) at t_f is printed. Expected for the printed version: 2 (a/g) |sin(ωT/2)|
(v_c drops out), zero only when T is a whole number of swing periods.

  .venv/bin/python docs/scripts/printed_eq12.py [--speed 0.27] [--a-max 0.9] [--lengths 0.2 0.5]
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import brentq

from cranebrake import EStopState, Rig, plan_stop
from cranebrake.verify import simulate

G = 9.81


def braking_time(L, v, a):
    w = math.sqrt(G / L)
    alpha = brentq(lambda x: x - math.sin(x) - w * v / a, 0.0, w * v / a + 2.0, xtol=1e-15)
    return alpha / w


def steps_3(L, v, a, T, printed: bool):
    """(A_1, A_2, A_3) from eq. 16 with the printed or the corrected right-hand sides."""
    w, td, N = math.sqrt(G / L), braking_time(L, v, a), 3
    dt, tf = T / N, braking_time(L, v, a) + T
    k = np.arange(1, N + 1)
    beta = np.cos(w * (N - k) * dt) - np.cos(w * (N - k + 1) * dt)
    gamma = -np.sin(w * (N - k) * dt) + np.sin(w * (N - k + 1) * dt)
    phi = np.vstack([beta, gamma, np.ones(N)])
    if printed:
        rhs = [a * (1 - math.cos(w * tf)), a * math.sin(w * tf), (a * td - v) / dt]
    else:
        rhs = [a * (math.cos(w * T) - math.cos(w * tf)), a * (math.sin(w * tf) - math.sin(w * T)), (a * td - v) / dt]
    return np.linalg.solve(phi, rhs), td


def residual(L, v, a, T, printed: bool, nonlinear: bool = False):
    A, td = steps_3(L, v, a, T, printed)
    edges = td + T / 3 * np.arange(4)
    segments = [{"start": 0.0, "end": td, "coefficients": [-a]}]
    segments += [{"start": edges[j], "end": edges[j + 1], "coefficients": [A[j]]} for j in range(3)]
    tr = simulate(segments, L, G, speed=v, dt=1e-3, nonlinear=nonlinear)
    return tr.swing_amplitude(L, G), tr.v[-1], float(np.max(np.abs(A))), tr.x_payload.max()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--speed", type=float, default=0.27)
    p.add_argument("--a-max", type=float, default=0.9)
    p.add_argument("--lengths", type=float, nargs="+", default=[0.2, 0.5])
    args = p.parse_args()
    v, a = args.speed, args.a_max
    print(f"v_c = {v} m/s, a_max = {a} m/s², g = {G}; residual swing amplitude at t_f (rad), linear plant")
    print(f"{'L [m]':>6} {'T [s]':>8} {'T source':>22} {'printed':>10} {'formula':>10} {'corrected':>10} "
          f"{'v(t_f) printed':>16} {'max|A_k| pr.':>12}")
    for L in args.lengths:
        rig = Rig(L, a, G)
        w, period = rig.omega, rig.period
        plan = plan_stop(rig, EStopState(v), "steps", 3)
        cases = [(plan.shaping_time, "planner's shortest T")] if plan.feasible else []
        cases += [(f * period, f"{f:g} swing periods") for f in (0.5, 1.0, 1.3, 2.5)]
        for T, source in cases:
            pr, v_end, amax, _ = residual(L, v, a, T, True)
            co, _, _, _ = residual(L, v, a, T, False)
            formula = 2 * a / G * abs(math.sin(w * T / 2))
            print(f"{L:6.3f} {T:8.4f} {source:>22} {pr:10.4f} {formula:10.4f} {co:10.2e} {v_end:16.2e} {amax:12.4f}")
        # sweep T over 0.2 .. 3 periods (away from the singular times ωT = 3kπ)
        Ts = np.linspace(0.2, 3.0, 57) * period
        Ts = [T for T in Ts if abs(math.remainder(w * T, 3 * math.pi)) > 0.05]
        amps = [residual(L, v, a, T, True)[0] for T in Ts]
        print(f"{L:6.3f}  sweep T = 0.2..3 periods ({len(Ts)} values): printed residual "
              f"{min(amps):.4f} .. {max(amps):.4f} rad (bound 2a/g = {2 * a / G:.4f})")
    pr_nl = residual(0.5, v, a, plan_stop(Rig(0.5, a, G), EStopState(v), "steps", 3).shaping_time, True, True)[0]
    print(f"nonlinear plant, L = 0.5 m, planner's T: printed residual {pr_nl:.4f} rad")


if __name__ == "__main__":
    main()

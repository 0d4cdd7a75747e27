#!/usr/bin/env python3
"""Independent scan of the N = 3 shaping stage (3 steps / degree-2 polynomial), sharing no code with
cranebrake: for each shaping time T on a grid, solve the corrected end conditions (method.md §3; exact
moments for steps, composite Gauss quadrature for the polynomial), then check |u''| ≤ a, u ≤ X, x_p ≤ X
(and |u'| ≤ v_max if given) on a dense grid, integrating the linear plant with the trapezoid rule.
Prints the first T on the grid that meets every limit, if any; --envelope also prints the smallest
peak |u''| found in each swing period.

  .venv/bin/python docs/scripts/n3_scan.py --length 0.5 [--v-max 0.27] [--family poly] [--periods 20]
                                           [--from-periods 0] [--per-period 256] [--envelope]
"""
import argparse
import math

import numpy as np
from scipy.optimize import brentq

p = argparse.ArgumentParser()
p.add_argument("--length", type=float, required=True)
p.add_argument("--speed", type=float, default=0.27)
p.add_argument("--a-max", type=float, default=0.9)
p.add_argument("--v-max", type=float, default=None)
p.add_argument("--family", choices=["steps", "poly"], default="steps")
p.add_argument("--periods", type=float, default=20, help="longest T tried, in swing periods")
p.add_argument("--from-periods", type=float, default=0, help="shortest T tried, in swing periods")
p.add_argument("--per-period", type=int, default=256, help="shaping times tried per swing period")
p.add_argument("--envelope", action="store_true",
               help="scan the whole range and print the smallest peak |u''| in each swing period")
args = p.parse_args()
L, v, a, g = args.length, args.speed, args.a_max, 9.81
w = math.sqrt(g / L)
alpha = brentq(lambda x: x - math.sin(x) - w * v / a, 0.0, w * v / a + 2.0)
td = alpha / w
X = v * td - a * td ** 2 / 2 + a / w ** 2 * (1 - math.cos(alpha))
u_d, v_d = v * td - a * td ** 2 / 2, v - a * td
th_d, dth_d = a / g * (math.cos(alpha) - 1), -w * a / g * math.sin(alpha)   # eq. 5a/5b at t_d
rhs_z = a * (1 - np.exp(-1j * alpha)) / (1j * w)     # ∫_{td}^{tf} u'' e^{-iwτ} dτ
rhs_v = a * td - v
xg, wg = np.polynomial.legendre.leggauss(16)


def basis(T, s):
    """3 basis functions of the shaping input at s in [0, T] (rows: functions)."""
    s = np.asarray(s, float)
    if args.family == "poly":
        return np.vstack([np.ones_like(s), s, s ** 2])
    k = np.minimum((s / (T / 3)).astype(int), 2)
    return np.vstack([(k == j).astype(float) for j in range(3)])


def solve(T):
    if args.family == "steps":   # exact moments of the steps
        edges = td + T / 3 * np.arange(4)
        mz = (np.exp(-1j * w * edges[:-1]) - np.exp(-1j * w * edges[1:])) / (1j * w)
        mv = np.full(3, T / 3)
    else:
        panels = max(1, math.ceil(8 * T * w / (2 * math.pi)))   # composite Gauss: 8 panels per period
        h = T / panels
        s = (h * np.arange(panels)[:, None] + h / 2 * (xg + 1)).ravel()
        B = basis(T, s) * np.tile(h / 2 * wg, panels)
        mz = B @ np.exp(-1j * w * (td + s))
        mv = B.sum(axis=1)
    A = np.vstack([mz.real, mz.imag, mv])
    b = np.array([rhs_z.real, rhs_z.imag, rhs_v])
    return np.linalg.solve(A, b)


def check(T, c):
    """Dense-grid linear response over the shaping stage (trapezoid rule, ≥ 400 points per period)."""
    s = np.linspace(0, T, max(4000, int(400 * T * w / (2 * math.pi))))
    acc = c @ basis(T, s)
    ds = s[1] - s[0]
    vel = v_d + np.concatenate(([0], np.cumsum((acc[1:] + acc[:-1]) / 2) * ds))
    pos = u_d + np.concatenate(([0], np.cumsum((vel[1:] + vel[:-1]) / 2) * ds))
    # swing: z' = i w z + u''/L, z = θ' + i w θ
    z0 = dth_d + 1j * w * th_d
    e = np.exp(-1j * w * s)
    integ = np.concatenate(([0], np.cumsum((acc[1:] * e[1:] + acc[:-1] * e[:-1]) / 2) * ds))
    z = np.exp(1j * w * s) * (z0 + integ / L)
    theta = z.imag / w
    xp = pos - L * theta
    # after the stage the trolley rests at pos[-1]; the payload swings with amplitude |z_end|/w
    after = pos[-1] + L * abs(z[-1]) / w
    excess = max(xp.max(), pos.max(), after) - X
    peak = np.abs(acc).max()
    vpk = np.abs(vel).max()
    ok = peak <= a * (1 + 1e-6) and excess <= 1e-6 * X and (args.v_max is None or vpk <= args.v_max * (1 + 1e-6))
    return ok, peak, excess, vpk


period = 2 * math.pi / w
Ts = np.arange(max(1, int(args.from_periods * args.per_period)), int(args.periods * args.per_period) + 1) \
    * period / args.per_period
best = None
min_peak, T_min = math.inf, math.nan
envelope = {}
for T in Ts:
    try:
        c = solve(T)
    except np.linalg.LinAlgError:
        continue
    ok, peak, excess, vpk = check(T, c)
    if peak < min_peak:
        min_peak, T_min = peak, T
    k = int(T / period)
    envelope[k] = min(envelope.get(k, (math.inf, 0)), (peak, T))
    if ok and best is None:
        best = (T, peak, excess, vpk, c)
    if best and not args.envelope:
        break
print(f"L = {L} m, w = {w:.4f} rad/s, t_d = {td:.4f} s, X = {X:.6f} m, family {args.family}, N = 3, "
      f"v_max = {args.v_max}")
if args.envelope:
    print("smallest peak |u''| per swing period: " + ", ".join(
        f"[{k}] {pk:.3f}@{T:.2f}s" for k, (pk, T) in sorted(envelope.items())))
if best:
    T, peak, excess, vpk, c = best
    print(f"first feasible shaping time on the grid: T = {T:.4f} s (total {td + T:.4f} s), peak |u''| = {peak:.4f}, "
          f"peak |u'| = {vpk:.4f}, inputs {np.round(c, 4).tolist()}")
else:
    print(f"no feasible T up to {args.periods} periods ({Ts[-1]:.2f} s); smallest peak |u''| = {min_peak:.4f} m/s² "
          f"(at T = {T_min:.4f} s)")

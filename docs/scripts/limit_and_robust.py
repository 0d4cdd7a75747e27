"""Regenerate docs/results.md: every family against the physical limit, and the robust trade-off.

    .venv/bin/python docs/scripts/limit_and_robust.py

Every number is from `cranebrake.plan_stop`; the robust residuals are from the independent ODE
(`cranebrake.verify`) with the wrong cable length and with the nonlinear plant.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from cranebrake import EStopState, Rig, plan_stop, verify

ROOT = Path(__file__).resolve().parents[2]
RIGS = [(0.2, 0.27, 0.9), (0.5, 0.27, 0.9), (1.0, 0.5, 0.9), (2.0, 1.0, 0.5), (5.0, 2.0, 0.3)]
FAMILIES = [("steps", 3), ("steps", 4), ("steps", 5), ("steps", 6), ("poly", 4), ("poly", 5), ("poly", 6)]
TOLERANCES = [0.0, 0.05, 0.1, 0.15, 0.2]


def band_residual(plan, E: float, nonlinear: bool = False) -> float:
    """Worst residual swing over L(1 ± E), as a fraction of the swing at t_d (ODE)."""
    segs = [s.as_dict() for s in plan.segments]
    swing = abs(plan.stage.end.z) / plan.rig.omega
    worst = 0.0
    for f in np.linspace(1 - E, 1 + E, 9) if E else [1.0]:
        L = plan.rig.length * f
        y = verify.final_state(segs, L, plan.rig.gravity, plan.state.speed, nonlinear=nonlinear)
        worst = max(worst, math.hypot(y[2], y[3] / math.sqrt(plan.rig.gravity / L)) / swing)
    return worst


def limit_table() -> list[str]:
    head = "| L [m] | v [m/s] | a [m/s²] | time-optimal T [s] | " + " | ".join(f"{f}-{n}" for f, n in FAMILIES) + " |"
    lines = [head, "|" + "---|" * (4 + len(FAMILIES))]
    for L, v, a in RIGS:
        rig, state = Rig(L, a), EStopState(v)
        best = plan_stop(rig, state, "time-optimal")
        cells = []
        for f, n in FAMILIES:
            p = plan_stop(rig, state, f, n)
            cells.append(f"+{100 * (p.shaping_time / best.shaping_time - 1):.1f} %" if p.feasible else "infeasible")
        exact = "" if not best.note else " *"
        lines.append(f"| {L:g} | {v:g} | {a:g} | {best.shaping_time:.4f}{exact} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr)
    return lines


def robust_table(family="steps", n=10):
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    rows, points = [], []
    lines = ["| E | plan | stop time [s] | worst residual / swing at t_d (ODE, linear, L(1±E)) | same, nonlinear plant |",
             "|---|---|---|---|---|"]
    nominal = plan_stop(rig, state, "steps", 4)
    for E in TOLERANCES:
        plan = nominal if E == 0 else plan_stop(rig, state, family, n, robust=E)
        if not plan.feasible:
            lines.append(f"| {E:g} | {plan.name} | infeasible | {plan.reason} | |")
            continue
        lin, non = band_residual(plan, E), band_residual(plan, E, nonlinear=True)
        lines.append(f"| {E:g} | {plan.name} | {plan.duration:.4f} | {lin:.4f} | {non:.4f} |")
        points.append((E, plan.duration, lin))
        print(lines[-1], file=sys.stderr)
    for E in TOLERANCES[1:]:
        lines.append(f"| {E:g} | proposed-steps-4 (not robust) | {nominal.duration:.4f} | "
                     f"{band_residual(nominal, E):.4f} | {band_residual(nominal, E, True):.4f} |")
    return lines, points


def plot(points, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    E, T, r = zip(*points)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(np.array(E) * 100, T, "o-")
    for e, t, res in points:
        ax.annotate(f"{100 * res:.1f} %", (e * 100, t), textcoords="offset points", xytext=(4, -12))
    ax.set_xlabel("tolerated cable-length error E [%]")
    ax.set_ylabel("stop time [s]")
    ax.set_title("Robust shaping (steps, N = 10): stop time vs tolerated error\n"
                 "labels: worst residual / swing at t_d over L(1 ± E), ODE")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main():
    limit = limit_table()
    robust, points = robust_table()
    plot(points, ROOT / "docs" / "robust_tradeoff.png")
    text = ["# Results: the physical limit and robust shaping", "",
            "Regenerate with `.venv/bin/python docs/scripts/limit_and_robust.py` (writes this page and "
            "`docs/robust_tradeoff.png`).", "",
            "## Every family against the physical limit", "",
            "Shaping time of the time-optimal stage (bang-bang, never beyond X, |u''| ≤ a_max) and how much "
            "longer each paper family's shortest feasible shaping stage is. `*`: the state limit binds and "
            "the fine-step LP optimum is reported instead of the exact bang-bang.", ""] + limit + [
            "", "## Robust shaping: stop time vs tolerated cable-length error", "",
            "L = 0.5 m, v = 0.27 m/s, a_max = 0.9 m/s². `--robust E` bounds the residual swing by 5 % of the "
            "swing at t_d over L(1 ± E); the residuals below are measured by integrating the plant with the "
            "wrong length (9 lengths across the band), linear and nonlinear.", ""] + robust + [
            "", "![trade-off](robust_tradeoff.png)", ""]
    page = ROOT / "docs" / "results.md"
    kept = page.read_text().partition("<!-- limits-table: begin -->")  # limits_table.py's section stays
    page.write_text("\n".join(text) + ("\n" + kept[1] + kept[2] if kept[1] else ""))


if __name__ == "__main__":
    main()

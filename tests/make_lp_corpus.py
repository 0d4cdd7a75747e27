#!/usr/bin/env python3
"""Regenerates tests/data/lp_corpus.npz (and its text subset lp_corpus.txt for the C unit test): the LPs
dense_lp.solve receives in shortest-T searches over random rigs (benchmarks/plan_latency.py's draw), solved
by the frozen pure-Python oracle (tests/oracle/dense_lp.py), with the oracle's answers; and the oracle
planner's shortest shaping times over more rigs.

  .venv/bin/python tests/make_lp_corpus.py [--lp-rigs 50] [--rigs 100] [--keep 400] [--text 40]

Of the captured LPs --keep are stored (every one that is not optimal, a fixed-seed sample of the others), so
that the file stays small; the text file holds --text of those (the ones
that are not optimal first).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from oracle import dense_lp as oracle_lp  # noqa: E402

from cranebrake import EStopState, Rig, dense_lp, plan_stop  # noqa: E402

FAMILIES = [("steps", 3), ("steps", 4), ("steps", 5), ("poly", 4), ("poly", 5), ("time-optimal", 0)]
RANGES = {"length": (0.2, 5.0), "speed": (0.05, 1.5), "a_max": (0.2, 2.0)}  # benchmarks/plan_latency.py's
SEED = 20250101
OUT = HERE / "data"


def make_rigs(n: int, seed: int = SEED):
    """benchmarks/plan_latency.py's make_rigs: (L, v, a_max) per rig."""
    rng = np.random.default_rng(seed)
    cols = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in RANGES.items()}
    return [(float(cols["length"][i]), float(cols["speed"][i]), float(cols["a_max"][i])) for i in range(n)]


def run(lp_rigs: int, rigs: int):
    """(captured LPs, shortest shaping times [rig, family], NaN where infeasible) with the oracle solving."""
    captured, tag = [], {}

    def recording(c, G, h, A=None, b=None, bases=(), max_pivots=None):
        bases = [list(map(int, rows)) for rows in bases if rows is not None]
        solution = oracle_lp.solve(c, G, h, A, b, bases=bases, max_pivots=max_pivots)
        if tag["capture"]:
            captured.append(dict(c=np.asarray(c, float), G=np.asarray(G, float), h=np.asarray(h, float),
                                 A=np.zeros((0, len(c))) if A is None else np.asarray(A, float),
                                 b=np.zeros(0) if b is None else np.asarray(b, float), bases=bases,
                                 max_pivots=-1 if max_pivots is None else max_pivots, status=solution.status,
                                 x=solution.x, basis=list(solution.basis), pivots=solution.pivots,
                                 family=tag["family"], rig=tag["rig"]))
        return solution

    dense_lp.solve = recording  # feasibility.py calls dense_lp.solve by attribute
    times = np.full((rigs, len(FAMILIES)), np.nan)
    for i, (length, speed, a_max) in enumerate(make_rigs(rigs)):
        for f, (family, n) in enumerate(FAMILIES):
            tag.update(capture=i < lp_rigs, family=f, rig=i)
            plan = plan_stop(Rig(length, a_max), EStopState(speed), family, n)
            if plan.feasible:
                times[i, f] = plan.shaping_time
    return captured, times


def sample(captured, keep: int):
    """`keep` LPs in capture order: every one that is not OPTIMAL (they are rare), the rest a fixed-seed
    sample of the optimal ones (every family represented in proportion)."""
    rare = [i for i, lp in enumerate(captured) if lp["status"] != oracle_lp.OPTIMAL]
    optimal = [i for i, lp in enumerate(captured) if lp["status"] == oracle_lp.OPTIMAL]
    rng = np.random.default_rng(7)
    chosen = rng.choice(optimal, size=min(max(keep - len(rare), 0), len(optimal)), replace=False)
    return [captured[i] for i in sorted(rare + chosen.tolist())]


def pack(lps, times):
    """The LPs as flat arrays with per-LP offsets (npz keys)."""
    def cat(key, dtype=float):
        parts = [np.ravel(lp[key]) for lp in lps]
        return np.concatenate(parts).astype(dtype), np.cumsum([0] + [len(p) for p in parts])

    data = {"sizes": np.array([(len(lp["h"]), len(lp["c"]), len(lp["b"])) for lp in lps], np.int64).reshape(-1, 3)}
    for key in ("c", "G", "h", "A", "b"):
        data[key], data[key + "_at"] = cat(key)
    rows = [[r for cand in lp["bases"] for r in cand] for lp in lps]
    data["bases"] = np.array([r for rs in rows for r in rs], np.int64)
    data["bases_at"] = np.cumsum([0] + [len(rs) for rs in rows])
    data["bases_len"] = np.array([len(cand) for lp in lps for cand in lp["bases"]], np.int64)
    data["bases_count"] = np.array([len(lp["bases"]) for lp in lps], np.int64)
    data["status"] = np.array([lp["status"] for lp in lps], np.int64)
    data["pivots"] = np.array([lp["pivots"] for lp in lps], np.int64)
    data["max_pivots"] = np.array([lp["max_pivots"] for lp in lps], np.int64)
    data["family"] = np.array([lp["family"] for lp in lps], np.int64)
    data["rig"] = np.array([lp["rig"] for lp in lps], np.int64)
    data["x"] = np.concatenate([lp["x"] if lp["x"] is not None else np.full(len(lp["c"]), np.nan) for lp in lps])
    data["basis"] = np.array([r for lp in lps for r in lp["basis"]], np.int64)
    data["basis_at"] = np.cumsum([0] + [len(lp["basis"]) for lp in lps])
    data["shaping_times"] = times
    data["rigs"] = np.array(make_rigs(len(times)))
    data["families"] = np.array([f"{family}-{n}" for family, n in FAMILIES])
    return data


def write_text(lps, path: Path):
    """The C test's format: per LP `m n k candidates max_pivots`, c, G (row-major), h, A, b, each candidate as
    `count rows...`, then the oracle's `status pivots basis_size basis... ` and x (n values, OPTIMAL only)."""
    def line(values):
        return " ".join(repr(float(v)) for v in np.ravel(values)) + "\n"

    with open(path, "w") as out:
        out.write(f"{len(lps)}\n")
        for lp in lps:
            m, n, k = len(lp["h"]), len(lp["c"]), len(lp["b"])
            out.write(f"{m} {n} {k} {len(lp['bases'])} {lp['max_pivots']}\n")
            for key in ("c", "G", "h", "A", "b"):
                out.write(line(lp[key]))
            for cand in lp["bases"]:
                out.write(" ".join(map(str, [len(cand)] + cand)) + "\n")
            out.write(" ".join(map(str, [lp["status"], lp["pivots"], len(lp["basis"])] + lp["basis"])) + "\n")
            out.write(line(lp["x"] if lp["x"] is not None else np.zeros(n)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lp-rigs", type=int, default=50, help="rigs whose searches' LPs are captured")
    parser.add_argument("--rigs", type=int, default=100, help="rigs whose shortest shaping times are stored")
    parser.add_argument("--keep", type=int, default=400, help="captured LPs stored")
    parser.add_argument("--text", type=int, default=40, help="of those, LPs in the C test's text file")
    args = parser.parse_args(argv)
    captured, times = run(args.lp_rigs, max(args.rigs, args.lp_rigs))
    lps = sample(captured, args.keep)
    OUT.mkdir(exist_ok=True)
    np.savez_compressed(OUT / "lp_corpus.npz", **pack(lps, times))
    rare = [lp for lp in lps if lp["status"] != oracle_lp.OPTIMAL]
    write_text(rare + [lp for lp in lps if lp["status"] == oracle_lp.OPTIMAL][:max(args.text - len(rare), 0)],
               OUT / "lp_corpus.txt")
    print(f"{len(captured)} LPs captured, {len(lps)} stored; {np.isfinite(times).sum()} feasible shortest times "
          f"of {times.size}")


if __name__ == "__main__":
    main()

"""Cancel latency of a background plan: wall time from `EStopController.close()` (fmi2Terminate/FreeInstance)
to the end of the plan on the planning thread, cancelling mid-plan (docs/realtime.md).

Each try: a background controller latches an e-stop, `close()` is called after a random delay within the
plan's synchronous planning time (10-90 %; a fixed range for plans of minutes), and the time until the job has ended is taken (beyond
close()'s own STOP_TIMEOUT wait when needed, up to --cap s). Prints JSON: per case max / median (ms).
"""
from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import time

from cranebrake.controller import EStopController, Measurement
from cranebrake.rig import Rig

CASES = {  # name: (rig, family, N, robust, cycle time, speed)
    "poly-5": (Rig(1.0, 0.9), "poly", 5, 0.0, 0.01, 0.27),
    "time-optimal": (Rig(1.0, 0.9), "time-optimal", 3, 0.0, 0.01, 0.27),
    "time-optimal L=5 m": (Rig(5.0, 0.9, rear_limit=0.1), "time-optimal", 3, 0.0, 0.01, 0.27),
    "fallback chain L=5 m": (Rig(5.0, 0.9, rear_limit=0.0), "steps", 3, 0.3, 0.01, 0.27),
    # minutes per plan (the whole-cycle LPs of _sampled): cancelled 0.5-3 s after the e-stop
    "robust time-optimal, sampled": (Rig(1.0, 0.9), "time-optimal", 3, 0.1, 0.01, 0.27),
}
FIXED_DELAY = {"robust time-optimal, sampled": (0.5, 3.0)}


def controller(case, background):
    rig, family, n, robust, h, _ = case
    return EStopController(rig, family, n, robust=robust, cycle_time=h, log=lambda *_: None, background=background)


def one_try(case, delay: float, cap: float) -> float | None:
    """Seconds from close() to the plan's end; None when the plan had ended before close()."""
    ctl = controller(case, True)
    ctl.step(0.0, 1e-3, Measurement(True, 0.0, case[5], 0.0, 0.0))
    job = ctl._job
    time.sleep(delay)
    if job is None or job.wait(0):
        ctl.close()
        return None
    start = time.perf_counter()
    ctl.close()
    job.wait(cap)
    return time.perf_counter() - start if job.wait(0) else float("inf")


def _ms(seconds: float):
    """Milliseconds, or the string "> cap" for a plan still running after --cap s (valid JSON)."""
    return round(seconds * 1e3, 2) if math.isfinite(seconds) else "> cap"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tries", type=int, default=20, help="cancels per case (default 20)")
    ap.add_argument("--cap", type=float, default=30.0, help="longest wait for a cancelled plan, s (default 30)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="only these cases (repeatable)")
    ap.add_argument("--json", action="store_true", help="JSON only (the default output is JSON too)")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    out = {}
    for name, case in CASES.items():
        if args.case and name not in args.case:
            continue
        if name in FIXED_DELAY:
            plan_time, plan, delays = math.nan, None, FIXED_DELAY[name]
        else:
            ctl = controller(case, False)
            t0 = time.perf_counter()
            ctl.command(0.0, Measurement(True, 0.0, case[5], 0.0, 0.0))
            plan_time, plan = time.perf_counter() - t0, ctl.plan.name
            delays = (0.1 * plan_time, 0.9 * plan_time)
        waits = []
        while len(waits) < args.tries:
            w = one_try(case, rng.uniform(*delays), args.cap)
            if w is not None:
                waits.append(w)
        out[name] = {"plan_ms": None if math.isnan(plan_time) else round(plan_time * 1e3, 1), "plan": plan, "tries": len(waits),
                     "cancel_max_ms": _ms(max(waits)), "cancel_median_ms": _ms(statistics.median(waits)),
                     "over_cap": sum(w == math.inf for w in waits)}
        print(json.dumps({name: out[name]}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

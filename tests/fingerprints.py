"""Plan fingerprints: the JSON summary of the plan for each of a fixed set of requests.

    python tests/fingerprints.py            # print them (one JSON object)
    python tests/fingerprints.py --write    # regenerate tests/fingerprints.json, which test_fingerprints.py compares

Requests are written in the schema's names (cranebrake/schema.py) and planned with `plan_stop`, so the same
script runs on any commit that has it: run it before and after a change to the planner and diff the output.
"""
from __future__ import annotations

import json
import sys
from itertools import product
from pathlib import Path

STORED = Path(__file__).with_name("fingerprints.json")
FAMILIES = [("steps", 3), ("steps", 4), ("steps", 8), ("poly", 4), ("poly", 6), ("time-optimal", 3)]
RIG_A = dict(length=0.5, a_max=0.9, speed=0.27)
LIMITS_A = [{}, dict(v_max=0.2), dict(rear_limit=0.06), dict(robust=0.1)]
RIG_B = dict(length=2.0, a_max=0.5, speed=0.6, angle=0.02, rate=-0.01)
LIMITS_B = [{}, dict(rear_limit=0.3)]


def requests() -> list[dict]:
    """60 requests: 6 family choices × 4 limits × {continuous, 10 ms grid} on rig A, 6 × 2 limits on rig B."""
    out = [dict(RIG_A, family=f, inputs=n, cycle_time=h, **lim)
           for (f, n), lim, h in product(FAMILIES, LIMITS_A, (None, 0.01))]
    out += [dict(RIG_B, family=f, inputs=n, **lim) for (f, n), lim in product(FAMILIES, LIMITS_B)]
    return out


def plan(request: dict):
    """`plan_stop` of one request (schema names)."""
    from cranebrake import EStopState, Rig, plan_stop

    r = dict(request)
    rig = Rig(r.pop("length"), r.pop("a_max"), r.pop("gravity", 9.81), r.pop("v_max", None), r.pop("rear_limit", None))
    state = EStopState(r.pop("speed"), r.pop("angle", 0.0), r.pop("rate", 0.0))
    return plan_stop(rig, state, r.pop("family"), r.pop("inputs"), **r)


def fingerprints(planner=plan) -> list[dict]:
    """[{"request": ..., "plan": summary}] for every request, planned by `planner(request dict)`."""
    from cranebrake.output import json_safe

    return [{"request": r, "plan": json.loads(json.dumps(json_safe(planner(r).summary())))} for r in requests()]


if __name__ == "__main__":
    text = json.dumps(fingerprints(), indent=1, sort_keys=True)
    if sys.argv[1:] == ["--write"]:
        STORED.write_text(text + "\n")
    else:
        print(text)

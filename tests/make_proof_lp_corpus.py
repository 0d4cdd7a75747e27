#!/usr/bin/env python3
"""Regenerates tests/data/proof_lp_corpus.json: the impossible-stop proofs' LPs (impossible_stop.py, docs/limits.md
"no shaped stop") that tests/unit/test_core_proof.py, test_search_budget.py and test_limits.py create, captured as
their arguments (rig, start, limit, horizon: the LP is rebuilt from them by cb_proof_rows, in C or Python), with
the frozen oracle's answers (tests/oracle/impossible_stop.py, HiGHS): the certificate's value, the phase-1 optimum
sigma* and the reason's text.

  .venv/bin/python tests/make_proof_lp_corpus.py

The tests run in this process (pytest.main) with impossible_stop.certificate wrapped to record its arguments;
duplicates (the same arguments) are stored once, in the order first seen.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import pytest  # noqa: E402

from cranebrake import impossible_stop  # noqa: E402
from cranebrake.response import PlantState  # noqa: E402
from cranebrake.rig import Rig  # noqa: E402

OUT = HERE / "data" / "proof_lp_corpus.json"
TESTS = ["unit/test_core_proof.py", "unit/test_search_budget.py", "unit/test_limits.py"]


def key(rig: Rig, start: PlantState, limit: float, horizon: float) -> dict:
    z = complex(start.z)
    return dict(length=rig.length, a_max=rig.a_max, gravity=rig.gravity, v_max=rig.v_max, rear_limit=rig.rear_limit,
                u=start.u, v=start.v, z=[z.real, z.imag], limit=float(limit), horizon=float(horizon))


def case_args(case: dict):
    """(rig, start, limit, horizon) of a stored case."""
    rig = Rig(case["length"], case["a_max"], case["gravity"], v_max=case["v_max"], rear_limit=case["rear_limit"])
    return rig, PlantState(case["u"], case["v"], complex(*case["z"])), case["limit"], case["horizon"]


class Recorder:
    """A pytest plugin: impossible_stop.certificate records its arguments while the tests run."""

    def __init__(self):
        self.cases, self.seen = [], set()

    def pytest_configure(self, config):
        original = impossible_stop.certificate

        def recording(rig, start, limit, horizon):
            answer = original(rig, start, limit, horizon)  # (the tests' bad arguments raise: not recorded)
            case = key(rig, start, limit, horizon)
            tag = json.dumps(case, sort_keys=True)
            if tag not in self.seen:
                self.seen.add(tag)
                self.cases.append(case)
            return answer

        impossible_stop.certificate = recording


def main(argv=None):
    from oracle import impossible_stop as oracle_proof
    recorder = Recorder()
    flags = ["-q", "-p", "no:cacheprovider", "--hypothesis-seed=20"] + (["-n", "0"] if _has_xdist() else [])
    code = pytest.main([*flags, *[str(HERE / t) for t in TESTS]], plugins=[recorder])
    if code not in (0, 1):
        raise SystemExit(f"pytest exited with {code}")
    out = []
    for case in recorder.cases:
        args = case_args(case)
        started = time.perf_counter()
        value, sigma = oracle_proof.certificate(*args)
        spent = time.perf_counter() - started
        out.append(dict(case, period=args[0].period, periods=args[3] / args[0].period,
                        oracle_value=value if value == value and abs(value) != float("inf") else None,
                        oracle_sigma=sigma if sigma == sigma else None,
                        oracle_text=oracle_proof.no_shaped_stop.__wrapped__(*args), oracle_seconds=spent))
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps({"cases": out}, indent=1) + "\n")
    long = sum(c["periods"] >= 4 - 1e-9 for c in out)
    print(f"{len(out)} proof LPs stored in {OUT.relative_to(HERE.parent)} ({long} at 4 periods or more)")


def _has_xdist() -> bool:
    try:
        import xdist  # noqa: F401
        return True
    except ImportError:
        return False


if __name__ == "__main__":
    main()

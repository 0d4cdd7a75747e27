"""Issue 12 in closed loop: the planner FMU applies v_max and rear_limit in both stages.

Co-simulated with our FMPy master (plan at the e-stop, 1 ms): the measured trolley speed stays within
v_max and trolley and payload within R behind the trolley's e-stop position, from the e-stop to the end,
and the run matches the library's plan for the same rig (the FMU glue passes both limits through).
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("fmpy")

from cranebrake import EStopState, Rig, plan_stop  # noqa: E402
from cranebrake_fmi.cosim import METRIC_KEYS, CosimSession, Scenario  # noqa: E402

TOL = 1e-9


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


@pytest.mark.parametrize("length,speed,v_max,rear", [(10.0, 0.27, 0.5, 0.1), (2.0, 0.27, 0.27, None),
                                                     (10.0, -0.27, 0.0, 0.0)])
def test_fmu_holds_speed_and_rear_limit(session, length, speed, v_max, rear):
    s = Scenario(length=length, speed=speed, v_max=v_max, rear_limit=rear)
    r = session.run(s)
    m = r.metrics()
    assert r.plan_feasible and m["stop_time"] is not None
    k = r.estop_index
    d = r.direction
    origin = r.x_trolley[k]
    plan = plan_stop(Rig(length, 0.9, v_max=v_max or None, rear_limit=rear), EStopState(speed), "steps", 4,
                     cycle_time=s.step)
    assert m["predicted_stop_time"] == pytest.approx(plan.duration, abs=1e-9)
    assert m["safety_limit"] == pytest.approx(plan.safety_limit, abs=1e-12)
    if v_max:
        assert np.max(np.abs(r.v_trolley[k:])) <= v_max + TOL
    if rear is not None:
        assert np.min(d * (r.x_trolley[k:] - origin)) >= -rear - TOL
        assert np.min(d * (r.x_payload[k:] - origin)) >= -rear - TOL
    # the reported reversal is the measured one, and agrees with the plan's (grid: 1 ms)
    assert m["peak_reverse_speed"] == pytest.approx(plan.peak_reverse_speed, abs=0.9 * s.step + 1e-9)
    assert m["trolley_min_position"] == pytest.approx(plan.trolley_min_position, abs=1e-6)
    assert m["payload_min_position"] == pytest.approx(plan.payload_min_position, abs=1e-6)


def test_default_cosim_unchanged_and_reports_reversal(session):
    m = session.run(Scenario(length=2.0)).metrics()
    assert set(m) == set(METRIC_KEYS)
    assert m["peak_reverse_speed"] == pytest.approx(0.4766, abs=1e-3)   # issue 12: 0.477 m/s at L = 2 m
    assert m["trolley_min_position"] == pytest.approx(-0.49, abs=5e-3)  # ends 0.49 m behind


def test_cosim_cli_rear_limit(fmu_build):
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", "--build-dir", str(fmu_build),
                          "--length", "10", "--rear-limit", "0.1", "--json"], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    assert m["trolley_min_position"] >= -0.1 - TOL and m["payload_min_position"] >= -0.1 - TOL
    bad = subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", "--build-dir", str(fmu_build),
                          "--rear-limit", "-1"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--rear-limit -1" in bad.stderr

"""The planner-first master order with the payload swinging at the e-stop (issue 23; the FMU page's
"Timing per master pattern").

planner first: plant outputs -> planner inputs -> doStep planner -> read a_cmd -> plant a_trolley -> doStep
plant. The a_cmd read after the planner's step is its command for t_k + h; the plant holds it over
[t_k, t_k + h). With the e_stop input the planner sees what a Jacobi master shows it (it plans at t_e for
t_e + h, from the state it predicts there) and the plant gets that command stream one step early, from
its state at t_e. In cruise the two states differ only in position; with swing (or acceleration) at the
e-stop the plan is applied to the wrong state, and for the linear plant what is left after it is exactly
the difference: swing |dz|/omega (z = theta' + i omega theta) and trolley velocity dv. The state the plan
assumed is the Jacobi run's plant state at t_e + h (the plant FMU, exact zero-order hold).
"""
import math

import numpy as np
import pytest

from cranebrake_fmi.cosim import CosimSession, Scenario
from cranebrake_fmi.excursion import payload_excursion

SWING = {"initial swing 0.05 rad": {"plant.theta0": 0.05},
         "accelerating 0.3 m/s2 until the e-stop": {"planner.a_ref": 0.3}}


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


def z(result, k):
    return complex(result.dtheta[k], result.scenario.omega * result.theta[k])


@pytest.mark.parametrize("case", SWING)
def test_planner_first_with_swing_at_the_estop(session, case):
    s = Scenario()                                           # L 0.5 m, 0.27 m/s, a_max 0.9, 1 ms, e-stop 1 s
    steps = [s.step] * round((s.estop_time + 3.0) / s.step)
    first = session.run(s, SWING[case], order="planner-first", steps=steps)
    jacobi = session.run(s, SWING[case], order="jacobi", steps=steps)
    k, w, h = first.estop_index, s.omega, s.step
    before = SWING[case].get("planner.a_ref", 0.0)
    assert abs(z(first, k)) / w > 0.01                       # the payload swings at the e-stop
    # no start delay on the plant: the pre-e-stop command until t_e, -a_max from t_e
    assert first.a_cmd[k - 1] == pytest.approx(before, abs=1e-12) and first.a_cmd[k] == -s.a_max
    # ... but the plan is Jacobi's, made for t_e + h: same stop_time and X, its commands one step early
    assert first.predicted_stop_time == pytest.approx(jacobi.predicted_stop_time, abs=1e-12)
    assert first.planner_safety_limit == pytest.approx(jacobi.planner_safety_limit, abs=1e-12)
    np.testing.assert_allclose(first.a_cmd[k:-1], jacobi.a_cmd[k + 1:], atol=1e-12)
    # Jacobi's stop ends at rest, the planner-first one with what the plan did not know
    assert not jacobi.braking[-1] and not first.braking[-1]
    assert abs(z(jacobi, len(steps))) / w <= 1e-9 and abs(jacobi.v_trolley[-1]) <= 1e-9
    dz, dv = z(first, k) - z(jacobi, k + 1), first.v_trolley[k] - jacobi.v_trolley[k + 1]
    assert abs(z(first, len(steps))) == pytest.approx(abs(dz), rel=1e-6, abs=1e-12)
    assert first.v_trolley[-1] == pytest.approx(dv, rel=1e-6, abs=1e-12)
    assert dv == pytest.approx(-before * h, abs=1e-12)       # the trolley keeps -a·h of the command before
    if before == 0.0:                                         # free swing over h: |dz| = 2|z| sin(omega h / 2)
        assert abs(dz) == pytest.approx(2 * abs(z(first, k)) * math.sin(w * h / 2), rel=1e-6)
    assert abs(dz) / w > 1e-5                                 # not at rest: the master's error, not rounding
    # X (the planner's, from the trolley where its plan starts): the payload's farthest point beyond the
    # trolley at t_e stays within X up to the swing and speed the plan did not know
    assert first.plan_start_index == k                       # the report's origin: the trolley at t_e
    farthest = payload_excursion(first)["payload_max_excursion"]
    slack = s.length * abs(dz) / w + max(dv, 0.0) * (first.t[-1] - first.t[k])
    assert farthest <= first.planner_safety_limit + slack + 1e-12

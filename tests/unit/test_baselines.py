import math

import pytest

from cranebrake import verify
from cranebrake.baselines import all_baselines, time_optimal_zv, torb
from cranebrake.rig import EStopState, Rig


@pytest.mark.parametrize("length,speed,a_max", [(0.5, 0.27, 0.9), (1.5, 0.6, 0.4)])
def test_baselines_against_the_ode(length, speed, a_max):
    rig, state = Rig(length, a_max), EStopState(speed)
    for plan in all_baselines(rig, state):
        segs = [s.as_dict() for s in plan.segments]
        y = verify.final_state(segs, length, speed=speed)
        assert abs(y[1]) < 1e-12, plan.name
        amp = math.hypot(y[2], y[3] / rig.omega)
        assert abs(amp - plan.residual_swing_amplitude) < 1e-9, plan.name
        traj = verify.simulate(segs, length, speed=speed, t_end=plan.duration + rig.period, dt=1e-4)
        assert abs(traj.x_payload.max() - plan.payload_max_excursion) < 1e-6, plan.name
        assert plan.peak_acceleration <= a_max * (1 + 1e-12)
        if plan.name in ("zv", "zvd", "time-optimal-zv"):
            assert amp < 1e-9, plan.name


def test_torb_leaves_the_analytic_swing():
    rig, v = Rig(0.5, 0.9), 0.27
    plan = torb(rig, EStopState(v))
    w = rig.omega
    expected = 2 * rig.a_max / rig.gravity * abs(math.sin(w * v / rig.a_max / 2))
    assert plan.residual_swing_amplitude == pytest.approx(expected, rel=1e-12)


def test_time_optimal_zv_is_faster_than_zv():
    rig, s = Rig(0.5, 0.9), EStopState(0.27)
    names = {p.name: p for p in all_baselines(rig, s)}
    assert names["time-optimal-zv"].duration < names["zv"].duration
    assert time_optimal_zv(rig, s).duration >= 0.27 / 0.9

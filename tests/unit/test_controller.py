"""The e-stop controller behind the planner FMU, closed-loop with the plant model, checked by the ODE."""
import math

import numpy as np
import pytest

from cranebrake import verify
from cranebrake.controller import EStopController, Measurement
from cranebrake.plant import CranePlantModel
from cranebrake.rig import Rig


def run_loop(h, length=0.5, speed=0.27, estop_at=1.0, t_end=4.0, family="steps", n=4, chatter=False):
    rig = Rig(length, 0.9)
    ctl = EStopController(rig, family, n, log=lambda level, msg: None)
    plant = CranePlantModel(L=length, g=9.81, x0=0.0, v0=speed, theta0=0.0, dtheta0=0.0, nonlinear=False,
                            damping=0.0)
    commands, t = [], 0.0
    for k in range(int(round(t_end / h))):
        o = plant.outputs()
        e = t >= estop_at - 1e-12 and (not chatter or k % 2 == 0)
        m = Measurement(e, 0.0, o["v_trolley"], o["theta"], o["dtheta"])
        a = ctl.command(t, m)
        ctl.step(t, h, m)
        plant.step(a, h)
        commands.append({"start": t, "end": (k + 1) * h, "coefficients": [a]})
        t = (k + 1) * h
    return rig, ctl, commands


@pytest.mark.parametrize("h", [0.001, 0.01])
@pytest.mark.parametrize("length,speed", [(0.5, 0.27), (1.2, 0.5)])
def test_stops_with_no_residual_swing_at_fixed_steps(h, length, speed):
    rig, ctl, commands = run_loop(h, length, speed)
    assert ctl.mode == "rest" and ctl.feasible
    y = verify.final_state(commands, length, speed=speed)
    assert math.hypot(y[2], y[3] / rig.omega) < 1e-9
    assert abs(y[1]) < 1e-9
    assert max(abs(c["coefficients"][0]) for c in commands) <= rig.a_max
    traj = verify.simulate(commands, length, speed=speed, dt=1e-4)
    at_estop = np.interp(1.0, traj.t, traj.x_payload)
    assert traj.x_payload.max() - at_estop <= abs(ctl.safety_limit) + 1e-9


def test_chattering_estop_still_runs_to_rest():
    rig, ctl, commands = run_loop(0.01, chatter=True)
    y = verify.final_state(commands, 0.5, speed=0.27)
    assert math.hypot(y[2], y[3] / rig.omega) < 1e-9


def test_variable_steps_stop_safely():
    rig = Rig(0.5, 0.9)
    ctl = EStopController(rig, "steps", 4, log=lambda level, msg: None)
    plant = CranePlantModel(L=0.5, g=9.81, x0=0.0, v0=0.27, theta0=0.0, dtheta0=0.0, nonlinear=False, damping=0.0)
    rng = np.random.default_rng(1)
    t = 0.0
    while t < 4.0:
        h = float(rng.uniform(0.002, 0.02))
        o = plant.outputs()
        m = Measurement(t >= 1.0, 0.0, o["v_trolley"], o["theta"], o["dtheta"])
        a = ctl.command(t, m)
        assert abs(a) <= rig.a_max
        ctl.step(t, h, m)
        plant.step(a, h)
        t += h
    assert ctl.mode == "rest"
    o = plant.outputs()
    assert math.hypot(o["theta"], o["dtheta"] / rig.omega) < 0.02  # bounded, and reported
    assert ctl.residual_swing == pytest.approx(math.hypot(o["theta"], o["dtheta"] / rig.omega), abs=0.02)


def test_reengages_only_after_estop_released():
    rig = Rig(0.5, 0.9)
    ctl = EStopController(rig, "steps", 4, log=lambda level, msg: None)
    h = 0.01
    m = Measurement(True, 0.5, 0.0, 0.0, 0.0)  # at rest: nothing to plan
    ctl.step(0.0, h, m)
    assert ctl.command(h, Measurement(True, 0.5, 0.0, 0.0, 0.0)) == 0.0
    ctl.step(h, h, Measurement(False, 0.5, 0.0, 0.0, 0.0))
    assert ctl.command(2 * h, Measurement(False, 0.5, 0.0, 0.0, 0.0)) == 0.5


@pytest.mark.parametrize("rig, family, n, speed", [
    (Rig(1.2, 0.5), "poly", 3, 0.5),                    # poly-3 infeasible: the chain falls back to steps-5
    (Rig(0.5, 0.9, 9.81, None, 0.06), "steps", 4, 0.27)],  # a rear limit: the impossible-stop check first
    ids=["fallback", "rear-limit"])
def test_the_braking_stage_is_computed_once_per_estop(monkeypatch, rig, family, n, speed):
    """The controller's braking window and every plan of the fallback chain share one braking stage: the core
    computes it once per e-stop (cb_apply_braking in cb_controller.c) and hands it to the plans with the job, so
    no Python apply_braking runs at all; the plan that runs starts with that braking, and the stop ends at
    rest (ODE)."""
    from cranebrake import controller_state, plan as plan_module

    calls = []

    def counted(original):
        return lambda *args: calls.append(args) or original(*args)

    for module in (plan_module, controller_state):
        monkeypatch.setattr(module, "apply_braking", counted(module.apply_braking))
    ctl = EStopController(rig, family, n, log=lambda level, msg: None)
    plant = CranePlantModel(L=rig.length, g=9.81, x0=0.0, v0=speed, theta0=0.0, dtheta0=0.0, nonlinear=False,
                            damping=0.0)
    commands, h = [], 0.01
    for k in range(int(round(8.0 / h))):
        o = plant.outputs()
        m = Measurement(k * h >= 1.0 - 1e-12, 0.0, o["v_trolley"], o["theta"], o["dtheta"])
        a = ctl.command(k * h, m)
        ctl.step(k * h, h, m)
        plant.step(a, h)
        commands.append({"start": k * h, "end": (k + 1) * h, "coefficients": [a]})
    assert ctl.mode == "rest" and ctl.plan.stage is not None
    assert len(calls) == 0, calls
    assert ctl.plan.stage == ctl._window.stage == controller_state.BrakingWindow.of(rig, ctl._latched.state, h).stage
    y = verify.final_state(commands, rig.length, speed=speed)
    assert math.hypot(y[2], y[3] / rig.omega) < 1e-9 and abs(y[1]) < 1e-9

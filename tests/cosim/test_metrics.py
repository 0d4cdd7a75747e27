"""Metrics that do not mislead (issue 13 item 5), each checked against an independent computation."""
import json
import subprocess
import sys

import numpy as np
import pytest

from cranebrake import EStopState, Rig
from cranebrake.braking import braking_stage
from cranebrake.cli import compare_plans, compare_row
from cranebrake.controller import EStopController, Measurement
from cranebrake.verify import simulate
from cranebrake_fmi.cosim import CosimSession, Scenario, run_cosim

RIG, STATE = Rig(0.5, 0.9), EStopState(0.27)


def test_a_baseline_that_never_rests_says_so():
    rows = {r["name"]: r for r in (compare_row(p) for p in compare_plans(RIG, STATE))}
    torb = rows["torb"]
    assert torb["at_rest"] is False and torb["stop_time"] is None and torb["residual_swing_amplitude"] > 0.1
    for name in ("proposed-steps-4", "zv", "time-optimal"):
        assert rows[name]["at_rest"] is True and rows[name]["stop_time"] > 0
    # the ODE agrees that TORB leaves the payload swinging and ZV does not
    for name, swinging in (("torb", True), ("zv", False)):
        plan = next(p for p in compare_plans(RIG, STATE) if p.name == name)
        tr = simulate(plan.segments, RIG.length, RIG.gravity, speed=0.27, t_end=plan.duration + 1.0)
        assert (tr.swing_amplitude(RIG.length, RIG.gravity) > 1e-3) is swinging


def test_safety_limit_without_a_feasible_shaped_stop_is_the_braking_x():
    rig = Rig(0.5, 0.9, v_max=0.2)              # 0.27 m/s already breaks the speed limit: every family infeasible
    controller = EStopController(rig, "steps", 4, cycle_time=1e-3, log=lambda *_: None)
    controller.step(0.0, 1e-3, Measurement(True, 0.0, 0.27, 0.0, 0.0))
    assert controller.feasible is False
    assert controller.safety_limit == pytest.approx(braking_stage(rig, STATE).safety_limit, abs=1e-12)
    assert controller.safety_limit > 0.09


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


def _ode_excursion(result):
    """Farthest payload position after the e-stop, integrating the plant ODE under the held commands."""
    k = result.estop_index
    t = result.t[k:] - result.t[k]
    segments = [{"start": t[i], "end": t[i + 1], "coefficients": [result.a_cmd[k + i]]} for i in range(len(t) - 1)]
    tr = simulate(segments, result.scenario.length, result.scenario.gravity, speed=float(result.v_trolley[k]),
                  angle=float(result.theta[k]), rate=float(result.dtheta[k]), t_end=t[-1], dt=1e-4)
    return float(np.max(tr.x_payload))


@pytest.mark.parametrize("step", [1.0, 0.1, 0.001])
def test_cosim_excursion_includes_the_motion_inside_each_step(session, step):
    result = session.run(Scenario(step=step))
    m = result.metrics()
    assert m["excursion_within_steps"] is True and m["excursion_between_steps_unchecked"] is False
    assert m["payload_max_excursion"] == pytest.approx(_ode_excursion(result), abs=1e-9)
    assert m["payload_max_excursion"] > 0.09      # not 0, as the communication points alone gave at 1 s
    assert m["excursion_above_limit"] is False


def test_nonlinear_long_step_is_flagged(session):
    m = session.run(Scenario(step=0.2, nonlinear=True)).metrics()
    assert m["excursion_within_steps"] is False and m["excursion_between_steps_unchecked"] is True
    m = session.run(Scenario(step=0.01, nonlinear=True)).metrics()
    assert m["excursion_between_steps_unchecked"] is False


def _first_command(result) -> int:
    """The row of the first command after the e-stop that differs from the one held before it."""
    k = result.estop_index
    return k + int(np.flatnonzero(result.a_cmd[k:] != result.a_cmd[k - 1])[0])


def _ode_excursion_from_plan_start(result):
    """(farthest payload position, trolley position at the first plan command), both by the ODE from the
    e-stop under the held commands, relative to the trolley at the e-stop."""
    k, k0 = result.estop_index, _first_command(result)
    if k0 == k:
        return _ode_excursion(result), 0.0
    t = result.t[k:k0 + 1] - result.t[k]
    cruise = [{"start": t[i], "end": t[i + 1], "coefficients": [result.a_cmd[k + i]]} for i in range(len(t) - 1)]
    tr = simulate(cruise, result.scenario.length, result.scenario.gravity, speed=float(result.v_trolley[k]),
                  angle=float(result.theta[k]), rate=float(result.dtheta[k]), t_end=t[-1])
    return _ode_excursion(result), float(tr.u[-1])


def test_a_jacobi_masters_late_plan_start_is_reported_not_flagged_as_beyond_x(fmu_build):
    """libcosim with the e-stop as an input starts the plan one step late: X is relative to the trolley
    there, and so is the excursion now (from the e-stop it was v·h farther, a false alarm)."""
    s = Scenario()
    late = run_cosim(s, "libcosim", fmu_build)
    m, k0 = late.metrics(), _first_command(late)
    assert k0 == late.estop_index + 1
    assert m["plan_start_delay"] == pytest.approx(late.t[k0] - late.t[late.estop_index], abs=1e-12)
    assert m["plan_start_delay"] == pytest.approx(s.step, abs=1e-12)
    farthest, start = _ode_excursion_from_plan_start(late)
    assert start == pytest.approx(s.speed * s.step, rel=1e-9)          # one more step of cruise
    assert m["payload_max_excursion"] == pytest.approx(farthest - start, abs=1e-9)
    assert farthest - start <= m["safety_limit"] + 1e-9 and m["excursion_above_limit"] is False
    on_time = run_cosim(s, "libcosim", fmu_build, estop="parameter").metrics()
    assert on_time["plan_start_delay"] == 0.0 and on_time["excursion_above_limit"] is False


def test_a_payload_beyond_x_is_flagged(session):
    """A planner-first master on random steps (0.5-5 ms, seeded) passes X by tens of µm: the flag says so,
    and the ODE under the recorded commands agrees on the excursion from the plan start."""
    from cranebrake_fmi.cosim import predicted_stop_time
    from cranebrake_fmi.orderings import step_pattern

    horizon = 0.5 + predicted_stop_time(Scenario(step=2e-3)) + 1.5
    grid = np.concatenate(([0.0], np.cumsum(step_pattern("random", horizon, 1e-3, 0.5, seed=3))))
    t_e = float(grid[int(np.searchsorted(grid, 0.5))])
    r = session.run(Scenario(estop_time=t_e), order="planner-first",
                    steps=step_pattern("random", horizon, 1e-3, t_e, seed=3))
    m = r.metrics()
    farthest, start = _ode_excursion_from_plan_start(r)
    assert m["plan_start_delay"] == 0.0 and start == 0.0
    assert m["payload_max_excursion"] == pytest.approx(farthest, abs=1e-9)
    assert farthest > m["safety_limit"] + 1e-6          # the case passes X (the test's premise)
    assert m["excursion_above_limit"] is True


def test_sim_end_is_the_end_of_the_simulation_and_stop_time_no_flag(fmu_build):
    def cosim(*args):
        out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", "--build-dir", str(fmu_build),
                              "--json", *args], capture_output=True, text=True)
        return out.returncode, json.loads(out.stdout), out.stderr
    code, new, err = cosim("--sim-end", "2.9")
    assert code == 0 and not err and new["stop_time"] == pytest.approx(1.58)
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", "--build-dir", str(fmu_build), "--json",
                          "--stop-time", "2.9"], capture_output=True, text=True)
    assert out.returncode == 2 and "unrecognized arguments: --stop-time" in out.stderr


def test_one_swing_unit_in_every_plot(monkeypatch, tmp_path, session):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cranebrake import plan_stop
    from cranebrake.plots import SWING_UNIT, plot_compare, plot_plan

    figures = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    plot_plan(plan_stop(RIG, STATE), str(tmp_path / "plan.png"))
    plot_compare([p for p in compare_plans(RIG, STATE) if p.feasible], str(tmp_path / "compare.png"))
    session.run(Scenario(step=0.01)).plot(tmp_path / "cosim.png")
    labels = [a.get_ylabel() + " " + a.get_xlabel() for fig in figures for a in fig.axes]
    swing = [text for text in labels if "θ" in text or "swing" in text]
    assert len(swing) == 3 and all(f"[{SWING_UNIT}]" in text for text in swing), swing
    assert not any("deg" in text or "[rad]" in text for text in labels)

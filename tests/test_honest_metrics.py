"""Metrics that do not mislead (issue 13 item 5), each checked against an independent computation."""
import json
import math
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


def test_excursion_above_x_is_flagged_for_the_late_plan_of_a_jacobi_master(fmu_build):
    late = run_cosim(Scenario(), "libcosim", fmu_build).metrics()      # the plan starts one step late
    assert late["excursion_above_limit"] is True
    assert late["payload_max_excursion"] - late["safety_limit"] == pytest.approx(0.27 * 1e-3, rel=1e-6)
    on_time = run_cosim(Scenario(), "libcosim", fmu_build, estop="parameter").metrics()
    assert on_time["excursion_above_limit"] is False


def test_sim_end_and_the_deprecated_stop_time(fmu_build):
    def cosim(*args):
        out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", "--build-dir", str(fmu_build),
                              "--json", *args], capture_output=True, text=True)
        return out.returncode, json.loads(out.stdout), out.stderr
    code, new, err = cosim("--sim-end", "2.9")
    assert code == 0 and not err and new["stop_time"] == pytest.approx(1.58)
    code, old, err = cosim("--stop-time", "2.9")
    assert code == 0 and old == new and "--stop-time is deprecated, use --sim-end" in err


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

"""Closed-loop co-simulation of an e-stop: our FMPy master against the planner library, the SSP in
FMPy and in libcosim, session reuse, independent instances, failures, the `cranebrake cosim` CLI."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("libcosimpy")

from cranebrake import EStopState, Rig, plan_stop  # noqa: E402
from cranebrake_fmi.cosim import (METRIC_KEYS, CosimError, CosimSession, Scenario,  # noqa: E402
                                  predicted_stop_time, run_cosim)

ROOT = Path(__file__).resolve().parents[2]
AT_REST = 1e-6          # m/s and rad
AGREE = 1e-9            # engines / library
CASES = [(L, v) for L in (0.5, 1.5) for v in (0.27, 0.6)]


@pytest.fixture(scope="module")
def built(fmu_build):
    return fmu_build


@pytest.fixture(scope="module")
def session(built):
    with CosimSession(built) as s:
        yield s


@pytest.fixture(scope="module")
def gauss_seidel(session):
    """Our master, default scenario at 1 ms (reference for the engine comparisons)."""
    return session.run(Scenario())


def plan_command(plan, n_steps, h):
    """The plan's segment value at the start of each of n_steps steps from the plan start (0 after)."""
    out = np.zeros(n_steps)
    for j in range(n_steps):
        tau = j * h + 1e-9 * h
        for seg in plan.segments:
            if seg.start <= tau < seg.end:
                out[j] = plan.direction * sum(c * (j * h - seg.start) ** i for i, c in enumerate(seg.coefficients))
                break
    return out


def check_stopped(r, s, slack=0.0):
    """At rest, no residual swing, never beyond the safety limit (`slack`: how far the plan start's
    trolley is ahead of the payload at the e-stop), never above a_max."""
    m = r.metrics()
    assert abs(m["final_trolley_velocity"]) <= AT_REST
    assert m["residual_swing_amplitude"] <= AT_REST
    assert m["payload_max_excursion"] <= m["safety_limit"] + slack + AGREE
    assert np.max(r.x_payload) <= r.safety_limit_position + AGREE
    assert m["peak_acceleration"] <= s.a_max * (1 + 1e-12)
    assert m["plan_feasible"] is True
    return m


# ------------------------------------------------------------------------------- our FMPy master
@pytest.mark.parametrize("h", [1e-3, 1e-2])
@pytest.mark.parametrize("L,v", CASES)
def test_fmpy_master_stops_as_the_library_plans(session, h, L, v):
    s = Scenario(length=L, speed=v, step=h)
    r = session.run(s)
    m = check_stopped(r, s)
    assert set(m) == set(METRIC_KEYS)
    plan = plan_stop(Rig(L, 0.9), EStopState(v), "steps", 4, cycle_time=h)
    assert plan.feasible
    # Gauss-Seidel: the e-stop latches at t_e = 1 s, the plan starts there from the measured state.
    k_e = r.estop_index
    assert r.t[k_e] == pytest.approx(1.0, abs=1e-12) and r.plan_start_index == k_e
    assert m["plan_start_delay"] == 0.0
    assert m["stop_time"] == pytest.approx(plan.duration, abs=AGREE)
    assert m["predicted_stop_time"] == pytest.approx(plan.duration, abs=AGREE)
    assert m["safety_limit"] == pytest.approx(plan.safety_limit, abs=AGREE)
    assert m["payload_max_excursion"] <= plan.payload_max_excursion + AGREE
    # the command: a_ref (0) before the e-stop, then the plan's segment values, step by step, then 0
    assert np.all(r.a_cmd[:k_e] == 0.0) and not np.any(r.braking[:k_e])
    expected = plan_command(plan, len(r.t) - k_e, h)
    np.testing.assert_allclose(r.a_cmd[k_e:], expected, rtol=0, atol=AGREE)
    n_plan = int(round(plan.duration / h))
    assert np.all(r.braking[k_e:k_e + n_plan]) and not np.any(r.braking[k_e + n_plan:])
    # the horizon: e-stop + predicted stop + 1 s
    assert r.t[-1] == pytest.approx(1.0 + plan.duration + 1.0, abs=h)


def test_session_reuse_resets_every_parameter(session):
    a = Scenario(step=0.01)
    first = session.run(a)
    other = session.run(Scenario(length=1.5, speed=0.6, a_max=0.5, v_max=0.7, family="poly", inputs=5,
                                 step=0.01, estop_time=0.5))
    again = session.run(a)
    for name in ("a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "braking"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name), err_msg=name)
    assert again.metrics() == first.metrics()
    assert other.metrics()["safety_limit"] != first.metrics()["safety_limit"]
    assert other.metrics()["peak_acceleration"] <= 0.5 * (1 + 1e-12)


def test_scheduled_estop_equals_the_input_with_our_master(session):
    s = Scenario(step=0.01, length=1.5)
    a, b = session.run(s, estop="input"), session.run(s, estop="parameter")
    np.testing.assert_array_equal(a.x_payload, b.x_payload)
    assert a.metrics() == b.metrics()


def test_two_planner_instances_in_one_process_stay_independent(built, session):
    s1, s2 = Scenario(step=0.01), Scenario(length=1.5, speed=0.6, a_max=0.7, step=0.01, estop_time=0.3)
    alone1, alone2 = session.run(s1), session.run(s2)
    with CosimSession(built) as other:
        r1, r2 = session.start(s1), other.start(s2)
        while not (r1.done and r2.done):      # step the two loops alternately
            if not r1.done:
                r1.advance(1)
            if not r2.done:
                r2.advance(1)
        res1, res2 = r1.result(), r2.result()
    for mine, ref in ((res1, alone1), (res2, alone2)):
        for name in ("a_cmd", "x_trolley", "theta", "dtheta", "braking"):
            np.testing.assert_array_equal(getattr(mine, name), getattr(ref, name), err_msg=name)
        assert mine.metrics() == ref.metrics()
    assert res1.metrics()["safety_limit"] != res2.metrics()["safety_limit"]


def test_nonlinear_plant_stops_with_small_swing(session):
    s = Scenario(step=0.01, nonlinear=True)
    m = session.run(s).metrics()
    assert abs(m["final_trolley_velocity"]) <= AT_REST      # the trolley is driven kinematically
    assert 0.0 < m["residual_swing_amplitude"] < 1e-2       # the plan assumes the linear pendulum (~1.3e-3)


@pytest.mark.parametrize("params,word", [({"plant.damping": -1.0}, "damping"),
                                         ({"planner.n_inputs": 2}, "n_inputs")])
def test_bad_parameter_raises_with_the_fmu_log(session, params, word):
    """The FMU refuses the value (fmi2Error, its log names the parameter and the value)."""
    with pytest.raises(CosimError, match="fmi2Error during initialisation") as info:
        session.run(Scenario(step=0.01), parameters=params)
    assert word in str(info.value)
    assert session.run(Scenario(step=0.01)).metrics()["residual_swing_amplitude"] <= AT_REST  # still usable


# --------------------------------------------------------------------------- SSP: FMPy, libcosim
def test_ssp_engines_agree_with_the_scheduled_estop(built, gauss_seidel):
    """FMPy's simulate_ssp and libcosim are both Jacobi masters; with the e-stop scheduled by the
    planner's e_stop_time parameter both plan from t_e, and the run equals our Gauss-Seidel one."""
    s = Scenario()
    fm = run_cosim(s, "fmpy-ssp", built)
    lc = run_cosim(s, "libcosim", built, estop="parameter")
    check_stopped(fm, s)
    check_stopped(lc, s)
    assert fm.t[0] == pytest.approx(s.step) and lc.t[0] == 0.0
    np.testing.assert_array_equal(fm.t, lc.t[1:])
    for name in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload", "a_cmd"):
        np.testing.assert_allclose(getattr(fm, name), getattr(lc, name)[1:], rtol=0, atol=AGREE, err_msg=name)
        np.testing.assert_allclose(getattr(lc, name), getattr(gauss_seidel, name), rtol=0, atol=AGREE,
                                   err_msg=name)
    for key in ("stop_time", "predicted_stop_time", "plan_start_delay", "safety_limit", "payload_max_excursion"):
        assert fm.metrics()[key] == pytest.approx(gauss_seidel.metrics()[key], abs=AGREE), key
        assert lc.metrics()[key] == pytest.approx(gauss_seidel.metrics()[key], abs=AGREE), key
    assert gauss_seidel.metrics()["plan_start_delay"] == 0.0


def test_ssp_engines_agree_at_10ms_long_cable(built, session):
    s = Scenario(length=1.5, speed=0.6, step=0.01)
    fm = run_cosim(s, "fmpy-ssp", built)
    lc = run_cosim(s, "libcosim", built, estop="parameter")
    gs = session.run(s)
    check_stopped(fm, s)
    check_stopped(lc, s)
    for name in ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload"):
        np.testing.assert_allclose(getattr(fm, name), getattr(lc, name)[1:], rtol=0, atol=AGREE, err_msg=name)
        np.testing.assert_allclose(getattr(lc, name), getattr(gs, name), rtol=0, atol=AGREE, err_msg=name)


def test_libcosim_estop_input_is_one_step_late(built, gauss_seidel):
    """libcosim reads a_cmd before it sets the e-stop input: the plan starts at t_e + h from the
    predicted state, i.e. the Gauss-Seidel run delayed by one step."""
    s = Scenario()
    h, v = s.step, s.speed
    lc = run_cosim(s, "libcosim", built)               # estop="input"
    m, g = check_stopped(lc, s, slack=v * h), gauss_seidel.metrics()
    assert lc.plan_start_index == lc.estop_index + 1
    n = len(gauss_seidel.t)
    assert len(lc.t) == n + 1                           # the default horizon has the extra step
    for name in ("a_cmd", "v_trolley", "theta", "dtheta", "v_payload"):
        np.testing.assert_allclose(getattr(lc, name)[1:], getattr(gauss_seidel, name), rtol=0, atol=AGREE,
                                   err_msg=name)
    for name in ("x_trolley", "x_payload"):
        np.testing.assert_allclose(getattr(lc, name)[1:], getattr(gauss_seidel, name) + v * h, rtol=0,
                                   atol=AGREE, err_msg=name)
    assert m["stop_time"] == pytest.approx(g["stop_time"] + h, abs=AGREE)
    assert m["predicted_stop_time"] == pytest.approx(g["predicted_stop_time"] + h, abs=AGREE)
    assert m["plan_start_delay"] == pytest.approx(h, abs=1e-12) and g["plan_start_delay"] == 0.0
    # X and the excursion are both relative to the trolley at the plan start: the same as Gauss-Seidel's
    assert m["safety_limit"] == pytest.approx(g["safety_limit"], abs=AGREE)
    assert m["payload_max_excursion"] == pytest.approx(g["payload_max_excursion"], abs=AGREE)
    # ... which is v·h ahead of the payload at the e-stop, the excursion's origin before
    assert lc.x_trolley[lc.estop_index + 1] - lc.x_payload[lc.estop_index] == pytest.approx(v * h, abs=AGREE)
    assert m["excursion_above_limit"] is False
    assert lc.safety_limit_position == pytest.approx(gauss_seidel.safety_limit_position + v * h, abs=AGREE)


# ------------------------------------------------------------------------------- scenario, CLI
@pytest.mark.parametrize("kwargs,word", [
    (dict(length=0.0), "length"), (dict(length=float("nan")), "nan"), (dict(speed=float("inf")), "inf"),
    (dict(a_max=-1.0), "-1.0"), (dict(v_max=-0.1), "v_max"), (dict(family="spline"), "spline"),
    (dict(inputs=2), "2"), (dict(inputs=4.0), "4.0"), (dict(estop_time=-1.0), "estop_time"),
    (dict(step=0.0), "step"), (dict(sim_end=0.5), "0.5"), (dict(nonlinear="yes"), "yes")])
def test_scenario_validation_names_the_value(kwargs, word):
    with pytest.raises(ValueError, match=word.replace(".", r"\.").replace("-", r"\-")):
        Scenario(**kwargs)


def test_default_horizon():
    s = Scenario()
    assert s.n_steps() == int(math.ceil((1.0 + predicted_stop_time(s) + 1.0) / s.step - 1e-9))
    assert Scenario(sim_end=2.0).n_steps() == 2000
    with pytest.raises(TypeError, match="stop_time"):   # the end of the simulation is sim_end, only
        Scenario(stop_time=2.0)
    assert predicted_stop_time(s) == pytest.approx(plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 4,
                                                             cycle_time=1e-3).duration, abs=1e-12)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "cranebrake.cli", "cosim", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_cli_json_plot_csv(built, tmp_path):
    png, table = tmp_path / "cosim.png", tmp_path / "cosim.csv"
    p = cli("--step", "0.01", "--length", "1.5", "--speed", "0.6", "--json", "--build-dir", str(built),
            "--plot", str(png), "--csv", str(table))
    assert p.returncode == 0, p.stderr
    obj = json.loads(p.stdout)
    assert set(obj) == {*METRIC_KEYS, "warnings"} and obj["warnings"] == []
    assert obj["engine"] == "fmpy" and obj["residual_swing_amplitude"] <= AT_REST
    assert png.stat().st_size > 10_000
    rows = list(csv.DictReader(table.open()))
    assert float(rows[0]["t"]) == 0.0 and float(rows[-1]["v_trolley"]) == pytest.approx(0.0, abs=AT_REST)
    assert {"a_cmd", "x_trolley", "x_payload", "theta", "braking"} <= rows[0].keys()


def test_cli_reports_the_plan_start_delay(built):
    """The README's libcosim example: the plan starts one step late, which the report states, and the
    payload stays within the plan's X; our Gauss-Seidel master starts it at the e-stop."""
    late = cli("--engine", "libcosim", "--json", "--build-dir", str(built))
    assert late.returncode == 0, late.stderr
    obj = json.loads(late.stdout)
    assert obj["plan_start_delay"] == 0.001 and obj["excursion_above_limit"] is False
    text = cli("--engine", "libcosim", "--build-dir", str(built)).stdout
    assert "  plan start      0.001 s after the e-stop (plan_start_delay)" in text and "ABOVE X" not in text
    on_time = cli("--json", "--build-dir", str(built))
    assert on_time.returncode == 0 and json.loads(on_time.stdout)["plan_start_delay"] == 0.0
    assert "plan_start_delay" not in cli("--build-dir", str(built)).stdout


@pytest.mark.parametrize("shaper,inputs,robust,expected", [("steps", 10, 0.1, True), ("steps", 4, 0.0, False)],
                         ids=["robust-example", "default"])
def test_a_reversal_faster_than_travel_is_flagged(session, shaper, inputs, robust, expected):
    """Judged by the plant ODE under the recorded commands from the e-stop state."""
    from cranebrake.verify import simulate
    from cranebrake_fmi.cli import summary_text

    r = session.run(Scenario(family=shaper, inputs=inputs, robust=robust, step=0.01))
    k = r.estop_index
    t = r.t[k:] - r.t[k]
    tr = simulate([{"start": t[i], "end": t[i + 1], "coefficients": [r.a_cmd[k + i]]} for i in range(len(t) - 1)],
                  r.scenario.length, speed=float(r.v_trolley[k]), t_end=t[-1], dt=1e-3)
    faster = max(0.0, -float(tr.v.min())) > abs(float(r.v_trolley[k]))
    assert faster is expected and r.metrics()["reverses_faster_than_travel"] is faster
    warning = [line for line in summary_text(r).splitlines() if "faster than" in line]
    assert len(warning) == int(expected)
    if expected:
        assert warning[0].startswith("  warning         the trolley reverses at ")
        assert warning[0].endswith("faster than its 0.27 m/s at the e-stop")


def test_cli_builds_the_fmus_with_build_and_prints_a_summary(tmp_path):
    build = tmp_path / "fresh"
    p = cli("--step", "0.01", "--build-dir", str(build), "--engine", "libcosim", "--build")
    assert p.returncode == 0, p.stderr
    assert (build / "CraneBrakePlanner.fmu").exists() and (build / "CraneBrake.ssp").exists()
    assert "stop time" in p.stdout and "libcosim" in p.stdout and "built" in p.stderr


@pytest.mark.parametrize("args,word", [(["--length", "nan"], "nan"), (["--inputs", "2"], "2"),
                                       (["--engine", "simulink"], "simulink"), (["--step", "0"], "step"),
                                       (["--family", "spline"], "spline"), (["--stop-time", "0.5"], "0.5")])
def test_cli_invalid_arguments_exit_2(args, word, capsys, tmp_path):
    from cranebrake.cli import main

    assert main(["cosim", *args, "--json", "--build-dir", str(tmp_path)]) == 2   # in-process: fast
    out, err = capsys.readouterr()
    assert out == "" and word in err
    assert not any(tmp_path.iterdir())          # rejected before anything was built


def test_cli_help(capsys):
    from cranebrake.cli import main

    with pytest.raises(SystemExit) as info:
        main(["cosim", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "--estop-time" in out and "libcosim" in out and "--csv" in out


def test_reverse_travel_is_measured_in_the_direction_of_travel(session):
    fwd, rev = session.run(Scenario(step=0.01)), session.run(Scenario(step=0.01, speed=-0.27))
    np.testing.assert_allclose(rev.x_payload, -fwd.x_payload, rtol=0, atol=1e-15)
    mf, mr = fwd.metrics(), rev.metrics()
    for key in ("stop_time", "payload_max_excursion", "safety_limit", "residual_swing_amplitude",
                "peak_acceleration"):
        assert mr[key] == pytest.approx(mf[key], abs=1e-15), key
    assert mr["payload_max_excursion"] > 0


@pytest.mark.parametrize("shaper,inputs,robust,h", [("time-optimal", 4, 0.0, 0.001), ("time-optimal", 4, 0.0, 0.01),
                                                    ("steps", 10, 0.1, 0.01)])
def test_time_optimal_and_robust_through_the_fmu(session, shaper, inputs, robust, h):
    s = Scenario(family=shaper, inputs=inputs, robust=robust, step=h)
    r = session.run(s)
    m = check_stopped(r, s)
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), shaper, inputs, cycle_time=h, robust=robust)
    assert plan.feasible and m["plan_feasible"]
    assert m["stop_time"] == pytest.approx(plan.duration, abs=AGREE)
    np.testing.assert_allclose(r.a_cmd[r.estop_index:], plan_command(plan, len(r.t) - r.estop_index, h),
                               rtol=0, atol=AGREE)
    if shaper == "time-optimal":  # the physical limit: faster than the paper's families
        assert m["stop_time"] < plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 4, cycle_time=h).duration


FALLBACK_RIG = ["--length", "1.2", "--a-max", "0.5", "--speed", "0.5", "--inputs", "3"]


@pytest.mark.parametrize("args,active", [
    (FALLBACK_RIG + ["--family", "steps"], "proposed-steps-3"),            # feasible as requested
    (FALLBACK_RIG + ["--family", "poly"], "proposed-steps-5"),             # poly-3 infeasible: falls back
    (FALLBACK_RIG + ["--family", "steps", "--v-max", "0.4"], "full-deceleration"),  # v > v_max at the e-stop
], ids=["requested", "fallback", "full-deceleration"])
def test_cli_names_the_family_that_ran_and_exits_1_on_fallback(built, args, active):
    requested = active == "proposed-steps-3"
    p = cli("--step", "0.01", "--json", "--build-dir", str(built), *args)
    assert p.returncode == (0 if requested else 1), p.stderr
    obj = json.loads(p.stdout)
    assert (obj["shaper_active"], obj["fallback"], obj["plan_feasible"]) == (active, not requested, requested)
    text = cli("--step", "0.01", "--build-dir", str(built), *args)
    assert text.returncode == p.returncode and f"running {active}" in text.stdout
    assert ("FALLBACK" in text.stdout) is (not requested)


def test_cli_builds_the_fmus_into_a_fresh_folder(tmp_path):
    """`cranebrake cosim --build --build-dir NEW` builds first (cranebrake_fmi.fmu_build) (from any cwd)."""
    exe = Path(sys.executable).parent / "cranebrake"
    proc = subprocess.run([str(exe), "cosim", "--build", "--build-dir", str(tmp_path / "fresh"), "--json"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout)["stop_time"] == pytest.approx(1.58)
    assert (tmp_path / "fresh" / "CraneBrakePlanner.fmu").is_file()

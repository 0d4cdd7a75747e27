"""The default horizon comes from the planner FMU's own stop_time output, not from the host's library.

Our master and libcosim read the output as the run goes and end at e-stop + stop_time + 1 s; FMPy's
simulate_ssp, which needs its end up front, gets it from a short run of our master
(`master.planner_stop_time`, on a session opened for it and closed). The host library's prediction
(`Scenario.n_steps()` / `predicted_stop_time`, the same controller on the same cruise state) is the
independent check here: the horizons agree, and the masters run with that prediction made unusable.
"""
from __future__ import annotations

import gc

import numpy as np
import pytest

pytest.importorskip("fmpy")

import cranebrake_fmi.fmpy_engine as fmpy_engine  # noqa: E402
import cranebrake_fmi.master as master  # noqa: E402
import cranebrake_fmi.scenario as scenario_module  # noqa: E402
from cranebrake_fmi.cosim import SETTLE_TIME, CosimSession, Scenario, open_session, run_cosim  # noqa: E402
from cranebrake_fmi.master import planner_stop_time  # noqa: E402

CASES = [dict(), dict(family="poly", inputs=5), dict(family="time-optimal"), dict(speed=-0.3, v_max=0.25),
         dict(nonlinear=True, length=1.0, step=0.01), dict(rear_limit=0.05), dict(speed=0.0),
         dict(estop_time=0.3, step=0.002)]
FIELDS = ("t", "a_cmd", "x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload", "braking", "e_stop")


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


@pytest.mark.parametrize("values", CASES, ids=lambda v: ",".join(f"{k}={x}" for k, x in v.items()) or "default")
def test_our_master_ends_where_the_library_predicts(session, values):
    s = Scenario(**values)
    expected = s.n_steps()                         # the host library's prediction: the independent check
    result = session.run(s)
    assert len(result.t) == expected + 1
    assert result.t[-1] == pytest.approx(expected * s.step, abs=1e-12)


def test_the_horizon_does_not_ask_the_host_library(session, fmu_build, monkeypatch):
    s = Scenario(family="poly", inputs=5, speed=0.35)
    expected = s.n_steps()                         # before the host's prediction is made unusable

    def refuse(*_):
        raise AssertionError("the master asked the host's library for the horizon")
    monkeypatch.setattr(scenario_module, "predicted_stop_time", refuse)
    monkeypatch.setattr("cranebrake.controller.EStopController", refuse)   # scenario.py imports it when used
    assert len(session.run(s).t) == expected + 1
    assert len(run_cosim(s, engine="fmpy-ssp", build_dir=fmu_build).t) == expected       # no t = 0 row
    assert len(run_cosim(s, engine="libcosim", build_dir=fmu_build).t) == expected + 2   # one step late


def test_a_horizon_beyond_the_first_buffers_equals_the_same_run_with_sim_end(session):
    """At 0.2 ms the default run has 17 901 points, past the loop's first allocation (4096 after the
    e-stop): the buffers grow while the FMUs write into them, and the run is the one with that sim_end."""
    s = Scenario(step=2e-4)
    grown = session.run(s)
    n = len(grown.t) - 1
    assert n == s.n_steps() > 4096 + s.estop_index
    fixed = session.run(Scenario(step=2e-4, sim_end=n * 2e-4))
    for name in FIELDS:
        assert np.array_equal(getattr(grown, name), getattr(fixed, name)), name


def test_the_horizon_follows_the_fmus_values_not_the_scenarios(session):
    """An FMU parameter override the host library cannot see: the plant cruises at 0.4 m/s, not at the
    scenario's 0.27. The run ends where the FMU's plan for 0.4 m/s ends (the host would have said 0.27's)."""
    result = session.run(Scenario(), parameters={"plant.v0": 0.4})
    assert len(result.t) == Scenario(speed=0.4).n_steps() + 1 != Scenario().n_steps() + 1
    assert result.metrics()["stop_time"] == pytest.approx(result.predicted_stop_time, abs=1e-9)


def test_planner_stop_time_is_the_fmus_output(session, fmu_build):
    s = Scenario(family="time-optimal", speed=0.4)
    assert planner_stop_time(fmu_build, s) == session.run(s).predicted_stop_time


def test_an_estop_at_t0_runs_to_rest_and_one_second_beyond(session, fmu_build):
    """At t = 0 the planner shows braking only from the next point on (it plans from t + h): the horizon
    waits for its stop_time instead of taking that first point's braking false for "nothing to stop"."""
    s = Scenario(estop_time=0.0)
    for result in (session.run(s), run_cosim(s, engine="libcosim", build_dir=fmu_build)):
        m = result.metrics()
        assert m["stop_time"] == pytest.approx(result.predicted_stop_time, abs=1e-9), result.engine
        assert result.t[-1] >= m["stop_time"] + SETTLE_TIME - 1e-9, result.engine


def test_libcosim_runs_no_probe(fmu_build, monkeypatch):
    s = Scenario(family="poly", inputs=5, speed=0.35)

    def refuse(*_):
        raise AssertionError("libcosim asked our master for the horizon")
    monkeypatch.setattr(master, "planner_stop_time", refuse)
    monkeypatch.setattr(fmpy_engine, "planner_stop_time", refuse)
    assert len(run_cosim(s, engine="libcosim", build_dir=fmu_build).t) == s.n_steps() + 2             # a step late
    assert len(run_cosim(s, engine="libcosim", build_dir=fmu_build, estop="parameter").t) == s.n_steps() + 1


def open_sessions() -> int:
    gc.collect()
    return sum(isinstance(o, master.CosimSession) and not o._closed for o in gc.get_objects())


def test_the_fmpy_ssp_probe_leaves_no_session_open(fmu_build):
    """A one-shot run closes the session its probe opened; the engine's session keeps one until closed."""
    before = open_sessions()
    one_shot = run_cosim(Scenario(speed=0.2), engine="fmpy-ssp", build_dir=fmu_build)
    assert open_sessions() == before
    with open_session(fmu_build, engine="fmpy-ssp") as ssp:
        runs = [ssp.run(Scenario(speed=v)) for v in (0.2, 0.3)]
        assert open_sessions() == before + 1
    assert open_sessions() == before
    assert np.array_equal(runs[0].x_payload, one_shot.x_payload)
    assert [len(r.t) for r in runs] == [Scenario(speed=v).n_steps() for v in (0.2, 0.3)]   # no t = 0 row

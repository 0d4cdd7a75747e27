"""The master loop's points in C (cranebrake_fmi/native_loop.py, cmaster/cb_master.c) against the Python
loop (CRANEBRAKE_MASTER_LOOP=python): every series bit for bit and every metric equal, over both shaping
families, a given end and the planner's horizon, nothing to stop, a run advanced in pieces; the C loop is
used only where it applies (plant-first, untimed, FMI 2.0); a call failing inside the C loop is the
same CosimError as in the Python loop, and the session recovers."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

pytest.importorskip("fmpy")

from cranebrake_fmi import native_loop  # noqa: E402
from cranebrake_fmi.cosim import CosimError, CosimSession, Scenario  # noqa: E402

pytestmark = pytest.mark.skipif(not native_loop.available(), reason="cranebrake_fmi/_cbmaster*.so not built")

SCENARIOS = [Scenario(length=L, speed=v, family=f, estop_time=0.2, step=0.002, a_max=0.9)
             for L in (0.3, 1.6) for v in (0.25, 0.9) for f in ("steps", "poly")] + [
    Scenario(length=0.5, speed=0.4, estop_time=0.1, step=0.01, sim_end=3.0),       # a given end
    Scenario(length=0.5, speed=0.0, estop_time=0.1, step=0.01),                    # nothing to stop
    Scenario(length=0.8, speed=0.5, estop_time=0.0, step=0.01, robust=0.1),        # e-stop at t = 0
    Scenario(length=0.8, speed=0.5, estop_time=0.3, step=0.005, v_max=0.6, rear_limit=0.2, nonlinear=True)]


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


def series(r) -> np.ndarray:
    return np.column_stack([r.t, r.a_cmd, r.x_trolley, r.v_trolley, r.theta, r.dtheta, r.x_payload, r.v_payload,
                            r.braking, r.e_stop])


def both(session, monkeypatch, run):
    native = run()
    assert session._active.loop._native is not None
    with monkeypatch.context() as patch:
        patch.setenv(native_loop.ENVIRONMENT, "python")
        python = run()
        assert session._active.loop._native is None
    return native, python


@pytest.mark.parametrize("index", range(len(SCENARIOS)))
def test_c_loop_equals_the_python_loop(session, monkeypatch, index):
    native, python = both(session, monkeypatch, lambda: session.run(SCENARIOS[index]))
    assert np.array_equal(series(native), series(python))
    assert native.metrics() == python.metrics()
    assert native.engine == python.engine == "fmpy"


def test_advanced_in_pieces(session, monkeypatch):
    def pieces():
        run = session.start(SCENARIOS[0])
        while not run.advance(37):
            pass
        return run.result()
    native, python = both(session, monkeypatch, pieces)
    assert np.array_equal(series(native), series(python))
    assert np.array_equal(series(native), series(session.run(SCENARIOS[0])))


def test_only_where_it_applies(session):
    scenario = Scenario(step=0.01)
    for options in (dict(order="jacobi"), dict(order="planner-first"), dict(until_rest=True), dict(step_times=[])):
        run = session.start(scenario, **options)
        assert run.loop._native is None, options
        run.abort()


def test_a_failed_call_in_the_c_loop(session, monkeypatch):
    """The planner's fmi2DoStep returns fmi2Error from its 51st call on (a wrapper in the C loop's pair)."""
    reference = session.run(Scenario(step=0.01)).metrics()
    step_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
    real_pair, keep = native_loop.pair, []

    def failing_pair(*args):
        p = real_pair(*args)
        step, done = step_type(p.planner_do_step), [0]

        def do_step(component, t, h, flag):
            done[0] += 1
            return 3 if done[0] > 50 else step(component, t, h, flag)
        keep.append(step_type(do_step))
        p.planner_do_step = ctypes.cast(keep[-1], ctypes.c_void_p).value
        return p
    with monkeypatch.context() as patch:
        patch.setattr(native_loop, "pair", failing_pair)
        with pytest.raises(CosimError, match=r"^planner: fmi2DoStep returned fmi2Error during the communication "
                                             r"point t = 0\.5 s"):
            session.run(Scenario(step=0.01))
    assert session.run(Scenario(step=0.01)).metrics() == reference

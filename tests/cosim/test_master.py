"""Our master's failure path: a per-step call that returns worse than Warning stops the run with a
CosimError naming the FMU, the function, the status and the communication point, and the session stays
usable. The failing status is injected into the Python loop's call adapter (the FMUs do not fail on
demand; the C loop's failures: tests/cosim/test_native_loop.py)."""
from __future__ import annotations

import pytest

pytest.importorskip("fmpy")

from cranebrake_fmi.cosim import CosimError, CosimSession, Scenario  # noqa: E402
from cranebrake_fmi.hosting import HostedFmu  # noqa: E402
from cranebrake_fmi.native_loop import ENVIRONMENT  # noqa: E402

ERROR = 3   # fmi2Error


@pytest.fixture(scope="module")
def session(fmu_build):
    with CosimSession(fmu_build) as s:
        yield s


def failing_calls(fail_at: int):
    """HostedFmu.calls whose do_step returns fmi2Error from the `fail_at`-th step on."""
    real = HostedFmu.calls

    def calls(fmu):
        adapter = real(fmu)
        step, done = adapter.do_step, [0]

        def do_step(t, h):
            done[0] += 1
            return ERROR if done[0] > fail_at else step(t, h)
        adapter.do_step = do_step
        return adapter
    return calls


def test_a_failed_step_raises_cosim_error_and_the_session_recovers(session, monkeypatch):
    reference = session.run(Scenario(step=0.01)).metrics()
    with monkeypatch.context() as patch:
        patch.setenv(ENVIRONMENT, "python")   # the Python loop, whose call adapter fails here
        patch.setattr(HostedFmu, "calls", failing_calls(50))
        with pytest.raises(CosimError, match=r"^planner: fmi2DoStep returned fmi2Error during the communication "
                                             r"point t = 0\.5 s"):
            session.run(Scenario(step=0.01))
    assert session.run(Scenario(step=0.01)).metrics() == reference

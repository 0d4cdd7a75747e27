"""Our master's loop (`cranebrake_fmi.loop.MasterLoop`) drives FMI 2.0 and FMI 3.0 slaves alike.

The benchmark's trivial controller + plant (pythonfmu, FMI 2.0: benchmarks/trivial_fmus/) and their FMI 3.0
twins (pythonfmu3: tests/fmi3_trivial/, the same variables and arithmetic) are run by the same loop, once
through `hosting.Fmi2Calls` and once through `hosting.Fmi3Calls`: every row must be the same, bit for bit.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
from pythonfmu import FmuBuilder as Fmi2Builder  # noqa: E402
from pythonfmu3 import FmuBuilder as Fmi3Builder  # noqa: E402

from cranebrake_fmi.hosting import Fmi2Calls, Fmi3Calls, HostedFmu  # noqa: E402
from cranebrake_fmi.master import Clock, MasterLoop, first_point, initialise  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
H, N, ESTOP = 1e-3, 1000, 0.5


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    out = tmp_path_factory.mktemp("trivial")
    fmi2 = {s.stem: Path(Fmi2Builder.build_FMU(s, dest=out, needsExecutionTool=False))
            for s in sorted((ROOT / "benchmarks" / "trivial_fmus").glob("*.py"))}
    fmi3 = {s.stem: Path(Fmi3Builder.build_FMU(s, dest=out)) for s in sorted((ROOT / "tests" / "fmi3_trivial").glob("*.py"))}
    return {"2.0": (fmi2["BenchTrivialController"], fmi2["BenchTrivialPlant"]),
            "3.0": (fmi3["Fmi3TrivialController"], fmi3["Fmi3TrivialPlant"])}


def run(controller: Path, plant_fmu: Path):
    fmus = [HostedFmu(plant_fmu, "plant", logging=False), HostedFmu(controller, "planner", logging=False)]
    try:
        plant, planner = fmus
        initialise(fmus, {"plant": {"v0": 0.3}}, 0.0, N * H)
        loop = MasterLoop(planner, plant, Clock(H), N, first_point(lambda k: k * H >= ESTOP))
        loop.advance()
        rows, braking = loop.series()
        kinds = {type(fmu.calls()) for fmu in fmus}
        for fmu in fmus:
            fmu.slave.terminate()
        return rows.copy(), braking.copy(), loop.k_e, kinds
    finally:
        for fmu in fmus:
            fmu.close()


def test_the_loop_gives_the_same_rows_through_fmi2_and_fmi3(pairs):
    rows2, braking2, k_e, kinds2 = run(*pairs["2.0"])
    rows3, braking3, _, kinds3 = run(*pairs["3.0"])
    assert kinds2 == {Fmi2Calls} and kinds3 == {Fmi3Calls}
    assert rows2.shape == rows3.shape == (N + 1, 7)
    assert np.array_equal(rows2, rows3) and np.array_equal(braking2, braking3)
    # the loop did what it says: v0 set before initialisation, cruise, then a_cmd = -gain v from the e-stop on
    assert k_e == 500 and rows3[0, 2] == 0.3 and not braking3[:k_e].any() and braking3[k_e:].all()
    assert np.all(rows3[:k_e, 0] == 0.0)
    assert np.array_equal(rows3[k_e:, 0], -2.0 * rows3[k_e:, 2])
    assert rows3[-1, 2] == pytest.approx(0.3 * (1 - 2 * H) ** (N - k_e), rel=1e-12)   # explicit Euler decay


def test_the_c_loop_gives_the_python_loops_rows(pairs, monkeypatch):
    """The FMI 2.0 pair runs in the C loop (cranebrake_fmi/native_loop.py), the FMI 3.0 pair in the Python
    loop: their rows are equal above; here the FMI 2.0 pair once more in the Python loop."""
    from cranebrake_fmi import native_loop
    if not native_loop.available():
        pytest.skip("the C loop is not built")
    rows_c, braking_c, *_ = run(*pairs["2.0"])
    monkeypatch.setenv(native_loop.ENVIRONMENT, "python")
    rows_py, braking_py, *_ = run(*pairs["2.0"])
    assert np.array_equal(rows_c, rows_py) and np.array_equal(braking_c, braking_py)

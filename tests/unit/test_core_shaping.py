"""The C core's exact check of a candidate shaping stage (cranebrake/core/cb_shaping.c, behind
cranebrake.shaping.check, ShapingProblem.check and shaping.rear_overshoot) against the frozen pure-Python
oracle (tests/oracle/shaping.py: shaping.py with the check that was feasibility.ShapingProblem.check), on random
problems and inputs (hypothesis: steps and poly, N = 3..12, continuous and on 5 ms and 10 ms grids, rigs L
0.1-20 m, with and without v_max and the rear limit, lifted limits) and on every check the planner makes for its
plans (steps, poly, v_max, rear limit, grid, robust), those plans ODE-verified; the C unit test program (strict
flags, and under valgrind); the argument errors.

Tolerances: none. The core performs the oracle's operations in the same order (the same comparisons, the
overshoot from the larger best with the payload's among equals, X + lift t t + POSITION_TOL, -R - low, Python's
min of (value, time) pairs), on the extrema of cb_extrema.c, so every field of the Check is equal bit for bit
to the oracle's on the library's response and extrema, and to the pure oracle's on its plain-float paths
(`serial_oracle`: tests/unit/test_core_response.py shows the extrema equal there bit for bit)."""
import re
import subprocess
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranebrake import EStopState, Rig, bases, extrema, optimal, plan as plan_module, plan_stop, response, shaping
from cranebrake.response import PiecewiseInput, PlantState

from helpers import build_core_test, check_plan_by_ode, plan_in_python, run_under_valgrind, serial_oracle
from oracle import feasibility as oracle_feasibility
from oracle import shaping as oracle_shaping

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
FIELDS = ("peak", "t_peak", "overshoot", "t_overshoot", "speed_over", "t_speed", "band_ratio", "rear_over", "t_rear",
          "peaks")


@contextmanager
def oracle_on_core_extrema():
    """The oracle's check on the library's response and extrema (so that the check's own assembly is compared)."""
    saved = oracle_shaping.PiecewiseInput, oracle_shaping.extrema
    oracle_shaping.PiecewiseInput, oracle_shaping.extrema = response.PiecewiseInput, extrema
    try:
        yield
    finally:
        oracle_shaping.PiecewiseInput, oracle_shaping.extrema = saved


def same_check(found, expected) -> None:
    """Every field equal bit for bit (arrays: same shape and values)."""
    for name in FIELDS:
        assert getattr(found, name) == getattr(expected, name), (name, getattr(found, name), getattr(expected, name))
        assert type(getattr(found, name)) is type(getattr(expected, name)), name
    for name in ("t_accel_extrema", "t_beyond"):
        a, b = getattr(found, name), getattr(expected, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), (name, a, b)


def oracle_check(problem, basis, p, lift):
    """(the oracle's check on the library's extrema, the pure oracle's on its plain-float paths)."""
    with oracle_on_core_extrema():
        on_core = oracle_shaping.check(problem, basis, p, lift)
    with serial_oracle():
        pure = oracle_shaping.check(problem, basis, p, lift)
    return on_core, pure


@st.composite
def check_cases(draw):
    """(problem, basis, inputs p, lift) over the planner's ranges."""
    family, n = draw(st.sampled_from(["steps", "poly"])), draw(st.integers(3, 12))
    cycle = draw(st.sampled_from([None, 0.005, 0.01]))
    T = draw(st.floats(0.05, 8.0))
    if cycle is not None:
        T = bases.snap_to_grid(T, n * cycle if family == "steps" else cycle)
    basis = (bases.equal_steps if family == "steps" else bases.polynomial)(T, n, cycle)
    v_max, rear = draw(st.sampled_from([None, 0.8])), draw(st.sampled_from([None, 0.0, 0.05]))
    rig = Rig(draw(st.floats(0.1, 20.0)), draw(st.floats(0.1, 3.0)), v_max=v_max, rear_limit=rear)
    start = PlantState(draw(st.floats(0.0, 5.0)), draw(st.floats(-2.0, 2.0)),
                       complex(draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0))))
    problem = SimpleNamespace(rig=rig, start=start, limit=draw(st.floats(0.0, 6.0)), a_eff=rig.a_max * (1 - 1e-9),
                              robust=None)
    p = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    lift = draw(st.sampled_from([0.0, 0.0, 1e-3, -1e-3])) * draw(st.floats(0.0, 100.0))
    return problem, basis, p, lift


@settings(max_examples=150, deadline=None)
@given(check_cases())
def test_random_checks_give_the_oracles_check(case):
    problem, basis, p, lift = case
    found = shaping.check(problem, basis, p, lift)
    on_core, pure = oracle_check(problem, basis, p, lift)
    same_check(found, on_core)
    same_check(found, pure)
    r = PiecewiseInput(basis.breaks, basis.command(p), problem.rig.omega, problem.rig.length, problem.start)
    with oracle_on_core_extrema():
        assert shaping.rear_overshoot(problem.rig, r) == oracle_shaping.rear_overshoot(problem.rig, r)


def test_many_candidates_take_a_second_call():
    """More candidate maxima than the first try has room for (a short pendulum swinging for 30 s)."""
    rig = Rig(0.1, 1.0, v_max=0.9, rear_limit=0.1)
    problem = SimpleNamespace(rig=rig, start=PlantState(0.0, 0.0, 0.3 + 0.1j), limit=0.0, a_eff=1.0, robust=None)
    basis = bases.polynomial(30.0, 4, 0.01)
    p = np.array([1e-6, -2e-6, 0.0, 1e-6])
    found = shaping.check(problem, basis, p, 0.0)
    assert len(found.peaks) > shaping.PEAKS_CAPACITY
    on_core, pure = oracle_check(problem, basis, p, 0.0)
    same_check(found, on_core)
    same_check(found, pure)


class Recorder:
    """Wraps feasibility's exact check: every check the planner makes, compared with the oracle's."""

    def __init__(self):
        self.count, self.robust = 0, 0

    def __call__(self, problem, basis, p, lift=0.0):
        found = shaping.check(problem, basis, p, lift)
        with oracle_on_core_extrema():
            same_check(found, oracle_shaping.check(problem, basis, p, lift))
        self.count += 1
        self.robust += problem.robust is not None
        return found


PLANS = [  # (rig, speed, family, N, cycle, robust)
    (dict(length=2.5, a_max=0.8), 1.1, "steps", 5, None, 0.0),
    (dict(length=0.3, a_max=1.5), 0.5, "poly", 8, None, 0.0),
    (dict(length=2.5, a_max=0.8, v_max=1.2), 1.1, "poly", 5, None, 0.0),
    (dict(length=12.0, a_max=0.4, rear_limit=0.05), 1.6, "steps", 4, None, 0.0),
    (dict(length=2.5, a_max=0.8, rear_limit=0.0, v_max=1.15), 1.1, "poly", 4, 0.005, 0.0),
    (dict(length=2.5, a_max=0.8), 1.1, "poly", 12, 0.001, 0.0),
    (dict(length=2.5, a_max=1.5), 0.6, "steps", 8, None, 0.1),
    (dict(length=2.5, a_max=1.5), 0.6, "poly", 8, None, 0.1),
    (dict(length=2.5, a_max=0.8), 1.1, "time-optimal", 4, None, 0.0),
]


@pytest.mark.parametrize("rig, speed, family, n, cycle, robust", PLANS)
def test_the_planners_checks_give_the_oracles(monkeypatch, rig, speed, family, n, cycle, robust):
    """Every exact check of a plan's search equal to the oracle's bit for bit; the plan ODE-verified. The
    search runs on the frozen originals (tests/oracle/feasibility.py), which call shaping.check from Python:
    the core's own search makes its checks inside C (tests/unit/test_core_search.py compares whole plans)."""
    recorder = Recorder()
    monkeypatch.setattr(oracle_feasibility, "exact_check", recorder)
    monkeypatch.setattr(plan_module, "ShapingProblem", oracle_feasibility.ShapingProblem)
    monkeypatch.setattr(optimal, "ShapingProblem", oracle_feasibility.ShapingProblem)
    plan_in_python(monkeypatch)  # (the core's plan assembly makes its problem in C)
    plan = plan_stop(Rig(**rig), EStopState(speed), family, n, cycle_time=cycle, robust=robust)
    assert recorder.count > 0
    if robust:
        assert recorder.robust > 0
    assert plan.feasible, plan.reason
    check_plan_by_ode(plan)


def test_the_core_has_the_constants_of_the_python_side():
    defines = dict(re.findall(r"#define (\w+) (\S+)", (CORE / "cb_shaping.h").read_text()))
    assert float(defines["CB_POSITION_TOL"]) == shaping.POSITION_TOL == oracle_shaping.POSITION_TOL
    assert float(defines["CB_ACCEL_MARGIN"]) == shaping.ACCEL_MARGIN == oracle_shaping.ACCEL_MARGIN


def test_bad_arguments_raise_value_errors():
    problem = SimpleNamespace(rig=Rig(1.0, 0.9), start=PlantState(), limit=0.5, a_eff=0.9, robust=None)
    with pytest.raises(ValueError, match=r"3 inputs needed, p has shape \(2,\)"):
        shaping.check(problem, bases.equal_steps(1.0, 3), [0.1, 0.2])
    with pytest.raises(ValueError, match=r"cb_shaping_check: .*lift not finite"):
        shaping.check(problem, bases.equal_steps(1.0, 3), [0.1, 0.2, 0.3], float("nan"))


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_shaping")


def test_c_unit_tests(tmp_path):
    """tests/core/test_shaping.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 100


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

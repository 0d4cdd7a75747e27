"""The C core's crane plant (cranebrake/core/cb_plant.c, behind cranebrake.plant) against the frozen pure-Python
oracle (tests/oracle/plant.py), on random rigs (hypothesis) and on the planner's plans; against an independent
reference (the exponential in extended precision, a Radau integration, verify.py's ODE); the C unit test
program (strict flags, and under valgrind); the struct's layout; the argument errors and failed steps.

Tolerances (measured on 200 random rigs x 1000 steps each, L in [0.01, 20] m, g in [1, 20] m/s², damping in
[0, 1] 1/s, h in [1e-4, 0.1] s and in [1, 30] s).
- Linear, ||M h||_1 <= theta_13 = 5.37: the core forms the same Padé approximant with the same operations as
  the oracle's numpy version, but numpy's matmul and LAPACK's solve round differently (blocked sums, FMA), so
  expm(M h) agrees to rounding: rows within ROW_TOL (4e-15) of each row's largest entry (measured 9e-16, as
  for each against the extended-precision exponential; a small entry such as theta's response to a,
  (1 - cos wh)/g, may differ by 5e-14 of itself). The step is then the oracle's 4x5 product operation for
  operation: one step from the same state within STEP_TOL (1e-14) of max_j |phi_ij| sum_j |z_j| (what the row
  bound gives, plus the product's rounding; measured 2.7e-16); over 1000 steps without resynchronisation
  the difference accumulates about linearly, at most 1000 x STEP_TOL: within TRAJECTORY_TOL (1e-11) of
  max(1, |state|) (measured 6e-14 on random rigs, 1.2e-12 at the corners: L = 20 m undamped, theta0 = -1.5
  rad, theta0' = 2 rad/s, where the phase difference grows over 28 s of swing).
- Linear, beyond theta_13: the core scales and squares Higham's r_13 where the oracle calls scipy's expm (Al-Mohy
  & Higham 2009), so both are judged against the exponential computed in extended precision (np.longdouble,
  Taylor series on a scaled matrix, squared): the core within BIG_ROW_TOL (2e-13, measured 4.6e-14) of each
  row's largest entry; scipy measured 1e-12 there, so core and oracle are compared through the reference only.
- Nonlinear: DOP853 with scipy's step control performs the same steps as the oracle's solve_ivp when no
  rounding difference flips a step decision; measured 3e-16 of max(1, |state|) over 300 steps on random
  rigs, 1.6e-13 at the corners (L = 0.1 m, theta0 = -1.5 rad). The tolerance
  NONLINEAR_TOL (1e-11) is ten times rtol: what two valid 1e-12-accurate step sequences may differ by. Against
  Radau (rtol 1e-12) within RADAU_TOL (1e-11: ten times the reference's rtol; measured 1.2e-13), against
  verify.py's ODE (DOP853, rtol 1e-13) on the planner's plans within ODE_TOL (1e-11; measured 6e-15 linear,
  4e-14 nonlinear), both of max(1, |state|)."""
import copy
import ctypes
import math
import pickle
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from cranebrake import EStopState, Rig, _core, plan_stop, verify
from cranebrake.plant import CranePlantModel, linear_system_matrix, matrix_exponential
from cranebrake.schema import check

from oracle import plant as oracle
from helpers import build_core_test, run_under_valgrind

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "cranebrake" / "core"
FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]
THETA13 = 5.371920351148152
ROW_TOL = 4e-15
STEP_TOL = 1e-14
TRAJECTORY_TOL = 1e-11
BIG_ROW_TOL = 2e-13
NONLINEAR_TOL = 1e-11
RADAU_TOL = 1e-11
ODE_TOL = 1e-11


def rigs(length=(0.01, 20.0)):
    return st.fixed_dictionaries({
        "L": st.floats(*length), "g": st.floats(1.0, 20.0), "damping": st.floats(0.0, 1.0),
        "x0": st.floats(-5.0, 5.0), "v0": st.floats(-2.0, 2.0), "theta0": st.floats(-1.5, 1.5),
        "dtheta0": st.floats(-2.0, 2.0)})


def norm_of(kw, h) -> float:
    return float(np.abs(linear_system_matrix(kw["L"], kw["g"], kw["damping"]) * h).sum(axis=0).max())


def expm_extended(A) -> np.ndarray:
    """exp(A) in np.longdouble (64-bit mantissa): Taylor series of A / 2^s, ||A / 2^s||_1 <= 1/4, squared s
    times (no formula shared with the core's Padé approximant)."""
    A = np.asarray(A, dtype=np.longdouble)
    norm = float(np.abs(A).sum(axis=0).max())
    s = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0 else 0
    X = A / np.longdouble(2.0) ** s
    E = term = np.eye(len(A), dtype=np.longdouble)
    for k in range(1, 30):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def row_errors(found, reference, w) -> np.ndarray:
    """|found - reference| of each row's entries of expm(M h) over that row's scale: its largest |entry|, and
    for theta and theta' at least the swing block's size in (theta, theta'/w) (times w for theta'): after a
    heavy damping (c h = 30) a row decays to 1e-7 while its rounding stays that of the block's O(1) entries."""
    reference = np.asarray(reference, dtype=np.longdouble)
    scale = np.abs(reference).max(axis=1)
    swing = max(scale[2], scale[3] / w)
    scale[2], scale[3] = max(scale[2], swing), max(scale[3], w * swing)
    return (np.abs(np.asarray(found, dtype=np.longdouble) - reference) / scale[:, None]).astype(float)


def rows_of(model: CranePlantModel) -> np.ndarray:
    return np.array(model._plant.rows[:]).reshape(4, 5)


@settings(max_examples=40, deadline=None)
@given(rigs(), st.lists(st.floats(-4.0, -1.0), min_size=4, max_size=4), st.integers(0, 2 ** 32 - 1))
def test_linear_plant_agrees_with_the_oracle(kw, log_steps, seed):
    """1000 steps over four steps in [1e-4, 0.1] s: each step from the oracle's state within STEP_TOL, the
    cached rows within ROW_TOL, the trajectory (no resynchronisation) within TRAJECTORY_TOL."""
    rng = np.random.default_rng(seed)
    steps = [10.0 ** e for e in log_steps]
    synced, free, reference = CranePlantModel(**kw), CranePlantModel(**kw), oracle.CranePlantModel(**kw)
    seen = set()
    for k in range(1000):
        h, a = steps[k % 4], float(rng.normal())
        z = np.array([*reference.state, a])
        phi = reference.transition_matrix(h)[:4]
        p = synced._plant
        p.x, p.v, p.theta, p.dtheta = reference.state
        synced.advance(a, h)
        free.advance(a, h)
        reference.advance(a, h)
        small = norm_of(kw, h) <= THETA13
        if h not in seen:
            seen.add(h)
            expected = phi if small else expm_extended(linear_system_matrix(kw["L"], kw["g"], kw["damping"]) * h)[:4]
            w = math.sqrt(kw["g"] / kw["L"])
            assert np.all(row_errors(rows_of(synced), expected, w) <= (ROW_TOL if small else BIG_ROW_TOL)), (kw, h)
        if small:
            scale = np.abs(phi).max(axis=1) * np.abs(z).sum()
            assert np.all(np.abs(synced.state - reference.state) <= STEP_TOL * scale), (kw, h, k)
    if all(norm_of(kw, h) <= THETA13 for h in steps):
        assert np.all(np.abs(free.output_vector() - reference.output_vector())
                      <= TRAJECTORY_TOL * np.maximum(1.0, np.abs(reference.output_vector())))
        assert free.time == reference.time


@settings(max_examples=60, deadline=None)
@given(rigs(), st.floats(-4.0, 1.5))
def test_the_exponential_against_extended_precision(kw, log_step):
    """expm(M h), h in [1e-4, 30] s, for the core and the oracle against the extended-precision exponential:
    both within ROW_TOL at ||M h||_1 <= theta_13; the core within BIG_ROW_TOL beyond (scipy's expm there is
    the oracle's: not judged)."""
    A = linear_system_matrix(kw["L"], kw["g"], kw["damping"]) * 10.0 ** log_step
    reference, w = expm_extended(A), math.sqrt(kw["g"] / kw["L"])
    core = matrix_exponential(A)
    if norm_of(kw, 10.0 ** log_step) <= THETA13:
        assert np.all(row_errors(core, reference, w) <= ROW_TOL)
        assert np.all(row_errors(oracle.matrix_exponential(A), reference, w) <= ROW_TOL)
        assert np.all(row_errors(core, oracle.matrix_exponential(A), w) <= ROW_TOL)
    else:
        assert np.all(row_errors(core, reference, w) <= BIG_ROW_TOL)
    assert np.array_equal(core[:2, 2:4], np.zeros((2, 2))) and core[0, 0] == 1.0 and core[1, 1] == 1.0


def test_large_steps_beyond_theta_13():
    """Steps of 6..40 s (||M h||_1 up to ~4e4, 13 squarings) on stiff and soft rigs, each from the state of the
    extended-precision exponential's trajectory: within BIG_ROW_TOL of row max |phi_ij| times sum |z_j| (the
    row bound, plus the product's rounding); the trolley exact."""
    for L, g, c in ((0.01, 9.81, 0.0), (0.5, 9.81, 0.3), (20.0, 1.0, 1.0)):
        model = CranePlantModel(L=L, g=g, damping=c, v0=0.4, theta0=0.1)
        z = np.array([0.0, 0.4, 0.1, 0.0], dtype=np.longdouble)
        for h, a in ((6.0, 0.3), (7.5, -0.2), (40.0, 0.05), (9.0, 0.0)):
            assert norm_of(dict(L=L, g=g, damping=c), h) > THETA13
            p = model._plant
            p.x, p.v, p.theta, p.dtheta = z.astype(float)
            za = np.append(z.astype(float), a).astype(np.longdouble)
            phi = expm_extended(linear_system_matrix(L, g, c) * h)[:4]
            z = phi @ za
            model.advance(a, h)
            scale = (np.abs(phi).max(axis=1) * np.abs(za).sum()).astype(float)
            w = math.sqrt(g / L)
            swing = max(scale[2], scale[3] / w)
            scale[2], scale[3] = max(scale[2], swing), max(scale[3], w * swing)  # (row_errors' scale)
            assert np.all(np.abs(model.state - z.astype(float)) <= BIG_ROW_TOL * scale), (L, h)
            x0, v0 = float(za[0]), float(za[1])
            assert model.x_trolley == pytest.approx(x0 + v0 * h + a * h * h / 2, rel=1e-15, abs=1e-15)
            assert model.v_trolley == pytest.approx(v0 + a * h, rel=1e-15, abs=1e-15)


@settings(max_examples=12, deadline=None)
@given(rigs(length=(0.1, 20.0)), st.integers(0, 2 ** 32 - 1))
def test_nonlinear_plant_agrees_with_the_oracle(kw, seed):
    """300 steps of 1 ms .. 0.1 s against solve_ivp(DOP853) with the same tolerances: within NONLINEAR_TOL."""
    rng = np.random.default_rng(seed)
    model, reference = CranePlantModel(nonlinear=True, **kw), oracle.CranePlantModel(nonlinear=True, **kw)
    for k in range(300):
        a, h = float(rng.uniform(-2.0, 2.0)), float(10.0 ** rng.uniform(-3.0, -1.0))
        model.advance(a, h)
        reference.advance(a, h)
        assert np.all(np.abs(model.output_vector() - reference.output_vector())
                      <= NONLINEAR_TOL * np.maximum(1.0, np.abs(reference.output_vector()))), (kw, k)
    assert model.time == reference.time


def test_nonlinear_plant_against_radau():
    """An independent integrator (implicit Radau IIA, rtol 1e-12) over the same zero-order-hold segments,
    with damping and large angles."""
    L, g, c = 0.9, 9.81, 0.25
    model = CranePlantModel(L=L, g=g, damping=c, v0=0.3, theta0=1.2, dtheta0=-0.5, nonlinear=True)
    y = np.array([0.0, 0.3, 1.2, -0.5])
    rng = np.random.default_rng(5)
    for _ in range(60):
        a, h = float(rng.uniform(-1.0, 1.0)), float(rng.uniform(0.005, 0.08))
        model.advance(a, h)
        sol = solve_ivp(lambda t, s: [s[1], a, s[3], -g / L * math.sin(s[2]) - c * s[3] + a / L * math.cos(s[2])],
                        (0.0, h), y, method="Radau", rtol=1e-12, atol=1e-14)
        y = sol.y[:, -1]
    assert np.all(np.abs(model.state - y) <= RADAU_TOL * np.maximum(1.0, np.abs(y)))


@pytest.mark.parametrize("nonlinear", [False, True])
@pytest.mark.parametrize("length,speed,cycle", [(0.5, 0.27, None), (1.5, 0.5, 0.01), (8.0, 1.2, None)])
def test_planner_plans_step_like_the_oracle_and_the_ode(nonlinear, length, speed, cycle):
    """A real stop (the steps family; one plant step per segment: h from ~10 ms to seconds) on the core and the
    oracle plant; the end state against verify.py's ODE (DOP853 at rtol 1e-13)."""
    plan = plan_stop(Rig(length, 0.9), EStopState(speed), "steps", 4, cycle_time=cycle)
    model = CranePlantModel(L=length, v0=speed, nonlinear=nonlinear)
    reference = oracle.CranePlantModel(L=length, v0=speed, nonlinear=nonlinear)
    for segment in plan.segments:
        (a,) = segment.coefficients
        model.advance(float(a), segment.end - segment.start)
        reference.advance(float(a), segment.end - segment.start)
    tol = NONLINEAR_TOL if nonlinear else TRAJECTORY_TOL
    assert np.all(np.abs(model.output_vector() - reference.output_vector())
                  <= tol * np.maximum(1.0, np.abs(reference.output_vector())))
    y = verify.final_state(plan.segments, length, speed=speed, nonlinear=nonlinear)
    assert np.all(np.abs(model.state - y) <= ODE_TOL * np.maximum(1.0, np.abs(y)))
    if not nonlinear:
        assert math.hypot(model.theta, model.dtheta / model.omega) < 1e-9 and abs(model.v_trolley) < 1e-9


# ------------------------------------------------------------------------------------------------ errors
def init(*values, nonlinear=0):
    p, reason = _core.Plant(), ctypes.create_string_buffer(_core.REASON_SIZE)
    status = _core.lib.cb_plant_init(ctypes.byref(p), *values[:3], nonlinear, *values[3:], reason, _core.REASON_SIZE)
    return status, reason.value.decode()


@pytest.mark.parametrize("name,quantity,default", [
    ("length", "length", 0.5), ("gravity", "gravity", 9.81), ("damping", "damping", 0.0), ("x0", "x0", 0.0),
    ("v0", "v0", 0.0), ("theta0", "theta0", 0.0), ("dtheta0", "dtheta0", 0.0)])
def test_the_core_checks_the_schema_ranges(name, quantity, default):
    """cb_plant_init accepts exactly what schema.check accepts, at the ends of each range and beyond; a
    refusal names the parameter and its value."""
    order = ("length", "gravity", "damping", "x0", "v0", "theta0", "dtheta0")
    base = dict(length=0.5, gravity=9.81, damping=0.0, x0=0.0, v0=0.0, theta0=0.0, dtheta0=0.0)
    candidates = [1e-3, 1e3, 0.0, -0.0, math.pi / 2, -math.pi / 2, -1.0, 2.0, 1e300, math.inf, -math.inf, math.nan]
    candidates += [math.nextafter(v, d) for v in (1e-3, 1e3, math.pi / 2, -math.pi / 2, 0.0) for d in (-1, 1)]
    for value in candidates:
        try:
            check(quantity, value)
            valid = True
        except ValueError:
            valid = False
        status, reason = init(*(value if n == name else base[n] for n in order))
        assert status == (_core.OK if valid else _core.EINVAL), (name, value, reason)
        if not valid:
            assert reason.startswith(f"{name} = ") and float(reason.split()[2]) == value or math.isnan(value), reason


def test_bad_parameters_raise_value_errors_naming_them():
    for kw, text in [(dict(L=-1.0), "L must be within [0.001, 1000] m, got -1.0"), (dict(g=0.0), "g must be"),
                     (dict(damping=-0.1), "damping must be within [0, inf) 1/s, got -0.1"),
                     (dict(theta0=2.0), "theta0 must be within"), (dict(v0=math.nan), "v0 must be finite, got nan"),
                     (dict(x0="one"), "x0 must be a number, got 'one'")]:
        with pytest.raises(ValueError, match=re.escape(text)):
            CranePlantModel(**kw)
    assert init(-1.0, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0) == (_core.EINVAL, "length = -1 is out of [0.001, 1000] (m)")


@pytest.mark.parametrize("nonlinear", [False, True])
def test_bad_steps_and_failed_steps_leave_the_state(nonlinear):
    model = CranePlantModel(L=0.5, v0=0.27, theta0=0.1, nonlinear=nonlinear)
    model.advance(0.3, 0.01)
    before, time = model.output_values(), model.time
    raw = bytes(model._plant)
    for a, h, text in [(math.nan, 0.01, "a_trolley = nan is not finite"), (math.inf, 0.01, "a_trolley = inf"),
                       (0.0, 0.0, "h = 0 must be > 0"), (0.0, -1e-3, "h = -0.001 must be > 0"),
                       (0.0, math.inf, "h = inf"), ("x", 0.01, "a_trolley must be a number"),
                       (0.0, None, "h must be a number")]:
        with pytest.raises(ValueError, match=re.escape(text)):
            model.advance(a, h)
        assert model.output_values() == before and model.time == time and bytes(model._plant) == raw
    with pytest.raises(RuntimeError, match="DOP853" if nonlinear else "non-finite"):
        model.advance(1e300, 1e10)
    assert model.output_values() == before and model.time == time and bytes(model._plant) == raw
    model.advance(0.3, 0.01)  # still usable
    assert model.time == pytest.approx(time + 0.01)


def test_a_failed_integration_raises_with_the_reason():
    model = CranePlantModel(L=1e-3, g=1e3, theta0=1.0, nonlinear=True)
    before = bytes(model._plant)
    with pytest.raises(RuntimeError, match="DOP853 took more than 100000 steps"):
        model.advance(0.0, 1e5)
    assert bytes(model._plant) == before


def test_matrix_exponential_arguments():
    for bad, text in [(np.ones((2, 3)), "square"), (np.full((2, 2), np.nan), "not finite")]:
        with pytest.raises(ValueError, match=text):
            matrix_exponential(bad)
    assert matrix_exponential(np.zeros((0, 0))).shape == (0, 0)
    assert np.array_equal(matrix_exponential(np.zeros((3, 3))), np.eye(3))


def test_outputs_follow_the_oracle_formulas():
    for nonlinear in (False, True):
        model = CranePlantModel(L=1.3, v0=0.2, theta0=0.4, dtheta0=-0.3, nonlinear=nonlinear)
        reference = oracle.CranePlantModel(L=1.3, v0=0.2, theta0=0.4, dtheta0=-0.3, nonlinear=nonlinear)
        assert model.output_values() == reference.output_values()
        assert model.outputs() == reference.outputs() and list(model.outputs()) == list(oracle.OUTPUT_NAMES)
        assert isinstance(model.output_values(), tuple) and all(type(v) is float for v in model.output_values())


def test_copies_and_pickles_are_independent_plants():
    for nonlinear in (False, True):
        model = CranePlantModel(L=0.7, v0=0.2, theta0=0.3, nonlinear=nonlinear)
        model.advance(0.5, 0.01)
        twins = [copy.deepcopy(model), pickle.loads(pickle.dumps(model))]
        assert all(t.output_values() == model.output_values() and t.time == model.time for t in twins)
        model.advance(-0.5, 0.02)
        assert all(t.output_values() != model.output_values() for t in twins)   # not sharing the struct
        for t in twins:
            t.advance(-0.5, 0.02)
            assert t.output_values() == model.output_values() and t.time == model.time


# ------------------------------------------------------------------------------------------------ C side
def test_the_struct_layout_is_the_compilers(tmp_path):
    """_core.Plant's size and field offsets are cb_plant's as the C compiler lays it out."""
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    names = [name for name, _ in _core.Plant._fields_]
    source = tmp_path / "layout.c"
    source.write_text("#include <stddef.h>\n#include <stdio.h>\n#include \"cb_plant.h\"\nint main(void) {\n"
                      "    printf(\"%zu\\n\", sizeof(cb_plant));\n"
                      + "".join(f"    printf(\"%zu\\n\", offsetof(cb_plant, {n}));\n" for n in names)
                      + "    return 0;\n}\n")
    exe = tmp_path / "layout"
    proc = subprocess.run(["gcc", *FLAGS, f"-I{CORE}", "-o", str(exe), str(source)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    printed = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert printed == [ctypes.sizeof(_core.Plant), *(getattr(_core.Plant, n).offset for n in names)]


def build_c_test(tmp_path) -> Path:
    return build_core_test(tmp_path, "test_plant")


def test_c_unit_tests(tmp_path):
    """tests/core/test_plant.c, compiled with the core's strict flags."""
    proc = subprocess.run([str(build_c_test(tmp_path))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 2000


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_c_test(tmp_path))])

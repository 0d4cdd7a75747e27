"""The e-stop controller in the C core (cranebrake/core/cb_controller.c, through cranebrake/controller.py)
against the frozen Python controller (tests/oracle/controller.py), side by side on the same measurement
streams, closed loop with the exact linear plant: every command bit for bit, every log message with its
level, every output after every call (mode, braking, planning, stop_time, safety_limit, feasible, fallback,
running, residual_swing, the plan's name), and the same exceptions with the same texts.

Both controllers get the same planner, fallback chain and braking stage (the library's), so the comparison
is of the state machine: latch via command or via step first, fixed and variable steps, e-stop chatter, the
re-plan on a guessed cycle (kept and refused), bad inputs, rest then drive again, a step longer than the
stop, the speed limit's and the rear limit's full deceleration, synchronous and background planning. The
ODE check of the stops themselves is tests/unit/test_controller.py's (the commands here are the same).
"""
import ctypes
import math
import re
import subprocess

import numpy as np
import pytest

from cranebrake import _core
from cranebrake import controller as wrapper
from cranebrake.plant import CranePlantModel
from cranebrake.rig import Rig
from helpers import build_core_test, run_under_valgrind
from oracle import controller as oracle


def outputs(ctl):
    return (ctl.mode, ctl.braking, ctl.planning, ctl.stop_time, ctl.safety_limit, ctl.feasible, ctl.fallback,
            ctl.running, Ulp(ctl.residual_swing), ctl.origin, None if ctl.plan is None else ctl.plan.name)


class Ulp(float):
    """The residual swing, hypot(theta, theta' / w): the core's is the C library's hypot, the oracle's
    math.hypot (CPython's own compensated sum); the two differ by one ulp in about 0.1 % of random arguments, so
    this output is compared within one ulp (every command, and the at-rest clamp's hypot, bit for bit here)."""


def same(a, b):
    """Equal, bit for bit for floats (NaN equal to NaN; Ulp within one ulp)."""
    if isinstance(a, Ulp) and isinstance(b, Ulp):
        return abs(a - b) <= math.ulp(max(abs(a), abs(b)))
    if isinstance(a, float) and isinstance(b, float):
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


class Twins:
    """The oracle and the C wrapper, fed the same calls; every result and output compared after each."""

    def __init__(self, rig, family="steps", n=4, **kw):
        self.logs = ([], [])
        self.calls = 0
        self.ctl = [module.EStopController(rig, family, n, log=lambda level, msg, k=k: self.logs[k].append(
            (level, msg)), **kw) for k, module in enumerate((oracle, wrapper))]

    def _both(self, name, *args):
        results = []
        for ctl in self.ctl:
            try:
                results.append(("ok", getattr(ctl, name)(*args)))
            except Exception as exc:   # noqa: BLE001 - compared below
                results.append((type(exc).__name__, str(exc)))
        self.calls += 1
        where = f"call {self.calls}: {name}{args[:2]}"
        assert same(results[0], results[1]), f"{where}: oracle {results[0]} != core {results[1]}"
        assert self.logs[0] == self.logs[1], f"{where}: logs differ"
        assert same(outputs(self.ctl[0]), outputs(self.ctl[1])), \
            f"{where}: outputs {outputs(self.ctl[0])} != {outputs(self.ctl[1])}"
        if results[0][0] != "ok":
            raise RuntimeError(results[0])
        return results[0][1]

    def command(self, t, m):
        return self._both("command", t, m)

    def step(self, t, h, m):
        return self._both("step", t, h, m)

    def close(self):
        for ctl in self.ctl:
            ctl.close()
        assert same(outputs(self.ctl[0]), outputs(self.ctl[1]))


def loop(twins, rig, steps, *, speed, theta0=0.0, dtheta0=0.0, estop=lambda k, t: t >= 0.2 - 1e-12,
         read_first=True, a_ref=lambda k, t: 0.0, measure=None):
    """Closed loop with the exact linear plant driven by the (common) command; returns the commands."""
    plant = CranePlantModel(L=rig.length, g=rig.gravity, x0=0.0, v0=speed, theta0=theta0, dtheta0=dtheta0,
                            nonlinear=False, damping=0.0)
    commands, t = [], 0.0
    for k, h in enumerate(steps):
        o = plant.outputs()
        m = oracle.Measurement(bool(estop(k, t)), a_ref(k, t), o["v_trolley"], o["theta"], o["dtheta"])
        if measure:
            m = measure(k, t, m)
        if read_first:
            a = twins.command(t, m)
            twins.step(t, h, m)
        else:
            twins.step(t, h, m)
            a = twins.command(t + h, m)
        plant.step(a, h)
        commands.append(a)
        t += h
    return commands


def fixed(h, t_end):
    return [h] * int(round(t_end / h))


def random_steps(t_end, seed, low=5e-4, high=5e-3):
    rng = np.random.default_rng(seed)
    out = []
    while sum(out) < t_end:
        out.append(float(rng.uniform(low, high)))
    return out


CASES = [  # id, rig, family, N, kw, speed, theta0, dtheta0, steps, read_first
    ("steps4-1ms", Rig(0.5, 0.9), "steps", 4, {}, 0.27, 0.0, 0.0, fixed(1e-3, 2.5), True),
    ("steps3-10ms", Rig(2.0, 0.4), "steps", 3, {}, 0.6, 0.0, 0.0, fixed(1e-2, 7.0), True),
    ("poly4-swinging", Rig(1.0, 1.2), "poly", 4, {}, 0.5, 0.02, -0.05, fixed(4e-3, 4.0), True),
    ("time-optimal", Rig(0.8, 0.7), "time-optimal", 3, {}, 0.4, 0.0, 0.0, fixed(1e-3, 3.0), True),
    ("reverse", Rig(0.3, 1.5), "steps", 5, {}, -0.8, 0.0, 0.0, fixed(2e-3, 2.5), True),
    ("planner-first", Rig(0.5, 0.9), "steps", 4, {}, 0.27, 0.0, 0.0, fixed(1e-3, 2.5), False),
    ("random-steps", Rig(0.5, 0.9), "steps", 4, {}, 0.27, 0.0, 0.0, random_steps(2.5, 3), True),
    ("random-steps-planner-first", Rig(0.5, 0.9), "steps", 4, {}, 0.27, 0.0, 0.0, random_steps(2.5, 4), False),
    ("random-steps-cycle-time", Rig(0.5, 0.9), "steps", 4, {"cycle_time": 2e-3}, 0.27, 0.0, 0.0,
     random_steps(2.5, 5, 1e-3, 3e-3), True),
    ("fallback-poly3", Rig(1.2, 0.5), "poly", 3, {}, 0.5, 0.0, 0.0, fixed(1e-2, 6.0), True),
    ("torb-vmax", Rig(0.5, 0.9, 9.81, 0.25), "steps", 4, {}, 0.27, 0.0, 0.0, fixed(1e-3, 1.5), True),
    ("rear-limit", Rig(0.5, 0.9, 9.81, None, 0.06), "steps", 4, {}, 0.27, 0.0, 0.0, fixed(1e-2, 4.0), True),
    ("rear-limit-full-deceleration", Rig(0.5, 0.9, 9.81, None, 0.0), "steps", 4, {}, -0.05, 0.2, 0.0,
     fixed(1e-2, 4.0), True),
    ("limited-braking-rear", Rig(0.5, 0.9, 9.81, None, 0.0), "steps", 4, {}, 0.27, 0.1, 0.0, fixed(1e-2, 4.0), True),
    ("limited-braking-rear-1ms", Rig(0.5, 0.9, 9.81, None, 0.0), "steps", 4, {}, 0.05, 0.0, 0.3, fixed(1e-3, 3.0),
     True),
    ("robust", Rig(0.5, 0.9), "steps", 6, {"robust": 0.1}, 0.27, 0.0, 0.0, fixed(1e-2, 6.0), True),
    ("nothing-to-brake", Rig(0.5, 0.9), "steps", 4, {}, 0.05, -0.1, 0.3, fixed(1e-3, 3.0), True),
    ("at-rest", Rig(0.5, 0.9), "steps", 4, {}, 0.0, 0.0, 0.0, fixed(1e-2, 1.0), True),
]


@pytest.mark.parametrize("background", [False, True], ids=["sync", "background"])
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_core_controller_equals_the_oracle(case, background):
    _, rig, family, n, kw, speed, th, dth, steps, read_first = case
    twins = Twins(rig, family, n, background=background, **kw)
    try:
        loop(twins, rig, steps, speed=speed, theta0=th, dtheta0=dth, read_first=read_first)
    finally:
        twins.close()
    assert twins.logs[1], "the controller logged nothing"


@pytest.mark.parametrize("background", [False, True], ids=["sync", "background"])
def test_chatter_and_rest_then_drive_again(background):
    """E-stop chatter while braking; after rest a_ref passes only once e_stop is false; a second e-stop."""
    rig = Rig(0.5, 0.9)
    twins = Twins(rig, background=background)

    def estop(k, t):
        return (0.2 <= t < 2.2 and k % 2 == 0) or 0.2 <= t < 1.0 or t >= 3.0

    try:
        commands = loop(twins, rig, fixed(1e-2, 5.5), speed=0.27, estop=estop,
                        a_ref=lambda k, t: 0.3 if 2.3 < t < 2.8 else -0.2 if 2.8 <= t < 3.0 else 0.0)
    finally:
        twins.close()
    assert 0.3 in commands and twins.logs[1].count(("info", twins.logs[1][0][1])) == 1
    assert sum("plan complete" in msg for _, msg in twins.logs[1]) == 2


@pytest.mark.parametrize("background", [False, True], ids=["sync", "background"])
@pytest.mark.parametrize("h_estop, state, text", [
    (5e-3, (0.27, 0.0, 0.0), "re-planned"), (2e-2, (0.27, 0.0, 0.0), "re-planned"),
    (1e-2 + 1e-12, (0.27, 0.0, 0.0), "re-planned"), (2e-2, (0.02, 0.0, 0.2), "re-planned"),
    (3e-3, (0.05, -0.1, 0.3), "e-stop planned on a 0.01 s cycle")],
    ids=["shorter", "longer", "off-by-rounding", "slow-window", "refused-no-window"])
def test_replan_on_the_step_at_the_estop(background, h_estop, state, text):
    """A command latches on the previous step's size (10 ms); the step at the e-stop has another size: the
    plan is re-planned on it, kept or (no window: its first command differs) refused, then variable steps."""
    rig = Rig(0.5, 0.9)
    steps = [1e-2] * 20 + [h_estop] + [1e-2] * 300
    twins = Twins(rig, background=background)
    speed, theta0, dtheta0 = state
    try:
        loop(twins, rig, steps, speed=speed, theta0=theta0, dtheta0=dtheta0, estop=lambda k, t: k >= 20)
    finally:
        twins.close()
    assert any(text in msg for _, msg in twins.logs[1])


@pytest.mark.parametrize("background", [False, True], ids=["sync", "background"])
def test_bad_inputs(background):
    """A non-finite or out-of-range measurement: no latch by command (0 commanded), the step's latch and its
    error, a bad value at the residual measurement (skipped until a good one)."""
    rig = Rig(0.5, 0.9)
    twins = Twins(rig, background=background)
    nan = float("nan")

    def measure(k, t, m):
        if k in (20, 21):
            return m._replace(theta=2.0)            # outside ±π/2: the command does not latch
        if 60 <= k < 64:
            return m._replace(dtheta=nan)
        return m

    try:
        loop(twins, rig, fixed(1e-2, 3.0), speed=0.27, estop=lambda k, t: k >= 20, measure=measure)
    except RuntimeError as exc:   # the step's latch from theta = 2 fails the same way in both
        assert "ValueError" in str(exc) or "RuntimeError" in str(exc)
    finally:
        twins.close()
    for bad in (oracle.Measurement(True, nan, 0.1, 0.0, 0.0), oracle.Measurement(True, 0.0, 0.1, -1.6, 0.0),
                oracle.Measurement(True, 0.0, 0.1, 0.0, math.inf), oracle.Measurement(False, 0.0, 0.1, 0.0, 0.0)):
        assert wrapper.Measurement(*bad).bad_value() == bad.bad_value() or math.isnan(bad.a_ref)
    # the residual measurement skips bad inputs: after rest, a NaN step then a good one
    twins = Twins(rig, background=background)
    try:
        loop(twins, rig, fixed(1e-2, 3.0), speed=0.27,
             measure=lambda k, t, m: m._replace(theta=nan) if 250 <= k < 253 else m)
    finally:
        twins.close()
    assert twins.ctl[1].residual_swing > 0.0


def test_a_step_longer_than_the_stop_is_refused_the_same_way():
    rig = Rig(0.5, 0.9)
    for background in (False, True):
        twins = Twins(rig, background=background)
        m = oracle.Measurement(True, 0.0, 0.27, 0.0, 0.0)
        twins.step(0.0, 1e-2, oracle.Measurement(False, 0.0, 0.27, 0.0, 0.0))
        twins.command(1e-2, m)
        with pytest.raises(RuntimeError, match="ValueError.*communication step size 12.5 s is longer"):
            twins.step(1e-2, 12.5, m)
        twins.step(1e-2, 1e-2, m)    # the refused step changed nothing the next step would see
        twins.close()


def test_provider_exceptions_come_out_of_the_call(monkeypatch):
    """An exception while planning (the planner's, or the background job's) comes out of command/step."""
    rig = Rig(0.5, 0.9)

    class Boom(Exception):
        pass

    def boom(self, request, progress=None, stage=None):
        raise Boom("no plan today")

    monkeypatch.setattr(wrapper.Planner, "calculate", boom)
    for background in (False, True):
        ctl = wrapper.EStopController(rig, log=lambda *_: None, background=background)
        m = wrapper.Measurement(True, 0.0, 0.27, 0.0, 0.0)
        ctl.step(0.0, 1e-2, wrapper.Measurement(False, 0.0, 0.27, 0.0, 0.0))
        with pytest.raises(Boom, match="no plan today"):
            t = 1e-2
            while True:    # background: the window's commands first, then the call that needs the plan
                ctl.command(t, m)
                ctl.step(t, 1e-2, m)
                t += 1e-2
        ctl.close()


def test_measurement_bad_is_bad_value():
    """cb_measurement_bad (what a native FMU refuses inputs by) names what Measurement.bad_value names."""
    bad = _core.lib.cb_measurement_bad
    nan, inf, half = math.nan, math.inf, math.pi / 2
    values = [0.0, 1.0, -3.0, nan, inf, -inf, half, -half, np.nextafter(half, 0), 1.6, -1.6]
    rng = np.random.default_rng(5)
    for _ in range(400):
        m = oracle.Measurement(bool(rng.integers(2)), *(float(v) for v in rng.choice(values, 4)))
        name, value, why = ctypes.c_char_p(), ctypes.c_double(), ctypes.c_char_p()
        found = bad(ctypes.byref(_core.Measurement(*m)), ctypes.byref(name), ctypes.byref(value), ctypes.byref(why))
        expected = m.bad_value()
        assert bool(found) == (expected is not None), m
        if found:
            assert (name.value.decode(), why.value.decode()) == (expected[0], expected[2])
            assert same(value.value, float(expected[1])), m


def test_format_repr_is_pythons():
    """cb_format_repr (the refusal's step size, `{h!r}` in controller.py) prints what Python's repr does."""
    buf = ctypes.create_string_buffer(64)
    for x in (0.5, 12.5, 1e-05, 1.5e-05, 0.0001, 1e16, 1234567890123456.0, 0.1 + 0.2, -2.0, 0.0, -0.0, 1e-300,
              5e-324, 1.7976931348623157e308, math.inf, -math.inf, 123.0, 0.001 + 1e-12):
        _core.lib.cb_format_repr(x, buf, 64)
        assert buf.value.decode() == repr(x)
    rng = np.random.default_rng(7)
    for x in rng.uniform(-10, 10, 300) * 10.0 ** rng.integers(-8, 8, 300):
        _core.lib.cb_format_repr(float(x), buf, 64)
        assert buf.value.decode() == repr(float(x))


def test_c_unit_tests(tmp_path):
    """tests/core/test_controller.c (a fixed plan from a trivial provider), with the core's strict flags."""
    proc = subprocess.run([str(build_core_test(tmp_path, "test_controller"))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.fullmatch(r"(\d+) checks; 0 failures\n", proc.stdout), proc.stdout
    assert int(proc.stdout.split()[0]) >= 700


def test_c_unit_tests_under_valgrind(tmp_path):
    run_under_valgrind([str(build_core_test(tmp_path, "test_controller"))])


@pytest.mark.parametrize("background", [False, True], ids=["sync", "background"])
@pytest.mark.parametrize("case", [c for c in CASES if c[0] in ("steps4-1ms", "poly4-swinging",
                                                               "rear-limit", "random-steps", "limited-braking-rear",
                                                               "limited-braking-rear-1ms")], ids=lambda c: c[0])
def test_the_core_moves_into_a_larger_block_when_a_plan_does_not_fit(monkeypatch, case, background):
    """Room for 2 segments and 6 doubles of braking work at first: every plan and limited braking stage makes
    the wrapper move the core into a larger block (cb_controller_move) and repeat the call; the run is still
    the oracle's, call by call, and each plan is made once."""
    monkeypatch.setattr(wrapper, "SEGMENTS", 2)
    monkeypatch.setattr(wrapper, "COEFFICIENTS", 2)
    monkeypatch.setattr(wrapper, "BRAKING_WORK", 6)
    moves = []
    real_move = _core.lib.cb_controller_move
    monkeypatch.setattr(_core.lib, "cb_controller_move", lambda *a: moves.append(1) or real_move(*a))
    _, rig, family, n, kw, speed, th, dth, steps, read_first = case
    twins = Twins(rig, family, n, background=background, **kw)
    try:
        loop(twins, rig, steps, speed=speed, theta0=th, dtheta0=dth, read_first=read_first)
    finally:
        twins.close()
    assert moves and twins.ctl[1]._capacity.max_segments >= len(twins.ctl[1].plan.response.coefficients)


@pytest.mark.parametrize("seed", range(16))
def test_random_streams(seed):
    """Random rigs, e-stop states, families, step patterns (fixed, variable, a guessed cycle at the e-stop), call
    orders, e-stop chatter and releases, synchronous or background: the core is the oracle's, call by call."""
    rng = np.random.default_rng(1000 + seed)
    v_max = float(rng.uniform(0.3, 1.0)) if rng.random() < 0.2 else None
    rear = float(rng.uniform(0.0, 0.3)) if rng.random() < 0.2 else None
    rig = Rig(float(rng.uniform(0.3, 2.0)), float(rng.uniform(0.4, 1.5)), 9.81, v_max, rear)
    family = str(rng.choice(["steps", "poly", "time-optimal"]))
    n = int(rng.integers(3, 7))
    speed = float(rng.choice([-1, 1]) * rng.uniform(0.0, 0.6))
    theta0, dtheta0 = float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.2, 0.2))
    h = float(rng.choice([1e-3, 2e-3, 5e-3, 1e-2]))
    kind = rng.integers(3)
    t_end = 2.0 * rig.period + 1.0
    if kind == 0:
        steps = fixed(h, t_end)
    elif kind == 1:
        steps = random_steps(t_end, seed, h / 2, 2 * h)
    else:   # a guessed cycle: another step size at the e-stop (k = 30), the grid after it
        steps = [h] * 30 + [float(rng.choice([h / 2, 2 * h, 3 * h]))] + fixed(h, t_end)
    chatter, release = rng.random() < 0.3, rng.random() < 0.3
    release_at = float(rng.uniform(1.0, t_end))

    def estop(k, t):
        on = k >= 30 and (not chatter or k % 3 != 1)
        return on and not (release and release_at <= t < release_at + 0.2)

    background = bool(rng.random() < 0.5)
    twins = Twins(rig, family, n, background=background, **({"cycle_time": h} if rng.random() < 0.2 else {}))
    try:
        loop(twins, rig, steps, speed=speed, theta0=theta0, dtheta0=dtheta0, estop=estop,
             read_first=bool(rng.random() < 0.7), a_ref=lambda k, t: 0.2 * math.sin(t))
    except RuntimeError as exc:   # an exception both raised alike (e.g. a step longer than the stop)
        assert "ValueError" in str(exc), exc
    finally:
        twins.close()

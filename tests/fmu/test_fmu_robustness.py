"""Robustness of the two FMUs through FMPy's low-level API: bad parameters, bad inputs, bad step sizes,
odd e-stop timing — every case gets a clear status, a log message naming the variable and the value,
no NaN/inf on any output, and leaves another instance in the same process unaffected.

The matrix runs in a subprocess (this file run as a script, `--worker`), one closed loop per case, with
a healthy reference pair (planner + plant) stepped interleaved with the case's instances in the same
process. The pytest process only reads the JSON results, so even a crash of the host (after an
fmi2Fatal, the old wrapper dropped the Python instance and the next fmi2DoStep segfaulted) would fail that case
instead of the session. The master is the one of the FMU contract: per communication point t, get the
plant outputs → set the planner inputs → get a_cmd → set a_trolley → doStep planner, doStep plant.
FMPy's FMU2Slave raises FMICallException on a status above fmi2Warning; the master catches it and reads
`.status`. After a refused value or step the master repairs the cause (valid inputs, the nominal step
size) and retries the same step — a refused call must leave the instance unchanged, so the repaired run
must reproduce the nominal one exactly.

Status mapping (the contract of docs/importing.md, fmu_src/runtime + fmi2_runtime.py):

| case | call -> status | why |
|---|---|---|
| invalid parameter (NaN, +-inf, 0/negative where > 0 is required, outside the declared [min, max]: shaper not in {1, 2, 3}, n_inputs not in 3..12, cycle_time not in [0, 1], plant \\|theta0\\| > pi/2) | fmi2SetReal/Integer -> Error + log naming the parameter and the value; the value is not taken (the start value stays); exitInitializationMode, doStep, getters -> OK | FMI 2.0: an illegal value is fmi2Error |
| NaN/+-inf planner input (a_ref, v_trolley, theta, dtheta) before, at and during braking | fmi2SetReal -> Error + log; value not taken; the master's next valid set and step reproduce the nominal run | checked when set |
| theta outside +-pi/2 (no declared range) | set OK; doStep -> Error + log; state unchanged; retry reproduces the nominal run | the step cannot be computed from that measurement |
| NaN/+-inf plant input a_trolley (any phase) | fmi2SetReal -> Error + log; value not taken | same |
| communication step 0, < 0, NaN, inf (any phase) | doStep -> Error (both FMUs) + log; state unchanged | not a step |
| huge step (100 s, longer than the whole stop) at the e-stop or while braking | planner doStep -> Error + log; state unchanged | the command is held over the step: no part of the plan could be realised |
| huge step before any e-stop | doStep -> OK | nothing to control; the plant is exact for any step |
| variable steps, e-stop chattering every step, e-stop at t = 0, at the last step, while standing, while reversing, payload swinging at standstill | every call -> OK | regular operation |
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NAN, INF = float("nan"), float("inf")
H = 0.02            # nominal communication step (s)
T_ESTOP = 0.2       # e-stop time of the nominal scenario (s)
N_STEPS = 100       # nominal run: 2 s (the stop takes 1.6 s)
BEFORE, AT, DURING = 5, int(round(T_ESTOP / H)), int(round(T_ESTOP / H)) + 15  # step indices of the phases
PLANT_OUT = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")
PLANNER_OUT = ("a_cmd", "stop_time", "safety_limit", "residual_swing")
PLANNER_BOOL = ("braking", "plan_feasible")
OK, DISCARD, ERROR, FATAL = 0, 2, 3, 4


# =========================================================================================== the matrix
def _cases() -> list[dict]:
    cases = []

    def add(id, **kw):
        cases.append(dict(id=id, **kw))

    # -- parameters ------------------------------------------------------------------------------
    positive = [NAN, INF, -INF, 0.0, -1.0]
    for name in ("L", "g", "a_max"):
        for v in positive:
            add(f"planner-param-{name}={v!r}", kind="param", fmu="planner", name=name, value=v)
    for v in [NAN, INF, -INF, -0.5]:
        add(f"planner-param-v_max={v!r}", kind="param", fmu="planner", name="v_max", value=v)
    for v in [NAN, INF, -INF, -0.001, 2.0]:
        add(f"planner-param-cycle_time={v!r}", kind="param", fmu="planner", name="cycle_time", value=v)
    for v in [NAN, INF, -INF]:
        add(f"planner-param-e_stop_time={v!r}", kind="param", fmu="planner", name="e_stop_time", value=v)
    for v in [NAN, INF, -INF, 2000.0]:
        add(f"planner-param-rear_limit={v!r}", kind="param", fmu="planner", name="rear_limit", value=v)
    for name, v in [("shaper", 0), ("shaper", 4), ("n_inputs", 2), ("n_inputs", 13), ("n_inputs", -4)]:
        add(f"planner-param-{name}={v!r}", kind="param", fmu="planner", name=name, value=v)
    for name in ("L", "g"):
        for v in positive:
            add(f"plant-param-{name}={v!r}", kind="param", fmu="plant", name=name, value=v)
    for v in [NAN, INF, -0.1]:
        add(f"plant-param-damping={v!r}", kind="param", fmu="plant", name="damping", value=v)
    for name in ("x0", "v0", "dtheta0"):
        for v in [NAN, -INF]:
            add(f"plant-param-{name}={v!r}", kind="param", fmu="plant", name=name, value=v)
    for v in [NAN, INF, 2.0]:
        add(f"plant-param-theta0={v!r}", kind="param", fmu="plant", name="theta0", value=v)

    # -- inputs at every phase -------------------------------------------------------------------
    for phase, k in (("before", BEFORE), ("at", AT), ("during", DURING)):
        for name in ("a_ref", "v_trolley", "theta", "dtheta"):
            for v in (NAN, INF, -INF):
                add(f"planner-input-{name}={v!r}-{phase}", kind="planner_input", step=k, name=name, value=v,
                    phase=phase)
        for v in (NAN, INF, -INF):
            add(f"plant-input-a_trolley={v!r}-{phase}", kind="plant_input", step=k, name="a_trolley", value=v,
                phase=phase)
    add("planner-input-theta=2.0-at", kind="planner_input", step=AT, name="theta", value=2.0, phase="at")

    # -- communication step sizes ----------------------------------------------------------------
    for phase, k in (("before", BEFORE), ("during", DURING)):
        for v in (0.0, -H, NAN, INF):
            add(f"step={v!r}-{phase}", kind="step", step=k, value=v, phase=phase)
    add("step=huge-at-estop", kind="planner_step", step=AT, value=100.0, phase="at")
    add("step=huge-during", kind="planner_step", step=DURING, value=100.0, phase="during")
    add("step=huge-before", kind="accepted_step", step=BEFORE, value=100.0, phase="before")

    # -- regular operation at the edges ------------------------------------------------------------
    add("nominal", kind="scenario")
    add("variable-steps", kind="scenario", steps="variable")
    add("estop-chatter", kind="scenario", estop="chatter")
    add("estop-t0", kind="scenario", estop="t0", a_ref=0.5)
    add("estop-last-step", kind="scenario", estop="last")
    add("estop-standing", kind="scenario", plant=dict(v0=0.0))
    add("estop-standing-swinging", kind="scenario", plant=dict(v0=0.0, theta0=0.03, dtheta0=-0.05))
    add("estop-reversing", kind="scenario", plant=dict(v0=-0.27))
    return cases


CASES = _cases()


# =============================================================================== the worker (subprocess)
class Sinks:
    """FMPy's logger proxy forwards to ONE process-global Python callback (the latest addLoggerProxy), so
    the one dispatcher of cranebrake_fmi.hosting routes messages by componentEnvironment to the instance
    that logged them, as (status, category, message)."""

    def callbacks(self, sink: list):
        from cranebrake_fmi.hosting import log_callbacks

        return log_callbacks(sink, with_instance=False)[0]


class Instance:
    """One FMU instance on fmpy.fmi2.FMU2Slave; every call returns its status (FMICallException caught)."""

    def __init__(self, sinks: Sinks, unzipdir: str, md, name: str):
        from fmpy.fmi2 import FMU2Slave

        self.vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.messages: list = []
        self.dead = False
        self._cb = sinks.callbacks(self.messages)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=True)

    def call(self, fname, *args):
        from fmpy.fmi1 import FMICallException

        if self.dead:  # after fmi2Fatal no call is allowed
            return FATAL, None
        try:
            return OK, getattr(self.fmu, fname)(*args)
        except FMICallException as exc:
            self.dead = exc.status == FATAL
            return exc.status, None

    def set(self, **values) -> int:
        worst = OK
        for name, value in values.items():
            vr, kind = self.vr[name]
            worst = max(worst, self.call("set" + kind, [vr], [value])[0])
        return worst

    def get(self, names) -> tuple[int, list]:
        worst, out = OK, []
        for name in names:
            vr, kind = self.vr[name]
            status, value = self.call("get" + kind, [vr])
            worst = max(worst, status)
            out.append((bool(value[0]) if kind == "Boolean" else value[0]) if status == OK else None)
        return worst, out

    def init(self, **params) -> int:
        s = max(self.call("setupExperiment", None, 0.0)[0], self.call("enterInitializationMode")[0])
        s = max(s, self.set(**params))
        return max(s, self.call("exitInitializationMode")[0])

    def step(self, t, h) -> int:
        return self.call("doStep", t, h)[0]

    def close(self) -> int:
        if self.dead:
            return FATAL
        return max(self.call("terminate")[0], self.call("freeInstance")[0])


class Loop:
    """Planner + plant with the contract's master; `advance` does one communication step."""

    def __init__(self, world, name, planner=None, plant=None, estop=lambda k, t: t >= T_ESTOP - 1e-9, a_ref=0.0):
        self.pn = world.instance("planner", name + ".planner")
        self.pl = world.instance("plant", name + ".plant")
        self.init_status = (self.pn.init(**(planner or {})), self.pl.init(**(plant or {})))
        self.estop, self.a_ref = estop, a_ref
        self.t, self.k = 0.0, 0
        self.trace: list = []       # (t, a_cmd) per accepted step
        self.nonfinite: list = []   # any output that was NaN/inf (or unreadable), with where
        self.get_status = OK

    def read(self, where=""):
        s1, plant = self.pl.get(PLANT_OUT)
        s2, planner = self.pn.get(PLANNER_OUT)
        s3, flags = self.pn.get(PLANNER_BOOL)
        self.get_status = max(self.get_status, s1, s2, s3)
        for name, v in zip(PLANT_OUT + PLANNER_OUT, plant + planner):
            if v is None or not math.isfinite(v):
                self.nonfinite.append((where or f"t={self.t:.4f}", name, repr(v)))
        return dict(zip(PLANT_OUT, plant)), dict(zip(PLANNER_OUT + PLANNER_BOOL, planner + flags))

    def set_inputs(self, overrides=None) -> int:
        """Plant outputs -> planner inputs (with overrides); the worst status of the sets."""
        _, plant = self.pl.get(PLANT_OUT)
        inputs = dict(e_stop=bool(self.estop(self.k, self.t)), a_ref=self.a_ref, v_trolley=plant[1],
                      theta=plant[2], dtheta=plant[3])
        inputs.update(overrides or {})
        return self.pn.set(**inputs)

    def command(self, overrides=None) -> float | None:
        """Plant outputs -> planner inputs (with overrides) -> a_cmd."""
        self.set_inputs(overrides)
        status, (a,) = self.pn.get(["a_cmd"])
        self.get_status = max(self.get_status, status)
        if a is None or not math.isfinite(a):
            self.nonfinite.append((f"t={self.t:.4f}", "a_cmd", repr(a)))
        return a

    def advance(self, h=H) -> tuple[int, int]:
        a = self.command()
        self.pl.set(a_trolley=a)
        s1 = self.pn.step(self.t, h)
        s2 = self.pl.step(self.t, h) if s1 == OK else None
        if s1 == OK and s2 == OK:
            self.trace.append((self.t, a))
            self.t += h
            self.k += 1
            self.read()
        return s1, s2

    def close(self):
        return self.pn.close(), self.pl.close()


class World:
    def __init__(self, fmu_dir: Path, tmp: Path):
        from fmpy import extract, read_model_description

        self.sinks = Sinks()
        self.fmus = {}
        for key, model in (("planner", "CraneBrakePlanner"), ("plant", "CranePlant")):
            fmu = str(fmu_dir / f"{model}.fmu")
            self.fmus[key] = (extract(fmu, unzipdir=str(tmp / model)), read_model_description(fmu))
        self.count = 0

    def instance(self, key, name):
        self.count += 1
        unzipdir, md = self.fmus[key]
        return Instance(self.sinks, unzipdir, md, f"{name}#{self.count}")


REFERENCE = dict(planner=dict(L=0.8, a_max=0.6, n_inputs=3, shaper=1), plant=dict(L=0.8, v0=0.3))
REF_H, REF_STEPS = 0.05, 60


def reference_run(world, stepper=None) -> dict:
    """The healthy reference pair; `stepper()` is called between its steps (the case under test)."""
    ref = Loop(world, "reference", REFERENCE["planner"], REFERENCE["plant"], estop=lambda k, t: k >= 4)
    statuses = []
    for _ in range(REF_STEPS):
        statuses.append(ref.advance(REF_H))
        if stepper is not None:
            stepper()
    plant, planner = ref.read()
    close = ref.close()
    return dict(trace=ref.trace, plant=plant, planner=planner, statuses=sorted(set(map(str, statuses))),
                nonfinite=ref.nonfinite, close=close)


def new_messages(inst, since):
    return [m for m in inst.messages[since:] if m[0] != OK]


def run_case(world, case: dict) -> dict:
    """One case of the matrix, with the reference pair stepped in between in the same process."""
    kind = case["kind"]
    out = dict(id=case["id"])
    if kind == "param":
        bad = world.instance(case["fmu"], "bad")
        statuses = [bad.call("setupExperiment", None, 0.0)[0], bad.call("enterInitializationMode")[0]]
        start = bad.get([case["name"]])[1][0]
        out["set_status"] = bad.set(**{case["name"]: case["value"]})
        out["after_set"], out["start"] = bad.get([case["name"]])[1][0], start
        out["init_status"] = max(statuses + [bad.call("exitInitializationMode")[0]])
        init_messages = new_messages(bad, 0)
        steps = []

        def stepper():
            if len(steps) < 3:
                before = len(bad.messages)
                steps.append((bad.step(len(steps) * H, H), new_messages(bad, before)))
        out["reference"] = reference_run(world, stepper)
        names = PLANT_OUT if case["fmu"] == "plant" else PLANNER_OUT
        out["get_status"], values = bad.get(names)
        out["outputs"] = dict(zip(names, values))
        out["init_messages"], out["steps"] = init_messages, steps
        out["close"] = bad.close()
        return out

    # closed-loop cases
    estop = {"chatter": lambda k, t: t >= T_ESTOP - 1e-9 and k % 2 == 0, "t0": lambda k, t: True,
             "last": lambda k, t: k == N_STEPS - 1}.get(case.get("estop"), lambda k, t: t >= T_ESTOP - 1e-9)
    loop = Loop(world, "case", planner=case.get("planner"), plant=case.get("plant"), estop=estop,
                a_ref=case.get("a_ref", 0.0))
    out["init_status"] = loop.init_status
    if case.get("steps") == "variable":
        import random
        rnd = random.Random(7)
        sizes = [rnd.uniform(0.005, 0.03) for _ in range(200)]
    else:
        sizes = [H] * N_STEPS
    fault = dict(step=None)
    first_a = []

    def do_fault():
        """The faulty attempt at step `case['step']`, then the master's repair; returns when done."""
        t = loop.t
        m0, n0 = len(loop.pn.messages), len(loop.pl.messages)
        rec = dict(t=t)
        if kind == "planner_input":
            _, (before,) = loop.pn.get([case["name"]])
            rec["set"] = loop.set_inputs({case["name"]: case["value"]})
            _, (rec["after_set"],) = loop.pn.get([case["name"]])
            rec["before_set"] = before
            rec["a_cmd"], rec["planner"] = None, None
            if rec["set"] == OK:            # a value the set cannot refuse (theta = 2): the step refuses it
                rec["a_cmd"] = loop.command({case["name"]: case["value"]})
                loop.pl.set(a_trolley=rec["a_cmd"])
                rec["planner"] = loop.pn.step(t, H)
            rec["plant"] = None
        elif kind == "plant_input":
            _, (before,) = loop.pl.get([case["name"]])
            rec["set"] = loop.pl.set(a_trolley=case["value"])
            _, (rec["after_set"],) = loop.pl.get([case["name"]])
            rec["before_set"] = before
            rec["outputs_after"] = loop.read("after the refused plant input")[0]
            rec["retry"] = loop.advance(H)  # repair: the master sets a valid command and steps
        elif kind in ("step", "planner_step", "accepted_step"):
            a = loop.command()
            loop.pl.set(a_trolley=a)
            rec["planner"] = loop.pn.step(t, case["value"])
            rec["plant"] = loop.pl.step(t, case["value"]) if kind in ("step", "accepted_step") else None
            if kind == "accepted_step" and rec["planner"] == OK and rec["plant"] == OK:
                loop.trace.append((t, a))
                loop.t += case["value"]
                loop.k += 1
        rec["planner_messages"] = new_messages(loop.pn, m0)
        rec["plant_messages"] = new_messages(loop.pl, n0)
        if kind != "plant_input":
            rec["outputs_after"] = loop.read("after the faulty attempt")
        if kind in ("planner_input", "step", "planner_step"):
            rec["retry"] = loop.advance(H)  # repair: valid inputs and the nominal step size, same step
        fault["step"] = rec

    def stepper():
        if loop.k >= len(sizes):
            return
        if kind != "scenario" and loop.k == case["step"] and fault["step"] is None:
            do_fault()
            return
        if not first_a:
            first_a.append(loop.command())
        status = loop.advance(sizes[loop.k])
        if status != (OK, OK):
            out.setdefault("unexpected_status", []).append((loop.t, status))
            loop.k = len(sizes)  # stop the case loop

    out["reference"] = reference_run(world, lambda: [stepper() for _ in range(2)])
    while loop.k < len(sizes):
        stepper()
    plant, planner = loop.read("end")
    out.update(plant=plant, planner=planner, fault=fault["step"], trace=loop.trace, nonfinite=loop.nonfinite,
               get_status=loop.get_status, first_a_cmd=first_a[0] if first_a else None,
               planner_log=[m for m in loop.pn.messages if m[0] != OK], plant_log=[m for m in loop.pl.messages
                                                                                if m[0] != OK])
    out["close"] = loop.close()
    return out


def worker(fmu_dir: str, tmp: str, ids: list[str], out_path: str) -> None:
    world = World(Path(fmu_dir), Path(tmp))
    with open(out_path, "a") as out:
        out.write(json.dumps(dict(id="__baseline__", reference=reference_run(world))) + "\n")
        out.flush()
        by_id = {c["id"]: c for c in CASES}
        for case_id in ids:
            try:
                result = run_case(world, by_id[case_id])
            except Exception:  # a broken case (e.g. an instance lost to fmi2Fatal) must not stop the matrix
                import traceback
                result = dict(id=case_id, error=traceback.format_exc())
            out.write(json.dumps(result) + "\n")
            out.flush()


# ============================================================================== pytest side: fixtures
@pytest.fixture(scope="module")
def fmu_dir(fmu_build) -> Path:
    return fmu_build


@pytest.fixture(scope="module")
def results(fmu_dir, tmp_path_factory) -> dict:
    """Run the whole matrix in worker subprocesses; a worker that dies marks its current case crashed and a
    new worker continues with the rest."""
    tmp = tmp_path_factory.mktemp("robust_run")
    out_path = tmp / "results.jsonl"
    pending = [c["id"] for c in CASES]
    done: dict = {}
    crashes = {}
    attempt = 0
    while pending:
        attempt += 1
        proc = subprocess.run([sys.executable, __file__, "--worker", str(fmu_dir), str(tmp / f"x{attempt}"),
                               str(out_path), *pending], cwd=tmp, capture_output=True, text=True, timeout=1800,
                              env=dict(os.environ, PYTHONPATH=""))
        for line in out_path.read_text().splitlines():
            record = json.loads(line)
            done[record["id"]] = record
        pending = [i for i in pending if i not in done]
        if proc.returncode != 0 and pending:
            crashes[pending[0]] = f"worker exit {proc.returncode}: {proc.stderr[-2000:]}"
            done[pending[0]] = dict(id=pending[0], crashed=crashes[pending[0]])
            pending = pending[1:]
        elif proc.returncode != 0:
            crashes["__end__"] = proc.stderr[-2000:]
    done["__crashes__"] = crashes
    return done


@pytest.fixture(scope="module")
def nominal(results):
    return results["nominal"]


def _messages(records) -> str:
    return " | ".join(m for _, _, m in records)


def _assert_common(r: dict, baseline: dict):
    """No crash, no NaN/inf output, every get OK, the other instance (reference pair) unaffected."""
    assert "crashed" not in r, r.get("crashed")
    assert "error" not in r, r.get("error")
    ref = r["reference"]
    assert ref["nonfinite"] == [] and ref["statuses"] == [str((OK, OK))], ref
    assert ref["trace"] == baseline["trace"], "reference pair's commands changed"
    assert ref["plant"] == baseline["plant"] and ref["planner"] == baseline["planner"]
    assert ref["close"] == [OK, OK]
    assert r.get("nonfinite", []) == [], r["nonfinite"]
    assert r["get_status"] == OK
    assert r["close"] in (OK, [OK, OK]), r["close"]


def _named(message: str, name: str, value) -> bool:
    """The message shows `name = value` (value as given or as a float: 2 or 2.0)."""
    return f"{name} = {value!r}" in message or f"{name} = {float(value)!r}" in message


# ======================================================================================== the tests
def test_matrix_size_and_no_crash(results):
    assert len(CASES) >= 30
    assert results["__crashes__"] == {}, results["__crashes__"]
    baseline = results["__baseline__"]["reference"]
    assert baseline["planner"]["braking"] is False and abs(baseline["plant"]["v_trolley"]) < 1e-9


PARAM_CASES = [c for c in CASES if c["kind"] == "param"]


@pytest.mark.parametrize("case", PARAM_CASES, ids=[c["id"] for c in PARAM_CASES])
def test_invalid_parameter(results, case):
    """The set is refused (fmi2Error) with a log naming the parameter and the value; the value is not
    taken, so initialization and the steps run on the start value."""
    r = results[case["id"]]
    _assert_common(r, results["__baseline__"]["reference"])
    assert r["set_status"] == ERROR
    assert r["after_set"] == r["start"] and r["init_status"] == OK
    errors = [m for s, _, m in r["init_messages"] if s == ERROR]
    assert errors and _named(errors[0], case["name"], case["value"]), r["init_messages"]
    assert "value not taken" in errors[0]
    assert [status for status, _ in r["steps"]] == [OK, OK, OK]
    assert all(math.isfinite(v) for v in r["outputs"].values()), r["outputs"]


INPUT_CASES = [c for c in CASES if c["kind"] in ("planner_input", "plant_input")]


@pytest.mark.parametrize("case", INPUT_CASES, ids=[c["id"] for c in INPUT_CASES])
def test_invalid_input(results, nominal, case):
    """A NaN/inf input is refused when set (fmi2Error, value not taken, log naming input and value); an
    input without a declared range that the planner cannot use (theta = 2 rad) is refused by its doStep
    (fmi2Error, state unchanged). Either way the master's retry with valid inputs reproduces the nominal
    run exactly."""
    r = results[case["id"]]
    _assert_common(r, results["__baseline__"]["reference"])
    f = r["fault"]
    assert f is not None, "fault step never reached"
    messages = f["planner_messages"] if case["kind"] == "planner_input" else f["plant_messages"]
    assert any(_named(m, case["name"], case["value"]) for _, _, m in messages), messages
    if math.isfinite(case["value"]):         # theta = 2.0: accepted by the set, refused by the step
        assert f["set"] == OK and f["planner"] == ERROR and math.isfinite(f["a_cmd"])
        if case["phase"] == "at":
            assert f["a_cmd"] == 0.0  # e-stop requested, not latched: never a_ref
    else:
        assert f["set"] == ERROR and f["after_set"] == f["before_set"]
        assert all(s == ERROR for s, _, _ in messages)
    assert f["retry"] in (OK, [OK, OK])
    assert r["trace"] == nominal["trace"]
    assert r["plant"] == nominal["plant"] and r["planner"] == nominal["planner"]


STEP_CASES = [c for c in CASES if c["kind"] in ("step", "planner_step", "accepted_step")]


@pytest.mark.parametrize("case", STEP_CASES, ids=[c["id"] for c in STEP_CASES])
def test_communication_step(results, nominal, case):
    r = results[case["id"]]
    _assert_common(r, results["__baseline__"]["reference"])
    f = r["fault"]
    if case["kind"] == "accepted_step":  # a huge step before the e-stop: accepted, then a normal stop
        assert (f["planner"], f["plant"]) == (OK, OK)
        assert r["planner"]["braking"] is False and abs(r["plant"]["v_trolley"]) < 1e-9
        assert r["planner"]["residual_swing"] < 1e-9
        return
    assert f["planner"] == ERROR
    words = ("step size", repr(case["value"]))
    assert any(all(w in m for w in words) for _, _, m in f["planner_messages"]), f["planner_messages"]
    if case["kind"] == "step":
        assert f["plant"] == ERROR
        assert any(all(w in m for w in words) for _, _, m in f["plant_messages"]), f["plant_messages"]
    assert f["retry"] == [OK, OK]
    assert r["trace"] == nominal["trace"]
    assert r["plant"] == nominal["plant"] and r["planner"] == nominal["planner"]


def _swing(plant, L=0.5, g=9.81):
    return math.hypot(plant["theta"], plant["dtheta"] / math.sqrt(g / L))


def _no_errors(r):
    assert r["init_status"] == [OK, OK]
    assert "unexpected_status" not in r, r["unexpected_status"]
    assert [m for m in r["planner_log"] if m[0] >= 3] == [] and r["plant_log"] == []


def test_nominal_stop(results, nominal):
    _assert_common(nominal, results["__baseline__"]["reference"])
    _no_errors(nominal)
    p, q = nominal["plant"], nominal["planner"]
    assert q["braking"] is False and q["plan_feasible"] is True
    assert abs(p["v_trolley"]) < 1e-9 and _swing(p) < 1e-9
    assert q["residual_swing"] == pytest.approx(_swing(p), abs=1e-12)  # measured at the end of the plan
    x_estop = T_ESTOP * 0.27
    assert max(p["x_trolley"], p["x_payload"]) <= x_estop + q["safety_limit"] + 1e-9


def test_variable_steps(results):
    r = results["variable-steps"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    p, q = r["plant"], r["planner"]
    assert q["braking"] is False
    assert q["residual_swing"] == pytest.approx(_swing(p), abs=1e-12) and q["residual_swing"] < 0.02
    assert abs(p["v_trolley"]) < 0.05


def test_estop_chattering_every_step(results, nominal):
    r = results["estop-chatter"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    assert r["trace"] == nominal["trace"] and r["plant"] == nominal["plant"]


def test_estop_at_t0_never_passes_a_ref(results):
    r = results["estop-t0"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    assert r["first_a_cmd"] == 0.0  # a_ref = 0.5, but the e-stop is requested from the first point
    assert all(abs(a) <= 0.9 for _, a in r["trace"])
    assert r["planner"]["braking"] is False and abs(r["plant"]["v_trolley"]) < 1e-9 and _swing(r["plant"]) < 1e-9


def test_estop_at_last_step(results):
    r = results["estop-last-step"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    # (stop_time is not checked: the shaping stage may still be planned in the background, and
    # stop_time is 0 until the plan is ready)
    assert r["planner"]["braking"] is True
    assert r["trace"][-1][1] == -0.9  # the braking stage starts at once


def test_estop_while_standing(results):
    r = results["estop-standing"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    assert all(a == 0.0 for _, a in r["trace"])
    assert r["planner"]["braking"] is False and r["planner"]["stop_time"] == 0.0
    assert r["plant"]["x_trolley"] == 0.0


def test_estop_while_standing_with_swing(results):
    r = results["estop-standing-swinging"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    assert r["planner"]["braking"] is False and _swing(r["plant"]) < 1e-9 and abs(r["plant"]["v_trolley"]) < 1e-9


def test_estop_while_reversing(results, nominal):
    r = results["estop-reversing"]
    _assert_common(r, results["__baseline__"]["reference"])
    _no_errors(r)
    assert r["planner"]["safety_limit"] == -nominal["planner"]["safety_limit"]
    for name in PLANT_OUT:
        assert r["plant"][name] == pytest.approx(-nominal["plant"][name], abs=1e-12), name
    assert [a for _, a in r["trace"]] == pytest.approx([-a for _, a in nominal["trace"]], abs=1e-12)


# ============================================================ the library's ValueError messages name the value
@pytest.mark.parametrize("make,value", [
    (lambda v: __import__("cranebrake").Rig(v, 0.9), NAN),
    (lambda v: __import__("cranebrake").Rig(0.5, v), -0.25),
    (lambda v: __import__("cranebrake").Rig(0.5, 0.9, v), 0.0),
    (lambda v: __import__("cranebrake").Rig(0.5, 0.9, v_max=v), -INF),
    (lambda v: __import__("cranebrake").EStopState(v), INF),
    (lambda v: __import__("cranebrake").EStopState(0.27, v), 2.0),
    (lambda v: __import__("cranebrake").EStopState(0.27, 0.0, v), NAN),
    (lambda v: _plan(inputs=v), 2),
    (lambda v: _plan(inputs=v), 4.5),
    (lambda v: _plan(family=v), "ramp"),
    (lambda v: _plan(cycle_time=v), -0.001),
    (lambda v: _plan(shaping_time=v), INF),
    (lambda v: _plan(max_shaping_time=v), 0.0),
    (lambda v: _plant_model(L=v), -1.0),
    (lambda v: _plant_model(damping=v), NAN),
    (lambda v: _plant_model().step(v, 0.01), INF),
    (lambda v: _plant_model().step(0.0, v), -0.01),
], ids=["Rig.length", "Rig.a_max", "Rig.gravity", "Rig.v_max", "speed", "angle", "rate", "inputs-2",
        "inputs-4.5", "family", "cycle_time", "shaping_time", "max_shaping_time", "plant-L", "plant-damping",
        "plant-a_trolley", "plant-h"])
def test_library_value_errors_name_the_value(make, value):
    with pytest.raises(ValueError) as exc:
        make(value)
    assert repr(value) in str(exc.value) or repr(float(value) if not isinstance(value, str) else value) \
        in str(exc.value), str(exc.value)


def _plan(family="steps", inputs=4, **kw):
    from cranebrake import EStopState, Rig, plan_stop

    return plan_stop(Rig(0.5, 0.9), EStopState(0.27), family, inputs, **kw)


def _plant_model(**kw):
    from cranebrake.plant import CranePlantModel

    return CranePlantModel(**kw)


def test_controller_rejects_a_step_longer_than_the_stop():
    """The controller behind the planner FMU (no FMI): a huge step while braking is refused, state unchanged."""
    from cranebrake.controller import EStopController, Measurement
    from cranebrake.rig import Rig

    ctl = EStopController(Rig(0.5, 0.9), log=lambda *a: None)
    m = Measurement(True, 0.0, 0.27, 0.0, 0.0)
    ctl.step(0.0, H, Measurement(False, 0.0, 0.27, 0.0, 0.0))
    assert ctl.command(H, m) == -0.9 and ctl.braking
    before = (ctl.mode, ctl.origin, ctl.plan)
    with pytest.raises(ValueError, match="100.0"):
        ctl.step(H, 100.0, m)
    assert (ctl.mode, ctl.origin, ctl.plan) == before
    ctl.step(H, H, m)  # still usable


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "--worker":
    worker(sys.argv[2], sys.argv[3], sys.argv[5:], sys.argv[4])

"""The status-code contract of the FMI 3.0 FMUs (build/fmi3/), row by row, as tests/fmu/test_status.py
checks it for FMI 2.0: through FMPy's low-level FMI 3 API (fmpy.fmi3.FMU3Slave) and raw calls into the
binaries, every instance created with loggingOn = false (errors must reach the logger anyway). The rows
are `cranebrake_fmi/fmi_status.status_codes(3)`: each of them is one this file checks (ROWS).

The calls run in a worker subprocess (this file as a script) that writes one JSON record.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("fmpy")

from test_status import _check, _error  # noqa: E402 - one {status, messages, levels} record, one check

ROOT = Path(__file__).resolve().parents[2]
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
NAN, INF = float("nan"), float("inf")


# ================================================================================ the worker (subprocess)
class Fmu3:
    """One instance through fmpy.fmi3.FMU3Slave; `call` returns (status, value) (FMICallException
    caught), `raw` calls a function of the binary directly; `messages`: (status, category, message)."""

    def __init__(self, unzipdir, md, name):
        from fmpy.fmi3 import FMU3Slave

        self.md, self.messages = md, []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=False, logMessage=self._log)

    def _log(self, env, status, category, message):
        self.messages.append((int(status), (category or b"").decode(errors="replace"),
                              (message or b"").decode(errors="replace")))

    def call(self, fname, *args, **kwargs):
        from fmpy.fmi1 import FMICallException

        try:
            return OK, getattr(self.fmu, fname)(*args, **kwargs)
        except FMICallException as exc:
            return exc.status, None

    def raw(self, fname, *args):
        return getattr(self.fmu.dll, fname)(self.fmu.component, *args)

    def since(self, n):
        return self.messages[n:]


def _raw(fmu, what, fname, *args):
    n = len(fmu.messages)
    status = fmu.raw(fname, *args)
    return dict(what=what, status=status, messages=[m for _, _, m in fmu.since(n)],
                levels=[s for s, _, _ in fmu.since(n)])


def worker(fmu_dir: str, tmp: str, out_path: str) -> None:
    from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint32, c_void_p

    from fmpy import extract, read_model_description
    from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

    fmus = {}
    for model in ("CranePlant", "CraneBrakePlanner"):
        fmu = f"{fmu_dir}/{model}.fmu"
        fmus[model] = (extract(fmu, unzipdir=f"{tmp}/{model}"), read_model_description(fmu))
    out: dict = {}

    def new(model, name):
        return Fmu3(*fmus[model], name)

    def init(f, **params):
        f.call("enterInitializationMode", startTime=0.0)
        for k, v in params.items():
            f.call("setFloat64", [f.vr[k]], [v])
        return f.call("exitInitializationMode")[0]

    # -- success, value references, types, causality --------------------------------------------
    p = new("CraneBrakePlanner", "planner")
    out["success"] = init(p)
    out["unknown_vr"] = _check(p, "getFloat64 999", "getFloat64", [999])
    out["wrong_type"] = _check(p, "setFloat64 e_stop", "setFloat64", [p.vr["e_stop"]], [1.0])
    out["wrong_type_get"] = _check(p, "getInt32 a_cmd", "getInt32", [p.vr["a_cmd"]])
    out["other_type"] = _check(p, "getString a_cmd", "getString", [p.vr["a_cmd"]])
    out["n_values"] = _check(p, "getFloat64 nValues 2 for 1", "getFloat64", [p.vr["a_cmd"]], nValues=2)
    out["set_output"] = _check(p, "setFloat64 a_cmd", "setFloat64", [p.vr["a_cmd"]], [0.5])
    out["fixed_after_init"] = _check(p, "setFloat64 L", "setFloat64", [p.vr["L"]], [0.7])
    out["L_after"] = p.call("getFloat64", [p.vr["L"]])[1]
    out["set_time"] = _check(p, "setFloat64 time", "setFloat64", [p.vr["time"]], [1.0])
    out["input_nan"] = _check(p, "setFloat64 v_trolley nan", "setFloat64", [p.vr["v_trolley"]], [NAN])
    out["v_after_nan"] = p.call("getFloat64", [p.vr["v_trolley"]])[1]
    out["boolean_round_trip"] = [p.call("setBoolean", [p.vr["e_stop"]], [True])[0],
                                 p.call("getBoolean", [p.vr["e_stop"]])[1]]
    p.call("setBoolean", [p.vr["e_stop"]], [False])
    out["int32_get"] = p.call("getInt32", [p.vr["shaper"], p.vr["n_inputs"]])[1]
    out["ok_after_errors"] = _check(p, "doStep", "doStep", 0.0, 0.01)
    out["time_after_step"] = p.call("getFloat64", [p.vr["time"]])[1]
    # -- wrong state --------------------------------------------------------------------------------
    out["enter_twice"] = _check(p, "enterInitializationMode in step mode", "enterInitializationMode")
    # -- step size ------------------------------------------------------------------------------------
    last = c_double()
    flags = [c_bool(), c_bool(), c_bool()]
    out["step_zero"] = _check(p, "doStep h=0", "doStep", 0.01, 0.0)
    out["step_nan"] = _raw(p, "doStep h=nan", "fmi3DoStep", c_double(0.01), c_double(NAN), c_bool(True),
                           *(byref(f) for f in flags), byref(last))
    out["last_time"] = last.value
    out["step_flags"] = [f.value for f in flags]
    out["step_after_bad"] = _check(p, "doStep h=0.01", "doStep", 0.01, 0.01)
    out["step_result"] = list(out["step_after_bad"]["value"])
    # -- optional capabilities --------------------------------------------------------------------------
    n = len(p.messages)
    state, size = c_void_p(), c_size_t()
    vr = (c_uint32 * 1)(p.vr["a_cmd"])
    value = (c_double * 1)()
    out["optional"] = dict(
        get_state=p.raw("fmi3GetFMUState", byref(state)),
        set_state=p.raw("fmi3SetFMUState", state),
        serialized_size=p.raw("fmi3SerializedFMUStateSize", state, byref(size)),
        directional=p.raw("fmi3GetDirectionalDerivative", vr, c_size_t(1), vr, c_size_t(1), value, c_size_t(1),
                          value, c_size_t(1)),
        adjoint=p.raw("fmi3GetAdjointDerivative", vr, c_size_t(1), vr, c_size_t(1), value, c_size_t(1), value,
                      c_size_t(1)),
        output_derivatives=p.raw("fmi3GetOutputDerivatives", vr, c_size_t(1), (c_int * 1)(1), value, c_size_t(1)),
        event_mode=p.raw("fmi3EnterEventMode"),
        step_mode=p.raw("fmi3EnterStepMode"),
        configuration=p.raw("fmi3EnterConfigurationMode"),
        clock=p.raw("fmi3GetIntervalDecimal", vr, c_size_t(1), value, (c_int * 1)()),
        model_exchange=p.raw("fmi3SetTime", c_double(0.0)))
    out["optional_messages"] = [m for _, _, m in p.since(n)]
    # -- terminate, free ---------------------------------------------------------------------------------
    out["terminate"] = p.call("terminate")[0]
    out["step_after_terminate"] = _check(p, "doStep after terminate", "doStep", 0.02, 0.01)
    out["get_after_terminate"] = p.call("getFloat64", [p.vr["a_cmd"]])[0]
    p.fmu.fmi3FreeInstance(p.fmu.component)
    out["free"] = OK

    # -- wrong state before initialization, reset --------------------------------------------------------
    q = new("CranePlant", "plant")
    out["get_instantiated"] = _check(q, "getFloat64 in instantiated", "getFloat64", [q.vr["x_trolley"]])
    out["step_instantiated"] = _check(q, "doStep in instantiated", "doStep", 0.0, 0.01)
    q.call("enterInitializationMode", startTime=0.0)
    out["step_in_init"] = _check(q, "doStep in initialization mode", "doStep", 0.0, 0.01)
    out["param_out_of_range"] = _check(q, "setFloat64 L=-1", "setFloat64", [q.vr["L"]], [-1.0])
    out["param_inf"] = _check(q, "setFloat64 theta0=inf", "setFloat64", [q.vr["theta0"]], [INF])
    q.call("setFloat64", [q.vr["v0"]], [0.4])
    q.call("exitInitializationMode")
    q.call("doStep", 0.0, 0.1)
    out["reset"] = q.call("reset")[0]
    q.call("enterInitializationMode", startTime=0.0)
    out["after_reset"] = q.call("getFloat64", [q.vr["v0"], q.vr["x_trolley"], q.vr["v_trolley"], q.vr["time"]])[1]
    q.call("exitInitializationMode")
    q.call("terminate")
    q.fmu.fmi3FreeInstance(q.fmu.component)
    out["reset_free"] = OK

    # -- a parameter set the model rejects at fmi3ExitInitializationMode: the error state -----------------
    e = new("CranePlant", "exit_error")
    e.call("enterInitializationMode", startTime=0.0)
    glue = [m for k, m in sys.modules.items() if k.startswith("_cranebrake_fmu_CranePlant_") and k.endswith(".CranePlant")]
    assert len(glue) == 1, glue

    def reject(self):
        raise ValueError("invalid parameter: L = 0.5 and g = 9.81 rejected by the test")
    glue[0].CranePlant.exit_initialization_mode = reject
    out["exit_error"] = _check(e, "exitInitializationMode", "exitInitializationMode")
    out["exit_error_step"] = _check(e, "doStep in the error state", "doStep", 0.0, 0.01)
    out["exit_error_get"] = _check(e, "getFloat64 in the error state", "getFloat64", [e.vr["x_trolley"]])
    out["exit_error_reset"] = e.call("reset")[0]
    e.fmu.fmi3FreeInstance(e.fmu.component)

    # -- fatal: an exception the glue did not expect, and a broken runtime object -------------------------
    for key, target in (("fatal_glue", "glue"), ("fatal_runtime", "runtime")):
        f = new("CranePlant", key)
        init(f)
        modules = [m for k, m in sys.modules.items() if k.startswith("_cranebrake_fmu_CranePlant_")
                   and k.endswith(".CranePlant" if target == "glue" else ".fmi2_runtime")]
        assert len(modules) == 1, list(modules)        # only this instance is alive
        if target == "glue":
            modules[0].CranePlant.do_step = lambda self, t, h: 1 / 0
        else:   # fmi3_runtime.Runtime.do_step calls the shared Runtime's: change that function's code in place
            modules[0].Runtime.do_step.__code__ = (lambda self, t, h: "not a status").__code__
        out[key] = _check(f, "doStep", "doStep", 0.0, 0.01)
        out[key + "_next"] = _check(f, "getFloat64", "getFloat64", [f.vr["x_trolley"]])
        f.fmu.fmi3FreeInstance(f.fmu.component)

    # -- instantiate: token mismatch, bad resource paths, event mode, model exchange; loggingOn false --------
    unzipdir, md = fmus["CranePlant"]
    lib = Fmu3(unzipdir, md, "lib")          # a loaded library (and one live instance) to call into
    messages: list = []
    log = fmi3LogMessageCallback(
        lambda env, status, category, message: messages.append((status, category.decode(), message.decode())))
    cosim, me = lib.fmu.dll.fmi3InstantiateCoSimulation, lib.fmu.dll.fmi3InstantiateModelExchange
    cosim.restype = me.restype = c_void_p
    resources = (str(Path(unzipdir).resolve() / "resources") + "/").encode()
    results = {}
    for key, token, path, event_mode in (
            ("token", b"{00000000-0000-0000-0000-000000000000}", resources, False),
            ("no_resources", md.guid.encode(), b"/nonexistent/resources/", False),
            ("event_mode", md.guid.encode(), resources, True),
            ("no_trailing_slash", md.guid.encode(), resources.rstrip(b"/"), False)):
        n = len(messages)
        c = cosim(b"raw_" + key.encode(), token, path, False, False, event_mode, False, None, c_size_t(0), None,
                  log, fmi3IntermediateUpdateCallback())
        results[key] = dict(null=not c, messages=[m for _, _, m in messages[n:]],
                            levels=[s for s, _, _ in messages[n:]])
        if c:
            lib.fmu.dll.fmi3FreeInstance(c_void_p(c))
    n = len(messages)
    c = me(b"raw_me", md.guid.encode(), resources, False, False, None, log)
    results["model_exchange"] = dict(null=not c, messages=[m for _, _, m in messages[n:]],
                                     levels=[s for s, _, _ in messages[n:]])
    out["instantiate"] = results
    lib.fmu.freeInstance()
    Path(out_path).write_text(json.dumps(out))


# ============================================================================================ pytest
@pytest.fixture(scope="module")
def status(fmu_build, tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("status3_run")
    out = tmp / "status.json"
    proc = subprocess.run([sys.executable, __file__, "--worker", str(fmu_build / "fmi3"), str(tmp / "x"), str(out)],
                          cwd=tmp, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"worker exit {proc.returncode}: {proc.stderr[-3000:]}"
    r = json.loads(out.read_text())
    r["stderr"] = proc.stderr
    return r


def test_success(status):
    assert status["success"] == OK and status["ok_after_errors"]["status"] == OK
    assert status["boolean_round_trip"] == [OK, [True]]       # fmi3Boolean is C bool
    assert status["int32_get"] == [1, 4]                      # shaper, n_inputs start values
    assert status["time_after_step"] == [0.01]                # the independent variable


def test_n_values_must_match_the_value_references(status):
    _error(status["n_values"], "fmi3GetFloat64", "nValues = 2", "1 value references")


def test_unknown_or_wrong_type_value_reference(status):
    _error(status["unknown_vr"], "fmi3GetFloat64", "999", "unknown value reference")
    _error(status["wrong_type"], "fmi3SetFloat64", "value reference 0", "e_stop", "Boolean")
    _error(status["wrong_type_get"], "fmi3GetInt32", "a_cmd", "Float64")
    _error(status["other_type"], "fmi3GetString", "not a String variable")


def test_variable_that_may_not_be_set_now(status):
    _error(status["set_output"], "fmi3SetFloat64", "a_cmd", "output")
    _error(status["fixed_after_init"], "fmi3SetFloat64", "L", "fixed parameter", "after initialization")
    _error(status["set_time"], "fmi3SetFloat64", "time", "independent variable")
    assert status["L_after"] == [0.5]


def test_call_in_the_wrong_state(status):
    _error(status["enter_twice"], "fmi3EnterInitializationMode", "step mode")
    _error(status["get_instantiated"], "fmi3GetFloat64", "instantiated")
    _error(status["step_instantiated"], "fmi3DoStep", "instantiated")
    _error(status["step_in_init"], "fmi3DoStep", "initialization mode")
    _error(status["step_after_terminate"], "fmi3DoStep", "terminated")
    assert status["get_after_terminate"] == OK


def test_invalid_parameter_values(status):
    _error(status["param_out_of_range"], "fmi3SetFloat64", "L = -1.0", "outside [0.001, 1000.0]")
    _error(status["param_inf"], "fmi3SetFloat64", "theta0 = inf", "not finite")


def test_parameter_set_rejected_at_exit_initialization(status):
    _error(status["exit_error"], "fmi3ExitInitializationMode", "invalid parameter", "L = 0.5")
    _error(status["exit_error_step"], "fmi3DoStep", "state error", "fmi3ExitInitializationMode failed")
    assert status["exit_error_get"]["status"] == OK and status["exit_error_reset"] == OK


def test_invalid_input_value_is_not_taken(status):
    _error(status["input_nan"], "fmi3SetFloat64", "v_trolley = nan", "value not taken")
    assert status["v_after_nan"] == [0.0]


def test_bad_step_size_leaves_the_state_unchanged(status):
    _error(status["step_zero"], "fmi3DoStep", "step size", "0.0")
    _error(status["step_nan"], "fmi3DoStep", "step size", "nan")
    assert status["last_time"] == 0.01 and status["step_flags"] == [False, False, False]
    assert status["step_after_bad"]["status"] == OK
    assert status["step_result"] == [False, False, False, 0.02]   # no event, no termination, no early return


def test_optional_capabilities_not_declared(status):
    assert set(status["optional"].values()) == {ERROR}, status["optional"]
    text = " | ".join(status["optional_messages"])
    for name in ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializedFMUStateSize", "fmi3GetDirectionalDerivative",
                 "fmi3GetAdjointDerivative", "fmi3GetOutputDerivatives", "fmi3EnterEventMode", "fmi3EnterStepMode",
                 "fmi3EnterConfigurationMode", "fmi3GetIntervalDecimal", "fmi3SetTime"):
        assert f"{name}: not supported" in text, name


def test_broken_runtime_is_fatal(status):
    r = status["fatal_glue"]
    assert r["status"] == FATAL and any("unexpected ZeroDivisionError" in m for m in r["messages"]), r
    r = status["fatal_runtime"]
    assert r["status"] == FATAL and any("embedded Python runtime failed" in m for m in r["messages"]), r
    for key in ("fatal_glue_next", "fatal_runtime_next"):
        assert status[key]["status"] == FATAL and any("unusable after a fatal error" in m for m in status[key]["messages"])


def test_instantiate_failures_are_reported_with_logging_off(status):
    inst = status["instantiate"]
    for key, words in (("token", ["instantiationToken", "does not match"]),
                       ("no_resources", ["bad resourcePath", "/nonexistent/resources"]),
                       ("event_mode", ["eventModeUsed", "hasEventMode"]),
                       ("model_exchange", ["co-simulation FMU only"])):
        r = inst[key]
        assert r["null"], key
        assert r["levels"] == [ERROR] and all(w in r["messages"][0] for w in words), (key, r)
        function = "fmi3InstantiateModelExchange" if key == "model_exchange" else "fmi3InstantiateCoSimulation"
        assert any(line.startswith(f"CranePlant: {function}(raw_") and all(w in line for w in words)
                   for line in status["stderr"].splitlines()), key
    assert not inst["no_trailing_slash"]["null"] and inst["no_trailing_slash"]["messages"] == []


def test_terminate_free_reset(status):
    assert status["terminate"] == OK and status["free"] == OK
    assert status["reset"] == OK and status["reset_free"] == OK
    assert status["after_reset"] == [0.27, 0.0, 0.27, 0.0]   # start values again (v0 had been set to 0.4)


#: the first cell of each row of fmi_status.status_codes(3) -> the test(s) above covering it
ROWS = {
    "success": "test_success",
    "nValues not equal to nValueReferences": "test_n_values_must_match_the_value_references",
    "unknown value reference": "test_unknown_or_wrong_type_value_reference",
    "setting a variable that may not be set now": "test_variable_that_may_not_be_set_now",
    "a call in the wrong state": "test_call_in_the_wrong_state",
    "NaN / inf / out-of-[min,max] parameter": ["test_invalid_parameter_values",
                                               "test_parameter_set_rejected_at_exit_initialization"],
    "NaN / inf / out-of-range input value": "test_invalid_input_value_is_not_taken",
    "communication step size not finite or <= 0": "test_bad_step_size_leaves_the_state_unchanged",
    "an optional capability the FMU does not declare": "test_optional_capabilities_not_declared",
    "the embedded Python runtime itself is broken": "test_broken_runtime_is_fatal",
    "fmi3InstantiateCoSimulation fails": "test_instantiate_failures_are_reported_with_logging_off",
    "fmi3Terminate / fmi3FreeInstance / fmi3Reset": "test_terminate_free_reset",
}


def test_every_fmi3_status_row_is_checked():
    from cranebrake_fmi import fmi_status as module
    rows = module.status_codes(3)
    assert len(rows) == len(ROWS)
    for case, returns, _ in rows:
        key = next((k for k in ROWS if case.startswith(k)), None)
        assert key is not None, case
        assert "fmi2" not in case + returns, case
        for name in [ROWS[key]] if isinstance(ROWS[key], str) else ROWS[key]:
            assert name in globals(), name


if __name__ == "__main__" and sys.argv[1:2] == ["--worker"]:
    worker(*sys.argv[2:5])

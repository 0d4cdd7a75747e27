"""The FMI status-code contract (docs/importing.md, "Status codes") of the FMI 2.0 FMUs and of their FMI 3.0
twins (build/fmi3/), row by row, through FMPy's low-level API (fmpy.fmi2.FMU2Slave, fmpy.fmi3.FMU3Slave) and
raw calls into the binaries, every instance created with loggingOn = false (errors must reach the logger
anyway). The tests run once per FMI version (the `status` fixture); a case only one standard has is a test
of that version alone.

The calls run in a worker subprocess (this file as a script, one per version) that writes one JSON record;
the pytest process only reads it. The FMI 2.0 table in docs/importing.md is parsed too, and the FMI 3.0 rows
are `cranebrake_fmi/fmi_status.status_codes(3)`: each row must be one this file checks (ROWS2, ROWS3), so
the docs cannot drift from the behaviour.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[2]
#: the FMU on the Python runtime whose runtime-only rows (a glue or runtime that breaks, resources) are checked;
#: CranePlant is a native C FMU: its rows are the `native` record of each worker
PY = "CraneBrakePlanner"
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
NAN, INF = float("nan"), float("inf")


# ================================================================================ the worker (subprocess)
#: FMPy's method names of the calls native_rows makes, per standard
PY_NAMES = {"2.0": dict(get_py="getReal", set_py="setReal", get_int_py="getInteger"),
            "3.0": dict(get_py="getFloat64", set_py="setFloat64", get_int_py="getInt32")}


class Fmu2:
    """One instance through fmpy.fmi2.FMU2Slave; `call` returns the status (FMICallException caught),
    `raw` calls a function of the binary directly."""

    def __init__(self, sinks, unzipdir, md, name):
        from fmpy.fmi2 import FMU2Slave

        self.md, self.messages = md, []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=sinks.callbacks(self.messages), loggingOn=False)

    def call(self, fname, *args):
        from fmpy.fmi1 import FMICallException

        try:
            return OK, getattr(self.fmu, fname)(*args)
        except FMICallException as exc:
            return exc.status, None

    def raw(self, fname, *args):
        return getattr(self.fmu.dll, fname)(self.fmu.component, *args)

    def since(self, n):
        return self.messages[n:]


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


def _check(fmu, what, *call, **kwargs):
    """{status, value, messages, levels} of one call."""
    n = len(fmu.messages)
    status, value = fmu.call(*call, **kwargs)
    return dict(what=what, status=status, value=value, messages=[m for _, _, m in fmu.since(n)],
                levels=[s for s, _, _ in fmu.since(n)])


def _raw(fmu, what, fname, *args):
    n = len(fmu.messages)
    status = fmu.raw(fname, *args)
    return dict(what=what, status=status, messages=[m for _, _, m in fmu.since(n)],
                levels=[s for s, _, _ in fmu.since(n)])


# ---------------------------------------------------------------- the native CranePlant (fmu_src/native)
def native_rows(f, names: dict, version: str) -> dict:
    """The value, step-size, state and capability rows on the native plant instance `f` (initialized)."""
    from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint32, c_void_p

    get, set_, get_int = names["get_py"], names["set_py"], names["get_int_py"]
    out = {"unknown_vr": _check(f, f"{get} 999", get, [999]),
           "wrong_type": _check(f, f"{set_} nonlinear", set_, [f.vr["nonlinear"]], [1.0]),
           "wrong_type_get": _check(f, f"{get_int} x_trolley", get_int, [f.vr["x_trolley"]]),
           "set_output": _check(f, f"{set_} x_trolley", set_, [f.vr["x_trolley"]], [0.5]),
           "fixed_after_init": _check(f, f"{set_} L", set_, [f.vr["L"]], [0.7])}
    out["L_after"] = f.call(get, [f.vr["L"]])[1]
    out["input_nan"] = _check(f, f"{set_} a_trolley nan", set_, [f.vr["a_trolley"]], [NAN])
    out["input_inf"] = _check(f, f"{set_} a_trolley inf", set_, [f.vr["a_trolley"]], [-INF])
    out["a_after_nan"] = f.call(get, [f.vr["a_trolley"]])[1]
    out["ok_step"] = _check(f, "doStep", "doStep", 0.0, 0.01)
    out["enter_twice"] = _check(f, "enterInitializationMode again", "enterInitializationMode",
                                **({"startTime": 0.0} if version == "3.0" else {}))
    before = f.call(get, [f.vr["x_trolley"], f.vr["v_trolley"], f.vr["theta"]])[1]
    out["step_zero"] = _check(f, "doStep h=0", "doStep", 0.01, 0.0)
    if version == "2.0":
        out["step_nan"] = _check(f, "doStep h=nan", "doStep", 0.01, NAN)
        last = c_double()
        f.raw("fmi2GetRealStatus", 2, byref(last))
        out["last_time"] = last.value
    else:
        last, flags = c_double(), [c_bool(), c_bool(), c_bool()]
        out["step_nan"] = _raw(f, "doStep h=nan", "fmi3DoStep", c_double(0.01), c_double(NAN), c_bool(True),
                               *(byref(x) for x in flags), byref(last))
        out["last_time"] = last.value
    out["unchanged"] = f.call(get, [f.vr["x_trolley"], f.vr["v_trolley"], f.vr["theta"]])[1] == before
    out["step_after_bad"] = _check(f, "doStep h=0.01", "doStep", 0.01, 0.01)
    n = len(f.messages)
    state = c_void_p()
    if version == "2.0":
        out["optional"] = dict(
            get_state=f.raw("fmi2GetFMUstate", byref(state)), set_state=f.raw("fmi2SetFMUstate", state),
            serialized_size=f.raw("fmi2SerializedFMUstateSize", state, byref(c_size_t())),
            directional=f.raw("fmi2GetDirectionalDerivative", None, 0, None, 0, None, None),
            input_derivatives=f.raw("fmi2SetRealInputDerivatives", None, 0, None, None),
            cancel=f.raw("fmi2CancelStep"))
    else:
        vr = (c_uint32 * 1)(f.vr["x_trolley"])
        value = (c_double * 1)()
        out["optional"] = dict(
            get_state=f.raw("fmi3GetFMUState", byref(state)), set_state=f.raw("fmi3SetFMUState", state),
            serialized_size=f.raw("fmi3SerializedFMUStateSize", state, byref(c_size_t())),
            directional=f.raw("fmi3GetDirectionalDerivative", vr, c_size_t(1), vr, c_size_t(1), value, c_size_t(1),
                              value, c_size_t(1)),
            adjoint=f.raw("fmi3GetAdjointDerivative", vr, c_size_t(1), vr, c_size_t(1), value, c_size_t(1), value,
                          c_size_t(1)),
            output_derivatives=f.raw("fmi3GetOutputDerivatives", vr, c_size_t(1), (c_int * 1)(1), value,
                                     c_size_t(1)),
            event_mode=f.raw("fmi3EnterEventMode"), step_mode=f.raw("fmi3EnterStepMode"),
            configuration=f.raw("fmi3EnterConfigurationMode"),
            clock=f.raw("fmi3GetIntervalDecimal", vr, c_size_t(1), value, (c_int * 1)()),
            model_exchange=f.raw("fmi3SetTime", c_double(0.0)))
        out["set_time"] = _check(f, "setFloat64 time", "setFloat64", [f.vr["time"]], [1.0])
        out["n_values"] = _check(f, "getFloat64 nValues 2 for 1", "getFloat64", [f.vr["x_trolley"]], nValues=2)
    out["optional_messages"] = [m for _, _, m in f.since(n)]
    out["terminate"] = f.call("terminate")[0]
    out["step_after_terminate"] = _check(f, "doStep after terminate", "doStep", 0.02, 0.01)
    return out


def worker2(fmu_dir: str, tmp: str, out_path: str) -> None:
    from ctypes import byref, c_double, c_size_t, c_void_p

    from fmpy import extract, read_model_description

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_fmu_robustness import Sinks

    sinks = Sinks()
    fmus = {}
    for model in ("CranePlant", "CraneBrakePlanner"):
        fmu = f"{fmu_dir}/{model}.fmu"
        fmus[model] = (extract(fmu, unzipdir=f"{tmp}/{model}"), read_model_description(fmu))
    out: dict = {}

    def new(model, name):
        return Fmu2(sinks, *fmus[model], name)

    def init(f, **params):
        f.call("setupExperiment", None, 0.0)
        f.call("enterInitializationMode")
        for k, v in params.items():
            f.call("setReal", [f.vr[k]], [v])
        return f.call("exitInitializationMode")[0]

    # -- success, value references, types, causality --------------------------------------------
    p = new("CraneBrakePlanner", "planner")
    out["success"] = init(p)
    out["unknown_vr"] = _check(p, "getReal 999", "getReal", [999])
    out["wrong_type"] = _check(p, "setReal e_stop", "setReal", [p.vr["e_stop"]], [1.0])
    out["wrong_type_get"] = _check(p, "getInteger a_cmd", "getInteger", [p.vr["a_cmd"]])
    out["set_output"] = _check(p, "setReal a_cmd", "setReal", [p.vr["a_cmd"]], [0.5])
    out["fixed_after_init"] = _check(p, "setReal L", "setReal", [p.vr["L"]], [0.7])
    out["L_after"] = p.call("getReal", [p.vr["L"]])[1]
    out["input_nan"] = _check(p, "setReal v_trolley nan", "setReal", [p.vr["v_trolley"]], [NAN])
    out["v_after_nan"] = p.call("getReal", [p.vr["v_trolley"]])[1]
    out["ok_after_errors"] = _check(p, "doStep", "doStep", 0.0, 0.01)
    # -- wrong state --------------------------------------------------------------------------------
    out["enter_twice"] = _check(p, "enterInitializationMode in step complete", "enterInitializationMode")
    out["setup_late"] = _check(p, "setupExperiment in step complete", "setupExperiment", None, 0.0)
    # -- step size ------------------------------------------------------------------------------------
    t_before = c_double()
    p.raw("fmi2GetRealStatus", 2, byref(t_before))       # fmi2LastSuccessfulTime = 2
    out["step_zero"] = _check(p, "doStep h=0", "doStep", 0.01, 0.0)
    out["step_nan"] = _check(p, "doStep h=nan", "doStep", 0.01, NAN)
    t_after = c_double()
    out["last_time_status"] = p.raw("fmi2GetRealStatus", 2, byref(t_after))
    out["last_time"] = [t_before.value, t_after.value]
    out["step_after_bad"] = _check(p, "doStep h=0.01", "doStep", 0.01, 0.01)
    # -- optional capabilities --------------------------------------------------------------------------
    n = len(p.messages)
    state = c_void_p()
    out["optional"] = dict(
        get_state=p.raw("fmi2GetFMUstate", byref(state)),
        set_state=p.raw("fmi2SetFMUstate", state),
        serialized_size=p.raw("fmi2SerializedFMUstateSize", state, byref(c_size_t())),
        directional=p.raw("fmi2GetDirectionalDerivative", None, 0, None, 0, None, None),
        input_derivatives=p.raw("fmi2SetRealInputDerivatives", None, 0, None, None),
        cancel=p.raw("fmi2CancelStep"))
    out["optional_messages"] = [m for _, _, m in p.since(n)]
    # -- terminate, free ---------------------------------------------------------------------------------
    out["terminate"] = p.call("terminate")[0]
    out["step_after_terminate"] = _check(p, "doStep after terminate", "doStep", 0.02, 0.01)
    out["free"] = p.call("freeInstance")[0]

    # -- wrong state before initialization, reset --------------------------------------------------------
    q = new("CranePlant", "plant")
    q.call("setupExperiment", None, 0.0)
    out["get_instantiated"] = _check(q, "getReal in instantiated", "getReal", [q.vr["x_trolley"]])
    q.call("enterInitializationMode")
    out["step_in_init"] = _check(q, "doStep in initialization mode", "doStep", 0.0, 0.01)
    out["param_out_of_range"] = _check(q, "setReal L=-1", "setReal", [q.vr["L"]], [-1.0])
    out["param_inf"] = _check(q, "setReal theta0=inf", "setReal", [q.vr["theta0"]], [INF])
    q.call("setReal", [q.vr["v0"]], [0.4])
    q.call("exitInitializationMode")
    q.call("doStep", 0.0, 0.1)
    out["reset"] = q.call("reset")[0]
    q.call("setupExperiment", None, 0.0)
    q.call("enterInitializationMode")
    out["after_reset"] = q.call("getReal", [q.vr["v0"], q.vr["x_trolley"], q.vr["v_trolley"]])[1]
    q.call("exitInitializationMode")
    q.call("terminate")
    out["reset_free"] = q.call("freeInstance")[0]

    # -- a parameter set the model rejects at fmi2ExitInitializationMode: the error state -----------------
    e = new(PY, "exit_error")
    e.call("setupExperiment", None, 0.0)
    e.call("enterInitializationMode")
    glue = [m for k, m in sys.modules.items() if k.startswith(f"_cranebrake_fmu_{PY}_") and k.endswith(f".{PY}")]
    assert len(glue) == 1, glue

    def reject(self):
        raise ValueError("invalid parameter: L = 0.5 and g = 9.81 rejected by the test")
    setattr(getattr(glue[0], PY), "exit_initialization_mode", reject)
    out["exit_error"] = _check(e, "exitInitializationMode", "exitInitializationMode")
    out["exit_error_step"] = _check(e, "doStep in the error state", "doStep", 0.0, 0.01)
    out["exit_error_get"] = _check(e, "getReal in the error state", "getReal", [e.vr["a_cmd"]])
    out["exit_error_reset"] = e.call("reset")[0]
    e.call("freeInstance")

    # -- fatal: an exception the glue did not expect, and a broken runtime object -------------------------
    for key, target in (("fatal_glue", "glue"), ("fatal_runtime", "runtime")):
        f = new(PY, key)
        init(f)
        modules = [m for k, m in sys.modules.items() if k.startswith(f"_cranebrake_fmu_{PY}_")
                   and k.endswith(f".{PY}" if target == "glue" else ".fmi2_runtime")]
        assert len(modules) == 1, list(modules)        # only this instance is alive
        if target == "glue":
            setattr(getattr(modules[0], PY), "do_step", lambda self, t, h: 1 / 0)
        else:   # the C side holds the bound method: change the function's code in place
            modules[0].Runtime.do_step.__code__ = (lambda self, t, h: "not a status").__code__
        out[key] = _check(f, "doStep", "doStep", 0.0, 0.01)
        out[key + "_next"] = _check(f, "getReal", "getReal", [f.vr["a_cmd"]])
        f.raw("fmi2FreeInstance")

    # -- instantiate: GUID mismatch, bad resource locations, loggingOn false -----------------------------
    from fmpy.fmi2 import FMU2Slave
    unzipdir, md = fmus[PY]
    lib = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=PY, instanceName="raw")
    messages: list = []
    cb = sinks.callbacks(messages)
    inst = lib.dll.fmi2Instantiate
    resources = Path(unzipdir).resolve() / "resources"
    results = {}
    for key, guid, uri in (
            ("guid", b"{00000000-0000-0000-0000-000000000000}", resources.as_uri().encode()),
            ("no_resources", md.guid.encode(), b"file:///nonexistent/resources"),
            ("remote", md.guid.encode(), b"file://server/share/resources"),
            ("bad_escape", md.guid.encode(), resources.as_uri().encode() + b"%zz"),
            ("one_slash", md.guid.encode(), b"file:" + str(resources).encode()),
            ("localhost", md.guid.encode(), b"file://localhost" + str(resources).encode())):
        n = len(messages)
        c = inst(b"raw_" + key.encode(), 1, guid, uri, byref(cb), 0, 0)
        results[key] = dict(null=not c, messages=[m for _, _, m in messages[n:]],
                            levels=[s for s, _, _ in messages[n:]])
        if c:
            lib.dll.fmi2FreeInstance(c)
    out["instantiate"] = results

    # -- a folder name that needs percent-encoding ---------------------------------------------------------
    odd = Path(tmp) / "dir with space, 100% and ü"
    odd_dir = extract(f"{fmu_dir}/{PY}.fmu", unzipdir=str(odd))
    g = Fmu2(sinks, odd_dir, fmus[PY][1], "odd")
    out["odd_folder"] = init(g)
    g.call("terminate")
    g.call("freeInstance")

    # -- the native plant: the rows above on a C FMU; instantiate with a wrong GUID ------------------------
    nat = new("CranePlant", "native")
    out["native_success"] = init(nat)
    out["native"] = native_rows(nat, PY_NAMES["2.0"], "2.0")
    nat.call("freeInstance")
    unzipdir, md = fmus["CranePlant"]
    lib = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="CranePlant", instanceName="raw")
    n = len(messages)
    c = lib.dll.fmi2Instantiate(b"raw_guid", 1, b"{00000000-0000-0000-0000-000000000000}", None, byref(cb), 0, 0)
    out["native_guid"] = dict(null=not c, messages=[m for _, _, m in messages[n:]],
                              levels=[s for s, _, _ in messages[n:]])
    Path(out_path).write_text(json.dumps(out))


def worker3(fmu_dir: str, tmp: str, out_path: str) -> None:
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
    e = new(PY, "exit_error")
    e.call("enterInitializationMode", startTime=0.0)
    glue = [m for k, m in sys.modules.items() if k.startswith(f"_cranebrake_fmu_{PY}_") and k.endswith(f".{PY}")]
    assert len(glue) == 1, glue

    def reject(self):
        raise ValueError("invalid parameter: L = 0.5 and g = 9.81 rejected by the test")
    setattr(getattr(glue[0], PY), "exit_initialization_mode", reject)
    out["exit_error"] = _check(e, "exitInitializationMode", "exitInitializationMode")
    out["exit_error_step"] = _check(e, "doStep in the error state", "doStep", 0.0, 0.01)
    out["exit_error_get"] = _check(e, "getFloat64 in the error state", "getFloat64", [e.vr["a_cmd"]])
    out["exit_error_reset"] = e.call("reset")[0]
    e.fmu.fmi3FreeInstance(e.fmu.component)

    # -- fatal: an exception the glue did not expect, and a broken runtime object -------------------------
    for key, target in (("fatal_glue", "glue"), ("fatal_runtime", "runtime")):
        f = new(PY, key)
        init(f)
        modules = [m for k, m in sys.modules.items() if k.startswith(f"_cranebrake_fmu_{PY}_")
                   and k.endswith(f".{PY}" if target == "glue" else ".fmi2_runtime")]
        assert len(modules) == 1, list(modules)        # only this instance is alive
        if target == "glue":
            setattr(getattr(modules[0], PY), "do_step", lambda self, t, h: 1 / 0)
        else:   # fmi3_runtime.Runtime.do_step calls the shared Runtime's: change that function's code in place
            modules[0].Runtime.do_step.__code__ = (lambda self, t, h: "not a status").__code__
        out[key] = _check(f, "doStep", "doStep", 0.0, 0.01)
        out[key + "_next"] = _check(f, "getFloat64", "getFloat64", [f.vr["a_cmd"]])
        f.fmu.fmi3FreeInstance(f.fmu.component)

    # -- instantiate: token mismatch, bad resource paths, event mode, model exchange; loggingOn false --------
    unzipdir, md = fmus[PY]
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

    # -- the native plant: the rows above on a C FMU; instantiate with a wrong token -----------------------
    nat = new("CranePlant", "native")
    out["native_success"] = init(nat)
    out["native"] = native_rows(nat, PY_NAMES["3.0"], "3.0")
    nat.fmu.fmi3FreeInstance(nat.fmu.component)
    unzipdir, md = fmus["CranePlant"]
    lib = Fmu3(unzipdir, md, "lib")
    n = len(messages)
    c = lib.fmu.dll.fmi3InstantiateCoSimulation(b"raw_token", b"{00000000-0000-0000-0000-000000000000}", None,
                                                False, False, False, False, None, c_size_t(0), None, log,
                                                fmi3IntermediateUpdateCallback())
    out["native_guid"] = dict(null=not c, messages=[m for _, _, m in messages[n:]],
                              levels=[s for s, _, _ in messages[n:]])
    lib.fmu.freeInstance()
    Path(out_path).write_text(json.dumps(out))


# ============================================================================================ pytest
@pytest.fixture(scope="module")
def run_worker(fmu_build, tmp_path_factory):
    """The worker's record for FMI `version` ("2.0", "3.0"), run once per version."""
    records = {}

    def run(version: str) -> dict:
        if version not in records:
            fmus = fmu_build if version == "2.0" else fmu_build / "fmi3"
            tmp = tmp_path_factory.mktemp(f"status{version[0]}_run")
            out = tmp / "status.json"
            proc = subprocess.run([sys.executable, __file__, "--worker", version, str(fmus), str(tmp / "x"), str(out)],
                                  cwd=tmp, capture_output=True, text=True, timeout=900)
            assert proc.returncode == 0, f"worker exit {proc.returncode}: {proc.stderr[-3000:]}"
            r = json.loads(out.read_text())
            r["stderr"], r["fmi"] = proc.stderr, version
            records[version] = r
        return records[version]
    return run


@pytest.fixture(scope="module", params=["2.0", "3.0"], ids=["fmi2", "fmi3"])
def status(run_worker, request) -> dict:
    return run_worker(request.param)


@pytest.fixture(scope="module")
def fmi2_status(run_worker) -> dict:
    return run_worker("2.0")


@pytest.fixture(scope="module")
def fmi3_status(run_worker) -> dict:
    return run_worker("3.0")


#: the functions and type names each standard's messages use
NAMES = {
    "2.0": dict(get="fmi2GetReal", set="fmi2SetReal", get_int="fmi2GetInteger", real="Real",
                enter_init="fmi2EnterInitializationMode", exit_init="fmi2ExitInitializationMode",
                step="fmi2DoStep", stepping="step complete"),
    "3.0": dict(get="fmi3GetFloat64", set="fmi3SetFloat64", get_int="fmi3GetInt32", real="Float64",
                enter_init="fmi3EnterInitializationMode", exit_init="fmi3ExitInitializationMode",
                step="fmi3DoStep", stepping="step mode"),
}
OPTIONAL = {
    "2.0": ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializedFMUstateSize", "fmi2GetDirectionalDerivative",
            "fmi2SetRealInputDerivatives", "fmi2CancelStep"),
    "3.0": ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializedFMUStateSize", "fmi3GetDirectionalDerivative",
            "fmi3GetAdjointDerivative", "fmi3GetOutputDerivatives", "fmi3EnterEventMode", "fmi3EnterStepMode",
            "fmi3EnterConfigurationMode", "fmi3GetIntervalDecimal", "fmi3SetTime"),
}
#: instantiate calls that must fail (key, words of the message) and ones that must succeed silently
INSTANTIATE_FAILS = {
    "2.0": (("guid", ["GUID", "does not match"]), ("no_resources", ["bad resource location"]),
            ("remote", ["remote host"]), ("bad_escape", ["bad escape"])),
    "3.0": (("token", ["instantiationToken", "does not match"]),
            ("no_resources", ["bad resourcePath", "/nonexistent/resources"]),
            ("event_mode", ["eventModeUsed", "hasEventMode"]),
            ("model_exchange", ["co-simulation FMU only"])),
}
INSTANTIATE_OK = {"2.0": ("one_slash", "localhost"), "3.0": ("no_trailing_slash",)}


def _error(r, *words):
    assert r["status"] == ERROR, r
    assert r["levels"] and all(level == ERROR for level in r["levels"]), r
    text = " | ".join(r["messages"])
    for w in words:
        assert w in text, (w, text)


def test_success(status):
    assert status["success"] == OK and status["ok_after_errors"]["status"] == OK
    if status["fmi"] == "3.0":
        assert status["boolean_round_trip"] == [OK, [True]]       # fmi3Boolean is C bool
        assert status["int32_get"] == [1, 4]                      # shaper, n_inputs start values
        assert status["time_after_step"] == [0.01]                # the independent variable


def test_n_values_must_match_the_value_references(fmi3_status):
    _error(fmi3_status["n_values"], "fmi3GetFloat64", "nValues = 2", "1 value references")


def test_unknown_or_wrong_type_value_reference(status):
    n = NAMES[status["fmi"]]
    _error(status["unknown_vr"], n["get"], "999", "unknown value reference")
    _error(status["wrong_type"], n["set"], "value reference 0", "e_stop", "Boolean")
    _error(status["wrong_type_get"], n["get_int"], "a_cmd", n["real"])
    if status["fmi"] == "3.0":
        _error(status["other_type"], "fmi3GetString", "not a String variable")


def test_variable_that_may_not_be_set_now(status):
    n = NAMES[status["fmi"]]
    _error(status["set_output"], n["set"], "a_cmd", "output")
    _error(status["fixed_after_init"], n["set"], "L", "fixed parameter", "after initialization")
    if status["fmi"] == "3.0":
        _error(status["set_time"], "fmi3SetFloat64", "time", "independent variable")
    assert status["L_after"] == [0.5]


def test_call_in_the_wrong_state(status):
    n = NAMES[status["fmi"]]
    _error(status["enter_twice"], n["enter_init"], n["stepping"])
    if status["fmi"] == "2.0":
        _error(status["setup_late"], "fmi2SetupExperiment", "step complete")
    _error(status["get_instantiated"], n["get"], "instantiated")
    if status["fmi"] == "3.0":
        _error(status["step_instantiated"], "fmi3DoStep", "instantiated")
    _error(status["step_in_init"], n["step"], "initialization mode")
    _error(status["step_after_terminate"], n["step"], "terminated")
    if status["fmi"] == "3.0":
        assert status["get_after_terminate"] == OK


def test_invalid_parameter_values(status):
    n = NAMES[status["fmi"]]
    _error(status["param_out_of_range"], n["set"], "L = -1.0", "outside [0.001, 1000.0]")
    _error(status["param_inf"], n["set"], "theta0 = inf", "not finite")


def test_parameter_set_rejected_at_exit_initialization(status):
    n = NAMES[status["fmi"]]
    _error(status["exit_error"], n["exit_init"], "invalid parameter", "L = 0.5")
    _error(status["exit_error_step"], n["step"], "state error", f"{n['exit_init']} failed")
    assert status["exit_error_get"]["status"] == OK and status["exit_error_reset"] == OK


def test_invalid_input_value_is_not_taken(status):
    _error(status["input_nan"], NAMES[status["fmi"]]["set"], "v_trolley = nan", "value not taken")
    assert status["v_after_nan"] == [0.0]


def test_bad_step_size_leaves_the_state_unchanged(status):
    n = NAMES[status["fmi"]]
    _error(status["step_zero"], n["step"], "step size", "0.0")
    _error(status["step_nan"], n["step"], "step size", "nan")
    if status["fmi"] == "2.0":
        assert status["last_time_status"] == OK and status["last_time"] == [0.01, 0.01]
    else:
        assert status["last_time"] == 0.01 and status["step_flags"] == [False, False, False]
    assert status["step_after_bad"]["status"] == OK
    if status["fmi"] == "3.0":
        assert status["step_result"] == [False, False, False, 0.02]   # no event, no termination, no early return


def test_optional_capabilities_not_declared(status):
    assert set(status["optional"].values()) == {ERROR}, status["optional"]
    text = " | ".join(status["optional_messages"])
    for name in OPTIONAL[status["fmi"]]:
        assert f"{name}: not supported" in text, name


def test_broken_runtime_is_fatal(status):
    r = status["fatal_glue"]
    assert r["status"] == FATAL and any("unexpected ZeroDivisionError" in m for m in r["messages"]), r
    r = status["fatal_runtime"]
    assert r["status"] == FATAL and any("embedded Python runtime failed" in m for m in r["messages"]), r
    for key in ("fatal_glue_next", "fatal_runtime_next"):
        assert status[key]["status"] == FATAL and any("unusable after a fatal error" in m for m in status[key]["messages"])


def _instantiate_line(version: str, key: str) -> str:
    """The start of the stderr line of a failed instantiate call."""
    if version == "2.0":
        return f"{PY}: fmi2Instantiate(raw_{key}) failed:"
    return f"{PY}: fmi3Instantiate{'ModelExchange' if key == 'model_exchange' else 'CoSimulation'}(raw_"


def test_instantiate_failures_are_reported_with_logging_off(status):
    inst = status["instantiate"]
    for key, words in INSTANTIATE_FAILS[status["fmi"]]:
        r = inst[key]
        assert r["null"], key
        assert r["levels"] == [ERROR] and all(w in r["messages"][0] for w in words), (key, r)
        # and on stderr, whatever loggingOn is
        assert any(line.startswith(_instantiate_line(status["fmi"], key)) and all(w in line for w in words)
                   for line in status["stderr"].splitlines()), key
    for key in INSTANTIATE_OK[status["fmi"]]:
        assert not inst[key]["null"] and inst[key]["messages"] == [], (key, inst[key])


def test_resource_folder_that_needs_percent_encoding(fmi2_status):
    assert fmi2_status["odd_folder"] == OK


def test_terminate_free_reset(status):
    assert status["terminate"] == OK and status["free"] == OK
    assert status["reset"] == OK and status["reset_free"] == OK
    time = [] if status["fmi"] == "2.0" else [0.0]               # FMI 3.0's independent variable
    assert status["after_reset"] == [0.27, 0.0, 0.27, *time]   # start values again (v0 had been set to 0.4)


# ------------------------------------------------------------------------------------ the native plant
def test_native_plant_status_rows(status):
    """The rows of the table on the native (C) CranePlant: the same statuses and the same words as the Python
    runtime's (fmu_src/native/fmu_native.c writes its messages)."""
    n, r = NAMES[status["fmi"]], status["native"]
    assert status["native_success"] == OK and r["ok_step"]["status"] == OK and r["step_after_bad"]["status"] == OK
    _error(r["unknown_vr"], n["get"], "999", "unknown value reference")
    _error(r["wrong_type"], n["set"], "value reference 7", "nonlinear", "Boolean", n["real"])
    _error(r["wrong_type_get"], n["get_int"], "x_trolley", n["real"])
    _error(r["set_output"], n["set"], "x_trolley is an output and cannot be set")
    _error(r["fixed_after_init"], n["set"], "L is a fixed parameter", "after initialization")
    assert r["L_after"] == [0.5]
    _error(r["input_nan"], n["set"], "input a_trolley = nan is not finite: value not taken")
    _error(r["input_inf"], n["set"], "input a_trolley = -inf is not finite")
    assert r["a_after_nan"] == [0.0]
    _error(r["enter_twice"], n["enter_init"], n["stepping"])
    _error(r["step_zero"], n["step"], "step size", "got 0.0", "step not taken")
    _error(r["step_nan"], n["step"], "step size", "nan")
    assert r["last_time"] == 0.01 and r["unchanged"]
    assert set(r["optional"].values()) == {ERROR}, r["optional"]
    text = " | ".join(r["optional_messages"])
    for name in OPTIONAL[status["fmi"]]:
        assert f"{name}: not supported" in text, name
    if status["fmi"] == "3.0":
        _error(r["set_time"], "fmi3SetFloat64", "time is the independent variable")
        _error(r["n_values"], "fmi3GetFloat64", "nValues = 2", "1 value references")
    assert r["terminate"] == OK
    _error(r["step_after_terminate"], n["step"], "terminated")
    guid = status["native_guid"]
    assert guid["null"] and guid["levels"] == [ERROR], guid
    assert "does not match" in guid["messages"][0], guid
    assert any(line.startswith("CranePlant: fmi") and "does not match" in line
               for line in status["stderr"].splitlines())


# ------------------------------------------------------------------------------- the table in the docs
#: the first cell of each row of the FMI 2.0 status table in docs/importing.md -> the test(s) above covering it
ROWS2 = {
    "success": "test_success",
    "unknown value reference": "test_unknown_or_wrong_type_value_reference",
    "setting a variable that may not be set now": "test_variable_that_may_not_be_set_now",
    "a call in the wrong state": "test_call_in_the_wrong_state",
    "NaN / inf / out-of-[min,max] parameter": ["test_invalid_parameter_values",
                                               "test_parameter_set_rejected_at_exit_initialization"],
    "NaN / inf / out-of-range input value": "test_invalid_input_value_is_not_taken",
    "communication step size not finite or <= 0": "test_bad_step_size_leaves_the_state_unchanged",
    "an optional capability the FMU does not declare": "test_optional_capabilities_not_declared",
    "the embedded Python runtime itself is broken": "test_broken_runtime_is_fatal",
    "fmi2Instantiate fails": "test_instantiate_failures_are_reported_with_logging_off",
    "fmi2Terminate / fmi2FreeInstance / fmi2Reset": "test_terminate_free_reset",
}


def _docs_table() -> list[tuple[str, str]]:
    text = (ROOT / "docs" / "importing.md").read_text()
    section = text.split("## Status codes", 1)[1]
    rows = []
    for line in section.splitlines():
        if line.startswith("|") and not line.startswith("|---") and not line.startswith("| case"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append((cells[0], cells[1]))
        elif rows and not line.startswith("|"):
            break
    return rows


def test_docs_status_table_matches_the_tested_rows():
    rows = _docs_table()
    assert len(rows) == len(ROWS2), rows
    for case, returns in rows:
        key = next((k for k in ROWS2 if case.startswith(k)), None)
        assert key is not None, f"docs row {case!r} has no test in tests/fmu/test_status.py"
        assert all(name in globals() for name in ([ROWS2[key]] if isinstance(ROWS2[key], str) else ROWS2[key]))
        assert re.match(r"(fmi2OK|fmi2Error|fmi2Fatal|NULL)\b", returns), returns
    expected = {"success": "fmi2OK", "the embedded Python runtime itself is broken": "fmi2Fatal",
                "fmi2Instantiate fails": "NULL", "fmi2Terminate / fmi2FreeInstance / fmi2Reset": "fmi2OK"}
    for case, returns in rows:
        key = next(k for k in ROWS2 if case.startswith(k))
        assert re.match(r"\w+", returns).group() == expected.get(key, "fmi2Error"), (case, returns)


#: the first cell of each row of fmi_status.status_codes(3) -> the test(s) above covering it
ROWS3 = {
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
    assert len(rows) == len(ROWS3)
    for case, returns, _ in rows:
        key = next((k for k in ROWS3 if case.startswith(k)), None)
        assert key is not None, case
        assert "fmi2" not in case + returns, case
        for name in [ROWS3[key]] if isinstance(ROWS3[key], str) else ROWS3[key]:
            assert name in globals(), name


WORKERS = {"2.0": worker2, "3.0": worker3}

if __name__ == "__main__" and sys.argv[1:2] == ["--worker"]:
    WORKERS[sys.argv[2]](*sys.argv[3:6])

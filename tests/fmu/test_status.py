"""The FMI 2.0 status-code contract (docs/importing.md, "Status codes"), row by row, through FMPy's
low-level API and raw calls into the FMU binaries, every instance created with loggingOn = false
(errors must reach the logger anyway).

The calls run in a worker subprocess (this file as a script) that writes one JSON record; the pytest
process only reads it. The table in docs/importing.md is parsed too: each of its rows must be one this
file checks (ROWS), so the docs cannot drift from the behaviour.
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
OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
NAN, INF = float("nan"), float("inf")


# ================================================================================ the worker (subprocess)
class Fmu:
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


def _check(fmu, what, *call, **kwargs):
    """{status, messages} of one call (tests/fmu/test_fmi3_status.py uses it too)."""
    n = len(fmu.messages)
    status, value = fmu.call(*call, **kwargs)
    return dict(what=what, status=status, value=value, messages=[m for _, _, m in fmu.since(n)],
                levels=[s for s, _, _ in fmu.since(n)])


def worker(fmu_dir: str, tmp: str, out_path: str) -> None:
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
        return Fmu(sinks, *fmus[model], name)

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
    e = new("CranePlant", "exit_error")
    e.call("setupExperiment", None, 0.0)
    e.call("enterInitializationMode")
    glue = [m for k, m in sys.modules.items() if k.startswith("_cranebrake_fmu_CranePlant_") and k.endswith(".CranePlant")]
    assert len(glue) == 1, glue

    def reject(self):
        raise ValueError("invalid parameter: L = 0.5 and g = 9.81 rejected by the test")
    glue[0].CranePlant.exit_initialization_mode = reject
    out["exit_error"] = _check(e, "exitInitializationMode", "exitInitializationMode")
    out["exit_error_step"] = _check(e, "doStep in the error state", "doStep", 0.0, 0.01)
    out["exit_error_get"] = _check(e, "getReal in the error state", "getReal", [e.vr["x_trolley"]])
    out["exit_error_reset"] = e.call("reset")[0]
    e.call("freeInstance")

    # -- fatal: an exception the glue did not expect, and a broken runtime object -------------------------
    for key, target in (("fatal_glue", "glue"), ("fatal_runtime", "runtime")):
        f = new("CranePlant", key)
        init(f)
        modules = [m for k, m in sys.modules.items() if k.startswith("_cranebrake_fmu_CranePlant_")
                   and k.endswith(".CranePlant" if target == "glue" else ".fmi2_runtime")]
        assert len(modules) == 1, list(modules)        # only this instance is alive
        if target == "glue":
            modules[0].CranePlant.do_step = lambda self, t, h: 1 / 0
        else:   # the C side holds the bound method: change the function's code in place
            modules[0].Runtime.do_step.__code__ = (lambda self, t, h: "not a status").__code__
        out[key] = _check(f, "doStep", "doStep", 0.0, 0.01)
        out[key + "_next"] = _check(f, "getReal", "getReal", [f.vr["x_trolley"]])
        f.raw("fmi2FreeInstance")

    # -- instantiate: GUID mismatch, bad resource locations, loggingOn false -----------------------------
    from fmpy.fmi2 import FMU2Slave
    unzipdir, md = fmus["CranePlant"]
    lib = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="CranePlant", instanceName="raw")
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
    odd_dir = extract(f"{fmu_dir}/CranePlant.fmu", unzipdir=str(odd))
    g = Fmu(sinks, odd_dir, fmus["CranePlant"][1], "odd")
    out["odd_folder"] = init(g)
    g.call("terminate")
    g.call("freeInstance")
    Path(out_path).write_text(json.dumps(out))


# ============================================================================================ pytest
@pytest.fixture(scope="module")
def status(fmu_build, tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("status_run")
    out = tmp / "status.json"
    proc = subprocess.run([sys.executable, __file__, "--worker", str(fmu_build), str(tmp / "x"), str(out)],
                          cwd=tmp, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"worker exit {proc.returncode}: {proc.stderr[-3000:]}"
    r = json.loads(out.read_text())
    r["stderr"] = proc.stderr
    return r


def _error(r, *words):
    assert r["status"] == ERROR, r
    assert r["levels"] and all(level == ERROR for level in r["levels"]), r
    text = " | ".join(r["messages"])
    for w in words:
        assert w in text, (w, text)


def test_success(status):
    assert status["success"] == OK and status["ok_after_errors"]["status"] == OK


def test_unknown_or_wrong_type_value_reference(status):
    _error(status["unknown_vr"], "fmi2GetReal", "999", "unknown value reference")
    _error(status["wrong_type"], "fmi2SetReal", "value reference 0", "e_stop", "Boolean")
    _error(status["wrong_type_get"], "fmi2GetInteger", "a_cmd", "Real")


def test_variable_that_may_not_be_set_now(status):
    _error(status["set_output"], "fmi2SetReal", "a_cmd", "output")
    _error(status["fixed_after_init"], "fmi2SetReal", "L", "fixed parameter", "after initialization")
    assert status["L_after"] == [0.5]


def test_call_in_the_wrong_state(status):
    _error(status["enter_twice"], "fmi2EnterInitializationMode", "step complete")
    _error(status["setup_late"], "fmi2SetupExperiment", "step complete")
    _error(status["get_instantiated"], "fmi2GetReal", "instantiated")
    _error(status["step_in_init"], "fmi2DoStep", "initialization mode")
    _error(status["step_after_terminate"], "fmi2DoStep", "terminated")


def test_invalid_parameter_values(status):
    _error(status["param_out_of_range"], "fmi2SetReal", "L = -1.0", "outside [0.001, 1000.0]")
    _error(status["param_inf"], "fmi2SetReal", "theta0 = inf", "not finite")


def test_parameter_set_rejected_at_exit_initialization(status):
    _error(status["exit_error"], "fmi2ExitInitializationMode", "invalid parameter", "L = 0.5")
    _error(status["exit_error_step"], "fmi2DoStep", "state error", "fmi2ExitInitializationMode failed")
    assert status["exit_error_get"]["status"] == OK and status["exit_error_reset"] == OK


def test_invalid_input_value_is_not_taken(status):
    _error(status["input_nan"], "fmi2SetReal", "v_trolley = nan", "value not taken")
    assert status["v_after_nan"] == [0.0]


def test_bad_step_size_leaves_the_state_unchanged(status):
    _error(status["step_zero"], "fmi2DoStep", "step size", "0.0")
    _error(status["step_nan"], "fmi2DoStep", "step size", "nan")
    assert status["last_time_status"] == OK and status["last_time"] == [0.01, 0.01]
    assert status["step_after_bad"]["status"] == OK


def test_optional_capabilities_not_declared(status):
    assert set(status["optional"].values()) == {ERROR}, status["optional"]
    text = " | ".join(status["optional_messages"])
    for name in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializedFMUstateSize", "fmi2GetDirectionalDerivative",
                 "fmi2SetRealInputDerivatives", "fmi2CancelStep"):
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
    for key, words in (("guid", ["GUID", "does not match"]), ("no_resources", ["bad resource location"]),
                       ("remote", ["remote host"]), ("bad_escape", ["bad escape"])):
        r = inst[key]
        assert r["null"], key
        assert r["levels"] == [ERROR] and all(w in r["messages"][0] for w in words), (key, r)
        # and on stderr, whatever loggingOn is
        assert any(line.startswith(f"CranePlant: fmi2Instantiate(raw_{key}) failed:") and all(w in line for w in words)
                   for line in status["stderr"].splitlines()), key
    for key in ("one_slash", "localhost"):
        assert not inst[key]["null"] and inst[key]["messages"] == [], (key, inst[key])


def test_resource_folder_that_needs_percent_encoding(status):
    assert status["odd_folder"] == OK


def test_terminate_free_reset(status):
    assert status["terminate"] == OK and status["free"] == OK
    assert status["reset"] == OK and status["reset_free"] == OK
    assert status["after_reset"] == [0.27, 0.0, 0.27]   # start values again (v0 had been set to 0.4)


# ------------------------------------------------------------------------------- the table in the docs
#: the first cell of each row of the status table in docs/importing.md -> the test(s) above covering it
ROWS = {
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
    assert len(rows) == len(ROWS), rows
    for case, returns in rows:
        key = next((k for k in ROWS if case.startswith(k)), None)
        assert key is not None, f"docs row {case!r} has no test in tests/test_fmi_status.py"
        assert all(name in globals() for name in ([ROWS[key]] if isinstance(ROWS[key], str) else ROWS[key]))
        assert re.match(r"(fmi2OK|fmi2Error|fmi2Fatal|NULL)\b", returns), returns
    expected = {"success": "fmi2OK", "the embedded Python runtime itself is broken": "fmi2Fatal",
                "fmi2Instantiate fails": "NULL", "fmi2Terminate / fmi2FreeInstance / fmi2Reset": "fmi2OK"}
    for case, returns in rows:
        key = next(k for k in ROWS if case.startswith(k))
        assert re.match(r"\w+", returns).group() == expected.get(key, "fmi2Error"), (case, returns)


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "--worker":
    worker(sys.argv[2], sys.argv[3], sys.argv[4])

"""CranePlant FMU: build, validation, accuracy, initial outputs, instances, errors.

The FMU is built once per session with ``build_fmu.py`` (in a subprocess, so
this process' module cache is not touched by the build).
"""
from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from scipy.integrate import solve_ivp

fmpy = pytest.importorskip("fmpy")

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2Error  # noqa: E402

from cranebrake_fmi.hosting import log_callbacks  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUTPUTS = ("x_trolley", "v_trolley", "theta", "dtheta", "x_payload", "v_payload")


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmu_build")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "--only", "CranePlant", "--no-ssp",
         "--build-dir", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    fmu = out / "CranePlant.fmu"
    assert fmu.exists(), proc.stdout
    return fmu


@pytest.fixture(scope="session")
def plant_unzipped(plant_fmu, tmp_path_factory) -> Path:
    return Path(extract(str(plant_fmu), unzipdir=str(tmp_path_factory.mktemp("fmu_unzip"))))


@pytest.fixture(scope="session")
def model_description(plant_fmu):
    return read_model_description(str(plant_fmu), validate=True)


class Instance:
    """Minimal FMI 2.0 CS driver around fmpy.FMU2Slave that records log messages."""

    def __init__(self, unzipdir: Path, md, name: str, logging_on: bool = True):
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        # the one logger dispatcher (cranebrake_fmi.hosting); keep the callbacks alive as long as the instance
        self._cb = cb = log_callbacks(self.messages, with_instance=False)[0]
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.time = 0.0

    def init(self, **params):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in params.items():
            if isinstance(value, bool):
                self.fmu.setBoolean([self.vr[name]], [value])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])
        self.fmu.exitInitializationMode()
        return self

    def outputs(self) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in OUTPUTS]))

    def step(self, a: float, h: float):
        self.fmu.setReal([self.vr["a_trolley"]], [float(a)])
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


# -------------------------------------------------------- independent reference
def reference(a_seq, h, L=0.5, g=9.81, state0=(0.0, 0.27, 0.0, 0.0), nonlinear=False,
              damping=0.0):
    """ZOH reference written independently of cranebrake.plant: one solve_ivp per step.

    The nonlinear case uses Radau (implicit) rather than the plant's DOP853 so
    that agreement is not an artefact of running the same integrator twice.
    """

    def rhs(_t, s, a):
        x, v, th, om = s
        if nonlinear:
            dom = -(g / L) * np.sin(th) - damping * om + (a / L) * np.cos(th)
        else:
            dom = -(g / L) * th - damping * om + a / L
        return [v, a, om, dom]

    def out(s):
        x, v, th, om = s
        if nonlinear:
            return [x, v, th, om, x - L * np.sin(th), v - L * om * np.cos(th)]
        return [x, v, th, om, x - L * th, v - L * om]

    s = np.array(state0, dtype=float)
    rows = [out(s)]
    for a in a_seq:
        sol = solve_ivp(rhs, (0.0, h), s, method="Radau" if nonlinear else "DOP853",
                        rtol=1e-12, atol=1e-14, args=(a,))
        s = sol.y[:, -1]
        rows.append(out(s))
    return np.array(rows)


def test_input(n, h):
    """Non-trivial piecewise-constant acceleration: sine + pulse + brake."""
    t = np.arange(n) * h
    return 0.9 * np.sin(2 * np.pi * 0.7 * t) + np.where((t > 0.3) & (t < 0.8), 0.5, 0.0) \
        - np.where(t > 1.5, 0.9, 0.0)


test_input.__test__ = False  # not a pytest test


def run_fmu(unzipdir, md, a_seq, h, name="p", **params):
    inst = Instance(unzipdir, md, name).init(**params)
    rows = [inst.outputs()]
    for a in a_seq:
        inst.step(a, h)
        rows.append(inst.outputs())
    inst.close()
    return np.array(rows)


# -------------------------------------------------------------------- tests
def test_fmpy_validate_clean(plant_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(plant_fmu)) == []
    cli = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(plant_fmu)],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0 and "No problems found" in cli.stdout, cli.stdout + cli.stderr


def test_model_description_metadata(plant_fmu, model_description):
    md = model_description
    assert md.coSimulation.needsExecutionTool is False
    units = {u.name for u in md.unitDefinitions}
    assert {"m", "m/s", "m/s2", "rad", "rad/s", "1/s"} <= units
    assert float(md.defaultExperiment.startTime) == 0.0
    assert float(md.defaultExperiment.stopTime) == pytest.approx(3.58)   # = cosim's default run (issue 13)
    assert float(md.defaultExperiment.stepSize) == pytest.approx(0.001)
    by_name = {v.name: v for v in md.modelVariables}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
        if v.causality == "output":
            assert v.initial == "exact", v.name
    assert by_name["a_trolley"].causality == "input"
    assert by_name["nonlinear"].type == "Boolean"
    assert by_name["nonlinear"].variability == "fixed"
    assert float(by_name["L"].start) == 0.5 and float(by_name["v0"].start) == 0.27
    assert float(by_name["damping"].min) == 0.0
    assert float(by_name["L"].min) > 0.0
    # Start values of the (exact) outputs = initial state for default parameters.
    assert float(by_name["v_trolley"].start) == 0.27
    assert float(by_name["v_payload"].start) == 0.27
    with zipfile.ZipFile(plant_fmu) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("modelDescription.xml"))
    # the native C FMU: sources and binaries, no Python of any kind (tests/fmu/test_native_fmu.py checks the rest)
    assert "sources/cb_plant.c" in names and "sources/model.c" in names
    assert not [n for n in names if n.startswith("resources/") or n.endswith((".py", ".pyc"))]
    assert root.get("version") and root.get("license") == "MIT" and root.get("copyright")
    ubm = {u.get("name"): u.find("BaseUnit").attrib for u in root.find("UnitDefinitions")}
    assert ubm["m/s2"] == {"m": "1", "s": "-2"}
    assert ubm["1/s"] == {"s": "-1"}


@pytest.mark.parametrize("h", [1e-3, 1e-2])
@pytest.mark.parametrize("case", [
    dict(nonlinear=False),
    dict(nonlinear=False, damping=0.3, theta0=0.05, dtheta0=-0.1, L=0.8),
    dict(nonlinear=True, theta0=0.6, dtheta0=0.2),
], ids=["linear", "linear-damped", "nonlinear"])
def test_against_independent_integration(plant_unzipped, model_description, h, case):
    T = 2.0
    n = int(round(T / h))
    a_seq = test_input(n, h)
    L = case.get("L", 0.5)
    params = dict(L=L, g=9.81, x0=0.1, v0=0.27, theta0=case.get("theta0", 0.0),
                  dtheta0=case.get("dtheta0", 0.0), nonlinear=case["nonlinear"],
                  damping=case.get("damping", 0.0))
    got = run_fmu(plant_unzipped, model_description, a_seq, h, **params)
    ref = reference(a_seq, h, L=L, g=9.81,
                    state0=(0.1, 0.27, params["theta0"], params["dtheta0"]),
                    nonlinear=case["nonlinear"], damping=params["damping"])
    assert got.shape == ref.shape == (n + 1, 6)
    assert np.all(np.isfinite(got))
    tol = 1e-9
    err = np.max(np.abs(got - ref), axis=0)
    assert np.all(err < tol), dict(zip(OUTPUTS, err))
    # The input really excites the pendulum.
    assert np.ptp(got[:, 2]) > 0.02


def test_nonlinear_differs_from_linear_at_large_angle(plant_unzipped, model_description):
    a_seq = np.zeros(500)
    lin = run_fmu(plant_unzipped, model_description, a_seq, 1e-3, theta0=0.8, nonlinear=False)
    non = run_fmu(plant_unzipped, model_description, a_seq, 1e-3, theta0=0.8, nonlinear=True)
    assert np.max(np.abs(lin[:, 2] - non[:, 2])) > 1e-2


@pytest.mark.parametrize("nonlinear", [False, True])
def test_outputs_at_t0_are_initial_state(plant_unzipped, model_description, nonlinear):
    L, x0, v0, th0, om0 = 0.8, 0.1, 0.2, 0.05, -0.1
    inst = Instance(plant_unzipped, model_description, "p0").init(
        L=L, x0=x0, v0=v0, theta0=th0, dtheta0=om0, nonlinear=nonlinear)
    out = dict(zip(OUTPUTS, inst.outputs()))
    inst.close()
    assert out["x_trolley"] == x0 and out["v_trolley"] == v0
    assert out["theta"] == th0 and out["dtheta"] == om0
    if nonlinear:
        assert out["x_payload"] == pytest.approx(x0 - L * math.sin(th0), abs=1e-15)
        assert out["v_payload"] == pytest.approx(v0 - L * om0 * math.cos(th0), abs=1e-15)
    else:
        assert out["x_payload"] == pytest.approx(x0 - L * th0, abs=1e-15)
        assert out["v_payload"] == pytest.approx(v0 - L * om0, abs=1e-15)


def test_default_start_values_and_simulate_fmu(plant_fmu):
    res = fmpy.simulate_fmu(str(plant_fmu), stop_time=1.0, step_size=1e-3, output_interval=1e-3)
    assert res["time"][0] == 0.0 and res["time"][-1] == pytest.approx(1.0)
    assert res["v_trolley"][0] == 0.27
    # No input -> constant velocity, no swing.
    assert res["x_trolley"][-1] == pytest.approx(0.27, abs=1e-12)
    assert np.max(np.abs(res["theta"])) == 0.0


def test_two_instances_in_one_process_are_independent(plant_unzipped, model_description,
                                                      tmp_path):
    from cranebrake.plant import CranePlantModel

    # Second instance loads from a second extraction of the same FMU as well.
    h, n = 1e-2, 150
    a1, a2 = test_input(n, h), -0.5 * np.ones(n)
    i1 = Instance(plant_unzipped, model_description, "p1").init(L=0.5)
    i2 = Instance(plant_unzipped, model_description, "p2").init(L=1.2, nonlinear=True, v0=0.0)
    m1 = CranePlantModel(L=0.5, v0=0.27)
    m2 = CranePlantModel(L=1.2, v0=0.0, nonlinear=True)
    for k in range(n):  # interleaved stepping
        i1.step(a1[k], h)
        i2.step(a2[k], h)
        m1.step(a1[k], h)
        m2.step(a2[k], h)
        if k % 25 == 0 or k == n - 1:
            np.testing.assert_allclose(i1.outputs(), m1.output_vector(), rtol=0, atol=1e-12)
            np.testing.assert_allclose(i2.outputs(), m2.output_vector(), rtol=0, atol=1e-12)
    i1.close()
    i2.close()
    # Alone, instance 1 gives the same trajectory.
    alone = run_fmu(plant_unzipped, model_description, a1, h, L=0.5)
    np.testing.assert_allclose(alone[-1], m1.output_vector(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name,value", [
    ("L", -1.0), ("L", 0.0), ("L", float("nan")), ("g", 0.0), ("g", float("inf")),
    ("damping", -0.1), ("x0", float("nan")), ("theta0", float("-inf")),
])
def test_bad_parameter_reports_error_without_crash(plant_unzipped, model_description,
                                                   name, value):
    """fmi2SetReal refuses the value (fmi2Error, logged with name and value); the start value stays."""
    inst = Instance(plant_unzipped, model_description, f"bad_{name}")
    with pytest.raises(FMICallException) as exc:
        inst.init(**{name: value})
    assert exc.value.status == fmi2Error
    errors = [m for s, _, m in inst.messages if s == 3]  # fmi2Error
    assert errors, inst.messages
    assert name in errors[0] and repr(value) in errors[0], errors[0]
    start = next(v.start for v in model_description.modelVariables if v.name == name)
    assert inst.fmu.getReal([inst.vr[name]]) == [float(start)]
    inst.fmu.exitInitializationMode()                  # initialization goes on with the start value
    out0 = inst.outputs()
    assert np.all(np.isfinite(out0))
    inst.step(0.1, 1e-3)
    assert np.all(np.isfinite(inst.outputs()))
    inst.close()


def test_non_finite_input_is_refused_and_keeps_outputs(plant_unzipped, model_description):
    inst = Instance(plant_unzipped, model_description, "nan_input").init()
    inst.step(0.5, 1e-2)
    before = inst.outputs()
    with pytest.raises(FMICallException) as exc:
        inst.step(float("nan"), 1e-2)                  # refused by fmi2SetReal: no step taken
    assert exc.value.status == fmi2Error
    assert any("a_trolley" in m and "nan" in m for s, _, m in inst.messages if s == 3)
    np.testing.assert_array_equal(inst.outputs(), before)
    assert inst.fmu.getReal([inst.vr["a_trolley"]]) == [0.5]   # the value was not taken
    inst.time -= 1e-2  # the refused step did not advance
    inst.step(-0.5, 1e-2)  # the instance is still usable
    assert np.all(np.isfinite(inst.outputs()))
    inst.close()


def test_fmu_runs_without_python_code(plant_fmu, tmp_path):
    """In a fresh process the native FMU runs and imports no Python module of ours (nothing named cranebrake, no
    bundled package)."""
    script = textwrap.dedent(f"""
        import sys
        from fmpy import extract, simulate_fmu
        d = extract({str(plant_fmu)!r}, unzipdir={str(tmp_path / 'u')!r})
        res = simulate_fmu(d, stop_time=0.1, output_interval=0.01)
        assert not any(k == "cranebrake" or k.startswith(("cranebrake.", "_cranebrake_fmu_")) for k in sys.modules)
        print(res['v_trolley'][-1])
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout.split()[-1]) == pytest.approx(0.27)


def test_plant_model_validation():
    from cranebrake.plant import CranePlantModel

    for kw, word in [(dict(L=0.0), "L"), (dict(g=-9.81), "g"), (dict(damping=-1.0), "damping"),
                     (dict(L=float("nan")), "L"), (dict(v0=float("inf")), "v0")]:
        with pytest.raises(ValueError, match=word):
            CranePlantModel(**kw)
    m = CranePlantModel()
    for a, h, word in [(float("nan"), 1e-3, "a_trolley"), (0.0, 0.0, "h"),
                       (0.0, -1e-3, "h"), (0.0, float("inf"), "h")]:
        with pytest.raises(ValueError, match=word):
            m.step(a, h)
    assert np.all(m.state == [0.0, 0.0, 0.0, 0.0])

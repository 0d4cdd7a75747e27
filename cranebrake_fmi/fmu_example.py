"""The closed-loop example on each FMU's documentation page: planner and plant with FMPy, an e-stop that brakes.

:func:`closed_loop_example` returns the Python code, per FMI version (FMPy's ``FMU2Slave`` / ``FMU3Slave``
calls). It is run as printed by tests/fmu/test_fmu_docs.py, in the folder that holds both FMUs; it leaves the
recorded rows in ``rows``. The order is the contract's (plant outputs -> planner inputs -> read ``a_cmd``
-> plant input -> step both).
"""
from __future__ import annotations

_API = {2: dict(module="fmpy.fmi2", slave="FMU2Slave", get="getReal", set="setReal",
                init="fmu.setupExperiment(startTime=0.0)\n    fmu.enterInitializationMode()"),
        3: dict(module="fmpy.fmi3", slave="FMU3Slave", get="getFloat64", set="setFloat64",
                init="fmu.enterInitializationMode(startTime=0.0)")}

_TEMPLATE = '''\
# Run in the folder that holds CranePlant.fmu and CraneBrakePlanner.fmu (FMI {version}.0).
from fmpy import extract, read_model_description
from {module} import {slave}


def load(path, name, **parameters):
    """An initialised instance of the FMU and {{variable name: value reference}}."""
    md = read_model_description(path)
    fmu = {slave}(guid=md.guid, unzipDirectory=extract(path), instanceName=name,
                    modelIdentifier=md.coSimulation.modelIdentifier)
    vr = {{v.name: v.valueReference for v in md.modelVariables}}
    fmu.instantiate()
    {init}
    fmu.{set}([vr[n] for n in parameters], list(parameters.values()))
    fmu.exitInitializationMode()
    return fmu, vr


plant, p = load("CranePlant.fmu", "plant", L=0.5, v0=0.27)  # cruising at 0.27 m/s
planner, q = load("CraneBrakePlanner.fmu", "planner", L=0.5, a_max=0.9)
h, t_estop, rows = 0.001, 1.0, []  # 1 ms step, e-stop at 1 s
measured = [p[n] for n in ("v_trolley", "theta", "dtheta")]
for k in range(3001):
    t = k * h
    v, theta, dtheta = plant.{get}(measured)  # the plant's state at t
    planner.setBoolean([q["e_stop"]], [t >= t_estop])
    planner.{set}([q["v_trolley"], q["theta"], q["dtheta"]], [v, theta, dtheta])
    a_cmd = planner.{get}([q["a_cmd"]])[0]  # read after the inputs are set
    (braking,) = planner.getBoolean([q["braking"]])
    plant.{set}([p["a_trolley"]], [a_cmd])  # held over [t, t + h)
    rows.append((t, a_cmd, braking, v, plant.{get}([p["x_payload"]])[0]))
    planner.doStep(t, h)
    plant.doStep(t, h)
stop_time, X = planner.{get}([q["stop_time"], q["safety_limit"]])
for fmu in (planner, plant):
    fmu.terminate()
    fmu.freeInstance()

k_e = round(t_estop / h)
stop = [r for r in rows if r[2]]  # the rows while braking
print(f"a_cmd {{rows[k_e - 1][1]:g}} m/s2 at t = {{rows[k_e - 1][0]:.3f}} s, "
      f"{{stop[0][1]:g}} m/s2 from t = {{stop[0][0]:.3f}} s; at rest at {{stop[-1][0] + h:.3f}} s "
      f"(stop_time {{stop_time:.3f}} s after the e-stop)")
print(f"payload {{max(r[4] for r in rows) - rows[k_e][4]:.4f}} m past its e-stop position "
      f"(X = {{X:.4f}} m); trolley speed at the end {{rows[-1][3]:.1g}} m/s")
'''


def closed_loop_example(fmi_version: int) -> str:
    """The example's Python code for the FMUs of FMI `fmi_version` (2 or 3)."""
    if fmi_version not in _API:
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    return _TEMPLATE.format(version=fmi_version, **_API[fmi_version])

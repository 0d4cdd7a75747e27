"""libcosim / FMPy engines on the CranePlant FMU and on the full SSP (planner, plant, e-stop schedule)."""
from __future__ import annotations

import zipfile

import numpy as np
import pytest

pytest.importorskip("fmpy")
pytest.importorskip("libcosimpy")

from cranebrake.plant import CranePlantModel  # noqa: E402

from cranebrake_fmi.fmu_build.sources import FMU_SRC, SSD_PATH  # noqa: E402
from cranebrake_fmi.fmu_build.ssp import check_ssd, ssd_bytes  # noqa: E402

PLANT_ONLY_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="PlantOnly">
  <ssd:System name="PlantOnly">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/CranePlant.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x_trolley" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v_trolley" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="theta" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p">
                <ssv:Parameters>
                  <ssv:Parameter name="L"><ssv:Real value="0.7"/></ssv:Parameter>
                  <ssv:Parameter name="v0"><ssv:Real value="0.27"/></ssv:Parameter>
                  <ssv:Parameter name="nonlinear"><ssv:Boolean value="false"/></ssv:Parameter>
                  <ssv:Parameter name="a_trolley"><ssv:Real value="-0.5"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
</ssd:SystemStructureDescription>
"""


@pytest.fixture(scope="module")
def built(fmu_build, tmp_path_factory):
    out = fmu_build
    ssp = tmp_path_factory.mktemp("engines") / "plant_only.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", PLANT_ONLY_SSD)
        z.write(out / "CranePlant.fmu", "resources/CranePlant.fmu")
    return out, ssp


def model_run(a_seq, h, **kw):
    m = CranePlantModel(**kw)
    rows = [m.output_vector()]
    for a in a_seq:
        m.step(a, h)
        rows.append(m.output_vector())
    return np.array(rows)


def test_repo_ssd_is_valid_ssp10(built):
    out, _ = built
    sources = check_ssd(ssd_bytes(SSD_PATH), out)
    assert sources == ["resources/CraneBrakePlanner.fmu", "resources/CranePlant.fmu", "resources/EStopSchedule.fmu"]


def test_libcosim_plant_only_ssp(built):
    from cranebrake_fmi.libcosim_engine import run_ssp_libcosim

    _, ssp = built
    h = 1e-3
    r = run_ssp_libcosim(ssp, step=h, stop_time=1.0, events=[(0.5, "plant.a_trolley", 0.3)])
    a_seq = np.where(np.arange(1000) * h >= 0.5 - 1e-12, 0.3, -0.5)
    ref = model_run(a_seq, h, L=0.7, v0=0.27)
    assert r["time"][0] == 0.0 and r["time"][-1] == pytest.approx(1.0) and len(r["time"]) == 1001
    for i, name in enumerate(("x_trolley", "v_trolley", "theta", "dtheta", "x_payload",
                              "v_payload")):
        np.testing.assert_allclose(r[f"plant.{name}"], ref[:, i], rtol=0, atol=1e-12,
                                   err_msg=name)


def test_libcosim_initial_values_override_bindings(built):
    from cranebrake_fmi.libcosim_engine import run_ssp_libcosim

    _, ssp = built
    r = run_ssp_libcosim(ssp, step=1e-2, stop_time=0.1,
                         initial_values={"plant.a_trolley": 0.0, "plant.nonlinear": True,
                                         "plant.v0": 0.1},
                         record=["plant.v_trolley", "plant.x_trolley"])
    assert set(r) == {"time", "plant.v_trolley", "plant.x_trolley"}
    np.testing.assert_allclose(r["plant.v_trolley"], 0.1, atol=1e-15)
    np.testing.assert_allclose(r["plant.x_trolley"], 0.1 * r["time"], atol=1e-14)


def test_libcosim_loose_fmus_two_instances(built):
    from cranebrake_fmi.libcosim_engine import run_fmus_libcosim

    out, _ = built
    fmu = out / "CranePlant.fmu"
    r = run_fmus_libcosim({"p1": fmu, "p2": fmu}, [("p1.v_trolley", "p2.a_trolley")],
                          step=1e-2, stop_time=0.5, initial_values={"p1.a_trolley": -0.5})
    np.testing.assert_allclose(r["p1.v_trolley"], 0.27 - 0.5 * r["time"], atol=1e-14)
    # Jacobi coupling: p2 sees p1's output from the previous communication point.
    v1 = r["p1.v_trolley"]
    v2_expected = 0.27 + np.concatenate([[0.0], np.cumsum(v1[:-1] * 1e-2)])
    np.testing.assert_allclose(r["p2.v_trolley"], v2_expected, atol=1e-13)


def test_fmpy_plant_only_ssp(built):
    from cranebrake_fmi.fmpy_engine import run_ssp_fmpy

    _, ssp = built
    h = 1e-2
    r = run_ssp_fmpy(ssp, step=h, stop_time=0.5)
    assert len(r) == 50 and r["time"][0] == pytest.approx(h) and r["time"][-1] == pytest.approx(0.5)
    ref = model_run(-0.5 * np.ones(50), h, L=0.7, v0=0.27)  # bindings applied
    np.testing.assert_allclose(r["plant.v_trolley"], ref[1:, 1], atol=1e-12)
    np.testing.assert_allclose(r["plant.theta"], ref[1:, 2], atol=1e-12)


def test_full_ssp_both_engines(built):
    """Plumbing of the planner+plant SSP in both engines (not planner quality)."""
    out, _ = built
    ssp = out / "CraneBrake.ssp"
    if not (FMU_SRC / "CraneBrakePlanner.py").exists():
        pytest.skip("fmu_src/CraneBrakePlanner.py not written yet")
    assert ssp.exists()
    from cranebrake_fmi.fmpy_engine import run_ssp_fmpy
    from cranebrake_fmi.libcosim_engine import run_ssp_libcosim

    h = 1e-3
    # libcosim, e-stop during initialisation: braking from t = 0 on.
    r = run_ssp_libcosim(ssp, step=h, stop_time=0.2, e_stop_time=0.0)
    assert r["planner.braking"][1]  # the planner latches e_stop in do_step
    assert r["planner.a_cmd"][1] < 0.0
    assert r["plant.v_trolley"][-1] < 0.27
    for k, v in r.items():
        assert np.all(np.isfinite(v.astype(float))), k
    # libcosim, e-stop at 0.1 s through the override manipulator (planner.e_stop is wired to the schedule, whose
    # e-stop at 1 s comes after this run; the override replaces the connection's value).
    r = run_ssp_libcosim(ssp, step=h, stop_time=0.2, e_stop_time=0.1)
    k_e = int(round(0.1 / h))
    assert not np.any(r["planner.braking"][:k_e + 1])
    assert np.all(r["planner.braking"][k_e + 1:])
    np.testing.assert_allclose(r["plant.v_trolley"][:k_e + 1], 0.27, atol=1e-15)
    # FMPy: e_stop is the schedule's (the SSD's demonstration e-stop at 1 s, moved after the run); a_ref
    # passed through.
    f = run_ssp_fmpy(ssp, step=h, stop_time=1.0, initial_values={"planner.a_ref": 0.1, "estop.e_stop_time": 2.0})
    assert not np.any(f["planner.braking"])
    np.testing.assert_allclose(f["planner.a_cmd"], 0.1, atol=1e-12)
    # First step: plant.a_trolley is still the connector's initial 0.0.
    assert f["plant.v_trolley"][-1] == pytest.approx(0.27 + 0.1 * (1.0 - h), abs=1e-12)


def test_two_instances_of_each_fmu_in_one_process(built):
    out, _ = built
    if not (out / "CraneBrakePlanner.fmu").exists():
        pytest.skip("planner FMU not built yet")
    from cranebrake_fmi.libcosim_engine import run_fmus_libcosim

    fmus = {"planner1": out / "CraneBrakePlanner.fmu", "planner2": out / "CraneBrakePlanner.fmu",
            "plant1": out / "CranePlant.fmu", "plant2": out / "CranePlant.fmu"}
    conns = []
    for i in "12":
        conns += [(f"planner{i}.a_cmd", f"plant{i}.a_trolley")]
        conns += [(f"plant{i}.{v}", f"planner{i}.{v}") for v in ("v_trolley", "theta", "dtheta")]
    r = run_fmus_libcosim(fmus, conns, step=1e-3, stop_time=0.3,
                          initial_values={"planner1.a_ref": 0.2, "plant1.v0": 0.0,
                                          "plant2.v0": 0.27},
                          events=[(0.1, "planner2.e_stop", True)])
    # Loop 1 follows a_ref, loop 2 brakes from 0.1 s: no cross-talk.
    assert not np.any(r["planner1.braking"])
    # libcosim transfers a_cmd during initialisation: a_ref acts from t = 0.
    assert r["plant1.v_trolley"][-1] == pytest.approx(0.2 * 0.3, abs=1e-9)
    assert np.all(r["planner2.braking"][102:])
    assert r["plant2.v_trolley"][-1] < 0.27

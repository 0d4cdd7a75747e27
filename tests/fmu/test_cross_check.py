"""FMI cross-check artefacts written by build_fmu.py (build/cross-check/<Model>/).

Each FMU is re-run alone the way a cross-check importer runs it -- its _in.csv and _ref.opt read with
FMPy's cross-check readers, ``fmpy.simulate_fmu`` with ``output_interval = StepSize`` -- and must
reproduce its _ref.csv.  The tests also pin down how FMPy applies the inputs (at t_k, held over
[t_k, t_{k+1})) and when it samples the planner's direct-feedthrough output.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.util import read_csv, read_ref_opt_file  # noqa: E402

from cranebrake_fmi.fmu_build.cross_check import CROSS_CHECK_DIR, CROSS_CHECK_E_STOP_TIME, CROSS_CHECK_OPTIONS  # noqa: E402

MODELS = ("CranePlant", "CraneBrakePlanner")
TOL = 1e-12


@pytest.fixture(scope="module")
def cross_check(fmu_build):
    return fmu_build


def _variables(fmu: Path, causality: str) -> list[str]:
    return [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == causality]


def _rerun(folder: Path, model: str):
    opts = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    signals = read_csv(folder / f"{model}_in.csv")
    return opts, signals, simulate_fmu(str(folder / f"{model}.fmu"), start_time=opts["StartTime"],
                                       stop_time=opts["StopTime"], output_interval=opts["StepSize"],
                                       relative_tolerance=opts["RelTol"], input=signals)


@pytest.mark.parametrize("model", MODELS)
def test_artefacts_follow_the_cross_check_layout(cross_check, model):
    folder = cross_check / CROSS_CHECK_DIR / model
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted([f"{model}.fmu", f"{model}_in.csv", f"{model}_ref.csv", f"{model}_ref.opt"])
    assert (folder / f"{model}.fmu").read_bytes() == (cross_check / f"{model}.fmu").read_bytes()
    opts = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    assert opts == CROSS_CHECK_OPTIONS
    fmu = folder / f"{model}.fmu"
    inputs, outputs = _variables(fmu, "input"), _variables(fmu, "output")
    signals, ref = read_csv(folder / f"{model}_in.csv"), read_csv(folder / f"{model}_ref.csv")
    assert list(signals.dtype.names) == ["time", *inputs]          # every input, nothing else
    assert list(ref.dtype.names) == ["time", *outputs]             # every output
    n = round((opts["StopTime"] - opts["StartTime"]) / opts["StepSize"]) + 1
    for table in (signals, ref):
        assert len(table) == n
        np.testing.assert_array_equal(table["time"], opts["StartTime"] + np.arange(n) * opts["StepSize"])
    for p in folder.glob("*.csv"):
        assert p.stat().st_size < 1_000_000, f"{p.name}: cross-check rules cap CSVs at 1 MB"


@pytest.mark.parametrize("model", MODELS)
def test_simulate_fmu_reproduces_the_reference(cross_check, model):
    folder = cross_check / CROSS_CHECK_DIR / model
    ref = read_csv(folder / f"{model}_ref.csv")
    _, _, result = _rerun(folder, model)
    assert len(result) == len(ref)
    np.testing.assert_array_equal(result["time"], ref["time"])
    for name in ref.dtype.names[1:]:
        err = np.abs(result[name].astype(float) - ref[name]).max()
        assert err <= TOL, f"{model}.{name}: max |result - ref| = {err:.3g}"


def test_plant_inputs_are_held_over_each_step(cross_check):
    """FMPy sets a_trolley(t_k) before doStep(t_k): the plant reference equals the library model
    driven by the same zero-order-held samples (so no interpolation inside a step, no shift)."""
    from cranebrake.plant import CranePlantModel

    folder = cross_check / CROSS_CHECK_DIR / "CranePlant"
    signals, ref = read_csv(folder / "CranePlant_in.csv"), read_csv(folder / "CranePlant_ref.csv")
    md = read_model_description(str(folder / "CranePlant.fmu"))
    start = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    model = CranePlantModel(**{k: (v == "true" if k == "nonlinear" else float(v)) for k, v in start.items()})
    t, a = signals["time"], signals["a_trolley"]
    rows = [model.output_vector()]
    for k in range(len(t) - 1):
        model.step(a[k], t[k + 1] - t[k])
        rows.append(model.output_vector())
    rows = np.array(rows)
    names = list(model.outputs())
    for j, name in enumerate(names):
        assert np.abs(rows[:, j] - ref[name]).max() <= TOL, name
    assert np.any(a != 0.0) and a.min() == pytest.approx(-0.9)     # a braking profile, not a constant


def test_signals_are_one_closed_loop(cross_check):
    """The planner's measured inputs are the plant's reference outputs (same closed loop, same grid)."""
    cc = cross_check / CROSS_CHECK_DIR
    planner_in = read_csv(cc / "CraneBrakePlanner" / "CraneBrakePlanner_in.csv")
    plant_ref = read_csv(cc / "CranePlant" / "CranePlant_ref.csv")
    for name in ("v_trolley", "theta", "dtheta"):
        assert np.abs(planner_in[name] - plant_ref[name]).max() <= TOL, name
    e_stop = planner_in["e_stop"]
    assert set(np.unique(e_stop)) == {0.0, 1.0}
    assert planner_in["time"][np.argmax(e_stop)] == CROSS_CHECK_E_STOP_TIME


def test_simulate_fmu_samples_a_cmd_before_setting_the_next_inputs(cross_check):
    """FMPy records the outputs at t_{k+1} right after doStep, before the inputs of t_{k+1} are set.

    In the closed loop (set inputs, then read a_cmd) the planner reacts at t_e = 1 s: the plant's
    a_trolley input is already -0.9 there. In the cross-check run the reference a_cmd at t_e is still
    0 (the getter saw e_stop = false) and braking shows from t_e + h: a get-before-set importer sees
    the e-stop one step later. Importers must therefore use FMPy's order to match _ref.csv.
    """
    cc = cross_check / CROSS_CHECK_DIR
    closed_loop_cmd = read_csv(cc / "CranePlant" / "CranePlant_in.csv")["a_trolley"]
    ref = read_csv(cc / "CraneBrakePlanner" / "CraneBrakePlanner_ref.csv")
    k = int(np.flatnonzero(ref["time"] == CROSS_CHECK_E_STOP_TIME)[0])
    assert closed_loop_cmd[k] == pytest.approx(-0.9)
    assert np.all(ref["a_cmd"][:k + 1] == 0.0) and np.all(ref["braking"][:k + 1] == 0.0)
    assert ref["a_cmd"][k + 1] == pytest.approx(-0.9) and ref["braking"][k + 1] == 1.0
    assert ref["plan_feasible"][-1] == 1.0 and ref["safety_limit"][-1] > 0.0
    assert 1.0 < ref["stop_time"][-1] < 2.5


def test_default_simulate_fmu_would_coarsen_the_step(cross_check):
    """Why the re-run passes output_interval: FMPy ignores step_size for co-simulation and, from the
    DefaultExperiment step, doubles the communication step until there are at most 1000 steps."""
    folder = cross_check / CROSS_CHECK_DIR / "CranePlant"
    opts = read_ref_opt_file(str(folder / "CranePlant_ref.opt"))
    signals = read_csv(folder / "CranePlant_in.csv")
    result = simulate_fmu(str(folder / "CranePlant.fmu"), stop_time=opts["StopTime"],
                          step_size=opts["StepSize"], input=signals)
    assert len(result) < len(signals)
    assert np.diff(result["time"]).min() > 1.5 * opts["StepSize"]

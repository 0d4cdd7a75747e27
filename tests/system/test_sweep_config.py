"""A sweep config is validated whole before any scenario runs: a bad value, family, key or combination
exits 2 naming the key and the value, with no FMU build, no Dask cluster and no result file."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cranebrake_fmi import engines, sweep, sweep_run
from cranebrake_fmi.scenario import Scenario

ROOT = Path(__file__).resolve().parents[2]
GOOD = "[scenario]\nestop_time = 0.1\nstep = 0.01\nsim_end = 3.0\n"


@pytest.fixture
def nothing_runs(monkeypatch):
    """Every way a sweep starts work (FMU build, cluster, scenarios) recorded instead of done."""
    calls = []
    monkeypatch.setattr(engines, "ensure_built", lambda *a, **k: calls.append("ensure_built"))
    monkeypatch.setattr(sweep_run, "_connect", lambda *a, **k: calls.append("cluster"))
    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **k: calls.append("run_sweep"))
    monkeypatch.setattr(sweep, "run_scenario", lambda *a, **k: calls.append("scenario"))
    return calls


@pytest.mark.parametrize("toml, words", [
    ("[sweep]\nlength = [-0.5, 1.0]\n", ["[sweep] length", "-0.5"]),
    ("[sweep]\nlength = [1.0, 0.5]\nfamily = [\"steps\", \"zv\"]\n", ["[sweep] family", "'zv'"]),
    ("[scenario]\nfamily = \"zv\"\n", ["[scenario] family", "'zv'"]),
    ("[scenario]\nshaper = \"steps\"\n", ["'shaper' (removed in 0.2.0: use family)"]),   # no alias any more
    ("[scenario]\naccel = 0.9\n", ["'accel' (removed in 0.2.0: use a_max)"]),
    ("[scenario]\nvmax = 0.3\n", ["'vmax' (removed in 0.2.0: use v_max)"]),
    ("[scenario]\nstop_time = 3.0\n", ["'stop_time' (removed in 0.2.0: use sim_end)"]),
    ("[sweep]\ninputs = [4, 13]\n", ["[sweep] inputs", "13"]),
    ("[scenario]\nv_max = -0.2\n", ["[scenario] v_max", "-0.2"]),
    ("[sweep]\nspeed = [0.2, nan]\n", ["[sweep] speed", "nan"]),
    ("[scenario]\na_mx = 0.9\n", ["'a_mx' (did you mean a_max"]),
    ("[sweep]\nfamly = [\"poly\"]\n", ["'famly' (did you mean family?)"]),
    # between fields: every combination is checked, not only the first
    ("[scenario]\nsim_end = 3.0\n[sweep]\nestop_time = [1.0, 5.0]\n",
     ["estop_time = 5.0", "sim_end must be > estop_time", "3.0"]),
])
def test_bad_config_exits_2_before_anything_runs(toml, words, tmp_path, capsys, nothing_runs):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(GOOD + toml if toml.startswith("[sweep]") else toml)
    out, plots = tmp_path / "out.csv", tmp_path / "plots"
    from cranebrake.cli import main
    code = main(["sweep", str(cfg), "--workers", "2", "--build-dir", str(tmp_path / "build"), "--out", str(out),
                 "--plot", str(plots), "--json", "--no-progress"])
    captured = capsys.readouterr()
    assert code == 2
    for word in words:
        assert word in captured.err, captured.err
    assert str(cfg) in captured.err
    assert nothing_runs == []
    assert captured.out == "" and not out.exists() and not plots.exists()


def test_unknown_key_hints_use_the_quantities_names():
    with pytest.raises(ValueError) as err:
        sweep.parse_config({"scenario": {"amax": 0.9, "vmx": 0.1, "sim_nd": 2.0}})
    text = str(err.value)
    assert "'amax' (did you mean a_max" in text and "'vmx' (did you mean v_max?)" in text
    assert "'sim_nd' (did you mean sim_end" in text
    known = text.split("known: ")[1]
    assert known.split(", ") == ["length", "speed", "a_max", "gravity", "v_max", "family", "inputs", "estop_time",
                                 "step", "sim_end", "nonlinear", "robust", "rear_limit"]
    for alias in ("accel", "vmax", "shaper", "stop_time"):
        assert not re.search(rf"\b{alias}\b", text), alias


def test_cli_in_a_subprocess_starts_no_cluster_and_builds_nothing(tmp_path):
    """The issue's example through the installed entry point: exit 2 naming length and -0.5; Dask is
    never imported, the build folder never made, no table written."""
    cfg = tmp_path / "neg.toml"
    cfg.write_text(GOOD + "[sweep]\nlength = [-0.5, 1.0]\n")
    build, out = tmp_path / "build", tmp_path / "out.parquet"
    script = ("import json, sys\nfrom cranebrake.cli import main\n"
              f"code = main(['sweep', {str(cfg)!r}, '--workers', '2', '--build-dir', {str(build)!r}, "
              f"'--out', {str(out)!r}, '--no-progress'])\n"
              "print(json.dumps({'code': code, 'dask': sorted(m for m in sys.modules "
              "if m.split('.')[0] in ('distributed', 'dask'))}))\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=300)
    report = json.loads(p.stdout.strip().splitlines()[-1])
    assert report == {"code": 2, "dask": []}, p.stderr
    assert "[sweep] length must be within" in p.stderr and "got -0.5" in p.stderr
    assert not build.exists() and not out.exists()


@pytest.mark.parametrize("field, value", [
    ("length", 1e-3), ("length", 0.9e-3), ("length", 1e3), ("length", 1.1e3), ("speed", -1e3), ("speed", 1.1e3),
    ("a_max", 1e-6), ("a_max", 0.0), ("gravity", 0.0), ("v_max", 0.0), ("v_max", -1e-9), ("v_max", 1e3),
    ("family", "time-optimal"), ("family", "ZV"), ("inputs", 3), ("inputs", 2), ("inputs", 12), ("inputs", 13),
    ("estop_time", 0.0), ("estop_time", -0.1), ("step", 1.0), ("step", 1.5), ("step", 1e-7), ("robust", 0.49),
    ("robust", 0.5), ("rear_limit", 0.0), ("rear_limit", -0.1), ("sim_end", 1.0), ("sim_end", 1.5),
])
def test_config_check_is_the_scenarios_check(field, value):
    """A value passes the config's check exactly when a Scenario takes it (one implementation)."""
    try:
        Scenario(**{field: value})
        scenario_ok = True
    except ValueError:
        scenario_ok = False
    try:
        sweep.parse_config({"sweep": {field: [value]}})
        config_ok = True
    except ValueError as exc:
        config_ok = False
        assert f"[sweep] {field}" in str(exc) or f"{field} = {value!r}" in str(exc)
    assert config_ok == scenario_ok


def test_a_valid_config_still_parses():
    fixed, axes = sweep.parse_config({"scenario": {"a_max": 0.9, "sim_end": 3.0},
                                      "sweep": {"family": ["steps", "poly"], "estop_time": [0.5, 1.0]}})
    assert fixed == {"a_max": 0.9, "sim_end": 3.0} and axes == {"family": ["steps", "poly"], "estop_time": [0.5, 1.0]}

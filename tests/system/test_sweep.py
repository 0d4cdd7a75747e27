"""`cranebrake sweep`: config expansion, a 20-scenario co-simulated sweep on 2 Dask workers (equal to
single `run_cosim` runs), bad scenarios as error rows, --library-only, --scheduler, Ctrl-C, output.
(A config with a bad value never runs: tests/system/test_sweep_config.py.)"""
from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("fmpy")
pytest.importorskip("pyarrow")
cosim = pytest.importorskip("cranebrake_fmi.cosim")

from cranebrake import EStopState, Rig, plan_stop  # noqa: E402
from cranebrake_fmi import sweep, sweep_run  # noqa: E402
from cranebrake_fmi.scenario import SWEEP_KEYS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

# 5 lengths x 2 speeds x 2 shapers = 20 scenarios; 10 ms steps and
# a 3 s run keep each co-simulation short (the longest stop here, L = 1.2 m, is about 2.4 s).
CONFIG = """
[scenario]
a_max = 0.9
inputs = 4
estop_time = 0.1
step = 0.01
sim_end = 3.0

[sweep]
length = [0.3, 0.5, 0.7, 0.9, 1.2]
speed = [0.2, 0.4]
family = ["steps", "poly"]
"""
N_SCENARIOS = 20
METRIC_KEYS = ("stop_time", "payload_max_excursion", "safety_limit", "residual_swing_amplitude",
               "peak_acceleration", "final_trolley_velocity", "engine", "plan_feasible",
               "predicted_stop_time")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep_fmus")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(out), "--no-ssp"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep_cfg") / "sweep.toml"
    path.write_text(CONFIG)
    return path


@pytest.fixture(scope="module")
def cosim_sweep(fmus, config, tmp_path_factory):
    """The CLI run of the sweep on 2 local workers: (exit code, JSON summary, CSV rows, plot dir)."""
    out = tmp_path_factory.mktemp("sweep_out")
    csv, plots = out / "sweep.csv", out / "plots"
    from io import StringIO
    from contextlib import redirect_stdout
    buf = StringIO()
    with redirect_stdout(buf):
        code = sweep.main([str(config), "--workers", "2", "--build-dir", str(fmus), "--out", str(csv),
                           "--plot", str(plots), "--json", "--no-progress"])
    return code, json.loads(buf.getvalue()), sweep.read_table(csv), plots


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as c:
        yield c


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


# ------------------------------------------------------------------------------------------ config
def test_expand_is_the_cartesian_product(config):
    fixed, axes = sweep.load_config(config)
    rows = sweep.expand(fixed, axes)
    assert len(rows) == N_SCENARIOS
    assert rows[0] == dict(a_max=0.9, inputs=4, estop_time=0.1, step=0.01, sim_end=3.0,
                           length=0.3, speed=0.2, family="steps")
    assert rows[1]["family"] == "poly" and rows[2]["speed"] == 0.4  # last key fastest
    assert len({tuple(sorted(r.items())) for r in rows}) == N_SCENARIOS


def test_integers_for_float_fields_become_floats():
    rows = sweep.expand(*sweep.parse_config({"scenario": {"a_max": 1, "inputs": 5}, "sweep": {"length": [1, 2]}}))
    assert rows[0]["a_max"] == 1.0 and isinstance(rows[0]["a_max"], float)
    assert isinstance(rows[0]["length"], float) and isinstance(rows[0]["inputs"], int)


@pytest.mark.parametrize("doc, words", [
    ({"scenario": {"lenght": 0.5, "sped": 1}}, ["'lenght'", "'sped'"]),
    ({"sweep": {"lenght": [0.5]}}, ["'lenght'"]),
    ({"scenarios": {}}, ["'scenarios'"]),
    ({"scenario": {"length": 0.5}, "sweep": {"length": [0.5]}}, ["'length'", "both"]),
    ({"sweep": {"length": 0.5}}, ["length", "list"]),
    ({"sweep": {"length": []}}, ["length", "non-empty"]),
    ({"scenario": {"length": [0.5]}}, ["length", "scalar"]),
])
def test_bad_config_is_a_value_error_naming_the_key(doc, words):
    with pytest.raises(ValueError) as err:
        sweep.parse_config(doc)
    for word in words:
        assert word in str(err.value)


def test_cli_bad_config_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep]\nlenght = [0.5]\n")
    assert sweep.main([str(bad), "--library-only", "--workers", "0", "--no-progress"]) == 2
    assert "'lenght'" in capsys.readouterr().err
    assert sweep.main([str(tmp_path / "missing.toml"), "--workers", "0"]) == 2


def test_example_config_is_valid():
    fixed, axes = sweep.load_config(ROOT / "examples" / "sweep.toml")
    rows = sweep.expand(fixed, axes)
    assert len(rows) == 24 and set(axes) == {"length", "speed", "family"}
    for values in rows:
        cosim.Scenario(**values)


def test_columns():
    cols = sweep.columns()
    assert cols[-3:] == ["wall_time_s", "status", "error"]
    for key in METRIC_KEYS:
        assert key in cols
    assert "sim_end" in cols and cols.count("stop_time") == 1
    assert cols[:13] == ["length", "speed", "a_max", "gravity", "v_max", "family", "inputs", "estop_time", "step",
                         "sim_end", "nonlinear", "robust", "rear_limit"]
    for removed in ("accel", "vmax", "shaper", "sim_stop_time"):   # the names before 0.2.0
        assert removed not in cols


# ------------------------------------------------------------------------------ co-simulated sweep
def test_sweep_table_is_complete(cosim_sweep):
    code, summary, rows, _ = cosim_sweep
    assert code == 0
    assert summary["scenarios"] == summary["finished"] == N_SCENARIOS
    assert summary["errors"] == 0 and summary["ok"] == N_SCENARIOS
    assert not summary["interrupted"] and summary["workers"] == 2
    assert len(rows) == N_SCENARIOS
    assert list(rows[0]) == sweep.columns()
    combos = [(r["length"], r["speed"], r["family"]) for r in rows]
    assert len(set(combos)) == N_SCENARIOS  # one row per scenario, in sweep order
    assert combos[0] == (0.3, 0.2, "steps") and combos[-1] == (1.2, 0.4, "poly")


def test_every_scenario_completes(cosim_sweep):
    _, summary, rows, _ = cosim_sweep
    for r in rows:
        assert r["status"] == "ok" and not r["error"], r["error"]
        assert r["engine"] == "fmpy" and r["plan_feasible"] is True
        assert r["wall_time_s"] > 0
        assert r["residual_swing_amplitude"] < 1e-3
        assert r["payload_max_excursion"] <= r["safety_limit"] + 1e-6
        assert abs(r["final_trolley_velocity"]) < 1e-6
        assert r["sim_end"] == 3.0 and r["step"] == 0.01
    assert [r["status"] for r in summary["rows"]] == [r["status"] for r in rows]


def test_bad_scenarios_are_error_rows_on_the_workers(cluster, fmus):
    """run_sweep (the API, no config check) takes scenarios as they come: a bad one is an error row made
    on a worker, and the others run."""
    from distributed import Client
    todo = [dict(length=-1.0, speed=0.2, estop_time=0.1, step=0.01, sim_end=3.0),
            dict(length=0.5, speed=0.2, estop_time=0.1, step=0.01, sim_end=3.0)]
    with Client(cluster.scheduler_address) as client:
        rows = sweep.run_sweep(todo, client=client, build_dir=str(fmus), progress=False).rows
    assert rows[0]["status"] == "error" and "length" in rows[0]["error"] and rows[0]["length"] == -1.0
    assert all(rows[0][k] is None for k in METRIC_KEYS)
    assert rows[1]["status"] == "ok" and rows[1]["engine"] == "fmpy" and not rows[1]["error"]


@pytest.mark.parametrize("index", [0, 10, 19])
def test_rows_equal_single_run_cosim(cosim_sweep, fmus, index):
    _, summary, rows, _ = cosim_sweep
    row = rows[index]
    values = {k: row[k] for k in SWEEP_KEYS}
    metrics = cosim.run_cosim(cosim.Scenario(**values), engine="fmpy", build_dir=str(fmus)).metrics()
    for key in METRIC_KEYS:
        expected = metrics[key]
        if isinstance(expected, float) and not math.isfinite(expected):
            expected = None
        assert same(row[key], expected), key  # from the CSV: exact round trip
        assert same(summary["rows"][index][key], expected), key  # from --json


def test_plots_written(cosim_sweep):
    *_, plots = cosim_sweep
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["residual_swing_heatmap.png", "safety_envelope.png", "vs_length.png", "vs_speed.png"]
    assert all((plots / n).stat().st_size > 10_000 for n in names)


# ---------------------------------------------------------------------------------- library only
def test_library_only_on_a_scheduler(cluster, config, tmp_path, capsys):
    out = tmp_path / "lib.parquet"
    code = sweep.main([str(config), "--library-only", "--scheduler", cluster.scheduler_address,
                       "--out", str(out), "--json", "--no-progress"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    rows = sweep.read_table(out)
    assert len(rows) == N_SCENARIOS and list(rows[0]) == sweep.columns()
    assert summary["library_only"] and summary["errors"] == 0
    for r in rows:
        assert r["status"] == "ok" and r["engine"] == "library" and r["plan_feasible"] is True
    for r in rows[4::5]:  # a few rows against the library called directly
        plan = plan_stop(Rig(r["length"], r["a_max"], r["gravity"]), EStopState(r["speed"]), r["family"],
                         r["inputs"], cycle_time=r["step"])
        assert r["stop_time"] == plan.duration == r["predicted_stop_time"]
        assert r["payload_max_excursion"] == plan.payload_max_excursion
        assert r["safety_limit"] == plan.safety_limit
        assert r["residual_swing_amplitude"] == plan.residual_swing_amplitude
        assert r["peak_acceleration"] == plan.peak_acceleration
        assert r["final_trolley_velocity"] == plan.final_trolley_velocity


def test_library_only_nan_is_an_error_row():
    rows = sweep.run_sweep([dict(length=0.5, speed=float("nan")), dict(length=0.5, speed=0.3, step=0.01)],
                           workers=0, library_only=True, progress=False).rows
    assert rows[0]["status"] == "error" and "speed" in rows[0]["error"] and math.isnan(rows[0]["speed"])
    assert rows[1]["status"] == "ok"


# ---------------------------------------------------------------------------------------- Ctrl-C
class _InterruptingBar:
    """Stands in for the tqdm bar: Ctrl-C arrives while the 5th finished scenario is reported."""

    def __init__(self, *a, **k):
        self.n = 0

    def update(self, k=1):
        self.n += k
        if self.n == 5:
            raise KeyboardInterrupt

    def close(self):
        pass


def test_ctrl_c_keeps_and_writes_what_finished(cluster, config, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep_run, "_progress", _InterruptingBar)
    out = tmp_path / "partial.csv"
    code = sweep.main([str(config), "--library-only", "--scheduler", cluster.scheduler_address,
                       "--out", str(out), "--json"])
    assert code == 130
    summary = json.loads(capsys.readouterr().out)
    assert summary["interrupted"] and summary["finished"] == 5 and summary["scenarios"] == N_SCENARIOS
    rows = sweep.read_table(out)
    assert len(rows) == 5 and all(r["status"] == "ok" for r in rows)
    # the cluster is still usable: nothing of the interrupted sweep is left running on it
    from distributed import Client
    with Client(cluster.scheduler_address) as client:
        assert client.submit(sum, [1, 2]).result() == 3


# ------------------------------------------------------------------------------ workers, CLI wiring
def _sessions_here():
    return {str(k): id(v) for k, v in sweep_run._SESSIONS.items()}


def test_each_worker_loads_the_fmus_once(cluster, fmus):
    from distributed import Client
    todo = [dict(length=L, speed=0.3, estop_time=0.05, step=0.01, sim_end=2.0) for L in (0.3, 0.6)]
    with Client(cluster.scheduler_address) as client:
        first = sweep.run_sweep(todo, client=client, build_dir=str(fmus), progress=False)
        sessions = client.run(_sessions_here)
        again = sweep.run_sweep(todo, client=client, build_dir=str(fmus), progress=False)
        assert client.run(_sessions_here) == sessions  # the same CosimSession objects, reused
    assert len(sessions) == 2 and all(len(s) == 1 for s in sessions.values())
    assert [r["status"] for r in first.rows + again.rows] == ["ok"] * 4
    assert [r["stop_time"] for r in first.rows] == [r["stop_time"] for r in again.rows]


def test_registered_in_the_cranebrake_cli(config):
    from cranebrake.cli import build_parser
    args = build_parser().parse_args(["sweep", str(config), "--workers", "3", "--library-only"])
    assert args.run is sweep.cmd_sweep and args.workers == 3 and args.library_only


@pytest.mark.parametrize("extra, word", [(["--out", "x.txt"], ".csv or .parquet"),
                                         (["--workers", "-1"], "--workers"),
                                         (["--workers", "2", "--scheduler", "tcp://h:1"], "exclude")])
def test_bad_arguments_exit_2(config, extra, word, capsys):
    from cranebrake.cli import main
    assert main(["sweep", str(config), "--library-only", *extra]) == 2
    assert word in capsys.readouterr().err


def test_unreachable_scheduler_exit_3(config, capsys):
    import dask
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        code = sweep.main([str(config), "--library-only", "--scheduler", "tcp://127.0.0.1:9", "--no-progress"])
    assert code == 3
    assert "cranebrake sweep:" in capsys.readouterr().err


@pytest.mark.parametrize("old,new", [("stop_time", "sim_end"), ("accel", "a_max"), ("vmax", "v_max"),
                                     ("shaper", "family")])
def test_the_keys_removed_in_0_2_are_unknown_naming_their_replacement(old, new):
    with pytest.raises(ValueError, match=rf"unknown key\(s\) '{old}' \(removed in 0.2.0: use {new}\)"):
        sweep.parse_config({"scenario": {old: 3.0}, "sweep": {"length": [0.5]}}, "cfg")


STATUS_CONFIG = """
[scenario]
length = 1.2
a_max = 0.5
speed = 0.5
inputs = 3
estop_time = 0.1
step = 0.01
sim_end = 6.0

[sweep]
v_max = [0.0, 0.4]
family = ["steps", "poly"]
"""


def test_status_ok_fallback_no_shaped_stop_counted(fmus, tmp_path):
    """steps-3 runs as asked (ok); poly-3 is infeasible and steps-5 runs (fallback); with v > v_max at the
    e-stop no shaping family can (no-shaped-stop, full deceleration): the rows, the summary and the table."""
    cfg = tmp_path / "status.toml"
    cfg.write_text(STATUS_CONFIG)
    run = lambda *extra: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "cranebrake.cli", "sweep", str(cfg), "--workers", "0", "--no-progress",
         "--build-dir", str(fmus), *extra], capture_output=True, text=True, cwd=ROOT, timeout=600)
    p = run("--json")
    assert p.returncode == 0, p.stderr        # fallbacks are not errors
    summary = json.loads(p.stdout)
    by = {(r["v_max"], r["family"]): r for r in summary["rows"]}
    assert {k: (r["status"], r["shaper_active"], r["fallback"]) for k, r in by.items()} == {
        (0.0, "steps"): ("ok", "proposed-steps-3", False), (0.0, "poly"): ("fallback", "proposed-steps-5", True),
        (0.4, "steps"): ("no-shaped-stop", "full-deceleration", True),
        (0.4, "poly"): ("no-shaped-stop", "full-deceleration", True)}
    assert summary["status_counts"] == {"ok": 1, "fallback": 1, "no-shaped-stop": 2, "error": 0}
    assert (summary["ok"], summary["fallback"], summary["no_shaped_stop"], summary["errors"]) == (1, 1, 2, 0)
    text = run()
    assert "1 ok, 1 fallback, 2 no-shaped-stop, 0 errors" in text.stdout
    assert text.stdout.count("no-shaped-stop") == 3 and "  fallback" in text.stdout   # the status column

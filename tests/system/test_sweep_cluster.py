"""`cranebrake sweep --scheduler tcp://HOST:PORT` on an existing cluster: a `dask scheduler` and two
`dask worker` processes started here as separate processes (this venv, so the workers import
cranebrake), a small co-simulated sweep through the CLI, its rows against single `cranebrake cosim`
runs, and every process torn down (terminate, then kill after a timeout; no orphans)."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("fmpy")

ROOT = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")
CRANEBRAKE = Path(sys.executable).with_name("cranebrake")

CONFIG = """
[scenario]
a_max = 0.9
inputs = 4
estop_time = 0.1
step = 0.01

[sweep]
length = [0.4, 0.9]
speed = [0.3, 0.6]
family = ["steps", "poly"]
"""
METRICS = ("stop_time", "predicted_stop_time", "payload_max_excursion", "safety_limit", "residual_swing_amplitude",
           "peak_acceleration", "final_trolley_velocity", "plan_feasible", "shaper_active", "engine")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs, timeout=20.0) -> None:
    """SIGTERM to each process group, wait, then SIGKILL what is left."""
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(10)


def _wait_for_workers(address: str, n: int, procs, timeout=120.0) -> None:
    from distributed import Client
    deadline = time.monotonic() + timeout
    with Client(address, timeout=timeout) as client:
        while len(client.scheduler_info()["workers"]) < n:
            dead = [p.args for p in procs if p.poll() is not None]
            assert not dead, f"exited: {dead}"
            assert time.monotonic() < deadline, f"{n} workers did not come up in {timeout} s"
            time.sleep(0.2)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("cluster_fmus")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(out), "--no-ssp"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """tcp://127.0.0.1:PORT of a `dask scheduler` with two `dask worker` processes (one thread each)."""
    if not DASK.exists():
        pytest.skip(f"{DASK} not installed")
    logs = tmp_path_factory.mktemp("cluster_logs")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = []

    def start(name, *args):
        log = open(logs / f"{name}.log", "w")
        procs.append(subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                                      cwd=str(logs), start_new_session=True))   # own group: killpg
        log.close()

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0",
              "--no-show")
        for i in range(2):
            start(f"worker{i}", "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-nanny",
                  "--host", "127.0.0.1", "--dashboard-address", ":0", "--name", f"w{i}")
        _wait_for_workers(address, 2, procs)
        yield address, procs
    finally:
        _stop(procs)
        for p in procs:
            assert p.poll() is not None, f"{p.args} still running"


def test_sweep_on_an_existing_cluster_equals_single_cosim_runs(scheduler, fmus, tmp_path):
    address, procs = scheduler
    config = tmp_path / "sweep.toml"
    config.write_text(CONFIG)
    proc = subprocess.run([str(CRANEBRAKE), "sweep", str(config), "--scheduler", address,
                           "--build-dir", str(fmus), "--json", "--no-progress"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["scenarios"] == summary["finished"] == summary["ok"] == 8
    assert summary["workers"] == 2 and not summary["interrupted"]
    rows = summary["rows"]
    assert [(r["length"], r["speed"], r["family"]) for r in rows][:2] == [(0.4, 0.3, "steps"), (0.4, 0.3, "poly")]
    for r in rows:
        assert r["status"] == "ok" and not r["excursion_above_limit"]
    # both workers ran scenarios, and they are still up: the sweep leaves an existing cluster running
    assert all(p.poll() is None for p in procs)
    for r in rows[::3]:
        args = [str(CRANEBRAKE), "cosim", "--build-dir", str(fmus), "--json",
                "--length", str(r["length"]), "--speed", str(r["speed"]), "--family", r["family"],
                "--a-max", str(r["a_max"]), "--inputs", str(r["inputs"]), "--estop-time", str(r["estop_time"]),
                "--step", str(r["step"])]
        single = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert single.returncode == 0, single.stderr
        metrics = json.loads(single.stdout)
        for key in METRICS:
            assert r[key] == metrics[key], (key, r[key], metrics[key])

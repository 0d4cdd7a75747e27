"""The process-wide switch interval has one owner, whatever the number of bundled copies:

- two copies of cranebrake/switch_interval.py loaded under other module names (as two FMU folders load
  theirs) find the one owner the first published; jobs of both, overlapping and ending in either order,
  leave the host's interval as it was, and it is lowered while any is in flight;
- a host that sets its own interval meanwhile keeps it; a release without an acquire is refused;
- two planner FMUs from two extracted folders in one plain FMPy process,
  e-stops 1 ms apart, terminated and freed: the interval is back, 20 rounds of 20.
"""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from cranebrake import switch_interval

ROOT = Path(__file__).resolve().parents[2]


def _copy(tmp_path: Path):
    """cranebrake/switch_interval.py loaded once more, from a copy, under a private module name."""
    name = f"_copy_{uuid.uuid4().hex}"
    path = tmp_path / f"{name}.py"
    path.write_text((ROOT / "cranebrake" / "switch_interval.py").read_text())
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def host_interval(idle_switch_interval):
    """The owner idle and the host's interval at 2 ms (not the default, so that a restored default is no
    accident); put back afterwards."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(2e-3)
    yield sys.getswitchinterval()
    sys.setswitchinterval(before)


def test_every_copy_uses_the_first_published_owner(tmp_path):
    a, b = _copy(tmp_path), _copy(tmp_path)
    assert a.OWNER is b.OWNER is switch_interval.OWNER is sys.modules[switch_interval.NAME].owner
    assert a.Owner is not switch_interval.Owner   # really another copy of the code


@pytest.mark.parametrize("order", ["first-in-first-out", "last-in-first-out"])
def test_overlapping_jobs_of_two_copies_restore_the_host_interval(tmp_path, host_interval, order):
    a, b = _copy(tmp_path), _copy(tmp_path)
    a.OWNER.acquire()
    lowered = sys.getswitchinterval()
    b.OWNER.acquire()
    assert lowered < host_interval and sys.getswitchinterval() == lowered
    first, second = (a, b) if order == "first-in-first-out" else (b, a)
    first.OWNER.release()
    assert sys.getswitchinterval() == lowered and switch_interval.OWNER.jobs == 1   # one still in flight
    second.OWNER.release()
    assert sys.getswitchinterval() == host_interval and switch_interval.OWNER.jobs == 0


def test_an_interval_the_host_set_meanwhile_is_kept(host_interval):
    owner = switch_interval.Owner()
    owner.acquire()
    sys.setswitchinterval(1e-3)
    owner.release()
    assert sys.getswitchinterval() == pytest.approx(1e-3, rel=1e-6)
    owner.acquire()   # the next job saves the host's new value and restores it
    assert sys.getswitchinterval() < 1e-4
    owner.release()
    assert sys.getswitchinterval() == pytest.approx(1e-3, rel=1e-6)


def test_a_release_without_acquire_is_refused(host_interval):
    with pytest.raises(ValueError, match="jobs = 0"):
        switch_interval.Owner().release()
    assert sys.getswitchinterval() == host_interval


ROUNDS = 20
TWO_PLANNERS = r'''
import json, sys, tempfile, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, rounds = sys.argv[1], int(sys.argv[2])
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
params = dict(L=1.0, a_max=0.9, cycle_time=0.001)      # shaper: time-optimal (a plan of some 20 ms)
inputs = dict(a_ref=0.0, v_trolley=0.27, theta=0.0, dtheta=0.0)
def workers():                                          # the bundled copies' planning workers, in load order
    return [m.WORKER for n, m in list(sys.modules.items()) if n.endswith(".cranebrake.background")]
def step(p, t, e_stop):
    p.setReal([vr[k] for k in inputs], list(inputs.values()))
    p.setBoolean([vr["e_stop"]], [e_stop])
    p.doStep(t, 0.001)
out, t0 = [], time.monotonic()
for r in range(rounds):
    before = sys.getswitchinterval()
    with tempfile.TemporaryDirectory() as tmp:
        planners = []
        for k in "ab":                                  # two folders: two copies of the library
            p = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, unzipdir=f"{tmp}/{k}"),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"planner_{k}")
            p.instantiate(loggingOn=False)
            p.setupExperiment(startTime=0.0)
            p.enterInitializationMode()
            p.setReal([vr[k] for k in params], list(params.values()))
            p.setInteger([vr["shaper"]], [3])
            p.exitInitializationMode()
            step(p, 0.0, False)
            planners.append(p)
        copies = len(workers())
        lowered = []
        for k, p in enumerate(planners):                # e-stop a, 1 ms later e-stop b
            if k:
                time.sleep(0.001)
            step(p, 0.001, True)
            lowered.append(sys.getswitchinterval() < before)
        busy = [w.busy for w in workers()]              # both plans in the making: the jobs overlap
        for p in planners:                              # a first (its job ends first: the order that lost it)
            p.terminate()
            p.freeInstance()
            p.freeLibrary()
        left = [n for n in sys.modules if n.startswith("_cranebrake_fmu_")]
    out.append(dict(before=before, after=sys.getswitchinterval(), copies=copies, lowered=lowered, busy=busy,
                    left=left))
print(json.dumps(dict(rounds=out, seconds=time.monotonic() - t0)))
'''


def test_two_planner_fmus_in_one_fmpy_process_give_the_interval_back(fmu_build, tmp_path):
    """One plain FMPy process (nothing of this repository imported): each round extracts the planner FMU
    into two new folders (two bundled copies of the library), e-stops one instance of each 1 ms apart,
    then terminates and frees both while the plans are in the making."""
    proc = subprocess.run([sys.executable, "-c", TWO_PLANNERS, str(fmu_build / "CraneBrakePlanner.fmu"),
                           str(ROUNDS)], capture_output=True, text=True, timeout=1800, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    rounds = result["rounds"]
    overlapping = sum(r["busy"] == [True, True] for r in rounds)
    print(f"{ROUNDS} rounds in {result['seconds']:.1f} s, {overlapping} with both plans in flight at the free")
    assert len(rounds) == ROUNDS
    assert all(r["copies"] == 2 and r["left"] == [] for r in rounds), rounds
    assert all(r["lowered"] == [True, True] for r in rounds), rounds   # a plan was in flight at each e-stop
    assert overlapping > 0, rounds                                      # the case that lost the interval
    host = rounds[0]["before"]
    assert [(r["before"], r["after"]) for r in rounds] == [(host, host)] * ROUNDS, rounds

"""FMU life cycle through FMPy's low-level API, both FMUs, in one (sub)process:

- 100 × instantiate → initialize → run a short e-stop → terminate → free: identical results every time;
- fmi2Reset, then initialization again, reproduces the first run (the reset re-creates the Python slave,
  so every variable is back to its start value and the parameters must be set again; values can be read
  again from initialization mode on, a get in the instantiated state is an fmi2Error);
- two planner instances with different parameters, stepped interleaved, equal each one run alone;
- FMU state get/set: only if modelDescription says canGetAndSetFMUstate (our FMUs do not), else the flag
  is checked false and the round trip is skipped (tests/fmu/test_status.py checks the fmi2Error).

Everything runs in a worker subprocess (this file as a script; the FMI driver is the one of
test_fmu_robustness.py), so the pytest process never hosts the embedded slaves: FMPy's logger proxy is
process-global, and a crash would take the session down.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_fmu_robustness import ERROR, OK, PLANNER_BOOL, PLANNER_OUT, PLANT_OUT, Loop, World  # noqa: E402

CYCLES = 100
H, STEPS = 0.05, 50  # 2.5 s: an e-stop at 0.1 s and the whole stop (2.1 s; N = 3 steps, no LP)
PARAMS = dict(planner=dict(L=0.7, a_max=0.8, n_inputs=3), plant=dict(L=0.7, v0=0.3, theta0=0.01))
OTHER = dict(planner=dict(L=1.3, a_max=0.5, shaper=2, n_inputs=4, g=9.7), plant=dict(L=1.3, g=9.7, v0=-0.4))


def run(loop: Loop, steps=STEPS, h=H) -> dict:
    statuses = set()
    for _ in range(steps):
        statuses.add(str(loop.advance(h)))
    plant, planner = loop.read("end")
    return dict(trace=loop.trace, plant=plant, planner=planner, statuses=sorted(statuses),
                nonfinite=loop.nonfinite, get_status=loop.get_status)


def estop(k, t):
    return t >= 0.1 - 1e-9


def rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# ====================================================================================== the worker
def worker(fmu_dir: str, tmp: str, out_path: str) -> None:
    world = World(Path(fmu_dir), Path(tmp))
    out: dict = {}

    # -- 100 full life cycles ------------------------------------------------------------------------
    results, closes, rss, t0 = [], set(), [], time.monotonic()
    for i in range(CYCLES):
        loop = Loop(world, f"cycle{i}", PARAMS["planner"], PARAMS["plant"], estop=estop)
        r = run(loop)
        r["init"] = loop.init_status
        closes.add(str(loop.close()))
        results.append(r)
        if i in (0, 9, CYCLES - 1):
            rss.append(rss_mb())
    out["cycles"] = dict(first=results[0], distinct=len({json.dumps(r, sort_keys=True) for r in results}),
                         closes=sorted(closes), rss_mb=rss, seconds=time.monotonic() - t0)

    # -- reset, set the parameters again, run again ----------------------------------------------------
    loop = Loop(world, "reset", PARAMS["planner"], PARAMS["plant"], estop=estop)
    first = run(loop)
    reset = [loop.pn.call("reset")[0], loop.pl.call("reset")[0]]
    get_before_init = loop.pn.get(["L"])[0]
    for inst in (loop.pn, loop.pl):
        inst.call("setupExperiment", None, 0.0)
        inst.call("enterInitializationMode")
    _, after_reset_pn = loop.pn.get(["L", "a_max"])
    _, after_reset_int = loop.pn.get(["n_inputs"])
    _, after_reset_pl = loop.pl.get(["L", "v0", "theta0"] + list(PLANT_OUT))
    _, after_reset_out = loop.pn.get(list(PLANNER_OUT) + list(PLANNER_BOOL))
    reinit = [max(inst.set(**params), inst.call("exitInitializationMode")[0])
              for inst, params in ((loop.pn, PARAMS["planner"]), (loop.pl, PARAMS["plant"]))]
    loop.t, loop.k, loop.trace = 0.0, 0, []
    second = run(loop)
    out["reset"] = dict(first=first, second=second, reset=reset, reinit=reinit, get_before_init=get_before_init,
                        planner_params_after_reset=after_reset_pn + after_reset_int,
                        plant_after_reset=after_reset_pl, planner_outputs_after_reset=after_reset_out,
                        close=loop.close())

    # -- two planners with different parameters, interleaved, vs. each alone ----------------------------
    a = Loop(world, "a", PARAMS["planner"], PARAMS["plant"], estop=estop)
    b = Loop(world, "b", OTHER["planner"], OTHER["plant"], estop=lambda k, t: t >= 0.3 - 1e-9)
    statuses = set()
    for _ in range(STEPS):
        statuses.add(str(a.advance(H)))
        statuses.add(str(b.advance(0.02)))  # a different step size too
    b_more = run(b, steps=150, h=0.02)  # b's stop is longer: finish it alone
    both = dict(a=run(a, steps=0), b=b_more, statuses=sorted(statuses), close=[a.close(), b.close()])
    alone_a = Loop(world, "alone_a", PARAMS["planner"], PARAMS["plant"], estop=estop)
    alone_b = Loop(world, "alone_b", OTHER["planner"], OTHER["plant"], estop=lambda k, t: t >= 0.3 - 1e-9)
    out["two"] = dict(both=both, alone_a=run(alone_a), alone_b=run(alone_b, steps=STEPS + 150, h=0.02),
                      close=[alone_a.close(), alone_b.close()])
    Path(out_path).write_text(json.dumps(out))


# ============================================================================================ pytest
@pytest.fixture(scope="module")
def fmu_dir(fmu_build) -> Path:
    return fmu_build


@pytest.fixture(scope="module")
def lifecycle(fmu_dir, tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("lifecycle_run")
    out = tmp / "lifecycle.json"
    proc = subprocess.run([sys.executable, __file__, "--worker", str(fmu_dir), str(tmp / "x"), str(out)],
                          cwd=tmp, capture_output=True, text=True, timeout=1800, env=dict(os.environ, PYTHONPATH=""))
    assert proc.returncode == 0, f"worker exit {proc.returncode}: {proc.stderr[-3000:]}"
    return json.loads(out.read_text())


def _clean(r: dict):
    assert r["statuses"] == [str((OK, OK))] and r["nonfinite"] == [] and r["get_status"] == OK, r


def test_hundred_life_cycles_identical(lifecycle):
    c = lifecycle["cycles"]
    assert c["distinct"] == 1, "results differ between life cycles"
    assert c["closes"] == [str((OK, OK))]
    first = c["first"]
    _clean(first)
    assert first["init"] == [OK, OK]
    assert first["planner"]["braking"] is False and first["planner"]["plan_feasible"] is True
    assert abs(first["plant"]["v_trolley"]) < 1e-9 and first["planner"]["residual_swing"] < 1e-9
    # no leak worth the name: the resident set after 100 cycles vs. after 10
    assert c["rss_mb"][2] - c["rss_mb"][1] < 100, c["rss_mb"]


def test_reset_then_reinitialize_reproduces_the_first_run(lifecycle):
    r = lifecycle["reset"]
    assert r["reset"] == [OK, OK] and r["reinit"] == [OK, OK] and r["close"] == [OK, OK]
    assert r["get_before_init"] == ERROR   # FMI 2.0: no fmi2GetReal in the instantiated state
    # the reset re-creates the slave: start values again (L = 0.5, a_max = 0.9, N = 4; v0 = 0.27)
    assert r["planner_params_after_reset"] == [0.5, 0.9, 4]
    assert r["plant_after_reset"][:3] == [0.5, 0.27, 0.0]
    assert r["planner_outputs_after_reset"][0] == 0.0 and r["planner_outputs_after_reset"][-2] is False
    _clean(r["first"])
    _clean(r["second"])
    assert r["second"]["trace"] == r["first"]["trace"]
    assert r["second"]["plant"] == r["first"]["plant"] and r["second"]["planner"] == r["first"]["planner"]


def test_two_planners_with_different_parameters_are_independent(lifecycle):
    two = lifecycle["two"]
    both, alone_a, alone_b = two["both"], two["alone_a"], two["alone_b"]
    assert both["statuses"] == [str((OK, OK))] and two["close"] == [[OK, OK], [OK, OK]]
    assert both["close"] == [[OK, OK], [OK, OK]]
    assert both["a"]["trace"] == alone_a["trace"] and both["a"]["plant"] == alone_a["plant"]
    assert both["a"]["planner"] == alone_a["planner"]
    assert both["b"]["trace"] == alone_b["trace"] and both["b"]["plant"] == alone_b["plant"]
    assert both["b"]["planner"] == alone_b["planner"]
    # and they did differ: different rigs, families, directions
    assert alone_a["planner"]["safety_limit"] > 0 > alone_b["planner"]["safety_limit"]
    assert alone_a["planner"]["stop_time"] != alone_b["planner"]["stop_time"]
    for r in (alone_a, alone_b):
        _clean(r)
        assert r["planner"]["braking"] is False and abs(r["plant"]["v_trolley"]) < 1e-9


@pytest.mark.parametrize("model", ["CraneBrakePlanner", "CranePlant"])
def test_fmu_state_get_set(fmu_dir, model):
    from fmpy import read_model_description

    cs = read_model_description(str(fmu_dir / f"{model}.fmu")).coSimulation
    if not cs.canGetAndSetFMUstate:
        assert cs.canSerializeFMUstate is False
        pytest.skip(f"{model}: canGetAndSetFMUstate=false, so fmi2GetFMUstate/fmi2SetFMUstate may not be "
                    "called (they return fmi2Error: tests/fmu/test_status.py)")
    pytest.fail(f"{model} declares canGetAndSetFMUstate: add the get -> run -> set -> run round trip here")


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "--worker":
    worker(sys.argv[2], sys.argv[3], sys.argv[4])

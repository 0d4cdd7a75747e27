"""`reverses_faster_than_travel` in plan, compare and sweep output (issue 18 item 4), judged by the plant ODE
(cranebrake/verify.py) under each plan's segment table."""
import json

import pytest

from cranebrake import EStopState, Rig, plan_stop
from cranebrake import cli as cranebrake_cli
from cranebrake.cli import compare_row, main
from cranebrake.verify import simulate

RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]
ROBUST = ["--family", "steps", "--inputs", "10", "--robust", "0.1"]   # the README's robust example
WARNING = "warning         the trolley reverses at"


def plan_cli(capsys, *args):
    code = main(["plan", *args])
    return code, capsys.readouterr()


def ode_reverses_faster(segments, speed: float, length: float = 0.5) -> tuple[bool, float]:
    """(whether the ODE's trolley runs back faster than |speed|, its fastest backward speed), travel frame."""
    end = max(s["end"] for s in segments)
    tr = simulate(segments, length, 9.81, speed=abs(speed), t_end=end + 1.0, dt=1e-4)
    peak = max(0.0, -float(tr.v.min()))
    return peak > abs(speed), peak


@pytest.mark.parametrize("args,expected", [(ROBUST, True), ([], False)], ids=["robust-example", "default"])
def test_plan_json_flags_a_reversal_faster_than_travel(capsys, args, expected):
    code, out = plan_cli(capsys, *RIG, *args, "--json")
    assert code == 0
    obj = json.loads(out.out)                      # stdout: one JSON object, nothing else
    faster, peak = ode_reverses_faster(obj["segments"], 0.27)
    assert faster is expected
    assert obj["reverses_faster_than_travel"] is faster
    assert obj["peak_reverse_speed"] == pytest.approx(peak, abs=0.9 * 1e-4 + 1e-9)
    code, text = plan_cli(capsys, *RIG, *args)
    assert code == 0 and (WARNING in text.out) is expected
    if expected:
        assert f"reverses at {peak:.2f} m/s, faster than its speed at the e-stop" in text.out


def test_the_flag_follows_the_direction_of_travel(capsys):
    """Travelling in -x the backward speed is positive: the flag compares speeds, not velocities."""
    plan = plan_stop(Rig(0.5, 0.9), EStopState(-0.27), "steps", 10)
    faster, _ = ode_reverses_faster([s.as_dict() for s in plan.segments], -0.27)
    assert plan.summary()["reverses_faster_than_travel"] is faster
    code, out = plan_cli(capsys, "--length", "0.5", "--speed", "-0.27", "--a-max", "0.9", *ROBUST, "--json")
    obj = json.loads(out.out)
    assert code == 0 and obj["direction"] == -1
    assert obj["reverses_faster_than_travel"] is ode_reverses_faster(obj["segments"], -0.27)[0] is True


def test_compare_rows_carry_the_flag_and_the_text_warns(capsys, monkeypatch):
    rig, state = Rig(0.5, 0.9), EStopState(0.27)
    plans = [plan_stop(rig, state, "steps", 4), plan_stop(rig, state, "steps", 10, robust=0.1)]
    rows = [compare_row(p) for p in plans]
    for plan, row in zip(plans, rows):
        assert row["reverses_faster_than_travel"] is ode_reverses_faster([s.as_dict() for s in plan.segments], 0.27)[0]
    assert [r["reverses_faster_than_travel"] for r in rows] == [False, True]
    monkeypatch.setattr(cranebrake_cli, "compare_plans", lambda *_a, **_k: plans)
    assert main(["compare", *RIG]) == 0
    warnings = [line for line in capsys.readouterr().out.splitlines() if line.startswith("warning:")]
    assert warnings == [f"warning: {plans[1].name}: the trolley reverses at {plans[1].peak_reverse_speed:.2f} m/s, "
                        "faster than its 0.27 m/s at the e-stop"]


def test_infeasible_plan_has_no_verdict():
    plan = plan_stop(Rig(0.5, 0.9, v_max=0.2), EStopState(0.27), "steps", 4)   # 0.27 m/s breaks v_max
    assert not plan.feasible and plan.summary()["reverses_faster_than_travel"] is None


@pytest.mark.parametrize("step,expected", [(1.0, True), (0.01, False)])
def test_sweep_library_rows_carry_the_flag(step, expected):
    pytest.importorskip("cranebrake_fmi")
    from cranebrake_fmi import sweep
    from cranebrake_fmi.scenario import Scenario

    scenario = Scenario(step=step, family="steps", inputs=10)
    m = sweep.library_metrics(scenario)
    plan = plan_stop(Rig(0.5, 0.9), EStopState(0.27), "steps", 10, cycle_time=step)
    assert ode_reverses_faster([s.as_dict() for s in plan.segments], 0.27)[0] is expected
    assert m["reverses_faster_than_travel"] is expected and m["plan_start_delay"] == 0.0
    assert {"reverses_faster_than_travel", "plan_start_delay"} <= set(sweep.columns())

import json
import subprocess
import sys

import pytest

from cranebrake.cli import main

PLAN_KEYS = {"alpha", "braking_time", "safety_limit", "shaping_time", "stop_time", "payload_max_excursion",
             "trolley_max_position", "trolley_final_position", "residual_swing_amplitude", "peak_acceleration",
             "feasible", "reason", "inputs", "segments"}
RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]


def run(args):
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", *args], capture_output=True, text=True)
    return out.returncode, out.stdout, out.stderr


def test_plan_json_contract(tmp_path):
    png = tmp_path / "plan.png"
    code, out, _ = run(["plan", *RIG, "--inputs", "4", "--json", "--plot", str(png)])
    assert code == 0
    obj = json.loads(out)
    assert PLAN_KEYS <= obj.keys() and obj["feasible"] is True
    seg = obj["segments"]
    assert seg[0]["start"] == 0.0 and seg[0]["coefficients"] == [-0.9]
    assert seg[-1]["end"] == pytest.approx(obj["stop_time"])
    assert all(a["end"] == b["start"] for a, b in zip(seg, seg[1:]))
    assert png.stat().st_size > 10_000


def test_plan_infeasible_exit_1_with_json():
    code, out, _ = run(["plan", *RIG, "--family", "poly", "--inputs", "3", "--max-shaping-time", "3", "--json"])
    assert code == 1
    obj = json.loads(out)
    assert obj["feasible"] is False and obj["reason"]


@pytest.mark.parametrize("args,word", [(["--length", "nan", "--speed", "1", "--a-max", "1"], "nan"),
                                       (["--length", "0.5", "--speed", "0.27", "--a-max", "-2"], "-2"),
                                       ([*RIG, "--inputs", "2"], "2"), ([*RIG, "--family", "spline"], "spline")])
def test_invalid_arguments_exit_2_naming_the_value(args, word):
    code, out, err = run(["plan", *args, "--json"])
    assert code == 2 and out == "" and word in err


def test_compare_rows():
    code, out, _ = run(["compare", *RIG, "--json"])
    assert code == 0
    rows = json.loads(out)["rows"]
    names = [r["name"] for r in rows]
    assert names == ["proposed-steps-3", "proposed-steps-4", "proposed-steps-5", "proposed-poly-4",
                     "proposed-poly-5", "torb", "zv", "zvd", "ei", "time-optimal-zv",
                     "time-optimal", "proposed-steps-10-robust-0.1"]
    limit = rows[names.index("time-optimal")]
    assert limit["slower_than_limit"] == 0.0
    assert all(r["slower_than_limit"] >= -1e-12 for r in rows if r["name"].startswith("proposed"))
    for r in rows:
        assert {"stop_time", "payload_max_excursion", "residual_swing_amplitude", "peak_acceleration"} <= r.keys()


def test_singular_times_json():
    code, out, _ = run(["singular-times", "--length", "0.5", "--family", "steps", "--inputs", "3",
                        "--max-time", "5", "--json"])
    assert code == 0
    assert [round(t, 2) for t in json.loads(out)["singular_times"]] == [2.13, 4.26]


@pytest.mark.parametrize("sub", ["plan", "compare", "singular-times"])
def test_help(sub, capsys):
    with pytest.raises(SystemExit) as e:
        main([sub, "--help"])
    assert e.value.code == 0
    assert "--json" in capsys.readouterr().out

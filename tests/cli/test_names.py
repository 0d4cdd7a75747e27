"""One name per quantity (issue 14 item 1): the quantity's name is the primary flag and TOML key
(--a-max, --v-max, --family; a_max, v_max, family), the published spellings (--accel, --vmax, --shaper;
accel, vmax, shaper) are deprecated aliases that give exactly the same result; plan JSON has v_max beside
its deprecated alias speed_limit; docs/reference.md lists every alias."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from cranebrake import cli, schema
from cranebrake.reference import render
from cranebrake_fmi import cli as fmi_cli
from cranebrake_fmi import sweep
from cranebrake_fmi.scenario import TOML_KEYS, Scenario, scenario_keys

ROOT = Path(__file__).resolve().parents[2]
RENAMED = {"a_max": ("--a-max", "--accel", "a_max", "accel"), "v_max": ("--v-max", "--vmax", "v_max", "vmax"),
           "family": ("--family", "--shaper", "family", "shaper")}


def spelled(old: bool, length="0.5", a_max="0.9", v_max="0.3", family="steps"):
    """The rig and family options of `plan`, in the old or the new spelling."""
    pick = 1 if old else 0
    return ["--length", length, "--speed", "0.27", RENAMED["a_max"][pick], a_max, RENAMED["v_max"][pick], v_max,
            RENAMED["family"][pick], family]


def run_json(capsys, argv) -> tuple[int, dict]:
    code = cli.main(argv)
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_the_schema_names_each_renamed_flag_and_key():
    for name, (flag, old_flag, key, old_key) in RENAMED.items():
        q = schema.QUANTITIES[name]
        assert (q.flag, q.flag_aliases, q.toml, q.toml_aliases) == (flag, (old_flag,), key, (old_key,))
        assert q.dest == old_key == q.scenario_field     # argparse dest and Scenario field: the published name
        assert TOML_KEYS[key] == TOML_KEYS[old_key] == old_key


@pytest.mark.parametrize("family,v_max", [("steps", "0.3"), ("poly", "0"), ("time-optimal", "0.25")])
def test_old_and_new_flags_give_the_same_plan_json(capsys, family, v_max):
    new = run_json(capsys, ["plan", *spelled(False, family=family, v_max=v_max), "--json"])
    old = run_json(capsys, ["plan", *spelled(True, family=family, v_max=v_max), "--json"])
    assert new == old
    code, plan = new
    assert code in (0, 1) and plan["v_max"] == plan["speed_limit"]
    assert plan["v_max"] == (None if v_max == "0" else float(v_max))


def test_old_and_new_flags_give_the_same_compare_and_singular_times(capsys):
    rig_new = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9", "--v-max", "0.3"]
    rig_old = ["--length", "0.5", "--speed", "0.27", "--accel", "0.9", "--vmax", "0.3"]
    assert run_json(capsys, ["compare", *rig_new, "--json"]) == run_json(capsys, ["compare", *rig_old, "--json"])
    times = [run_json(capsys, ["singular-times", "--length", "0.5", flag, "poly", "--inputs", "3", "--max-time",
                               "6", "--json"]) for flag in ("--family", "--shaper")]
    assert times[0] == times[1] and len(times[0][1]["singular_times"]) == 6


def test_old_and_new_cosim_flags_give_the_same_scenario():
    parser = cli.build_parser()
    new = fmi_cli._scenario(parser.parse_args(["cosim", *spelled(False, family="poly")]))
    old = fmi_cli._scenario(parser.parse_args(["cosim", *spelled(True, family="poly")]))
    assert new == old == Scenario(length=0.5, speed=0.27, accel=0.9, vmax=0.3, shaper="poly")


def test_old_and_new_cosim_flags_give_the_same_cosim_json(fmu_build, capsys):
    """The co-simulation itself (FMPy, our master) with either spelling: the same metrics JSON."""
    runs = []
    for old in (False, True):
        argv = ["cosim", *spelled(old, v_max="0.3", family="poly"), "--inputs", "5", "--sim-end", "3",
                "--build-dir", str(fmu_build), "--json"]
        runs.append(run_json(capsys, argv))
    assert runs[0] == runs[1]
    code, metrics = runs[0]
    assert code in (0, 1) and metrics["stop_time"] is not None


@pytest.mark.parametrize("command", ["plan", "compare", "cosim", "singular-times"])
def test_help_lists_each_deprecated_alias(command):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    text = " ".join(sub.format_help().split())
    names = ("family",) if command == "singular-times" else ("a_max", "v_max") + (("family",) if command != "compare"
                                                                                else ())
    for name in names:
        flag, old_flag = RENAMED[name][:2]
        assert f"{flag} " in text and f"deprecated alias: {old_flag}" in text, (command, name)


@pytest.mark.parametrize("typed", ["--a-max", "--accel"])
def test_a_range_error_names_the_flag_typed(capsys, typed):
    code = cli.main(["plan", "--length", "0.5", "--speed", "0.27", typed, "-2"])
    err = capsys.readouterr().err
    assert code == 2 and f"{typed} -2.0 is out of range" in err


def test_both_flag_spellings_exit_2(capsys):
    code = cli.main(["plan", "--length", "0.5", "--speed", "0.27", "--a-max", "0.9", "--accel", "0.9"])
    err = capsys.readouterr().err
    assert code == 2 and "--a-max and --accel" in err
    assert cli.main(["plan", "--length", "0.5", "--speed", "0.27", "--accel", "0.9", "--accel", "0.9", "--json"]) == 0


def config(scenario: dict, swept: dict) -> dict:
    return {"scenario": scenario, "sweep": swept}


def test_old_and_new_toml_keys_give_the_same_scenarios():
    new = sweep.expand(*sweep.parse_config(config({"a_max": 0.5, "v_max": 0.4}, {"family": ["steps", "poly"]})))
    old = sweep.expand(*sweep.parse_config(config({"accel": 0.5, "vmax": 0.4}, {"shaper": ["steps", "poly"]})))
    assert new == old == [{"accel": 0.5, "vmax": 0.4, "shaper": s} for s in ("steps", "poly")]
    assert [Scenario(**row) for row in new] == [Scenario(accel=0.5, vmax=0.4, shaper=s) for s in ("steps", "poly")]
    # the CSV/parquet columns keep the published names (a contract)
    assert {"accel", "vmax", "shaper"} <= set(sweep.columns()) and not {"a_max", "v_max", "family"} & set(sweep.columns())


@pytest.mark.parametrize("name", list(RENAMED))
@pytest.mark.parametrize("table", ["scenario", "sweep"])
def test_both_spellings_in_one_table_is_an_error_naming_both(name, table):
    key, old_key = RENAMED[name][2:]
    value = "steps" if name == "family" else 0.5
    if table == "sweep":
        value = [value]
    with pytest.raises(ValueError) as err:
        sweep.parse_config({table: {key: value, old_key: value}})
    assert key in str(err.value) and old_key in str(err.value) and f"[{table}]" in str(err.value)
    with pytest.raises(ValueError, match=f"{key}.*{old_key}|{old_key}.*{key}"):
        scenario_keys({old_key: value, key: value})


def test_both_spellings_exit_2(tmp_path, capsys):
    path = tmp_path / "both.toml"
    path.write_text("[scenario]\naccel = 0.9\na_max = 0.9\n[sweep]\nlength = [0.5]\n")
    assert sweep.main([str(path), "--library-only", "--workers", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "accel" in err and "a_max" in err


def test_the_reference_lists_every_alias():
    text = (ROOT / "docs" / "reference.md").read_text()
    assert text == render()
    aliases = text.split("## Deprecated aliases")[1]
    for q in schema.QUANTITIES.values():
        for old in q.flag_aliases:
            assert f"| `{old}` | `{q.flag}` |" in aliases, old
        for old in q.toml_aliases:
            assert f"| TOML `{old}` | `{q.toml}` |" in aliases, old
    assert "| plan JSON `speed_limit` | `v_max` |" in aliases


def test_readme_examples_use_the_primary_names():
    readme = (ROOT / "README.md").read_text()
    commands = [line for line in readme.splitlines() if line.lstrip().startswith("cranebrake ")]
    assert commands
    for line in commands:
        for old in ("--accel", "--vmax", "--shaper"):
            assert f"{old} " not in line, line

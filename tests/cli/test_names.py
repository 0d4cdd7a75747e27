"""One name per quantity (issue 19 item 3): the quantity's name is the flag's argparse attribute, the TOML key,
the Scenario field, the sweep column and the JSON key; the spellings 0.2.0 removed (--accel, --vmax, --shaper,
cosim --stop-time; TOML accel, vmax, shaper, stop_time; plan JSON total_time, final_velocity, speed_limit;
sweep columns accel, vmax, shaper, sim_stop_time) are gone, not deprecated."""
from __future__ import annotations

import json
import re
from dataclasses import fields
from pathlib import Path

import pytest

from cranebrake import __version__, cli, schema
from cranebrake.reference import render
from cranebrake_fmi import cli as fmi_cli
from cranebrake_fmi import sweep
from cranebrake_fmi.scenario import SWEEP_KEYS, Scenario

ROOT = Path(__file__).resolve().parents[2]
RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]
REMOVED_FLAGS = {"plan": ["--accel", "--vmax", "--shaper"], "compare": ["--accel", "--vmax"],
                 "singular-times": ["--shaper"], "cosim": ["--accel", "--vmax", "--shaper", "--stop-time"]}
REMOVED_KEYS = ("accel", "vmax", "shaper", "stop_time")
REMOVED_JSON = ("total_time", "final_velocity", "speed_limit")
REMOVED_COLUMNS = ("accel", "vmax", "shaper", "sim_stop_time")


def run_json(capsys, argv) -> tuple[int, dict]:
    code = cli.main(argv)
    return code, json.loads(capsys.readouterr().out)


def test_the_issue_example_exits_2():
    assert cli.main(["plan", "--accel", "0.9"]) == 2


@pytest.mark.parametrize("command,flag", [(c, f) for c, flags in REMOVED_FLAGS.items() for f in flags])
def test_a_removed_flag_is_an_unknown_option(command, flag, capsys):
    needs = {"plan": RIG, "compare": RIG, "singular-times": ["--length", "0.5", "--max-time", "6"],
             "cosim": ["--build-dir", "/nonexistent"]}[command]
    assert cli.main([command, *needs, flag, "0.9"]) == 2
    assert f"unrecognized arguments: {flag}" in capsys.readouterr().err


def test_the_argparse_attribute_of_each_flag_is_its_quantity():
    parser = cli.build_parser()
    subs = next(a for a in parser._actions if a.dest == "command").choices
    seen = set()
    for command, sub in subs.items():
        for name, dest, flag, _ in sub.get_default("checked_options") or ():
            assert dest == name and flag == schema.QUANTITIES[name].flag, (command, name, dest)
            seen.add(name)
    assert {"a_max", "v_max", "family", "angle", "rate", "sim_end"} <= seen


def test_cosim_flags_make_the_scenario_in_its_names():
    args = cli.build_parser().parse_args(["cosim", *RIG, "--v-max", "0.3", "--family", "poly"])
    assert fmi_cli._scenario(args) == Scenario(length=0.5, speed=0.27, a_max=0.9, v_max=0.3, family="poly")


def test_the_schema_has_no_alias_machinery():
    q = schema.QUANTITIES["a_max"]
    for gone in ("flag_aliases", "toml_aliases", "dest", "scenario_field"):
        assert not hasattr(q, gone), gone
    for q in schema.QUANTITIES.values():
        assert "deprecated" not in f"{q.json} {q.csv} {q.python}", q.name


def test_scenario_fields_are_the_quantities_names():
    names = {f.name for f in fields(Scenario)}
    assert names <= set(schema.QUANTITIES) and set(SWEEP_KEYS) <= names
    for old in ("accel", "vmax", "shaper", "stop_time"):
        assert old not in names
        with pytest.raises(TypeError):
            Scenario(**{old: 1.0})


@pytest.mark.parametrize("key", REMOVED_KEYS)
def test_a_removed_toml_key_is_unknown(key, tmp_path, capsys):
    path = tmp_path / "old.toml"
    path.write_text(f"[scenario]\n{key} = 0.9\n[sweep]\nlength = [0.5]\n")
    assert sweep.main([str(path), "--library-only", "--workers", "0", "--no-progress"]) == 2
    assert f"unknown key(s) '{key}'" in capsys.readouterr().err


def test_sweep_columns_are_the_primary_names():
    cols = sweep.columns()
    assert {"a_max", "v_max", "family", "sim_end"} <= set(cols)
    assert not set(REMOVED_COLUMNS) & set(cols)


def test_plan_json_has_only_the_primary_keys(capsys):
    code, plan = run_json(capsys, ["plan", *RIG, "--v-max", "0.3", "--json"])
    assert code == 0 and plan["v_max"] == 0.3 and plan["stop_time"] > 0 and "final_trolley_velocity" in plan
    assert not set(REMOVED_JSON) & set(plan)


def test_the_reference_lists_no_alias():
    text = (ROOT / "docs" / "reference.md").read_text()
    assert text == render()
    assert "Deprecated aliases" not in text and "deprecated" not in text.lower()


@pytest.mark.parametrize("path", ["README.md", "docs/reference.md", "docs/importing.md", "examples/sweep.toml"])
def test_docs_use_only_the_primary_names(path):
    text = (ROOT / path).read_text()
    for old in ("--accel", "--vmax", "--shaper", "--stop-time", "total_time", "final_velocity", "speed_limit",
                "sim_stop_time"):
        assert not re.search(rf"(?<![\w-]){re.escape(old)}(?![\w-])", text), (path, old)
    for line in text.splitlines():   # TOML keys (README's and the example's config blocks)
        assert not re.match(r"\s*(accel|vmax|shaper|stop_time)\s*=", line), (path, line)


def test_the_version_and_the_changelog_list_the_removals():
    assert __version__ == "0.2.0"
    changelog = (ROOT / "CHANGELOG.md").read_text()
    removed = changelog.split("## 0.2.0")[1].split("\n## ")[0].split("### Removed")[1]
    for old in [*{f for flags in REMOVED_FLAGS.values() for f in flags}, *REMOVED_JSON, "sim_stop_time"]:
        assert f"`{old}`" in removed, old
    for key in REMOVED_KEYS:
        assert f"TOML `{key}`" in removed, key

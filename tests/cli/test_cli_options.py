"""Issue 23, the command line: every option's range error names the flag; plausibility warnings; cosim
runs given FMU files and refuses a build folder that lacks them; --version loads no solver."""
import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cranebrake import schema
from cranebrake.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]
NEEDS = {"plan": RIG, "compare": RIG, "singular-times": ["--length", "0.5", "--max-time", "3"], "cosim": [],
         "sweep": [str(ROOT / "examples" / "sweep.toml"), "--library-only"]}
NO_RANGE = {"--plot", "--csv", "--out", "--scheduler", "--build-dir", "--planner", "--plant", "--engine"}


def subparsers():
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def bad_values(command, action):
    """Values out of range for the option: outside its schema range at each finite end, nan, not a
    choice; -1 for the other numbers (none of them accepts a negative)."""
    name = next((n for n, dest, _, fmu in subparsers()[command].get_default("checked_options") or ()
                 if dest == action.dest), None)
    if action.choices is not None:
        return ["bogus"]
    if name is not None:
        q = schema.QUANTITIES[name]
        r = q.fmu_range if q.fmu_range is not None and action.dest == "inputs" and command == "cosim" else q.range
        ends = [e for e in (r.low - max(1.0, abs(r.low)), r.high * 10 + 1) if math.isfinite(e)]
        values = [int(e) for e in ends] if action.type is int else ends
        return [repr(v) for v in values] + ([] if action.type is int else ["nan"])
    return ["-1", "nan"] if action.type is float else ["-1"]


CASES = [(command, action.option_strings, value)
         for command, parser in subparsers().items() for action in parser._actions
         if action.option_strings and action.nargs != 0 and not set(action.option_strings) & NO_RANGE
         and action.dest != "help" for value in bad_values(command, action)]


def test_every_value_taking_option_is_walked():
    walked = {(c, o[0]) for c, o, _ in CASES}
    assert {("plan", "--initial-angle"), ("plan", "--inputs"), ("cosim", "--sim-end"),
            ("cosim", "--estop-time"), ("singular-times", "--max-time"), ("sweep", "--workers")} <= walked


def shown(value: str) -> tuple:
    """How a message may show the value typed: as typed, or as the float it is."""
    try:
        return value, repr(float(value))
    except ValueError:
        return (value,)


@pytest.mark.parametrize("command,flags,value", CASES, ids=[f"{c} {o[-1]} {v}" for c, o, v in CASES])
def test_an_out_of_range_value_exits_2_naming_the_flag_as_typed(command, flags, value, capsys):
    folder = ["--build-dir", "/nonexistent"] if command in ("cosim", "sweep") else []   # nothing may run
    needs = NEEDS[command]
    if flags[0] in needs:                               # the option under test replaces the required one
        at = needs.index(flags[0])
        needs = needs[:at] + needs[at + 2:]
    for flag in flags:
        assert main([command, *needs, *folder, flag, value]) == 2
        err = capsys.readouterr().err
        assert flag in err and any(v in err for v in shown(value)), err


@pytest.mark.parametrize("args,names", [
    (["--sim-end", "0.5"], ["--sim-end 0.5", "--estop-time 1.0"]),
    (["--step", "1e-6", "--sim-end", "100"], ["--sim-end 100.0", "--step 1e-06"]),
])
def test_cosim_cross_option_errors_name_both_flags(args, names, capsys):
    assert main(["cosim", *args]) == 2
    err = capsys.readouterr().err
    assert all(n in err for n in names), err


def test_plan_speed_in_cm_per_s_warns_on_stderr_and_in_json_exit_0(capsys):
    assert main(["plan", "--length", "0.5", "--speed", "27", "--a-max", "0.9", "--json"]) == 0
    out, err = capsys.readouterr()
    warnings = json.loads(out)["warnings"]
    assert len(warnings) == 1 and warnings[0].startswith("--speed 27 m/s") and warnings[0] in err
    assert main(["plan", *RIG]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(["plan", *RIG, "--json"]) == 0 and json.loads(capsys.readouterr().out)["warnings"] == []


def test_compare_warns_for_a_length_in_mm(capsys):
    assert main(["compare", "--length", "500", "--speed", "0.27", "--a-max", "0.9", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["warnings"][0].startswith("--length 500 m") and "--length 500 m" in err


def test_sweep_summary_lists_each_implausible_value_once(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text("[scenario]\nlength = 0.5\n[sweep]\nspeed = [0.27, 27.0]\nfamily = ['steps', 'poly']\n")
    assert main(["sweep", str(cfg), "--library-only", "--workers", "0", "--no-progress", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["warnings"] == ["speed 27 m/s is outside what real overhead cranes have ([-6, 6] m/s): "
                                           "a unit slip? It is used as given"]
    assert err.count("warning: speed 27") == 1


def test_the_plausible_ranges_hold_the_paper_rig_and_refuse_the_unit_slips():
    from cranebrake.plausibility import plausibility_warnings

    assert plausibility_warnings({"length": 0.5, "speed": 0.27, "a_max": 0.9, "gravity": 9.81, "v_max": 0.3}) == []
    assert len(plausibility_warnings({"length": 500.0, "speed": -27.0, "a_max": 90.0, "gravity": 981.0})) == 4


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["plan", "--help"], ["cosim", "--help"]])
def test_version_and_help_load_no_solver(args):
    code = ("import sys\nfrom cranebrake.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'numpy', 'matplotlib')), "
            "file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr


def test_cosim_refuses_a_build_dir_without_the_fmus(tmp_path, capsys):
    missing = tmp_path / "typo"
    assert main(["cosim", "--build-dir", str(missing)]) == 2
    err = capsys.readouterr().err
    assert "--build-dir" in err and str(missing) in err and "--build" in err
    assert not missing.exists()                        # nothing built
    assert main(["cosim", "--build-dir", str(tmp_path), "--engine", "libcosim"]) == 2
    assert "CraneBrake.ssp" in capsys.readouterr().err
    assert main(["cosim", "--planner", str(tmp_path / "none.fmu")]) == 2
    assert "--planner" in capsys.readouterr().err


def test_cosim_without_build_dir_builds_what_build_lacks(tmp_path, monkeypatch):
    """No --build-dir: build/ of the current folder, built first when it lacks the FMUs (an installed
    package in an empty folder); the build itself is recorded, not run."""
    from cranebrake_fmi import cli as fmi_cli

    built, ran = [], []

    def run(scenario, engine, folder):
        ran.append(Path(folder))
        raise FileNotFoundError("recorded, not run")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(fmi_cli, "build_fmus", lambda folder, engine: built.append((folder, engine)))
    monkeypatch.setattr(fmi_cli, "run_cosim", run)
    assert main(["cosim", "--json"]) == 3
    assert built == [("build", "fmpy")] and ran == [Path("build")]


@pytest.fixture(scope="module")
def renamed(fmu_build, tmp_path_factory):
    """The built FMUs copied to another folder under other names."""
    folder = tmp_path_factory.mktemp("given")
    shutil.copyfile(fmu_build / "CraneBrakePlanner.fmu", folder / "my-planner.fmu")
    shutil.copyfile(fmu_build / "CranePlant.fmu", folder / "my-plant.fmu")
    return folder


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_cosim_runs_the_fmu_files_given(fmu_build, renamed, engine, tmp_path, capsys):
    base = ["cosim", "--step", "0.01", "--json", "--engine", engine]
    assert main([*base, "--build-dir", str(fmu_build)]) == 0
    default = json.loads(capsys.readouterr().out)
    assert main([*base, "--build-dir", str(tmp_path / "absent"), "--planner", str(renamed / "my-planner.fmu"),
                 "--plant", str(renamed / "my-plant.fmu")]) == 0
    given = json.loads(capsys.readouterr().out)
    assert default.pop("wall_time", None) == given.pop("wall_time", None)
    assert given == default and given["stop_time"] > 0
    assert sorted(p.name for p in renamed.iterdir()) == ["my-planner.fmu", "my-plant.fmu"]   # used as they are


def test_cosim_build_with_both_files_given_is_refused(renamed, capsys):
    assert main(["cosim", "--build", "--planner", str(renamed / "my-planner.fmu"),
                 "--plant", str(renamed / "my-plant.fmu")]) == 2
    assert "--build" in capsys.readouterr().err


def test_cosim_times_are_whole_steps_without_float_noise(fmu_build, tmp_path, capsys):
    table = tmp_path / "c.csv"
    assert main(["cosim", "--step", "0.001", "--json", "--build-dir", str(fmu_build), "--csv", str(table)]) == 0
    stop = json.loads(capsys.readouterr().out)["stop_time"]
    assert stop == float(f"{stop:.3f}") and len(repr(stop)) <= 5       # k steps of 1 ms, e.g. 1.58
    times = [line.split(",")[0] for line in table.read_text().splitlines()[1:]]
    assert all(t == repr(round(k * 1e-3, 3)) for k, t in enumerate(times))

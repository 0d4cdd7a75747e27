"""CLI conventions (issue 13 item 6): --version, a bare `cranebrake`, defaults in --help, exit 2 for
out-of-range options and wrong-type TOML values, progress on stderr, one line on Ctrl-C in a sweep."""
import argparse
import io
import os
import signal
import subprocess
import sys
import time

import pytest

import cranebrake
from cranebrake.cli import build_parser
from cranebrake.progress import Progress

RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]


def run(*args, **kw):
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", *args], capture_output=True, text=True, **kw)
    return out.returncode, out.stdout, out.stderr


def test_version():
    code, out, _ = run("--version")
    assert code == 0 and out.strip() == f"cranebrake {cranebrake.__version__}"
    from importlib.metadata import version
    assert version("cranebrake") == cranebrake.__version__


def test_bare_command_prints_the_help():
    code, out, err = run()
    assert code == 0 and out.startswith("usage: cranebrake") and "plan" in out and "sweep" in out and not err


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action.choices


def test_every_option_states_its_default():
    parser, subs = _subparsers()
    assert {"plan", "compare", "singular-times", "cosim", "sweep"} <= set(subs)
    for name, sub in [("cranebrake", parser), *subs.items()]:
        formatter = sub._get_formatter()
        for action in sub._actions:
            if not action.option_strings or action.required or isinstance(
                    action, (argparse._HelpAction, argparse._VersionAction, argparse._StoreTrueAction)):
                continue
            text = formatter._expand_help(action)
            assert "default" in text, f"{name} {action.option_strings[0]}: {text!r}"


@pytest.mark.parametrize("args,named", [
    (["plan", *RIG, "--cycle-time", "100"], "--cycle-time 100.0"),
    (["plan", *RIG, "--cycle-time", "0"], "--cycle-time 0.0"),
    (["plan", *RIG, "--max-shaping-time", "1e6"], "--max-shaping-time 1000000.0"),
    (["plan", *RIG, "--shaping-time", "-1"], "--shaping-time -1.0"),
    (["singular-times", "--length", "0.5", "--max-time", "1e6"], "--max-time 1000000.0"),
])
def test_out_of_range_options_exit_2_naming_them(args, named):
    t0 = time.perf_counter()
    code, out, err = run(*args)
    assert code == 2 and named in err and "out of range" in err and not out
    assert time.perf_counter() - t0 < 60      # refused, not searched


@pytest.mark.parametrize("toml,named", [
    ('[scenario]\nlength = "long"\n', "length = 'long'"),
    ('[sweep]\nnonlinear = [1]\n', "nonlinear = 1"),
    ('[sweep]\ninputs = [4.5]\n', "inputs = 4.5"),
    ('[scenario]\nfamily = 2\n', "family = 2"),
])
def test_wrong_type_in_toml_exits_2_naming_key_and_value(tmp_path, toml, named):
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    code, out, err = run("sweep", str(path), "--library-only", "--workers", "0", "--no-progress")
    assert code == 2 and named in err and "wrong type" in err and not out


def test_progress_shows_only_for_slow_work():
    fast = io.StringIO()
    with Progress("x", stream=fast, after=1.0) as p:
        p(0.5)
    assert fast.getvalue() == ""
    slow = io.StringIO()
    with Progress("x", stream=slow, after=0.05, every=0.05) as p:
        p(1.25)
        time.sleep(1.3)
    lines = slow.getvalue().splitlines()
    assert lines[0].startswith("x: ") and "T = 1.25 s" in lines[0] and lines[-1].startswith("x: done in")


def test_slow_plan_reports_progress_on_stderr_and_keeps_stdout_json():
    # steps-10 robust to ±30 % of L searches every shaping time up to 20 periods: about a second, less on a
    # fast machine, so progress is asked for from the start instead of after the default 1 s of silence
    env = dict(os.environ, CRANEBRAKE_PROGRESS_AFTER="0")
    code, out, err = run("plan", *RIG, "--family", "steps", "--inputs", "10", "--robust", "0.3", "--json", env=env)
    import json
    assert json.loads(out)["name"] == "proposed-steps-10-robust-0.3"
    lines = err.splitlines()
    assert len(lines) >= 2 and "shaping times tried" in lines[0] and lines[-1].startswith("cranebrake plan: done in")


@pytest.mark.skipif(os.name != "posix", reason="process groups and SIGINT")
def test_ctrl_c_in_a_sweep_prints_one_line(tmp_path, fmu_build):
    import re
    import threading

    config = tmp_path / "long.toml"
    config.write_text("[scenario]\nsim_end = 30.0\n[sweep]\nlength = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]\n"
                      "speed = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]\n")
    proc = subprocess.Popen([sys.executable, "-m", "cranebrake.cli", "sweep", str(config), "--workers", "2",
                             "--build-dir", str(fmu_build)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    err, started = [], threading.Event()

    def read():   # the progress bar on stderr says when the workers run scenarios
        for chunk in iter(lambda: proc.stderr.read(1), ""):
            err.append(chunk)
            if not started.is_set() and re.search(r"\b[1-9]\d*/80\b", "".join(err[-200:])):
                started.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        _interrupt_and_check(proc, err, started, reader)
    finally:   # a sweep that did not end (a failed run once left one behind, hung after its Ctrl-C)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


def _interrupt_and_check(proc, err, started, reader):
    t0 = time.monotonic()
    assert started.wait(300), "".join(err)
    t_started = time.monotonic() - t0
    os.killpg(proc.pid, signal.SIGINT)      # a terminal's Ctrl-C: the whole foreground process group
    proc.wait(timeout=120)
    t_ended = time.monotonic() - t0
    reader.join(timeout=30)
    out = proc.stdout.read()
    bar = "".join(err).replace("\r", "\n").splitlines()
    lines = [line for line in bar if line.strip() and not line.startswith("sweep")]  # tqdm's bar lines: "sweep"
    assert proc.returncode == 130, (lines, bar[-3:], out[-400:], f"interrupt at {t_started:.1f} s, end at "
                                    f"{t_ended:.1f} s")
    assert len(lines) == 1 and lines[0].startswith("cranebrake sweep: interrupted:"), lines

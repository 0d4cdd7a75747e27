"""Compare what two git revisions compute (HEAD and an older one by default): plan fingerprints, the FMUs'
cross-check CSVs and the default co-simulation report.

    python tests/compare_revision.py REV                 # fingerprints (the quick set), cross-check, cosim
    python tests/compare_revision.py REV --all           # the cycle-grid and robust requests too (slow)
    python tests/compare_revision.py REV --only fingerprints|fmus
    python tests/compare_revision.py REV --new REV2      # REV2 instead of HEAD

Both sides are `git archive` exports (so uncommitted changes are not compared), each installed (pip, not
editable, no dependencies: C core built, package data in place) into its own folder and run in its own
`python -S` process with this venv's numpy, scipy and fmpy. Keys renamed by 0.2.0 (CHANGELOG.md) are mapped
to their new names before comparing; every other difference is printed. Exit 0 when all is equal, else 1.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import runpy
import subprocess
import sys
import sysconfig
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SITE = "_site"  # where export() installs a revision
FINGERPRINTS = ROOT / "tests" / "fingerprints.py"
#: 0.2.0's renamed JSON keys (old: new)
RENAMED = {"total_time": "stop_time", "final_velocity": "final_trolley_velocity", "speed_limit": "v_max"}


def slow(request: dict) -> bool:
    """The requests left out of the quick set: those on a cycle grid or with a robust tolerance (older
    revisions take minutes of CPU on each)."""
    return bool(request.get("cycle_time") or request.get("robust"))


def export(rev: str, into: Path) -> str:
    """REV's tree into `into` (its C core built in place); returns the full commit hash."""
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                            capture_output=True, text=True)
    if commit.returncode:
        raise SystemExit(f"unknown git revision {rev!r}: {commit.stderr.strip()}")
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit.stdout.strip()], capture_output=True,
                             check=True)
    into.mkdir(parents=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    # installed (not editable, no dependencies) into into/_site: the package as a user gets it, C core built,
    # fmu_src/ and ssp/ where its package data puts them
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(into / SITE),
                    str(into)], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return commit.stdout.strip()


def isolated_env(tree: Path) -> dict:
    """The environment of a process run with `python -S` that imports `tree`'s packages and this venv's
    third-party ones: -S skips site's .pth files, so an editable install of this checkout cannot shadow
    `tree`'s packages."""
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree / SITE), sysconfig.get_paths()["purelib"]]),
                MPLBACKEND="Agg")


def run_python(tree: Path, code: str, *args: str, cwd: Path | None = None) -> str:
    """stdout of `python -S -c code args` importing `tree`'s installed packages (checked), run in tree/build."""
    (tree / "build").mkdir(exist_ok=True)
    env = isolated_env(tree)
    guard = (f"import cranebrake, pathlib; assert pathlib.Path(cranebrake.__file__).is_relative_to({str(tree / SITE)!r}),"
             " cranebrake.__file__\n")
    proc = subprocess.run([sys.executable, "-S", "-c", guard + code, *args], env=env, cwd=cwd or tree / "build",
                          capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"{tree.name}: {proc.stderr.strip()[-2000:]}")
    return proc.stdout


def renamed(value):
    """`value` with 0.2.0's renamed keys mapped to their new names (recursively)."""
    if isinstance(value, dict):
        return {RENAMED.get(k, k): renamed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [renamed(v) for v in value]
    return value


def differences(old, new, path="") -> list[str]:
    """Paths where `old` and `new` differ, with both values."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            if key not in old or key not in new:
                out.append(f"{path}/{key}: only in {'new' if key in new else 'old'}")
            else:
                out += differences(old[key], new[key], f"{path}/{key}")
        return out
    return [] if old == new else [f"{path}: {old!r} -> {new!r}"]


def fingerprints(tree: Path, everything: bool) -> list[dict]:
    code = ("import json, runpy, sys\n"
            f"m = runpy.run_path({str(FINGERPRINTS)!r})\n"
            "from cranebrake.output import json_safe\n"
            "out = []\n"
            "for r in json.loads(sys.argv[1]):\n"
            "    out.append({'request': r, 'plan': json_safe(m['plan'](r).summary())})\n"
            "print(json.dumps(out))\n")
    requests = runpy.run_path(str(FINGERPRINTS))["requests"]()
    if not everything:
        requests = [r for r in requests if not slow(r)]
    return json.loads(run_python(tree, code, json.dumps(requests)))


def compare_fingerprints(old_tree: Path, new_tree: Path, everything: bool) -> int:
    with ThreadPoolExecutor(2) as pool:  # each side is its own process: both run at once
        old, new = pool.map(lambda tree: fingerprints(tree, everything), (old_tree, new_tree))
    bad = 0
    for a, b in zip(old, new):
        diff = differences(renamed(a["plan"]), b["plan"])
        if diff:
            bad += 1
            print(f"plan differs for {json.dumps(b['request'])}:\n  " + "\n  ".join(diff))
    print(f"fingerprints: {len(new) - bad} of {len(new)} plans equal")
    return bad


def read_csv(path: Path) -> list[list[str]]:
    with path.open(newline="") as f:
        return list(csv.reader(f))


def csv_difference(old: list[list[str]], new: list[list[str]]) -> str:
    """How two CSV tables differ: header or length, else the largest |difference| per column relative to the
    column's largest |value| (the numeric columns)."""
    if old[0] != new[0] or len(old) != len(new):
        return f"header {old[0]} -> {new[0]}, {len(old)} -> {len(new)} rows"
    a, b = (np.array([[float(v) for v in row] for row in rows[1:]]) for rows in (old, new))
    scale = np.maximum(np.abs(a).max(axis=0), np.finfo(float).tiny)
    worst = np.abs(a - b).max(axis=0) / scale
    return ", ".join(f"{name} {w:.2g}" for name, w in zip(old[0], worst) if w)


def compare_fmus(old_tree: Path, new_tree: Path) -> int:
    bad = 0
    for tree in (old_tree, new_tree):
        run_python(tree, "import sys\nfrom cranebrake_fmi.fmu_build.build import main\nsys.exit(main(sys.argv[1:]))\n",
                   "--build-dir", str(tree / "build"))
    files = sorted(p.relative_to(new_tree / "build") for p in (new_tree / "build").rglob("cross-check/**/*.csv"))
    for rel in files:
        old_file = old_tree / "build" / rel
        if not old_file.is_file():
            print(f"cross-check {rel}: not written by the old revision")
            bad += 1
        else:
            old_rows, new_rows = read_csv(old_file), read_csv(new_tree / "build" / rel)
            if old_rows != new_rows:
                print(f"cross-check {rel}: differs ({csv_difference(old_rows, new_rows)})")
                bad += 1
    print(f"cross-check: {len(files) - bad} of {len(files)} CSVs equal")
    code = "import sys\nfrom cranebrake.cli import main\nsys.exit(main())\n"
    reports = [json.loads(run_python(tree, code, "cosim", "--json", "--build-dir", str(tree / "build")))
               for tree in (old_tree, new_tree)]
    diff = differences(renamed(reports[0]), reports[1])
    print("cosim --json: " + ("equal" if not diff else "differs:\n  " + "\n  ".join(diff)))
    return bad + bool(diff)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rev", help="the git revision to compare with (e.g. HEAD~3)")
    p.add_argument("--new", default="HEAD", help="the revision to compare it with (default HEAD)")
    p.add_argument("--all", action="store_true", help="every fingerprint request (those on a cycle grid or robust too)")
    p.add_argument("--only", choices=("fingerprints", "fmus"), help="one comparison only")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="compare-revision-") as tmp:
        old_tree, new_tree = Path(tmp) / "old", Path(tmp) / "new"
        print(f"{args.rev} = {export(args.rev, old_tree)[:12]}, {args.new} = {export(args.new, new_tree)[:12]}")
        bad = 0
        if args.only in (None, "fingerprints"):
            bad += compare_fingerprints(old_tree, new_tree, args.all)
        if args.only in (None, "fmus"):
            bad += compare_fmus(old_tree, new_tree)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

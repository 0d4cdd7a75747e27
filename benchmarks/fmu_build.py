"""What the FMU benchmarks share: our two FMUs built into a folder (build_fmu.py in a subprocess, so the
benchmark measures the FMUs as shipped), a percentile that tolerates an empty sample, and the record of
where and when a result was measured."""
from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def build_fmus(dest: Path, *options: str) -> Path:
    """Build CranePlant.fmu and CraneBrakePlanner.fmu into `dest` (no SSP, plus `options`); exits with
    build_fmu.py's output if it fails; returns `dest`."""
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(dest), "--no-ssp",
                           *options], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(proc.stdout + proc.stderr)
    return dest


def percentile(x, q) -> float | None:
    """The q-th percentile of x, None for an empty x."""
    return float(np.percentile(np.asarray(x), q)) if len(x) else None


def run_record(started: _dt.datetime, load_before: list) -> dict:
    """The result file's provenance: git commit, machine, load average before and after, date."""
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    return {"git_commit": head.stdout.strip() or None,
            "machine": {"platform": platform.platform(), "logical_cpus": os.cpu_count(),
                        "python": platform.python_version()},
            "load_average_before": load_before, "load_average_after": list(os.getloadavg()),
            "date": started.isoformat(timespec="seconds")}

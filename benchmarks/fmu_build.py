"""What the FMU benchmarks share: our two FMUs built into a folder (build_fmu.py in a subprocess, so the
benchmark measures the FMUs as shipped), and a percentile that tolerates an empty sample."""
from __future__ import annotations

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

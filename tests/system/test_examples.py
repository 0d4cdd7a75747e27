"""examples/ run as a user runs them (issue 13 item 8), and their numbers agree with cranebrake's own."""
import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def run_example(name, *args):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / name), *args], capture_output=True, text=True,
                         cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_fmpy_batch_over_cable_lengths(fmu_build, tmp_path):
    from cranebrake_fmi.cosim import CosimSession, Scenario

    out = tmp_path / "batch.csv"
    text = run_example("fmpy_batch.py", "--build-dir", str(fmu_build), "--lengths", "0.3", "1.0", "2.0",
                       "--out", str(out))
    assert "3 rows written" in text
    rows = list(csv.DictReader(open(out)))
    assert [float(r["length"]) for r in rows] == [0.3, 1.0, 2.0]
    with CosimSession(fmu_build) as session:           # the same e-stops through cranebrake's master
        for r in rows:
            result = session.run(Scenario(length=float(r["length"]), speed=0.27))
            m = result.metrics()
            k = result.estop_index    # the example samples at the communication points, as its docstring says
            sampled = float(np.max(result.x_payload[k:] - result.x_payload[k]))
            assert float(r["stop_time"]) == pytest.approx(m["stop_time"], abs=1e-9)
            assert float(r["payload_max_excursion"]) == pytest.approx(sampled, abs=1e-12)
            assert sampled <= m["payload_max_excursion"] <= sampled + 1e-6   # cosim's includes inside the steps
            assert float(r["safety_limit"]) == pytest.approx(m["safety_limit"], abs=1e-12)
            assert float(r["residual_swing"]) < 1e-9 and abs(float(r["final_trolley_velocity"])) < 1e-9
            assert float(r["payload_max_excursion"]) <= float(r["safety_limit"]) + 1e-9


def test_library_example():
    text = run_example("library_api.py")
    assert text.startswith("proposed-steps-4: braking")
    ode = re.search(r"ODE: max payload ([\d.]+) m, final speed (\S+) m/s, swing left (\S+) rad", text)
    limit = float(re.search(r"safety limit X = ([\d.]+) m", text).group(1))
    assert ode and float(ode.group(1)) <= limit + 1e-6
    assert abs(float(ode.group(2))) < 1e-9 and float(ode.group(3)) < 1e-9

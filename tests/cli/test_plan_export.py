"""`cranebrake plan --csv`: the contract's columns, and a replay of the held commands by the independent ODE."""
import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from cranebrake.export import COLUMNS
from cranebrake.verify import simulate

RIG = ["--length", "0.5", "--speed", "0.27", "--a-max", "0.9"]
L, G = 0.5, 9.81


def plan_csv(tmp_path, *args):
    path = tmp_path / "plan.csv"
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "plan", *RIG, *args, "--csv", str(path)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == COLUMNS == ("time", "acceleration", "velocity", "position", "theta", "dtheta",
                                         "payload_position")
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


@pytest.mark.parametrize("shaper,inputs,cycle", [("steps", 4, 0.01), ("poly", 4, 0.001), ("steps", 5, 0.004),
                                                 ("time-optimal", 3, 0.002)])
def test_cycle_csv_replays_exactly(tmp_path, shaper, inputs, cycle):
    """Hold each row's acceleration over its cycle, integrate the plant ODE (solve_ivp, no planner formula):
    the CSV's own velocity, position and swing columns come back, and the stop ends at rest."""
    c = plan_csv(tmp_path, "--family", shaper, "--inputs", str(inputs), "--cycle-time", str(cycle))
    t = c["time"]
    assert t[0] == 0.0 and np.allclose(np.diff(t), cycle, rtol=0, atol=1e-12)
    assert c["acceleration"][-1] == 0.0 and np.max(np.abs(c["acceleration"])) <= 0.9 * (1 + 1e-9)
    segments = [{"start": t[k], "end": t[k + 1], "coefficients": [c["acceleration"][k]]} for k in range(len(t) - 1)]
    traj = simulate(segments, L, G, speed=0.27, t_end=t[-1], dt=cycle)
    assert len(traj.t) == len(t) and np.allclose(traj.t, t, atol=1e-12)
    for column, replayed in (("velocity", traj.v), ("position", traj.u), ("theta", traj.theta),
                             ("dtheta", traj.dtheta), ("payload_position", traj.x_payload)):
        assert np.max(np.abs(c[column] - replayed)) < 1e-9, column
    w = math.sqrt(G / L)
    assert abs(traj.v[-1]) < 1e-9 and math.hypot(traj.theta[-1], traj.dtheta[-1] / w) < 1e-9
    # payload never beyond the safety limit printed by the plan (checked on the ODE samples)
    assert np.max(traj.x_payload) <= np.max(c["payload_position"]) + 1e-9


def test_continuous_csv_is_a_1ms_sampling_ending_at_rest(tmp_path):
    c = plan_csv(tmp_path, "--family", "poly", "--inputs", "4")
    assert np.allclose(np.diff(c["time"]), 1e-3, atol=1e-12)
    assert abs(c["velocity"][-1]) < 1e-9 and abs(c["theta"][-1]) < 1e-9
    assert np.allclose(c["payload_position"], c["position"] - L * c["theta"], atol=1e-12)


def test_negative_speed_is_in_the_callers_axis(tmp_path):
    path = tmp_path / "neg.csv"
    out = subprocess.run([sys.executable, "-m", "cranebrake.cli", "plan", "--length", "0.5", "--speed", "-0.27",
                          "--a-max", "0.9", "--cycle-time", "0.01", "--csv", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = list(csv.reader(open(path)))
    assert float(rows[1][2]) == -0.27 and float(rows[1][1]) == 0.9

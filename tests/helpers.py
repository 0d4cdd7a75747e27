"""What several test folders share: the ODE check of a plan, the oracle on its plain-float paths, the FMU
sources as modules, the FMUs' pins, polling, the long run's records (pytest's pythonpath puts this folder on
sys.path: `from helpers import ...`)."""
import json
import os
import shutil
import subprocess
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from cranebrake import verify

FIELDS = ("acceleration", "velocity", "position", "theta", "dtheta", "payload_position", "payload_velocity")
LIMIT_TOL = 1e-9  # m, m/s²: rounding allowed on the 0.1 ms grid
ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "cranebrake" / "core"
CORE_FLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]  # setup.py's, for a program


def build_core_test(tmp_path: Path, name: str, sources=None, include: Path = CORE) -> Path:
    """tests/core/<name>.c compiled with the core's strict flags against `sources` (every file of the C core by
    default), into tmp_path; skips without gcc."""
    import pytest
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    exe = tmp_path / name
    sources = sorted(CORE.glob("*.c")) if sources is None else sources
    proc = subprocess.run(["gcc", *CORE_FLAGS, f"-I{include}", "-o", str(exe), str(ROOT / "tests" / "core" / f"{name}.c"),
                           *map(str, sources), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def run_under_valgrind(command) -> None:
    """`command` (a C test and its arguments) under valgrind: exit 0, no error and no leak reported; skips
    without valgrind."""
    import pytest
    if shutil.which("valgrind") is None:
        pytest.skip("no valgrind")
    proc = subprocess.run(["valgrind", "-q", "--error-exitcode=1", "--leak-check=full", *map(str, command)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr


def check_plan_by_ode(plan, residual_tol=1e-9, speed_tol=1e-9, dt=1e-4, with_final=False):
    """Integrate the plant under the plan's segments (independent of the planner) and check every limit.

    Returns the sampled trajectory, and with `with_final` also the final state (u, u', θ, θ')."""
    s = plan.state.in_travel_frame(plan.direction)
    segments = [seg.as_dict() for seg in plan.segments]
    traj = verify.simulate(segments, plan.rig.length, plan.rig.gravity, s.speed, s.angle, s.rate,
                           t_end=plan.duration, dt=dt)
    final = verify.final_state(segments, plan.rig.length, plan.rig.gravity, s.speed, s.angle, s.rate)
    w = plan.rig.omega
    assert np.hypot(final[2], final[3] / w) <= residual_tol, "residual swing"
    assert abs(final[1]) <= speed_tol, "trolley not stopped"
    X = plan.safety_limit
    assert traj.x_payload.max() <= X + LIMIT_TOL, "payload passes X"
    assert traj.u.max() <= X + LIMIT_TOL, "trolley passes X"
    assert np.abs(traj.acceleration).max() <= plan.rig.a_max * (1 + 1e-12)
    if plan.rig.v_max is not None:
        assert np.abs(traj.v).max() <= plan.rig.v_max + LIMIT_TOL, "trolley exceeds v_max"
    if plan.rig.rear_limit is not None:
        assert traj.u.min() >= -plan.rig.rear_limit - LIMIT_TOL, "trolley passes the rear limit"
        assert traj.x_payload.min() >= -plan.rig.rear_limit - LIMIT_TOL, "payload passes the rear limit"
    # the reversal the plan reports agrees with the ODE (on the 0.1 ms grid)
    assert abs(max(0.0, -traj.v.min()) - plan.peak_reverse_speed) <= plan.rig.a_max * dt + 1e-9
    assert abs(traj.u.min() - plan.trolley_min_position) < 1e-6
    assert abs(traj.x_payload.min() - plan.payload_min_position) < 1e-6
    # the plan's own closed-form claims agree with the ODE
    assert abs(traj.x_payload.max() - plan.payload_max_excursion) < 1e-6
    assert abs(final[0] - plan.trolley_final_position) < 1e-9
    return (traj, final) if with_final else traj


def _one_time_at(self, times):
    """The oracle's `at` through its one-time path for every time."""
    from oracle import response as oracle_response
    if isinstance(times, (float, int)):
        return self._at_scalar(float(times))
    t = np.asarray(times, dtype=float)
    values = [self._at_scalar(x) for x in t.ravel().tolist()]
    return oracle_response.Response(*(np.array([getattr(v, f) for v in values]).reshape(t.shape) for f in FIELDS))


@contextmanager
def serial_oracle():
    """The oracle on its plain-float paths only: break states segment by segment, the grid in floats, the
    response at many times one time at a time (tests/oracle: the frozen pure-Python response and extrema)."""
    from oracle import extrema as oracle_extrema
    from oracle import response as oracle_response
    saved = oracle_response.FEW_SEGMENTS, oracle_extrema.FEW_SEGMENTS, oracle_response.PiecewiseInput.at
    oracle_response.FEW_SEGMENTS = oracle_extrema.FEW_SEGMENTS = 10 ** 9
    oracle_response.PiecewiseInput.at = _one_time_at
    try:
        yield
    finally:
        oracle_response.FEW_SEGMENTS, oracle_extrema.FEW_SEGMENTS, oracle_response.PiecewiseInput.at = saved


def fmu_script(model: str, tmp_path: Path):
    """The module of fmu_src/<model>.py (its VARIABLES, DEFAULT_EXPERIMENT), loaded as the FMU loads it: a
    staged bundle under a private package name (the glue imports the bundled library relatively)."""
    from cranebrake_fmi.fmu_build import packaging
    from cranebrake_fmi.fmu_build.sources import FMU_SRC

    bundle = packaging.stage_bundle(FMU_SRC / f"{model}.py", tmp_path / model)
    return packaging.load_model(bundle, model)[1]


def fmu_pins() -> tuple[str, ...]:
    """pyproject's numpy and scipy requirements ("numpy>=1.26", "scipy>=1.11"): what the FMUs need of
    their Python, and what their messages and documentation must state."""
    import tomllib
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    return tuple(d.replace(" ", "") for d in deps if d.split(">")[0].strip() in ("numpy", "scipy"))


def pip_line(python) -> str:
    """`python -m pip install 'numpy>=...' 'scipy>=...'` as the FMUs' messages give it."""
    return f"{python} -m pip install " + " ".join(f"'{pin}'" for pin in fmu_pins())


def wait_for(condition, what: str, guard: float = 120.0) -> None:
    """Poll until `condition()` holds; fail naming `what` only after `guard` s (a hang, not a timing check)."""
    end = time.monotonic() + guard
    while not condition():
        assert time.monotonic() < end, f"still waiting for {what} after {guard:g} s"
        time.sleep(1e-3)


_RECORDS: Path | None = None


def records_dir() -> Path:
    """Where the tests' records go (property stats, the long C-host counts): $CRANEBRAKE_RECORDS (make
    test-long: build/), else one temporary folder per process, never the source tree."""
    global _RECORDS
    if _RECORDS is None:
        where = os.environ.get("CRANEBRAKE_RECORDS")
        _RECORDS = Path(where) if where else Path(tempfile.mkdtemp(prefix="cranebrake-records-"))
    return _RECORDS


def remove_temporary_records() -> None:
    """Delete records_dir() if it is the temporary one (the end of a plain pytest run)."""
    if _RECORDS is not None and not os.environ.get("CRANEBRAKE_RECORDS"):
        shutil.rmtree(_RECORDS, ignore_errors=True)



POLISH_TOL = 5e-9  # s: continuous stop times with numpy's polish of A p = b against the core's (measured <= 2.05e-9 s)
RESCUED_TOL = 2e-5  # s: poly-12 against tests/data/shaping_stop_times.json: there the recording's LPs went to HiGHS,
# whose optima miss the exact ones (rational arithmetic on the final bases) by up to 8.3e-5 relative; cb_lp's
# rescue is exact to 3.4e-10, so those stops come 5.8e-6 to 1.4e-5 s earlier (CHANGELOG 0.2.0)


def recorded_stop_time_ok(case: dict, stop_time: float) -> bool:
    """`stop_time` agrees with the one tests/data/shaping_stop_times.json records for `case`: within POLISH_TOL
    (equal on a grid), or for poly-12 no later and at most RESCUED_TOL earlier."""
    error = stop_time - case["stop_time"]
    if case["family"] == "poly" and case["inputs"] == 12:
        return -RESCUED_TOL <= error <= POLISH_TOL
    return error == 0.0 if case["cycle_time"] else abs(error) <= POLISH_TOL


def first_shard() -> bool:
    """This process runs the first shard of the long run (or the run is not sharded)."""
    return os.environ.get("CRANEBRAKE_PROPERTY_SHARD", "0/1").split("/")[0] == "0"


def record_long(key, value):
    """Add `key: value` to the long run's C-host record, records_dir()/chost-long.json."""
    path = records_dir() / "chost-long.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    data[key] = value
    path.write_text(json.dumps(data, indent=1) + "\n")


# fmpy.simulate_fmu straight from the .fmu files, plant then planner, `rounds` times in one process: each run
# against its cross-check reference (argv: build folder, rounds)
SIMULATE_ROUNDS = r'''
import json, sys
from fmpy import simulate_fmu
from fmpy.util import read_csv
build, rounds = sys.argv[1], int(sys.argv[2])
out = []
for r in range(rounds):
    for model in ("CranePlant", "CraneBrakePlanner"):
        folder = f"{build}/cross-check/{model}"
        signals = read_csv(f"{folder}/{model}_in.csv")
        ref = read_csv(f"{folder}/{model}_ref.csv")
        res = simulate_fmu(f"{build}/{model}.fmu", start_time=0.0, stop_time=4.0, output_interval=0.001,
                           input=signals, output=[n for n in ref.dtype.names if n != "time"])
        equal = len(res) == len(ref) and all((res[n] == ref[n]).all() for n in ref.dtype.names)
        out.append(dict(round=r, model=model, equal=bool(equal), samples=len(res)))
print(json.dumps(out))
'''


def plan_in_python(monkeypatch) -> None:
    """Planner.calculate on its Python path (plan._calculate_in_python, plan.py's assembly before cb_plan.c) for
    the rest of the test: for tests that swap a Python building block (the shaping problem, the band) under the
    planner, which the core's plan assembly (cb_plan_calculate) would not see."""
    from cranebrake import plan
    monkeypatch.setattr(plan.Planner, "calculate", lambda self, request, progress=None, stage=None:
                        plan._calculate_in_python(request, progress, stage))

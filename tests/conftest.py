import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cranebrake import switch_interval, verify

LIMIT_TOL = 1e-9  # m, m/s²: rounding allowed on the 0.1 ms grid
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def fmu_build(tmp_path_factory) -> Path:
    """build_fmu.py's output (both FMUs, the SSP, the cross-check files), built once per test session;
    tests read it and may add files of their own, but change nothing in it."""
    out = tmp_path_factory.mktemp("fmus")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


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


@pytest.fixture
def ode_check():
    return check_plan_by_ode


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


@pytest.fixture
def idle_switch_interval():
    """The process's switch-interval owner once no job is in flight (a plan an earlier test dropped, in the
    library or in an FMU's copy, may still be running with the interval lowered)."""
    owner = switch_interval.OWNER
    wait_for(lambda: owner.jobs == 0, "the jobs in flight to end")
    return owner

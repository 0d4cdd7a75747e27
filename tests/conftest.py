"""Fixtures of every test folder; the functions they share are in helpers.py."""
import shutil
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

import pytest

from cranebrake import switch_interval
from helpers import ROOT, check_plan_by_ode, remove_temporary_records, wait_for

HYPOTHESIS_HOME = Path(tempfile.mkdtemp(prefix="cranebrake-hypothesis-"))


def pytest_configure(config):
    """Hypothesis keeps its files (example database, constants cache) in a temporary folder, not in the checkout."""
    from hypothesis.configuration import set_hypothesis_home_dir
    set_hypothesis_home_dir(HYPOTHESIS_HOME)


def pytest_unconfigure(config):
    """The run's temporary folders go (the FMUs and venvs stay in pytest's basetemp, which pytest rotates)."""
    shutil.rmtree(HYPOTHESIS_HOME, ignore_errors=True)
    remove_temporary_records()


@pytest.fixture(scope="session")
def fmu_build(tmp_path_factory) -> Path:
    """build_fmu.py's output (both FMUs, the SSP, the cross-check files), built once per test session;
    tests read it and may add files of their own, but change nothing in it."""
    out = tmp_path_factory.mktemp("fmus")
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--build-dir", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.fixture(scope="session")
def isolation_python(tmp_path_factory) -> Path:
    """A venv with fmpy, numpy and scipy only (the versions of this venv, from pip's cache), made once per
    session in pytest's temporary folder."""
    home = tmp_path_factory.mktemp("isolation-venv")
    python = home / "bin" / "python"
    venv.EnvBuilder(with_pip=True, clear=True).create(home)
    import fmpy, numpy, scipy  # noqa: E401 - pin what this venv runs
    pins = [f"fmpy=={fmpy.__version__}", f"numpy=={numpy.__version__}", f"scipy=={scipy.__version__}"]
    proc = subprocess.run([str(python), "-m", "pip", "install", "--quiet", *pins],
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    check = subprocess.run([str(python), "-c", "import cranebrake"], capture_output=True, text=True, cwd=home)
    assert check.returncode != 0, "the isolation venv must not have cranebrake installed"
    return python


@pytest.fixture
def ode_check():
    return check_plan_by_ode


@pytest.fixture
def idle_switch_interval():
    """The process's switch-interval owner once no job is in flight (a plan an earlier test dropped, in the
    library or in an FMU's copy, may still be running with the interval lowered)."""
    owner = switch_interval.OWNER
    wait_for(lambda: owner.jobs == 0, "the jobs in flight to end")
    return owner

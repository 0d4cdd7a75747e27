"""The engine registry: which master runs a :class:`~cranebrake_fmi.scenario.Scenario`.

An engine implements :class:`Engine`: ``run(scenario, build_dir, estop, parameters)`` returns a
:class:`~cranebrake_fmi.results.CosimResult`; an engine that loads its FMUs once for many runs also has
``open(build_dir)``, a session with ``run(scenario, parameters, estop)``. Registered:

- ``fmpy``: our master (:mod:`cranebrake_fmi.master`);
- ``libcosim``: the packed SSP with libcosim's fixed-step master (:mod:`cranebrake_fmi.libcosim_engine`);
- ``fmpy-ssp``: the same SSP with FMPy's ``simulate_ssp`` (:mod:`cranebrake_fmi.fmpy_engine`).

Engine modules are imported when first used (libcosimpy and FMPy's SSP reader load only then); none of
them imports this registry.
"""
from __future__ import annotations

import contextlib
import importlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional, Protocol, Tuple

from .hosting import CosimError
from .scenario import Scenario

if TYPE_CHECKING:      # the master loads numpy: imported when a run needs it, not for `cranebrake --help`
    from .results import CosimResult

__all__ = ["Engine", "ENGINES", "engine_named", "open_session", "run_cosim", "EngineSession", "ensure_built", "build_fmus",
           "missing_files"]

_REGISTRY = {"fmpy": ("cranebrake_fmi.master", "FMPY"),
             "libcosim": ("cranebrake_fmi.libcosim_engine", "ENGINE"),
             "fmpy-ssp": ("cranebrake_fmi.fmpy_engine", "ENGINE")}
ENGINES = tuple(_REGISTRY)


class Engine(Protocol):
    """A co-simulation master for the planner + plant pair."""

    name: str
    estop_modes: Tuple[str, ...]   # how it can give the e-stop ("input", "parameter"); the first is the default
    files: Tuple[str, ...]         # what it needs in the build folder

    def run(self, scenario: Scenario, build_dir: Path, estop: str,
            parameters: Optional[Mapping[str, object]] = None) -> CosimResult:
        """Run ``scenario``; ``parameters`` ({"plant.damping": 0.1}) override FMU variables after its values."""


def engine_named(name: str) -> Engine:
    """The registered engine called ``name``."""
    if name not in _REGISTRY:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {name!r}")
    module, attribute = _REGISTRY[name]
    return getattr(importlib.import_module(module), attribute)


def _missing(eng: Engine, build_dir: Path) -> None:
    missing = [f for f in eng.files if not (build_dir / f).exists()]
    if missing:
        raise FileNotFoundError(f"{', '.join(missing)} not found in {build_dir} (build with build_fmu.py)")


def run_cosim(scenario: Scenario, engine: str = "fmpy", build_dir="build", *,
              estop: Optional[str] = None, parameters: Optional[Mapping[str, object]] = None) -> CosimResult:
    """Run one scenario with ``engine`` (``fmpy`` = our master, ``libcosim``, ``fmpy-ssp``).

    ``estop``: ``"input"`` (the planner's e_stop input; default for fmpy and libcosim) or
    ``"parameter"`` (the planner's e_stop_time parameter; the only choice for fmpy-ssp). For many
    scenarios use one session (:func:`open_session`; for fmpy loading costs about a second).
    ``parameters`` ({"plant.damping": 0.1}) override FMU variables after the scenario's values.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    from .master import ESTOP_MODES

    eng = engine_named(engine)
    if estop is None:
        estop = eng.estop_modes[0]
    if estop not in ESTOP_MODES:
        raise ValueError(f"estop must be one of {', '.join(ESTOP_MODES)}, got {estop!r}")
    return eng.run(scenario, Path(build_dir), estop, parameters)


class EngineSession:
    """The session interface (``run``, ``close``, ``with``) of an engine that loads its FMUs for every run."""

    def __init__(self, eng: Engine, build_dir):
        self.engine, self._engine, self.build_dir = eng.name, eng, Path(build_dir)
        _missing(eng, self.build_dir)
        self._closed = False

    def run(self, scenario: Scenario, parameters: Optional[Mapping[str, object]] = None,
            estop: Optional[str] = None) -> CosimResult:
        if self._closed:
            raise RuntimeError("session is closed")
        return run_cosim(scenario, self.engine, self.build_dir, estop=estop, parameters=parameters)

    def close(self) -> None:
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_session(build_dir="build", engine: str = "fmpy"):
    """A session of ``engine`` on the FMUs in ``build_dir``: for ``fmpy`` our
    :class:`~cranebrake_fmi.master.CosimSession` (FMUs loaded once, :meth:`start` for stepwise runs),
    for the SSP engines an :class:`EngineSession`."""
    eng = engine_named(engine)
    opener = getattr(eng, "open", None)
    return opener(build_dir) if opener is not None else EngineSession(eng, build_dir)


def build_fmus(build_dir, engine: str = "fmpy") -> None:
    """Build the FMUs and the SSP into ``build_dir`` with :func:`cranebrake_fmi.fmu_build.build.main`; CosimError
    when the build fails or leaves out what ``engine`` needs. Its progress goes to stderr, so that stdout stays
    clean for --json."""
    from .fmu_build.build import main as build
    from .master import PLANNER_FMU, PLANT_FMU

    build_dir = Path(build_dir)
    needed = list(dict.fromkeys((PLANNER_FMU, PLANT_FMU, *engine_named(engine).files)))
    print(f"building the FMUs into {build_dir} ...", file=sys.stderr)
    with contextlib.redirect_stdout(sys.stderr):
        status = build(["--build-dir", str(build_dir)])
    missing = [f for f in needed if not (build_dir / f).exists()]
    if status or missing:
        raise CosimError(f"the FMU build failed (status {status}); missing: {', '.join(missing) or 'none'}")


def ensure_built(build_dir, engine: str = "fmpy") -> None:
    """:func:`build_fmus` when ``build_dir`` lacks what ``engine`` needs (the sweep's way)."""
    if not missing_files(build_dir, engine):
        return
    build_fmus(build_dir, engine)


def missing_files(build_dir, engine: str = "fmpy", given=()) -> list:
    """The files ``engine`` needs that ``build_dir`` lacks: both FMUs and the engine's own files (the
    SSP), or, when some FMUs are ``given`` (their names, PLANNER_FMU / PLANT_FMU), only the others."""
    from .master import PLANNER_FMU, PLANT_FMU

    build_dir = Path(build_dir)
    needed = [f for f in (PLANNER_FMU, PLANT_FMU) if f not in given] if given \
        else list(dict.fromkeys((PLANNER_FMU, PLANT_FMU, *engine_named(engine).files)))
    return [f for f in needed if not (build_dir / f).exists()]

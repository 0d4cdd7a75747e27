"""FMU files named on the command line (`cosim --planner FILE.fmu --plant FILE.fmu`), run as they are.

The engines load ``CraneBrakePlanner.fmu`` and ``CranePlant.fmu`` from one folder (and the SSP engines
``CraneBrake.ssp``): :func:`fmu_folder` gives them a private folder holding copies of the given files under
those names (the build folder's FMU for one not given) and, for the SSP engines, an SSP packed from exactly
these FMUs and the SSP's e-stop schedule ``EStopSchedule.fmu`` with the package's ``ssp/SystemStructure.ssd``
(:func:`cranebrake_fmi.fmu_build.ssp.pack_ssp`, which also checks the SSD's connectors against the FMUs). Nothing
given is built; the schedule comes from the build folder, or, when it is not there, is built (a native C FMU
with no parameters of the scenario's but its e_stop_time, which the engines set).
"""
from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Iterator, Optional

from .engines import engine_named
from .hosting import CosimError

__all__ = ["fmu_folder"]


@contextlib.contextmanager
def fmu_folder(build_dir, engine: str, planner: Optional[str] = None,
               plant: Optional[str] = None) -> Iterator[Path]:
    """``build_dir`` when neither file is given, else a temporary folder for ``engine`` with the given
    planner / plant FMU files (removed afterwards)."""
    from .master import PLANNER_FMU, PLANT_FMU, SCHEDULE_FMU, SSP_FILE

    if planner is None and plant is None:
        yield Path(build_dir)
        return
    with tempfile.TemporaryDirectory(prefix="cranebrake-fmus-") as tmp:
        folder = Path(tmp)
        for name, given in ((PLANNER_FMU, planner), (PLANT_FMU, plant)):
            shutil.copyfile(given if given is not None else Path(build_dir) / name, folder / name)
        if SSP_FILE in engine_named(engine).files:
            from .fmu_build.packaging import PackagingError
            from .fmu_build.sources import BuildError
            from .fmu_build.ssp import pack_ssp

            try:
                with contextlib.redirect_stdout(sys.stderr):
                    if (Path(build_dir) / SCHEDULE_FMU).exists():
                        shutil.copyfile(Path(build_dir) / SCHEDULE_FMU, folder / SCHEDULE_FMU)
                    else:
                        from .fmu_build.build import build_native_fmu
                        from .fmu_build.sources import FMU_SRC

                        build_native_fmu(FMU_SRC / "EStopSchedule.py", folder)
                    packed = pack_ssp(folder)
            except (BuildError, PackagingError, OSError) as exc:
                raise CosimError(f"the SSP cannot be packed from these FMUs: {exc}") from None
            if packed is None:
                raise CosimError(f"the SSP could not be packed from {planner or PLANNER_FMU} and {plant or PLANT_FMU}")
        yield folder

"""EStopSchedule: a native (C) FMU whose Boolean output e_stop turns true at the parameter e_stop_time (issue 22).

``VARIABLES`` below is its interface (build_fmu.py writes modelDescription.xml and the C variable table from it);
the model is fmu_src/models/EStopSchedule/model.c: e_stop = (time >= e_stop_time), evaluated at each
communication point (the start time at exit initialization, then each step's end t + h). The class only gives
the build the start values; no Python runs in the FMU.
"""
from __future__ import annotations

from .cranebrake.schema import fmu_fields
from .fmi_table import TableSlave

VARIABLES = {
    "e_stop_time": dict(causality="parameter", variability="fixed", **fmu_fields(
        "estop_time", "Time from which e_stop is true (the default scenario's e-stop time)")),
    "e_stop": dict(causality="output", variability="discrete", initial="exact", dependencies=[], type="Boolean",
                   start=False, description="Emergency stop requested: time >= e_stop_time at this communication "
                                            "point"),
}

#: <DefaultExperiment>: the default scenario's run (e-stop at 1 s, 3.58 s in all).
DEFAULT_EXPERIMENT = dict(startTime=0.0, stopTime=3.58, stepSize=0.001)


class EStopSchedule(TableSlave):
    description = "E-stop schedule: e_stop becomes true at e_stop_time (native C FMU)"
    VARIABLES = VARIABLES

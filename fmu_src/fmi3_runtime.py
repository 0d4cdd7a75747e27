"""The FMI 3.0 adapter of the Python runtime (called by fmu_src/runtime/fmi3_python.c).

Everything but the version lives in `fmi2_runtime.Runtime`: the same slave, dispatch, checks, status
numbers and messages. FMI 3.0 changes the C types (fmi3Int32 is int32_t, fmi3Boolean is C `bool`,
fmi3ValueReference is uint32_t), the names in messages (fmi3GetFloat64, ...) and adds the one
independent variable every FMI 3.0 model description declares: `time`, a Float64 with the value
reference after the table's (`TIME_NAME`), read-only, the start of the experiment until the first step,
then the last successful communication point.
"""
from __future__ import annotations

import ctypes

from .fmi2_runtime import Runtime as _Runtime, Standard

FMI3 = Standard("fmi3", ("Float64", "Int32", "Boolean"), (ctypes.c_double, ctypes.c_int32, ctypes.c_bool),
                ctypes.c_uint32)
TIME_NAME = "time"


def time_value_reference(variables) -> int:
    """The value reference of `time`: the first after the table's (0 .. len - 1)."""
    return len(variables)


class Runtime(_Runtime):
    STANDARD = FMI3

    def _new_slave(self) -> None:
        super()._new_slave()
        self._time = 0.0
        vr = time_value_reference(self.slave.VARIABLES)
        self._readers[0][vr] = (TIME_NAME, lambda: self._time)
        self._writers[0][vr] = (TIME_NAME, lambda value, running:
                                f"{TIME_NAME} is the independent variable and cannot be set")

    def setup_experiment(self, tolerance_defined, tolerance, start, stop_defined, stop) -> int:
        status = super().setup_experiment(tolerance_defined, tolerance, start, stop_defined, stop)
        if status == 0:
            self._time = start
        return status

    def do_step(self, t: float, h: float) -> int:
        status = super().do_step(t, h)
        if status == 0:
            self._time = t + h
        return status

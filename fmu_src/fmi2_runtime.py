"""The Python half of the FMU runtime: what binaries/<platform>/<model> (fmu_src/runtime/*.c) calls.

The C side owns the FMI state machine and calls one `Runtime` object per FMU instance with plain
integers: a value kind (the neutral types of `fmi_table.KINDS`: 0 Float64, 1 Int32, 2 Boolean), the
address and length of the value-reference array, the address of the value array. Every method returns
a status number (0 OK, 3 Error, 4 Fatal; the same in FMI 2.0 and 3.0):

* a call the model rejects (unknown value reference, a value reference of another type, a variable
  that may not be set now, a NaN/inf/out-of-[min, max] value, a ValueError from the model: a bad
  parameter set, a step it cannot take) -> Error, logged, nothing changed;
* any other exception -> Fatal, logged with its type: the runtime or the glue is broken.

What depends on the FMI version is one `Standard` (the C types of the kinds and of a value reference,
the names in messages): `FMI2` here, `fmi3_runtime.FMI3` for FMI 3.0 (a subclass of `Runtime`, as the
C side of each version shares fmu_src/runtime/fmu_instance.c). The slave (`fmi_table.TableSlave`)
knows nothing about the FMI version.
"""
from __future__ import annotations

import ctypes
import math
from typing import NamedTuple

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
LOG_FUNCTION = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
_CATEGORY = {OK: b"logAll", WARNING: b"logStatusWarning", DISCARD: b"logStatusDiscard",
             ERROR: b"logStatusError", FATAL: b"logStatusFatal"}


class Standard(NamedTuple):
    """What an FMI version fixes about the calls: function prefix, the standard's name and C type of
    each neutral kind (in `fmi_table.KINDS` order), the C type of a value reference."""
    prefix: str
    kinds: tuple
    value_types: tuple
    value_reference: type


FMI2 = Standard("fmi2", ("Real", "Integer", "Boolean"), (ctypes.c_double, ctypes.c_int, ctypes.c_int),
                ctypes.c_uint)


class _Arrays:
    """ctypes views of the host's arrays, cached by (address, length): masters reuse a few buffers. A
    view does not own its memory and is only read or written during a call, while the host guarantees
    the array (FMI 2.0, 3.0); a stale view of memory the host has freed is never touched."""

    def __init__(self, element):
        self.element, self.views = element, {}

    def at(self, address: int, n: int):
        key = (address, n)
        view = self.views.get(key)
        if view is None:
            if len(self.views) > 256:
                self.views.clear()
            view = self.views[key] = (self.element * n).from_address(address)
        return view


_ARRAYS: dict = {}


def _arrays(element) -> _Arrays:
    """The one view cache per C type (shared by every instance and standard)."""
    return _ARRAYS.setdefault(element, _Arrays(element))


class Runtime:
    """One FMU instance: the slave object of `slave_class` plus the logger back into C."""

    STANDARD = FMI2

    def __init__(self, slave_class, instance_name: str, log_address: int, instance_address: int,
                 on_free=None):
        self._slave_class, self._name, self._on_free = slave_class, instance_name, on_free
        self._c_log, self._instance = LOG_FUNCTION(log_address), instance_address
        self._last_real: dict[int, float] = {}
        self._kinds = self.STANDARD.kinds
        self._vr_arrays = _arrays(self.STANDARD.value_reference)
        self._value_arrays = tuple(_arrays(t) for t in self.STANDARD.value_types)
        self._new_slave()

    def _new_slave(self) -> None:
        self.slave = self._slave_class(instance_name=self._name, log=self.log)
        self._readers, self._writers = self.slave.fmi_tables()
        self._last_real = {}

    # -- logging -------------------------------------------------------------------------------
    def log(self, status: int, message: str) -> None:
        """To the host's logger through C (errors always, the rest if the host enabled logging)."""
        self._c_log(self._instance, status, _CATEGORY.get(status, b"logAll"),
                    message.encode("utf-8", "replace"))

    def _rejected(self, function: str, message: str) -> int:
        self.log(ERROR, f"{self.STANDARD.prefix}{function}: {message}")
        return ERROR

    def _broken(self, function: str, exc: BaseException) -> int:
        self.log(FATAL, f"{self.STANDARD.prefix}{function}: unexpected {type(exc).__name__} in the model: {exc}")
        return FATAL

    def _guard(self, function: str, action) -> int:
        try:
            action()
        except ValueError as exc:
            return self._rejected(function, str(exc))
        except Exception as exc:  # noqa: BLE001 - the FMI boundary: never let an exception into C
            return self._broken(function, exc)
        return OK

    def _wrong_vr(self, function: str, kind: int, vr: int) -> int:
        for other, table in enumerate(self._readers):
            if vr in table:
                return self._rejected(function, f"value reference {vr} is {table[vr][0]}, a {self._kinds[other]} "
                                                f"variable, not a {self._kinds[kind]}")
        return self._rejected(function, f"unknown value reference {vr}")

    # -- values ----------------------------------------------------------------------------------
    def get(self, kind: int, vr_address: int, n: int, value_address: int) -> int:
        try:
            vrs = self._vr_arrays.at(vr_address, n)
            out = self._value_arrays[kind].at(value_address, n)
            readers, slave = self._readers[kind], self.slave
            status = OK
            for i in range(n):
                reader = readers.get(vrs[i])
                if reader is None:
                    return self._wrong_vr("Get" + self._kinds[kind], kind, vrs[i])
                name, getter = reader
                value = getter() if getter is not None else getattr(slave, name)
                if kind == 0:
                    if math.isfinite(value):
                        self._last_real[vrs[i]] = value
                    else:   # never hand out NaN/inf: the last valid value, and say so
                        last = self._last_real.get(vrs[i], 0.0)
                        status = self._rejected("Get" + self._kinds[kind], f"output {name} = {value!r} is not finite: "
                                                          f"kept {last!r}")
                        value = last
                out[i] = value
            return status
        except Exception as exc:  # noqa: BLE001
            return self._broken("Get" + self._kinds[kind], exc)

    def set(self, kind: int, vr_address: int, n: int, value_address: int, running: int) -> int:
        """All values or none: each is checked (type, may it be set now, finite, [min, max]) first."""
        try:
            vrs = self._vr_arrays.at(vr_address, n)
            values = self._value_arrays[kind].at(value_address, n)
            writers = self._writers[kind]
            for i in range(n):                        # check every value first: all or nothing
                writer = writers.get(vrs[i])
                if writer is None:
                    return self._wrong_vr("Set" + self._kinds[kind], kind, vrs[i])
                problem = writer[1](values[i], running)
                if problem:
                    return self._rejected("Set" + self._kinds[kind], problem)
            slave = self.slave
            for i in range(n):
                setattr(slave, writers[vrs[i]][0], bool(values[i]) if kind == 2 else values[i])
            return OK
        except Exception as exc:  # noqa: BLE001
            return self._broken("Set" + self._kinds[kind], exc)

    # -- life cycle --------------------------------------------------------------------------------
    def setup_experiment(self, tolerance_defined, tolerance, start, stop_defined, stop) -> int:
        return self._guard("SetupExperiment", lambda: self.slave.setup_experiment(
            start, stop if stop_defined else None, tolerance if tolerance_defined else None))

    def enter_initialization_mode(self) -> int:
        return self._guard("EnterInitializationMode", self.slave.enter_initialization_mode)

    def exit_initialization_mode(self) -> int:
        return self._guard("ExitInitializationMode", self.slave.exit_initialization_mode)

    def do_step(self, t: float, h: float) -> int:
        try:
            self.slave.do_step(t, h)
        except ValueError as exc:
            return self._rejected("DoStep", f"{exc} (t = {t!r} s, step {h!r} s): step not taken")
        except Exception as exc:  # noqa: BLE001
            return self._broken("DoStep", exc)
        return OK

    def terminate(self) -> int:
        return self._guard("Terminate", self.slave.terminate)

    def reset(self) -> int:
        """Back to the start values: the old slave freed, a new slave object."""
        def renew():
            self.slave.free()
            self._new_slave()
        return self._guard("Reset", renew)

    def free(self) -> int:
        """The instance is gone: free the slave (it stops what it runs beside the calls), then forget
        the bundled modules (`on_free`), the latter even if the former failed."""
        status = self._guard("FreeInstance", self.slave.free)
        if self._on_free is not None:
            status = max(status, self._guard("FreeInstance", self._on_free))
        return status

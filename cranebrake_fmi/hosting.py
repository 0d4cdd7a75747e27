"""FMI loading and hosting on FMPy: one FMU set-up helper, one logger callback, the raw per-step calls.

- :func:`load_slave`: read the model description, extract the FMU, create FMPy's slave object (the
  one set-up every FMPy master here uses: ours, the cross-check recording, the C-host twin, the
  benchmark's bare baseline).
- :class:`LogSinks` / :func:`log_callbacks`: FMU log messages. FMPy's native logger proxy
  (``fmpy.logging.addLoggerProxy``, which formats the variadic message) forwards to ONE process-global
  Python callback: the one of the latest ``addLoggerProxy`` call. A callback per session would get
  every session's messages, and once that session is gone the callback is freed and the next message
  crashes the process (segmentation fault). So there is one module-level dispatcher, never freed, and
  every callbacks struct carries its own ``componentEnvironment`` id, by which the dispatcher routes
  the message to its sink (a list of ``(instance, status, category, message)``).
- :class:`HostedFmu`: one instance addressed by variable name (set by name, restart, close).
- :class:`Fmi2Calls`: the FMI 2.0 functions a master calls per communication step, on plain
  addresses (preallocated buffers), each returning the status.
"""
from __future__ import annotations

import shutil
import tempfile
from ctypes import CFUNCTYPE, addressof, byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p, sizeof
from functools import partial
from pathlib import Path
from typing import Dict, Mapping, Optional, Tuple

__all__ = ["CosimError", "load_slave", "log_callbacks", "claim_logger", "release_log", "HostedFmu", "Fmi2Calls",
           "Fmi3Calls", "refs",
           "status_name", "LogMessage"]

LogMessage = Tuple[str, int, str, str]   # (instance, status, category, message)


class CosimError(RuntimeError):
    """An FMU failed (fmi2Discard / fmi2Error / fmi2Fatal); the message carries the FMU's log."""


def status_name(status: int) -> str:
    return {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}.get(status, str(status))


def load_slave(fmu_path, instance: str, unzipdir: Optional[str] = None):
    """(slave, model description, unzip folder) of ``fmu_path``: extracted into ``unzipdir`` (default: a
    new temporary folder; the caller removes it), FMPy's ``FMU2Slave`` (``FMU3Slave`` for an FMI 3.0
    FMU) loaded, not yet instantiated."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path), validate=False)
    folder = extract(str(fmu_path), unzipdir=unzipdir or tempfile.mkdtemp(prefix=f"cranebrake_{instance}_"))
    kind = FMU3Slave if md.fmiVersion.startswith("3") else FMU2Slave
    slave = kind(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                 instanceName=instance)
    return slave, md, folder


# ------------------------------------------------------------------------------------- the logger
_SINKS: Dict[int, Tuple[list, bool]] = {}
_DISPATCHER = None
_NEXT_ID = [1]


def _dispatch(env, instance, status, category, message):
    sink, with_instance = _SINKS.get(env or 0, (None, True))
    if sink is not None:
        entry = (int(status), category.decode(errors="replace") if category else "",
                 message.decode(errors="replace") if message else "")
        sink.append(((instance.decode(errors="replace") if instance else ""), *entry) if with_instance else entry)


def log_callbacks(sink: list, with_instance: bool = True):
    """(fmi2CallbackFunctions, id) whose FMU messages go to ``sink``, as :data:`LogMessage` tuples
    (without the instance name: ``(status, category, message)``). Keep the struct alive as long as any
    instance made with it (they keep a pointer to it); :func:`release_log` ``(id)`` when done."""
    global _DISPATCHER
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)

    if _DISPATCHER is None:
        _DISPATCHER = fmi2CallbackLoggerTYPE(_dispatch)
    ident = _NEXT_ID[0]
    _NEXT_ID[0] += 1
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _DISPATCHER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = c_void_p(ident)
    claim_logger(callbacks)
    _SINKS[ident] = (sink, with_instance)
    return callbacks, ident


def claim_logger(callbacks=None) -> None:
    """Make our dispatcher FMPy's global logger again (someone else may have installed theirs)."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    if callbacks is None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _DISPATCHER
    addLoggerProxy(byref(callbacks))  # s_logger = our dispatcher; callbacks.logger = the C proxy


def release_log(ident: Optional[int]) -> None:
    """Stop routing messages to the sink of ``ident`` (the dispatcher itself stays)."""
    _SINKS.pop(ident, None)


# ------------------------------------------------------------------------------ one hosted instance
_SETTERS = {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger", "Boolean": "setBoolean",
            "Float64": "setFloat64", "Int32": "setInt32"}
_GETTERS = {name: "g" + setter[1:] for name, setter in _SETTERS.items()}
_CAST = {"Real": float, "Float64": float, "Integer": int, "Enumeration": int, "Int32": int, "Boolean": bool}


class HostedFmu:
    """One extracted FMU instance on FMPy's FMU2Slave (FMU3Slave for FMI 3.0), addressed by variable name.
    ``callbacks`` from :func:`log_callbacks` (FMI 2.0; None: FMPy's default, which prints), ``log`` a sink
    for an FMI 3.0 FMU's messages (None: FMPy's default); with ``logging`` False the FMU logs nothing."""

    def __init__(self, fmu_path: Path, instance: str, callbacks=None, logging: bool = True,
                 log: Optional[list] = None):
        self.name, self.path, self._callbacks, self._logging = instance, fmu_path, callbacks, logging
        self.slave, md, self.unzipdir = load_slave(fmu_path, instance)
        self.fmi3 = md.fmiVersion.startswith("3")
        self._log3 = None if log is None else (
            lambda env, status, category, message: log.append(
                (instance, int(status), (category or b"").decode(errors="replace"),
                 (message or b"").decode(errors="replace"))))
        self.vars = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self._instantiate()
        self.used = False

    def _instantiate(self) -> None:
        if self.fmi3:
            self.slave.instantiate(loggingOn=self._logging, logMessage=self._log3)
        else:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=self._logging)

    def calls(self):
        """The per-step calls on this instance as it is now (a restart may make a new instance)."""
        return (Fmi3Calls if self.fmi3 else Fmi2Calls)(self.slave)

    def begin_initialisation(self, start: float = 0.0, stop: Optional[float] = None) -> None:
        """Into initialization mode: fmi2SetupExperiment + fmi2EnterInitializationMode, or
        fmi3EnterInitializationMode."""
        if self.fmi3:
            self.slave.enterInitializationMode(startTime=start, stopTime=stop)
        else:
            self.slave.setupExperiment(startTime=start, stopTime=stop)
            self.slave.enterInitializationMode()

    def get(self, names) -> list:
        """The values of the variables ``names`` (any types, in that order)."""
        return [getattr(self.slave, _GETTERS[self.vars[name][1]])([self.vr(name)])[0] for name in names]

    def vr(self, name: str) -> int:
        try:
            return self.vars[name][0]
        except KeyError:
            raise ValueError(f"{self.name} has no variable {name!r}") from None

    def set(self, values: Mapping[str, object]) -> None:
        groups: Dict[str, Tuple[list, list]] = {}
        for name, value in values.items():
            if name not in self.vars:
                raise ValueError(f"{self.name} has no variable {name!r}")
            vr, vtype = self.vars[name]
            refs_, vals = groups.setdefault(vtype, ([], []))
            refs_.append(vr)
            vals.append(value)
        for vtype, (refs_, vals) in groups.items():
            if vtype not in _SETTERS:
                raise ValueError(f"{self.name}: cannot set {vtype} variables")
            getattr(self.slave, _SETTERS[vtype])(refs_, [_CAST[vtype](v) for v in vals])

    def restart(self) -> None:
        """Back to the instantiated state: fmi2Reset (the FMU re-creates its slave object, so every
        parameter is back at its class default), or a fresh instance if the reset fails."""
        from fmpy.fmi1 import FMICallException

        if not self.used:
            return
        try:
            self.slave.reset()
        except FMICallException:
            try:
                self._free()
            finally:
                self._instantiate()
        self.used = False

    def _free(self) -> None:
        (self.slave.fmi3FreeInstance if self.fmi3 else self.slave.fmi2FreeInstance)(self.slave.component)

    def close(self) -> None:
        """Free the instance, unload the binary, remove the extracted folder."""
        try:
            self._free()
            self.slave.freeLibrary()
        finally:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


# ------------------------------------------------------------------------------- per-step FMI calls
def refs(vrs) -> "c_uint * n":
    """A C array of value references."""
    return (c_uint * len(vrs))(*vrs)


class Fmi2Calls:
    """The FMI 2.0 functions a master calls per communication step, taken from the shared library
    FMPy loaded for ``slave``, bound to its instance, with prototypes whose arrays are plain addresses
    (c_void_p), so a step passes preallocated buffers. Each returns the fmi2Status; the caller raises
    for a status > fmi2Warning, as FMPy's wrappers do (:attr:`FAILED`). An FMI 3.0 adapter gives the
    same five calls (fmi3GetFloat64 / fmi3GetBoolean / ... / fmi3DoStep) and its own Boolean size."""

    _ARRAY = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p)
    _STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
    BOOLEAN = "i4"                 # fmi2Boolean is an int
    NAMES = {"get_real": "fmi2GetReal", "set_real": "fmi2SetReal", "get_boolean": "fmi2GetBoolean",
             "set_boolean": "fmi2SetBoolean", "do_step": "fmi2DoStep"}

    def __init__(self, slave):
        component, dll = slave.component, slave.dll
        for attr in ("get_real", "set_real", "get_boolean", "set_boolean"):
            setattr(self, attr, partial(self._ARRAY((self.NAMES[attr], dll)), component))
        step = partial(self._STEP((self.NAMES["do_step"], dll)), component)
        self.do_step = lambda t, h: step(t, h, 1)   # noSetFMUStatePriorToCurrentPoint = fmi2True


class Fmi3Calls:
    """:class:`Fmi2Calls` for an FMI 3.0 instance (FMPy's FMU3Slave): fmi3GetFloat64 / fmi3SetFloat64 /
    fmi3GetBoolean / fmi3SetBoolean (fmi3Boolean is a C bool) / fmi3DoStep, with the same arguments."""

    _ARRAY = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)
    _STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_bool, c_void_p, c_void_p, c_void_p, c_void_p)
    BOOLEAN = "u1"
    NAMES = {"get_real": "fmi3GetFloat64", "set_real": "fmi3SetFloat64", "get_boolean": "fmi3GetBoolean",
             "set_boolean": "fmi3SetBoolean", "do_step": "fmi3DoStep"}

    def __init__(self, slave):
        instance, dll = slave.component, slave.dll
        for attr in ("get_real", "set_real", "get_boolean", "set_boolean"):
            setattr(self, attr, self._bound(self._ARRAY((self.NAMES[attr], dll)), instance))
        step = self._STEP((self.NAMES["do_step"], dll))
        self._flags = (c_bool * 3)()          # eventHandlingNeeded, terminateSimulation, earlyReturn
        self._last = c_double()               # lastSuccessfulTime
        flags = [addressof(self._flags) + i * sizeof(c_bool) for i in range(3)]
        last = addressof(self._last)
        self.do_step = lambda t, h: step(instance, t, h, True, *flags, last)

    @staticmethod
    def _bound(function, instance):
        return lambda vrs, n, values: function(instance, vrs, n, values, n)


FAILED = 1   # a status above fmi2Warning / fmi3Warning is a failed call

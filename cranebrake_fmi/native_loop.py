"""The master loop's points in C (cranebrake_fmi/cmaster/cb_master.c, built at install as
cranebrake_fmi/_cbmaster*.so): :class:`~cranebrake_fmi.loop.MasterLoop` hands its points to
:func:`run` when both instances are FMI 2.0 and the loop is plant-first and not timed. The C loop makes
the same FMI calls in the same order with the same values as the Python loop, straight through the
function pointers of the FMUs' binaries, so results are equal bit for bit; what goes is the
interpreter's work per call (a ctypes call and the loop's bookkeeping, about a third of a communication
step with the Python planner FMU). ``CRANEBRAKE_MASTER_LOOP=python`` keeps the Python loop (and the
package without its C part falls back to it).
"""
from __future__ import annotations

import ctypes
import importlib.machinery
import importlib.resources
import os
from pathlib import Path
from typing import Optional

__all__ = ["available", "Pair", "run", "ENVIRONMENT", "DONE", "HORIZON", "FAILED", "CALLS"]

ENVIRONMENT = "CRANEBRAKE_MASTER_LOOP"
DONE, HORIZON, FAILED, EINVAL = 0, 1, 2, 3
CALLS = ("get_real", "set_real", "get_boolean", "set_boolean", "do_step")   # cb_master.h's CBM_GET_REAL ...
_FUNCTIONS = ("fmi2GetReal", "fmi2SetReal", "fmi2GetBoolean", "fmi2SetBoolean", "fmi2DoStep")


class Pair(ctypes.Structure):  # cb_master.h: cbm_pair
    _fields_ = [("planner", ctypes.c_void_p), ("plant", ctypes.c_void_p),
                *((f"planner_{c}", ctypes.c_void_p) for c in CALLS),
                *((f"plant_{c}", ctypes.c_void_p) for c in ("get_real", "set_real", "do_step")),
                ("plant_outputs", ctypes.c_uint * 6), ("measurements", ctypes.c_uint * 3),
                *((name, ctypes.c_uint) for name in ("e_stop", "a_cmd", "braking", "stop_time", "a_trolley"))]


class Stop(ctypes.Structure):  # cb_master.h: cbm_stop
    _fields_ = [("k", ctypes.c_long), ("status", ctypes.c_int), ("fmu", ctypes.c_int), ("call", ctypes.c_int),
                ("stop_time", ctypes.c_double)]


def _library() -> Optional[ctypes.CDLL]:
    here = Path(str(importlib.resources.files(__package__)))
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"_cbmaster{suffix}"
        if path.is_file():
            lib = ctypes.CDLL(str(path))
            p, lg, i = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
            lib.cbm_run.argtypes = [ctypes.POINTER(Pair), p, p, p, p, lg, lg, lg, lg, i, i, i, ctypes.POINTER(Stop)]
            lib.cbm_run.restype = ctypes.c_int
            return lib
    return None


_LIB = _library()


def available() -> bool:
    """The C loop is built and not switched off (``CRANEBRAKE_MASTER_LOOP=python``)."""
    return _LIB is not None and os.environ.get(ENVIRONMENT, "").strip().lower() != "python"


def _address(slave, name: str) -> int:
    return ctypes.cast(getattr(slave.dll, name), ctypes.c_void_p).value


def pair(planner, plant, plant_outputs, measurements) -> Pair:
    """The C loop's view of two initialised FMI 2.0 instances (HostedFmu) as they are now (a planner without
    ``stop_time``, e.g. a benchmark's trivial controller, runs only with a given end: its reference is 0)."""
    p = Pair(planner=planner.slave.component, plant=plant.slave.component)
    for call, function in zip(CALLS, _FUNCTIONS):
        setattr(p, f"planner_{call}", _address(planner.slave, function))
    for call in ("get_real", "set_real", "do_step"):
        setattr(p, f"plant_{call}", _address(plant.slave, _FUNCTIONS[CALLS.index(call)]))
    p.plant_outputs[:] = [plant.vr(v) for v in plant_outputs]
    p.measurements[:] = [planner.vr(v) for v in measurements]
    for name in ("e_stop", "a_cmd", "braking"):
        setattr(p, name, planner.vr(name))
    p.stop_time = planner.vr("stop_time") if "stop_time" in planner.vars else 0
    p.a_trolley = plant.vr("a_trolley")
    return p


def run(p: Pair, rows, braking, times, steps, k0: int, end: int, n: Optional[int], k_e: int, set_estop: bool,
        watch: bool, resume: bool, stop: Stop) -> int:
    """cbm_run over numpy buffers (rows: float64 C-contiguous, 7 per point; braking: int32; times, steps:
    float64, one per point): DONE, HORIZON or FAILED, `stop` says where."""
    code = _LIB.cbm_run(ctypes.byref(p), rows.ctypes.data, braking.ctypes.data, times.ctypes.data,
                        steps.ctypes.data, k0, end, -1 if n is None else n, k_e, int(set_estop), int(watch),
                        int(resume), ctypes.byref(stop))
    if code == EINVAL:
        raise ValueError(f"cbm_run: invalid arguments (k0 {k0}, end {end})")
    return code

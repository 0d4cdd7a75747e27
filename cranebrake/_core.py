"""The C core (cranebrake/core/), loaded with ctypes from the shared library the package's build puts next to
this module (cranebrake/_cbcore*.so); its functions' signatures declared once here."""
from __future__ import annotations

import ctypes
import importlib.machinery
import importlib.resources
from pathlib import Path

REASON_SIZE = 160  # cb_status.h: CB_REASON_SIZE
OK, EINVAL, ENOSPACE = 0, 1, 2  # cb_status

_p = ctypes.c_void_p  # (array addresses: numpy's .ctypes.data)


class LpProblem(ctypes.Structure):
    _fields_ = [("m", ctypes.c_int), ("n", ctypes.c_int), ("k", ctypes.c_int), ("c", _p), ("G", _p), ("h", _p),
                ("A", _p), ("b", _p)]


class LpBases(ctypes.Structure):
    _fields_ = [("count", ctypes.c_int), ("start", _p), ("rows", _p)]


class LpResult(ctypes.Structure):
    _fields_ = [("status", ctypes.c_int), ("pivots", ctypes.c_int), ("basis_size", ctypes.c_int), ("x", _p),
                ("basis", _p)]


def library_path(here: Path | None = None) -> Path:
    """The built core in `here` (default: this package's folder, as package data); RuntimeError when the
    package was installed without it."""
    here = Path(str(importlib.resources.files(__package__))) if here is None else here
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"_cbcore{suffix}"
        if path.is_file():
            return path
    raise RuntimeError(f"cranebrake's C core (_cbcore*.so) is not built in {here}: reinstall the package with a "
                       "C compiler present (`pip install -e .` or `make .venv/.installed`)")


def _load() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(library_path()))
    lib.cb_lp_workspace_size.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
    lib.cb_lp_workspace_size.restype = ctypes.c_size_t
    lib.cb_lp_solve.argtypes = [ctypes.POINTER(LpProblem), ctypes.POINTER(LpBases), ctypes.c_int, ctypes.c_void_p,
                                ctypes.c_size_t, ctypes.POINTER(LpResult), ctypes.c_char_p, ctypes.c_size_t]
    lib.cb_lp_solve.restype = ctypes.c_int
    return lib


lib = _load()

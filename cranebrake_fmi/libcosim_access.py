"""libcosimpy by variable name: the slaves of an execution and their variables, initial values and
overrides, an execution from loose FMUs, and the file observer that records the Booleans of step 0
(``cosim_file_observer_create_from_cfg``: in libcosimc, its libcosimpy wrapper commented out, wrapped
here with ctypes; the CSV is only flushed when the execution is destroyed)."""
from __future__ import annotations

import csv
import math
import os
from ctypes import POINTER, c_char_p
from pathlib import Path
from typing import Dict, Iterable, Mapping, Sequence, Tuple
from xml.sax.saxutils import quoteattr

from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy._internal import get_last_error_message, libcosimc, wrap_function

__all__ = ["LibcosimError", "Slave", "slaves_of", "split", "set_initial", "override", "to_ns",
           "build_execution_from_fmus", "file_observer_from_cfg", "write_log_config", "read_step0_booleans",
           "REAL", "INT", "BOOL"]

NS = 1e9  # libcosim time unit: ns

REAL, INT, BOOL = CosimVariableType.REAL, CosimVariableType.INTEGER, CosimVariableType.BOOLEAN


class LibcosimError(RuntimeError):
    pass


def to_ns(seconds: float, what: str) -> int:
    if not math.isfinite(seconds):
        raise ValueError(f"{what} must be finite, got {seconds!r}")
    return int(round(seconds * NS))



# ------------------------------------------------------------------- execution
class Slave:
    def __init__(self, execution: CosimExecution, index: int, name: str):
        self.index = index
        self.name = name
        self.vars = {}
        for v in execution.slave_variables(index):
            self.vars[v.name.decode()] = (
                v.reference, CosimVariableType(v.type), CosimVariableCausality(v.causality))

    def ref(self, var: str) -> Tuple[int, CosimVariableType]:
        try:
            ref, vtype, _ = self.vars[var]
        except KeyError:
            raise KeyError(f"{self.name} has no variable {var!r}; "
                           f"available: {sorted(self.vars)}") from None
        return ref, vtype


def slaves_of(execution: CosimExecution) -> Dict[str, Slave]:
    return {info.name.decode(): Slave(execution, info.index, info.name.decode())
            for info in execution.slave_infos()}


def split(qualified: str) -> Tuple[str, str]:
    if "." not in qualified:
        raise ValueError(f"variable name must be 'component.variable', got {qualified!r}")
    comp, var = qualified.split(".", 1)
    return comp, var


def set_initial(execution, slave: Slave, var: str, value) -> None:
    ref, vtype = slave.ref(var)
    if vtype is REAL:
        ok = execution.real_initial_value(slave.index, ref, float(value))
    elif vtype is INT:
        ok = execution.integer_initial_value(slave.index, ref, int(value))
    elif vtype is BOOL:
        ok = execution.boolean_initial_value(slave.index, ref, bool(value))
    else:
        ok = execution.string_initial_value(slave.index, ref, str(value))
    if not ok:
        raise LibcosimError(f"setting initial value {slave.name}.{var} = {value!r} failed: "
                            f"{get_last_error_message()}")


def override(manipulator, slave: Slave, var: str, value) -> None:
    ref, vtype = slave.ref(var)
    if vtype is REAL:
        ok = manipulator.slave_real_values(slave.index, [ref], [float(value)])
    elif vtype is INT:
        ok = manipulator.slave_integer_values(slave.index, [ref], [int(value)])
    elif vtype is BOOL:
        ok = manipulator.slave_boolean_values(slave.index, [ref], [bool(value)])
    else:
        ok = manipulator.slave_string_values(slave.index, [ref], [str(value)])
    if not ok:
        raise LibcosimError(f"override {slave.name}.{var} = {value!r} failed: "
                            f"{get_last_error_message()}")


def build_execution_from_fmus(
    fmus: Mapping[str, os.PathLike | str],
    step: float,
    connections: Iterable[Tuple[str, str]] = (),
) -> CosimExecution:
    """Create an execution from loose FMUs (no SSP).

    ``fmus`` maps instance name -> FMU path; ``connections`` are
    ``("plant.v_trolley", "planner.v_trolley")`` (output -> input) pairs.
    """
    execution = CosimExecution.from_step_size(to_ns(step, "step"))
    for name, path in fmus.items():
        idx = execution.add_local_slave(CosimLocalSlave(str(Path(path).resolve()), name))
        if idx < 0:
            raise LibcosimError(f"cannot load {path}: {get_last_error_message()}")
    slaves = slaves_of(execution)
    connect = {REAL: execution.connect_real_variables, INT: execution.connect_integer_variables,
               BOOL: execution.connect_boolean_variables}
    for src, dst in connections:
        (sc, sv), (dc, dv) = split(src), split(dst)
        sref, stype = slaves[sc].ref(sv)
        dref, dtype = slaves[dc].ref(dv)
        if stype is not dtype:
            raise ValueError(f"type mismatch {src} ({stype.name}) -> {dst} ({dtype.name})")
        if connect[stype](slaves[sc].index, sref, slaves[dc].index, dref) != 0:
            raise LibcosimError(f"connect {src} -> {dst} failed: {get_last_error_message()}")
    return execution


def file_observer_from_cfg(log_dir: str, cfg_path: str) -> CosimObserver:
    create = wrap_function(lib=libcosimc(), funcname="cosim_file_observer_create_from_cfg",
                           argtypes=[c_char_p, c_char_p], restype=POINTER(CosimObserver))
    ptr = create(log_dir.encode(), cfg_path.encode())
    if not ptr:
        raise LibcosimError(f"cannot create file observer: {get_last_error_message()}")
    return CosimObserver(CosimObserver._CosimObserver__create_key, ptr)


def write_log_config(path: Path, booleans: Mapping[str, Sequence[str]]) -> None:
    lines = ['<?xml version="1.0" encoding="utf-8"?>', "<simulators>"]
    for comp, names in booleans.items():
        # Only step 0 (initialisation) is wanted: decimate everything else away.
        lines.append(f"  <simulator name={quoteattr(comp)} decimationFactor=\"{2**62}\">")
        lines += [f"    <variable name={quoteattr(n)}/>" for n in names]
        lines.append("  </simulator>")
    lines.append("</simulators>")
    path.write_text("\n".join(lines) + "\n")


def read_step0_booleans(log_dir: Path, comp: str) -> Dict[str, bool]:
    files = sorted(log_dir.glob(f"{comp}_*.csv"))
    if not files:
        return {}
    with open(files[-1], newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or rows[0].get("StepCount", "0").strip() != "0":
        return {}
    return {k.split(" [")[0].strip(): v.strip().lower() in ("1", "true")
            for k, v in rows[0].items() if k not in ("Time", "StepCount")}

"""The one master loop for the planner + plant pair (:class:`MasterLoop`), its :class:`Clock` and the
orderings of the calls at a communication point (:data:`ORDERINGS`).

At every communication point t_k (k = 0..n; no step after the last point), by ``order``:

- ``plant-first`` (Gauss-Seidel, the default)::

    read the plant outputs -> set the planner inputs (e_stop = k >= k_e, v, θ, θ')
    -> read the planner's a_cmd and braking -> set the plant's a_trolley -> doStep(planner), doStep(plant)

- ``planner-first`` (Gauss-Seidel): plant outputs -> planner inputs -> doStep(planner) -> a_cmd and
  braking (the planner's outputs after its step) -> the plant's a_trolley -> doStep(plant);
- ``jacobi``: read every output (plant outputs, a_cmd, braking) -> set every input -> doStep both.

The end: a given last point n; or (``n`` None) from the planner: from the e-stop on the loop reads the
planner's ``stop_time`` output (0 while the plan is being made during the braking stage) and, at the
first point where it is published (> 0) or, after the e-stop point, the planner reports no braking
(nothing to stop; at t = 0 the planner shows braking only from the next point on), fixes n with
``horizon`` (stop_time -> n); or (``until_rest``) the first point after the e-stop where braking turns false.

The FMI calls go through the hosted FMU's call adapter (:class:`~cranebrake_fmi.hosting.Fmi2Calls`, or
the FMI 3.0 one) on preallocated buffers: the plant's outputs and the planner's a_cmd are read straight
into the result rows, the planner's measurements and the plant's input are set from those rows. A
status worse than Warning raises FMPy's FMICallException (:attr:`MasterLoop.failed` names the FMU).
``pace`` starts every point at its wall-clock tick (a real-time host); ``step_times`` gets, per point,
(wall time of its FMI calls, their end minus the point's tick) in s.

A plant-first, untimed run (no ``pace``, ``step_times`` or ``until_rest``) of two FMI 2.0 instances does its
points in C (:mod:`~cranebrake_fmi.native_loop`): the same calls in the same order on the same buffers, so
the same results bit for bit, without the interpreter's work per call; ``CRANEBRAKE_MASTER_LOOP=python``
keeps this module's loop (:meth:`MasterLoop._points`).
"""
from __future__ import annotations

import itertools
import math
import time as _time
from typing import Callable, List, Optional, Sequence

import numpy as np

from . import native_loop
from .hosting import FAILED, CosimError, HostedFmu, refs
from .results import PLANT_OUTPUTS
from .scenario import MAX_STEPS

__all__ = ["MasterLoop", "Clock", "first_point", "ORDERINGS", "MEASUREMENTS"]

ORDERINGS = ("plant-first", "planner-first", "jacobi")
MEASUREMENTS = ("v_trolley", "theta", "dtheta")   # plant outputs the planner measures
_FIRST_CAPACITY = 4096                            # points allocated before the horizon is known


class Clock:
    """The times a master gives the FMUs: ``accumulate`` (t_{k+1} = t_k + h, as FMI 2.0 suggests) or on
    the grid t_k = start + k·h; every step h, or (``grid_steps``) t_{k+1} - t_k; or (``sequence``) the
    given steps, accumulated."""

    def __init__(self, step: float, start: float = 0.0, accumulate: bool = True, grid_steps: bool = False,
                 sequence: Optional[Sequence[float]] = None):
        self.step, self.start, self.accumulate, self.grid_steps = step, start, accumulate, grid_steps
        self.sequence = None if sequence is None else [float(h) for h in sequence]
        self.times: List[float] = [start]
        self.steps: List[float] = []

    @classmethod
    def of_steps(cls, steps: Sequence[float], start: float = 0.0) -> "Clock":
        """The clock of a given step sequence (its last point: len(steps))."""
        if not len(steps) or min(steps) <= 0.0:
            raise ValueError(f"steps must be a non-empty sequence of positive step sizes, got {steps!r}")
        clock = cls(min(steps), start, sequence=steps)
        clock.extend(len(steps))
        return clock

    def extend(self, n: int) -> None:
        """Make the first n steps known (a sequence: at most its own)."""
        h, times, steps, sequence = self.step, self.times, self.steps, self.sequence
        if sequence is not None:
            n = min(n, len(sequence))
        if sequence is None and self.accumulate and not self.grid_steps and len(steps) < n:
            # the same sums t_{k+1} = t_k + h, one after another, without a Python loop per point
            more = n - len(steps)
            times.extend(itertools.accumulate(itertools.repeat(h, more), initial=times[-1]))
            del times[-more - 1]                     # accumulate's initial value: times[-1] already there
            steps.extend(itertools.repeat(h, more))
            return
        while len(steps) < n:
            k = len(steps)
            t = times[k]
            if sequence is not None:
                h = sequence[k]
                t_next = t + h
            else:
                t_next = t + h if self.accumulate else self.start + (k + 1) * h
            times.append(t_next)
            steps.append(t_next - t if self.grid_steps else h)


def first_point(reached: Callable[[int], bool], guess: int = 0) -> int:
    """The first k >= 0 with ``reached(k)`` (a predicate that stays true once true), searched near ``guess``."""
    k = max(0, guess - 2)
    while not reached(k):
        k += 1
    while k > 0 and reached(k - 1):
        k -= 1
    return k


class MasterLoop:
    """The loop of the module docstring over two hosted FMUs (initialised, ready to step).

    ``n``: the last point (None: from the planner's outputs; ``horizon`` maps its stop_time output to n).
    ``estop_index``: k_e, the first point with e_stop true; ``set_estop`` False leaves the planner's
    e_stop input alone (the e-stop is its e_stop_time parameter). Rows: ``rows[k] = (a_cmd,
    *PLANT_OUTPUTS)`` at t_k, ``braking[k]``.
    """

    def __init__(self, planner: HostedFmu, plant: HostedFmu, clock: Clock, n: Optional[int] = None,
                 estop_index: int = 0, set_estop: bool = True,
                 horizon: Optional[Callable[[float], int]] = None, *, order: str = "plant-first",
                 until_rest: bool = False, pace: bool = False, step_times: Optional[list] = None):
        from fmpy.fmi1 import FMICallException

        if order not in ORDERINGS:
            raise ValueError(f"order must be one of {', '.join(ORDERINGS)}, got {order!r}")
        if n is None and horizon is None and not until_rest:
            raise ValueError("the loop needs its last point n, a horizon from the planner's stop_time "
                             "or until_rest")
        self._exc_type = FMICallException
        self.planner, self.plant, self.clock = planner, plant, clock
        self.n, self.k, self.k_e, self.set_estop, self._horizon = n, 0, estop_index, set_estop, horizon
        self.order, self.until_rest, self.pace, self.step_times = order, until_rest, pace, step_times
        self.failed: Optional[HostedFmu] = None        # the FMU whose call failed
        self._calls = (planner.calls(), plant.calls())  # bound to the instances as they are now
        self._wall0: Optional[float] = None             # perf_counter at t_0 (pace, step_times)
        self.rows = np.zeros((0, 1 + len(PLANT_OUTPUTS)))
        self.braking = np.zeros(0, dtype=self._calls[0].BOOLEAN)
        self._reserve(n if n is not None else estop_index + _FIRST_CAPACITY)
        self._y = refs([plant.vr(v) for v in PLANT_OUTPUTS])
        self._u = refs([planner.vr(v) for v in MEASUREMENTS])
        self._e, self._a, self._b = (refs([planner.vr(v)]) for v in ("e_stop", "a_cmd", "braking"))
        self._stop = refs([planner.vr("stop_time")]) if n is None and not until_rest else None
        self._at = refs([plant.vr("a_trolley")])
        self._on = np.ones(1, dtype=self.braking.dtype)
        self._off = np.zeros(1, dtype=self.braking.dtype)
        self._stop_time = np.zeros(1)
        # the points in C (native_loop.py): the same calls, without the interpreter's work per call
        self._native = None
        if (order == ORDERINGS[0] and not pace and step_times is None and not until_rest
                and not planner.fmi3 and not plant.fmi3 and native_loop.available()):
            self._native = native_loop.pair(planner, plant, PLANT_OUTPUTS, MEASUREMENTS)
            self._native_stop = native_loop.Stop()
            self._clock_arrays = (0, None, None)          # (points known, times, steps) as float64 arrays

    @property
    def done(self) -> bool:
        return self.n is not None and self.k > self.n

    def _reserve(self, last: int) -> None:
        """Room for the points 0..last (the buffers are the FMUs' targets: re-read their addresses)."""
        if last + 1 > len(self.rows):
            rows = np.zeros((last + 1, self.rows.shape[1]))
            braking = np.zeros(last + 1, dtype=self.braking.dtype)
            rows[:len(self.rows)], braking[:len(self.braking)] = self.rows, self.braking
            self.rows, self.braking = rows, braking
        self.clock.extend(last + 1)

    def _failed_call(self, fmu: HostedFmu, function: str, status: int):
        """A call returned worse than Warning: FMPy's exception (``self.failed`` names the FMU)."""
        self.failed = fmu
        raise self._exc_type(function, status)

    def advance(self, points: Optional[int] = None) -> bool:
        """Do up to ``points`` communication points (all remaining if None); returns :attr:`done`."""
        last = math.inf if points is None else self.k + points - 1
        if self._wall0 is None:
            self._wall0 = _time.perf_counter()
        while not self.done and self.k <= last:
            self._run(last)
        return self.done

    def _run(self, last) -> None:
        if self._native is not None:
            self._points_native(last)
        else:
            self._points(last)
        if self.n is not None:
            self._reserve(self.n)                          # the horizon may lie beyond the first buffers
        elif self.k >= len(self.rows):                     # no horizon yet: twice the room
            if self.k > MAX_STEPS:
                raise CosimError(f"the planner published no stop_time within {MAX_STEPS} steps (no horizon)")
            self._reserve(min(2 * len(self.rows) - 1, MAX_STEPS))

    def _points_native(self, last) -> None:
        """:meth:`_points` for plant-first, untimed, in C (native_loop.run): the same calls and values."""
        n, k = self.n, self.k
        end = min(last, len(self.rows) - 1 if n is None else n)
        known, times, steps = self._clock_arrays
        if known != len(self.clock.steps):                 # the clock grew (_reserve): new arrays
            times = np.array(self.clock.times[:len(self.clock.steps)])
            steps = np.array(self.clock.steps)
            self._clock_arrays = (len(steps), times, steps)
        stop, watch, resume = self._native_stop, n is None, False
        try:
            while True:
                code = native_loop.run(self._native, self.rows, self.braking, times, steps, k, end, n, self.k_e,
                                       self.set_estop, watch, resume, stop)
                k = stop.k
                if code == native_loop.HORIZON:            # point k's reads are done: fix n, then its step
                    self._stop_time[0] = stop.stop_time
                    n = self.n = max(self._horizon(float(stop.stop_time)), k)
                    end, watch, resume = min(end, n), False, True
                    continue
                if code == native_loop.FAILED:
                    fmu, calls = (self.planner, self._calls[0]) if stop.fmu == 0 else (self.plant, self._calls[1])
                    self._failed_call(fmu, calls.NAMES[native_loop.CALLS[stop.call]], stop.status)
                return
        finally:
            self.k = k

    def _points(self, last) -> None:
        planner, plant = self.planner, self.plant
        cp, ct = self._calls
        n = self.n
        end = min(last, len(self.rows) - 1 if n is None else n)
        rows, braking = self.rows, self.braking
        row0, stride = rows.ctypes.data, rows.strides[0]          # &rows[k, 0] = row0 + k * stride
        b0, bstride = braking.ctypes.data, braking.strides[0]
        y_vr, u_vr, vr_e, vr_a, vr_b, vr_at = self._y, self._u, self._e, self._a, self._b, self._at
        on, off = self._on.ctypes.data, self._off.ctypes.data
        k_e, set_estop, rest = self.k_e, self.set_estop, self.until_rest
        early, late = self.order == "jacobi", self.order == "planner-first"   # where a_cmd is read
        watch = n is None or rest
        stop_vr, stop_at = self._stop, self._stop_time.ctypes.data
        pl_set_bool, pl_set_real, pl_get_real, pl_get_bool, pl_step = \
            cp.set_boolean, cp.set_real, cp.get_real, cp.get_boolean, cp.do_step
        pt_get_real, pt_set_real, pt_step = ct.get_real, ct.set_real, ct.do_step
        times, steps = self.clock.times, self.clock.steps
        pace, step_times, wall0 = self.pace, self.step_times, self._wall0
        timed = pace or step_times is not None
        k = self.k
        try:
            while k <= end:
                if timed:
                    tick = wall0 + times[k]
                    if pace and (delay := tick - _time.perf_counter()) > 0:
                        _time.sleep(delay)
                    began = _time.perf_counter()
                row = row0 + k * stride
                # plant outputs -> rows[k, 1:7]
                if (st := pt_get_real(y_vr, 6, row + 8)) > FAILED:
                    self._failed_call(plant, ct.NAMES["get_real"], st)
                if early:
                    self._read_command(row, b0 + k * bstride)
                if set_estop and (st := pl_set_bool(vr_e, 1, on if k >= k_e else off)) > FAILED:
                    self._failed_call(planner, cp.NAMES["set_boolean"], st)
                # v_trolley, theta, dtheta = rows[k, 2:5] -> planner
                if (st := pl_set_real(u_vr, 3, row + 16)) > FAILED:
                    self._failed_call(planner, cp.NAMES["set_real"], st)
                if late and (n is None or k < n) and (st := pl_step(times[k], steps[k])) > FAILED:
                    self._failed_call(planner, cp.NAMES["do_step"], st)
                if not early:
                    # a_cmd -> rows[k, 0]; braking -> braking[k]
                    if (st := pl_get_real(vr_a, 1, row)) > FAILED:
                        self._failed_call(planner, cp.NAMES["get_real"], st)
                    if (st := pl_get_bool(vr_b, 1, b0 + k * bstride)) > FAILED:
                        self._failed_call(planner, cp.NAMES["get_boolean"], st)
                if watch and k >= k_e:
                    if rest:
                        if k > 0 and braking[k - 1] and not braking[k]:
                            n = self.n = k
                            end, watch = min(end, n), False
                    else:
                        if (st := pl_get_real(stop_vr, 1, stop_at)) > FAILED:
                            self._failed_call(planner, cp.NAMES["get_real"], st)
                        if self._stop_time[0] > 0.0 or (k > k_e and not braking[k]):
                            n = self.n = max(self._horizon(float(self._stop_time[0])), k)
                            end, watch = min(end, n), False
                if n is None or k < n:
                    if (st := pt_set_real(vr_at, 1, row)) > FAILED:       # a_trolley = rows[k, 0]
                        self._failed_call(plant, ct.NAMES["set_real"], st)
                    t, h = times[k], steps[k]
                    if not late and (st := pl_step(t, h)) > FAILED:
                        self._failed_call(planner, cp.NAMES["do_step"], st)
                    if (st := pt_step(t, h)) > FAILED:
                        self._failed_call(plant, ct.NAMES["do_step"], st)
                if timed and step_times is not None:
                    done = _time.perf_counter()
                    step_times.append((done - began, done - tick))
                k += 1
        finally:
            self.k = k

    def _read_command(self, row: int, braking_at: int) -> None:
        """a_cmd -> the row's first column, braking -> its buffer entry (Jacobi: before the inputs are set)."""
        cp = self._calls[0]
        if (st := cp.get_real(self._a, 1, row)) > FAILED:
            self._failed_call(self.planner, cp.NAMES["get_real"], st)
        if (st := cp.get_boolean(self._b, 1, braking_at)) > FAILED:
            self._failed_call(self.planner, cp.NAMES["get_boolean"], st)

    def series(self):
        """(rows, braking) of the points done (views)."""
        return self.rows[:self.k], self.braking[:self.k] != 0

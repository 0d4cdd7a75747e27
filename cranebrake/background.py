"""Run plans off the caller's thread: one process-wide daemon worker runs planning jobs in order.

The e-stop controller (controller.py) commands the braking stage in closed form at once and hands
the shaping plan to this worker; the communication step that first needs the plan waits for it.

Why one thread for the process: planning is pure Python and numpy/scipy that mostly hold the GIL,
so two planning threads could not run in parallel anyway; a single worker started once (not per
e-stop) costs nothing at the e-stop itself. The GIL: while a plan is in flight every other thread
(the FMI host's calls into the planner and plant FMUs) competes with it for the GIL, and CPython's
default switch interval (5 ms) would let the worker keep it for up to 5 ms per request. So while any
job is in flight the switch interval is lowered to FAST_SWITCH_INTERVAL and restored afterwards.
"""
from __future__ import annotations

import queue
import sys
import threading

FAST_SWITCH_INTERVAL = 5e-5   # s, while a plan is in flight (CPython's default is 5e-3 s)


class Cancelled(Exception):
    """Raised inside a job whose result nobody wants any more (see PlanJob.check)."""


class PlanJob:
    """One call `fn(job)` run on the worker; `result()` waits for it (and re-raises its exception)."""

    def __init__(self, fn):
        self._fn = fn
        self._done = threading.Event()
        self._result = None
        self._error: BaseException | None = None
        self.cancelled = False

    def done(self) -> bool:
        return self._done.is_set()

    def result(self):
        self._done.wait()
        if self._error is not None:
            raise self._error
        return self._result

    def cancel(self) -> None:
        """Nobody will read the result: the job stops at its next `check()` (or does not start)."""
        self.cancelled = True

    def check(self, *_):
        """Called by the job itself at safe points (e.g. as plan_stop's `progress`): stop if cancelled."""
        if self.cancelled:
            raise Cancelled

    def _run(self) -> None:
        try:
            self.check()
            self._result = self._fn(self)
        except BaseException as exc:  # noqa: BLE001 - handed to whoever waits for the result
            self._error = exc
        finally:
            self._done.set()


class _Worker:
    def __init__(self):
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._in_flight = 0
        self._saved_interval = None
        self._thread: threading.Thread | None = None

    def submit(self, fn) -> PlanJob:
        job = PlanJob(fn)
        with self._lock:
            if self._in_flight == 0:
                self._saved_interval = sys.getswitchinterval()
                sys.setswitchinterval(min(FAST_SWITCH_INTERVAL, self._saved_interval))
            self._in_flight += 1
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._loop, name="cranebrake-planner", daemon=True)
                self._thread.start()
        self._queue.put(job)
        return job

    def start(self) -> None:
        """Start the thread now (at initialization), so the first e-stop does not pay for it."""
        with self._lock:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._loop, name="cranebrake-planner", daemon=True)
                self._thread.start()

    def _loop(self) -> None:
        while True:
            job = self._queue.get()
            try:
                job._run()
            finally:
                with self._lock:
                    self._in_flight -= 1
                    if self._in_flight == 0 and self._saved_interval is not None:
                        sys.setswitchinterval(self._saved_interval)
                        self._saved_interval = None


WORKER = _Worker()


def submit(fn) -> PlanJob:
    """Run `fn(job)` on the planning thread; returns the job at once."""
    return WORKER.submit(fn)

"""Run plans off the caller's thread: one process-wide daemon worker runs planning jobs in order.

The e-stop controller (controller.py) commands the braking stage in closed form at once and hands
the shaping plan to this worker; the communication step that first needs the plan waits for it.

Why one thread for the process: planning is pure Python and numpy/scipy that mostly hold the GIL,
so two planning threads could not run in parallel anyway; a single worker started once (not per
e-stop) costs nothing at the e-stop itself. The GIL: while a plan is in flight every other thread
(the FMI host's calls into the planner and plant FMUs) competes with it for the GIL, and CPython's
default switch interval (5 ms) would let the worker keep it for up to 5 ms per request. So while any
job is in flight the switch interval is lowered to FAST_SWITCH_INTERVAL and restored afterwards.

Shutdown: the thread is stopped by an atexit handler (jobs still queued or running are cancelled), so
no daemon thread is left blocked on a lock that interpreter finalization frees — in an FMU whose
embedding runtime calls Py_Finalize (pythonfmu does, when its library is unloaded or the process
exits) such a thread can wake on freed memory and corrupt the heap. A later job starts it again.

Where not to use it (`threads_safe_here`): in an interpreter started by an FMU runtime inside a
non-Python host (tests/chost with pythonfmu 0.7), plans made on this thread left the heap corrupted:
glibc aborts the host at exit ("free(): corrupted unsorted chunks", found by OpenBLAS's and
libgfortran's finalizers) in about half the runs, while pure-Python, numpy-BLAS-only and HiGHS-only
jobs on the same thread were clean in every run; the cause was not found. There the FMU plans
synchronously, as before issue 11.
"""
from __future__ import annotations

import atexit
import queue
import sys
import threading
import time

FAST_SWITCH_INTERVAL = 5e-5   # s, while a plan is in flight (CPython's default is 5e-3 s)
START_DELAY = 5e-4            # s: a job starts this long after it is handed over, so that the rest of
                              # the host's e-stop step (e.g. the plant's doStep) need not wait for the GIL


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
        if self.cancelled or WORKER.stopping:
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
        self.stopping = False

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

    def stop(self, timeout: float = 10.0) -> None:
        """End the thread: cancel what is queued or running, wait for it (at most `timeout` s)."""
        with self._lock:
            thread, self._thread = self._thread, None
        if thread is None or not thread.is_alive():
            return
        self.stopping = True
        try:
            self._queue.put(None)
            thread.join(timeout)
        finally:
            self.stopping = False

    def _loop(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            time.sleep(START_DELAY)
            try:
                job._run()
            finally:
                with self._lock:
                    self._in_flight -= 1
                    if self._in_flight == 0 and self._saved_interval is not None:
                        sys.setswitchinterval(self._saved_interval)
                        self._saved_interval = None


WORKER = _Worker()
atexit.register(WORKER.stop)


def threads_safe_here() -> bool:
    """False in an interpreter started by an embedding runtime (sys.orig_argv is empty: no Python
    command line, e.g. a C host that loaded a pythonfmu FMU): see the module docstring."""
    return bool(getattr(sys, "orig_argv", None))


def submit(fn) -> PlanJob:
    """Run `fn(job)` on the planning thread; returns the job at once."""
    return WORKER.submit(fn)

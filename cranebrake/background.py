"""Run plans off the caller's thread: one process-wide daemon worker runs planning jobs in order.

The e-stop controller (controller.py) commands the braking stage in closed form at once and hands
the shaping plan to this worker; the communication step that first needs the plan waits for it.

Why one thread for the process: planning is pure Python and numpy/scipy that mostly hold the GIL,
so two planning threads could not run in parallel anyway; a single worker started once (not per
e-stop) costs nothing at the e-stop itself. The GIL: while a plan is in flight every other thread
(the FMI host's calls into the planner and plant FMUs) competes with it for the GIL, and CPython's
default switch interval (5 ms) would let the worker keep it for up to 5 ms per request. So while any
job is in flight the switch interval is lowered to switch_interval.FAST and restored afterwards, by the
process's one owner of that setting (switch_interval.py), which every bundled copy of this module shares.
(The worker itself is one per copy: two planner FMUs from two folders have a thread each.)

Lifetime: the thread runs while some controller holds it (`hold` at initialization, `release` when
the instance is terminated or freed: the last release stops it), so an FMU whose bundled modules are
loaded and forgotten again leaves no idle thread behind. Stopping cancels what is queued or running
and waits for it (`stop`), and so does a controller's `close` for its own job: a job stops at its next
`check()` (plan_stop calls it for every shaping time it tries, the fallback chain between families).

Why nothing may still run when the process exits: the C host's exit() runs the shared libraries'
finalizers (OpenBLAS frees its buffers and joins its threads) while the interpreter, never finalized
by our FMU runtime, keeps running the worker: a plan inside numpy's dgemm then segfaults (tests/chost,
host exiting mid-plan, 2 of 60 runs before this was done; gdb: the worker in scipy_cblas_dgemm64_,
the main thread in OpenBLAS's gotoblas_quit under _dl_fini). So: fmi2Terminate and fmi2FreeInstance
cancel and wait for the instance's plan (controller.close), and for a host that exits without freeing,
the FMU runtime runs Python's exit functions at exit() (fmu_src/runtime/fmi2_python.c), where the
atexit handler below stops the thread. In a Python host, the interpreter's own exit does the same.

`enabled()`: whether an FMU plans in the background; CRANEBRAKE_PLAN_IN_BACKGROUND=0 makes it plan
synchronously in the calls (as before issue 11), e.g. to compare the two.
"""
from __future__ import annotations

import atexit
import os
import queue
import threading
import time

from . import switch_interval

START_DELAY = 5e-4            # s: a job starts this long after it is handed over, so that the rest of
                              # the host's e-stop step (e.g. the plant's doStep) need not wait for the GIL
STOP_TIMEOUT = 10.0           # s: the longest close/stop wait for a cancelled job to reach its next check()
ENVIRONMENT = "CRANEBRAKE_PLAN_IN_BACKGROUND"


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

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the job has finished (or was dropped unstarted); False if `timeout` s passed first."""
        return self._done.wait(timeout)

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
        self._lock = threading.Lock()
        self._in_flight: set[PlanJob] = set()    # submitted and not finished (each holds the switch interval)
        self._thread: threading.Thread | None = None
        self._queue: queue.SimpleQueue | None = None   # the current thread's (each thread has its own)
        self._holders = 0

    def _ensure_thread(self) -> None:
        """(lock held) A running thread with its own queue."""
        if self._thread is None or not self._thread.is_alive():
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._loop, args=(self._queue,), name="cranebrake-planner",
                                            daemon=True)
            self._thread.start()

    def submit(self, fn) -> PlanJob:
        job = PlanJob(fn)
        with self._lock:
            switch_interval.OWNER.acquire()
            self._in_flight.add(job)
            self._ensure_thread()
            self._queue.put(job)
        return job

    def hold(self) -> None:
        """A controller will use the thread: start it now (at initialization), so the first e-stop does
        not pay for it."""
        with self._lock:
            self._holders += 1
            self._ensure_thread()

    def release(self) -> None:
        """A controller is done with the thread; the last one stops it."""
        with self._lock:
            self._holders = max(0, self._holders - 1)
            last = self._holders == 0
        if last:
            self.stop()

    @property
    def busy(self) -> bool:
        """Whether a job is queued or running (it holds the switch interval lowered while it is)."""
        with self._lock:
            return bool(self._in_flight)

    @property
    def alive(self) -> bool:
        thread = self._thread
        return thread is not None and thread.is_alive()

    def stop(self, timeout: float = STOP_TIMEOUT) -> bool:
        """End the thread: cancel what is queued or running, wait for it (at most `timeout` s). True if
        no thread is left running."""
        with self._lock:
            thread, jobs, self._thread = self._thread, self._queue, None
            for job in self._in_flight:
                job.cancel()
            if thread is not None:
                jobs.put(None)
        if thread is None or not thread.is_alive():
            return True
        thread.join(timeout)
        return not thread.is_alive()

    def _loop(self, jobs: queue.SimpleQueue) -> None:
        while True:
            job = jobs.get()
            if job is None:
                return
            if not job.cancelled:
                time.sleep(START_DELAY)
            try:
                job._run()
            finally:
                with self._lock:   # with the discard: not `busy` = this worker holds no interval
                    self._in_flight.discard(job)
                    switch_interval.OWNER.release()


WORKER = _Worker()
atexit.register(WORKER.stop)


def enabled() -> bool:
    """Whether FMUs plan in the background: yes unless CRANEBRAKE_PLAN_IN_BACKGROUND is "0"."""
    return os.environ.get(ENVIRONMENT, "1").strip() != "0"


def submit(fn) -> PlanJob:
    """Run `fn(job)` on the planning thread; returns the job at once."""
    return WORKER.submit(fn)

"""Running a sweep's scenarios: one row each, in this process or on Dask.

Execution: a Dask ``LocalCluster(n_workers=N, threads_per_worker=1, processes=True)`` or an existing
scheduler (its workers need this package installed and the FMUs at the same absolute path); ``workers=0``
runs in this process. Every worker process keeps one `CosimSession` per build directory in a module global
(`_SESSIONS`), so the FMUs are extracted and loaded once per worker and reused for every scenario it runs
(each scenario: fmi2Reset and every parameter again). Scenarios go to the workers in tasks of up to
`MAX_CHUNK` consecutive ones (`chunk_size`: 1 for small sweeps, so that every worker still gets at least 8
tasks), submitted in a bounded window (two tasks per worker) and collected as they complete; a task
returns its rows (a dict each, no time series), so memory stays flat however long the sweep. A tqdm bar
on stderr. The local cluster's workers run without Dask's statistical profiler (`WORKER_CONFIG`).
Ctrl-C cancels what is still queued and keeps the rows that finished. A script that calls
`run_sweep` needs the ``if __name__ == "__main__":`` guard (the workers are spawned processes).

A scenario that fails when it runs (a failed co-simulation, a default horizon of too many steps, a worker
that died) is an error row; the sweep goes on. With ``library_only`` each scenario is planned with the
library (`Planner.calculate` of the scenario's request on the step's grid) instead of co-simulated.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import threading
import time

from .metrics import metric_dict
from .sweep_table import ERROR, FALLBACK, NO_SHAPED_STOP, OK, STATUSES, row

DEFAULT_BUILD_DIR = "build"


#: Worker-process cache: one CosimSession per (build dir, engine); FMUs loaded once per worker.
_SESSIONS: dict = {}


def _session(build_dir: str, engine: str):
    key = (os.path.abspath(build_dir), engine)
    session = _SESSIONS.get(key)
    if session is None:
        from .engines import open_session
        session = open_session(build_dir=key[0], engine=engine)
        _SESSIONS[key] = session
    return session


def _drop_session(build_dir: str, engine: str) -> None:
    session = _SESSIONS.pop((os.path.abspath(build_dir), engine), None)
    if session is not None:
        try:
            session.close()
        except Exception:  # noqa: BLE001
            pass


def _message(exc: BaseException) -> str:
    text = str(exc).strip().replace("\n", " ")
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def library_metrics(scenario) -> dict:
    """The metrics of a scenario from the planner library alone (no FMU, no plant)."""
    from cranebrake.plan import Planner

    plan = Planner().calculate(scenario.request())
    ok = plan.feasible
    value = (lambda f: float(f())) if ok else (lambda f: None)
    return metric_dict(
        engine="library",
        stop_time=value(lambda: plan.duration),
        predicted_stop_time=value(lambda: plan.duration),
        plan_start_delay=0.0,     # the plan starts at the e-stop
        payload_max_excursion=value(lambda: plan.payload_max_excursion),
        safety_limit=plan.safety_limit,
        residual_swing_amplitude=value(lambda: plan.residual_swing_amplitude),
        peak_acceleration=value(lambda: plan.peak_acceleration),
        final_trolley_velocity=value(lambda: plan.final_trolley_velocity),
        plan_feasible=bool(ok),
        # the plan's exact closed form: its excursion is exact, between cycle points too
        excursion_above_limit=bool(ok and plan.payload_max_excursion > plan.safety_limit + 1e-9),
        excursion_within_steps=bool(ok),
        excursion_between_steps_unchecked=False,
        peak_reverse_speed=value(lambda: plan.peak_reverse_speed),
        trolley_min_position=value(lambda: plan.trolley_min_position),
        payload_min_position=value(lambda: plan.payload_min_position),
        reverses_faster_than_travel=plan.reverses_faster_than_travel if ok else None,
        shaper_active=plan.name if ok else None,
        fallback=False,
    )


def row_status(metrics: dict) -> str:
    """ok / fallback / no-shaped-stop from a scenario's metrics (cosim --json or library_metrics)."""
    if metrics.get("fallback"):
        from cranebrake.plan import FULL_DECELERATION
        return NO_SHAPED_STOP if metrics.get("shaper_active") == FULL_DECELERATION else FALLBACK
    return OK if metrics.get("plan_feasible", True) else NO_SHAPED_STOP


def run_scenario(values: dict, build_dir: str = DEFAULT_BUILD_DIR, library_only: bool = False,
                 engine: str = "fmpy") -> dict:
    """One table row for one scenario; never raises for a bad scenario (the row says status "error")."""
    t0 = time.perf_counter()
    try:
        from .scenario import Scenario

        scenario = Scenario(**values)
    except (TypeError, ValueError) as exc:
        return row(values, None, time.perf_counter() - t0, ERROR, _message(exc))
    full = dataclasses.asdict(scenario)
    try:
        if library_only:
            metrics = library_metrics(scenario)
        else:
            metrics = _session(build_dir, engine).run(scenario).metrics()
    except Exception as exc:  # noqa: BLE001 - a failed scenario is a row, not a lost sweep
        from .hosting import CosimError
        if not library_only and not isinstance(exc, (ValueError, CosimError)):
            # CosimSession stays usable after a CosimError (the next run resets the instances);
            # after anything unexpected start the next scenario on a fresh session
            _drop_session(build_dir, engine)
        return row(full, None, time.perf_counter() - t0, ERROR, _message(exc))
    return row(full, metrics, time.perf_counter() - t0, row_status(metrics), "")


def _warm(build_dir: str, engine: str) -> str:
    """Load the FMUs in this worker now (used once per worker before timing, and to fail early)."""
    _session(build_dir, engine)
    return f"{os.getpid()}"


@dataclasses.dataclass
class SweepResult:
    rows: list            # one dict per finished scenario, in sweep order
    total: int            # scenarios in the sweep
    interrupted: bool
    wall_time_s: float
    workers: int

    @property
    def errors(self) -> int:
        return sum(r["status"] == ERROR for r in self.rows)

    def counts(self) -> dict:
        """Rows per status (every status listed, 0 included)."""
        return {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}


def _progress(total: int, enabled: bool):
    from tqdm import tqdm
    # rate_noinv: always "scenario/s" (tqdm would switch to "s/scenario" below 1 per second)
    return tqdm(total=total, unit="scenario", desc="sweep", file=sys.stderr, disable=not enabled,
                smoothing=0.1, dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_noinv_fmt}]")


def run_chunk(chunk: list, build_dir: str = DEFAULT_BUILD_DIR, library_only: bool = False,
              engine: str = "fmpy") -> list:
    """The rows of consecutive scenarios, one Dask task (fewer tasks: less scheduling per scenario)."""
    return [run_scenario(values, build_dir, library_only, engine) for values in chunk]


def chunk_size(total: int, workers: int) -> int:
    """Scenarios per task: 1 for small sweeps, up to MAX_CHUNK for large ones, so that every worker still
    gets at least 8 tasks (the progress bar moves at least 8 times per worker, Ctrl-C loses at most a
    chunk in flight per worker)."""
    return max(1, min(MAX_CHUNK, total // (8 * max(1, workers))))


MAX_CHUNK = 8


def _serial(scenarios, build_dir, library_only, engine, bar, rows):
    for i, values in enumerate(scenarios):
        rows[i] = run_scenario(values, build_dir, library_only, engine)
        bar.update()


def _distributed(client, scenarios, build_dir, library_only, engine, bar, rows, window, size=1):
    """Keep at most `window` tasks of `size` consecutive scenarios in flight; collect them as they complete.
    A Ctrl-C is taken only between waits (`_interrupt_requested`), never inside Dask's own calls."""
    from distributed import wait

    pending = iter(range(0, len(scenarios), size))
    inflight = {}  # future key -> (first scenario index, future)
    tag = f"{os.getpid()}-{time.monotonic_ns()}"

    def submit_next():
        try:
            i = next(pending)
        except StopIteration:
            return
        fut = client.submit(run_chunk, scenarios[i:i + size], build_dir, library_only, engine, pure=False,
                            key=f"cranebrake-scenarios-{i}-{tag}")
        inflight[fut.key] = (i, fut)

    for _ in range(window):
        submit_next()
    with _interrupt_requested() as interrupted:
        try:
            while inflight:
                if interrupted.is_set():
                    raise KeyboardInterrupt
                try:
                    done, _ = wait([f for _, f in inflight.values()], timeout=POLL_INTERVAL,
                                   return_when="FIRST_COMPLETED")
                except TimeoutError:
                    continue
                for fut in done:
                    i, _ = inflight.pop(fut.key)
                    chunk = scenarios[i:i + size]
                    try:
                        rows[i:i + len(chunk)] = fut.result()
                    except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: a scenario crashed its worker
                        rows[i:i + len(chunk)] = [row(values, None, float("nan"), ERROR, _message(exc))
                                                  for values in chunk]
                    fut.release()
                    bar.update(len(chunk))
                    submit_next()
        finally:
            if inflight:  # interrupted: drop what is still queued or running
                try:
                    client.cancel([f for _, f in inflight.values()])
                except BaseException:  # noqa: BLE001
                    pass


POLL_INTERVAL = 0.2   # s: the longest a Ctrl-C waits to be taken while no task completes


@contextlib.contextmanager
def _interrupt_requested():
    """An event set by the first SIGINT (the main thread's handler only sets it; a second SIGINT raises
    KeyboardInterrupt at once). A KeyboardInterrupt raised wherever the main thread happens to be can land
    inside Dask's client, a lock or a finalizer, where it was once swallowed (the sweep ran on to the end)
    or left the client waiting forever; the sweep loop raises it itself, between waits. Outside the main
    thread nothing changes (the event is never set)."""
    event = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield event
        return

    def handler(signum, frame):
        if event.is_set():
            raise KeyboardInterrupt
        event.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield event
    finally:
        signal.signal(signal.SIGINT, previous)


def run_sweep(scenarios: list[dict], *, workers: int | None = None, scheduler: str | None = None,
              build_dir: str = DEFAULT_BUILD_DIR, library_only: bool = False, engine: str = "fmpy",
              progress: bool = True, window: int | None = None, client=None) -> SweepResult:
    """Run `scenarios` (dicts of Scenario fields) and return the finished rows in sweep order.

    workers = 0 runs them one after another in this process (no Dask); otherwise on a LocalCluster of
    `workers` single-threaded processes (default: the CPU count), or on the cluster at `scheduler`,
    or with an existing distributed `client` (left open).
    Ctrl-C (KeyboardInterrupt) stops the sweep; the rows finished so far are returned.
    """
    rows: list = [None] * len(scenarios)
    t0 = time.perf_counter()
    interrupted = False
    bar = _progress(len(scenarios), progress)
    n_workers = 0
    build_dir = os.path.abspath(build_dir)
    if not library_only:
        from .master import PLANNER_FMU, PLANT_FMU
        missing = [f for f in (PLANNER_FMU, PLANT_FMU) if not os.path.exists(os.path.join(build_dir, f))]
        if missing:
            bar.close()
            raise FileNotFoundError(f"{', '.join(missing)} not found in {build_dir} (build them with build_fmu.py)")
    own = client is None
    cluster = None
    try:
        if own and workers == 0 and scheduler is None:
            _serial(scenarios, build_dir, library_only, engine, bar, rows)
        else:
            if own:
                client, cluster = _connect(workers, scheduler)
            n_workers = max(1, sum(client.nthreads().values()))
            if not library_only:  # load the FMUs on every worker before the first scenario
                client.run(_warm, build_dir, engine)
            size = chunk_size(len(scenarios), n_workers)
            _distributed(client, scenarios, build_dir, library_only, engine, bar, rows,
                         window or max(2, 2 * n_workers), size)
    except KeyboardInterrupt:
        interrupted = True
        if own:   # only the cluster the sweep shuts down; a caller's client and logging stay as they are
            _quiet_shutdown_logs()
    finally:
        bar.close()
        if own:
            _shutdown(client, cluster)
    done = [r for r in rows if r is not None]
    return SweepResult(done, len(scenarios), interrupted, time.perf_counter() - t0, n_workers)


#: The local cluster's workers (the nanny hands its config to them): no statistical profiler, which
#: samples every thread's stack every 10 ms, for the dashboard nobody looks at during a sweep.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def _connect(workers, scheduler):
    import logging
    import warnings

    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None  # connect timeout: dask config distributed.comm.timeouts.connect
    n = workers or os.cpu_count() or 1
    with warnings.catch_warnings():
        # with the dashboard off the scheduler still serves /health on 8787, or a free port when that
        # one is taken (another cluster), saying so in a UserWarning: not the sweep's business
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        with _sigint_ignored(), dask.config.set(WORKER_CONFIG):  # Ctrl-C reaches only this process
            # CRITICAL: a scenario's failure is its row's status and error; what the workers would log
            # besides is their heartbeat failing while a Ctrl-C shuts the scheduler down before them
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.CRITICAL)
    return Client(cluster), cluster


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while the local workers are spawned (an ignored signal stays ignored in a child
    process, and Python then installs no KeyboardInterrupt handler there): a Ctrl-C in the terminal then
    interrupts only the sweep, which cancels the rest and says so in one line, instead of every worker
    printing its own KeyboardInterrupt traceback. The price: a Ctrl-C while the cluster starts (about a
    second) is lost. (Blocking SIGINT instead does not reach the workers: they still print tracebacks.)
    Outside the main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _quiet_shutdown_logs():
    """After a Ctrl-C the sweep says so in one line: the client's and the event loop's complaints about
    connections closing under them (distributed, tornado, asyncio loggers) are not shown."""
    import logging

    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


SHUTDOWN_TIMEOUT = 30.0   # s: the longest the client and the local cluster may take to close


def _shutdown(client, cluster):
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            thing.close(timeout=SHUTDOWN_TIMEOUT)
        except BaseException:  # noqa: BLE001 - shutting down after Ctrl-C must not raise again
            pass

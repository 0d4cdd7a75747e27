"""`cranebrake sweep CONFIG.toml`: run many co-simulated e-stops in parallel on Dask, one row each.

The config (TOML, read with tomllib):

    [scenario]            # fixed values for every scenario
    a_max = 0.9
    sim_end = 8.0
    [sweep]               # lists; their cartesian product is run
    length = [0.3, 0.5, 1.0]
    speed = [0.2, 0.4]
    family = ["steps", "poly"]

Keys are the quantities' names (docs/reference.md): length, speed, a_max, gravity, v_max, family, inputs,
estop_time, step, sim_end, nonlinear, robust, rear_limit; the field names of `cranebrake_fmi.scenario.Scenario`
accel, vmax and shaper are deprecated aliases of a_max, v_max and family, still accepted (one table with
both spellings of a quantity is a ValueError naming both); anything else is a ValueError naming it and
the known names close to it (under the quantities' names). The columns keep the field names (accel,
vmax, shaper: a contract). ``stop_time`` for the end of the simulation is a deprecated alias of
``sim_end`` (one release; a warning on stderr): ``stop_time`` means the time from the e-stop to rest,
as in every output.

Execution: a Dask ``LocalCluster(n_workers=N, threads_per_worker=1, processes=True)`` or an existing
scheduler (``--scheduler tcp://HOST:PORT``; its workers need this package installed and the FMUs at
the same absolute path, e.g. a shared file system); ``--workers 0`` runs in this process. Every worker
process keeps one `CosimSession` per build directory in a module global (`_SESSIONS`), so the FMUs
are loaded once per worker and reused for every scenario it runs. Scenarios are submitted in a
bounded window (a few per worker) and collected as they complete, with a tqdm bar on stderr.
Ctrl-C cancels what is still queued and writes the rows that finished. A script that calls
`run_sweep` needs the ``if __name__ == "__main__":`` guard (the workers are spawned processes).
Exit status: 0 all rows ok, 1 some error rows, 2 invalid config/arguments, 3 the sweep could not
run (FMUs missing and not buildable, scheduler unreachable), 130 interrupted.

Rows: the scenario's values under their TOML key names (all Scenario fields, defaults filled in;
the end of the simulation is the column ``sim_end``, ``stop_time`` is the metric of ``cosim --json``),
every metric of ``cosim --json`` under its JSON name, then
``wall_time_s`` (time of this scenario on its worker), ``status`` and ``error`` (the message, empty
unless status is "error"). ``status``: "ok" (the requested family ran), "fallback" (it was infeasible
and another shaping family ran), "no-shaped-stop" (no shaping family met the limits: full deceleration,
swing left; with --library-only: the requested family is infeasible) or "error".

The config is validated whole before anything runs (no FMU build, no cluster): every key, every fixed
value and every value of every list gets the check a `Scenario` gives that field, and every combination
the checks between fields (sim_end > estop_time, the number of steps). A bad one is exit 2 naming the key
as written and the value; no table or plot is written. A scenario that fails when it runs — a failed
co-simulation, a default horizon of too many steps, a worker that died — is an error row; the sweep goes
on. The summary counts each status; the exit status counts only errors.

``--library-only`` plans each scenario with `cranebrake.plan_stop` (cycle_time = step, cruise
state at the e-stop) instead of co-simulating: same columns, metrics from the plan, engine "library".

This module imports only the standard library at import time (the CLI loads it for every command);
dask, tqdm, pyarrow, matplotlib and the FMI master are imported when a sweep runs.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import os
import signal
import sys
import threading
import time
from pathlib import Path

from cranebrake.output import emit_json, json_safe

from .metrics import METRIC_KEYS, metric_dict

# ------------------------------------------------------------------------------------------ columns
FLAG_KEYS = ("plan_feasible", "excursion_above_limit", "excursion_within_steps", "excursion_between_steps_unchecked",
             "reverses_faster_than_travel", "fallback")
#: Scenario fields whose name is also a metric's get a column name of their own.
RENAMED_FIELDS: dict = {}
#: Deprecated TOML keys (one release) and the field each one means.
DEPRECATED_KEYS = {"stop_time": "sim_end"}
#: Deprecated columns (one release): the old name, written next to the field it copies.
DEPRECATED_COLUMNS = {"sim_end": "sim_stop_time"}
TAIL_COLUMNS = ("wall_time_s", "status", "error")
OK, FALLBACK, NO_SHAPED_STOP, ERROR = "ok", "fallback", "no-shaped-stop", "error"
STATUSES = (OK, FALLBACK, NO_SHAPED_STOP, ERROR)
DEFAULT_BUILD_DIR = "build"


def _scenario_class():
    from .scenario import Scenario
    return Scenario


def scenario_fields() -> dict:
    """{field name: default} of Scenario, in declaration order."""
    out = {}
    for f in dataclasses.fields(_scenario_class()):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:  # pragma: no cover - none today
            out[f.name] = f.default_factory()
        else:  # pragma: no cover
            out[f.name] = None
    return out


def column_name(field: str) -> str:
    return RENAMED_FIELDS.get(field, field)


def columns(fields=None) -> list[str]:
    fields = list(scenario_fields()) if fields is None else list(fields)
    names = []
    for f in fields:
        names.append(column_name(f))
        if f in DEPRECATED_COLUMNS:
            names.append(DEPRECATED_COLUMNS[f])
    return names + list(METRIC_KEYS) + list(TAIL_COLUMNS)


# ------------------------------------------------------------------------------------------- config
def load_config(path) -> tuple[dict, dict]:
    """Read a sweep TOML file: ({fixed key: value}, {swept key: [values]}). ValueError on bad content."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ValueError(f"cannot read sweep config {path}: {exc.strerror or exc}") from None
    return parse_config(doc, str(path))


def parse_config(doc: dict, where: str = "sweep config") -> tuple[dict, dict]:
    """({fixed field: value}, {swept field: [values]}), keys under their Scenario fields, of a config
    validated whole: every key known, every fixed value and every value of every list checked as a
    Scenario checks that field, and every combination a valid Scenario. ValueError naming the key (as
    written) and the value."""
    unknown_tables = sorted(set(doc) - {"scenario", "sweep"})
    if unknown_tables:
        raise ValueError(f"{where}: unknown table(s) {', '.join(map(repr, unknown_tables))} "
                         "(only [scenario] and [sweep])")
    fixed, axes = doc.get("scenario", {}), doc.get("sweep", {})
    for name, table in (("scenario", fixed), ("sweep", axes)):
        if not isinstance(table, dict):
            raise ValueError(f"{where}: [{name}] must be a table")
    spelled = {_field(k): k for table in (fixed, axes) for k in table}   # field -> the key as written
    fixed, axes = _renamed(fixed, "scenario", where), _renamed(axes, "sweep", where)
    known = scenario_fields()
    unknown = [k for k in [*fixed, *axes] if k not in known]
    if unknown:
        from .scenario import primary_key

        raise ValueError(f"{where}: unknown key(s) {', '.join(repr(k) + _hint(k) for k in sorted(unknown))}; "
                         f"known: {', '.join(map(primary_key, known))}")
    both = sorted(set(fixed) & set(axes))
    if both:
        raise ValueError(f"{where}: key(s) {', '.join(map(repr, both))} in both [scenario] and [sweep]")
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: [sweep] {spelled[key]} must be a non-empty list, got {values!r}")
        for v in values:
            if isinstance(v, (list, dict)):
                raise ValueError(f"{where}: [sweep] {spelled[key]} holds a non-scalar value {v!r}")
    for key, v in fixed.items():
        if isinstance(v, (list, dict)):
            raise ValueError(f"{where}: [scenario] {spelled[key]} must be a scalar (lists go in [sweep]), "
                             f"got {v!r}")
        check_value(f"{where}: [scenario]", spelled[key], key, v)
    for key, values in axes.items():
        for v in values:
            check_value(f"{where}: [sweep]", spelled[key], key, v)
    _check_combinations(fixed, axes, spelled, where)
    return dict(fixed), dict(axes)


def _field(key: str) -> str:
    """The Scenario field a TOML key sets (an unknown key: itself)."""
    from .scenario import TOML_KEYS

    key = DEPRECATED_KEYS.get(key, key)
    return TOML_KEYS.get(key, key)


def _hint(key: str) -> str:
    """' (did you mean a_max?)' for a key close to a known spelling (deprecated ones included), under
    the quantity's name; '' when none is close."""
    import difflib

    from .scenario import TOML_KEYS, primary_key

    close = difflib.get_close_matches(key, [*TOML_KEYS, *DEPRECATED_KEYS], n=3, cutoff=0.6)
    names = list(dict.fromkeys(primary_key(_field(c)) for c in close))
    return f" (did you mean {' or '.join(names)}?)" if names else ""


def check_value(where: str, key: str, field: str, value) -> None:
    """ValueError naming `where` (the table), the key as written and the value unless a TOML value is of
    the field's type and passes the Scenario's check of that field (range, family, ...)."""
    from .scenario import check_field

    default = scenario_fields()[field]
    check_type(f"{where} {key}", key, value, default)
    check_field(field, _coerce(field, value, default), f"{where} {key}")


def _check_combinations(fixed: dict, axes: dict, spelled: dict, where: str) -> None:
    """ValueError naming the swept keys and values of the first combination that is not a valid
    Scenario (the checks between fields, e.g. sim_end > estop_time)."""
    scenario = _scenario_class()
    for values in expand(fixed, axes):
        try:
            scenario(**values)
        except ValueError as exc:
            swept = ", ".join(f"{spelled[k]} = {values[k]!r}" for k in axes)
            raise ValueError(f"{where}: " + (f"the scenario with {swept}: " if swept else "[scenario]: ")
                             + str(exc)) from None


def _renamed(table: dict, name: str, where: str) -> dict:
    """The table with every key under its Scenario field (a_max -> accel, v_max -> vmax, family -> shaper;
    two spellings of one quantity: ValueError) and deprecated keys under their new names (a warning on
    stderr for each)."""
    from .scenario import scenario_keys

    out = scenario_keys(table, f"{where}: [{name}]")
    for old, new in DEPRECATED_KEYS.items():
        if old in out:
            if new in out:
                raise ValueError(f"{where}: [{name}] has both {new} and its deprecated alias {old}")
            print(f"cranebrake sweep: {where}: [{name}] {old} is deprecated, use {new} ({old} means the time "
                  "from the e-stop to rest)", file=sys.stderr)
            out[new] = out.pop(old)
    return out


def check_type(where: str, key: str, value, default) -> None:
    """ValueError (exit 2) naming the key and the value when a TOML value has the wrong type for the field
    (a number for the float fields, an integer for inputs, a string for shaper, a boolean for nonlinear)."""
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "a boolean"
    elif isinstance(default, int):
        ok, kind = isinstance(value, int) and not isinstance(value, bool), "an integer"
    elif isinstance(default, str):
        ok, kind = isinstance(value, str), "a string"
    else:  # float fields (and sim_end, default None)
        ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
    if not ok:
        raise ValueError(f"{where} = {value!r} has the wrong type: {key} must be {kind}")


def _coerce(key: str, value, default):
    """TOML integers for float fields become floats (so a column has one type); nothing else changes."""
    float_field = isinstance(default, float) or (default is None and key in ("sim_end", "rear_limit"))
    if float_field and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def expand(fixed: dict, axes: dict) -> list[dict]:
    """The cartesian product of the [sweep] lists over the [scenario] values: one dict per scenario,
    holding only the keys the config gave (the Scenario defaults fill the rest). First key slowest."""
    known = scenario_fields()
    base = {k: _coerce(k, v, known[k]) for k, v in fixed.items()}
    keys = list(axes)
    out = []
    for combo in itertools.product(*(axes[k] for k in keys)):
        values = dict(base)
        values.update({k: _coerce(k, v, known[k]) for k, v in zip(keys, combo)})
        out.append(values)
    return out


# ------------------------------------------------------------------------------------- one scenario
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


def _row(values: dict, metrics: dict | None, wall: float, status: str, error: str) -> dict:
    fields = scenario_fields()
    row = {}
    for name, default in fields.items():
        row[column_name(name)] = values.get(name, default)
        if name in DEPRECATED_COLUMNS:
            row[DEPRECATED_COLUMNS[name]] = row[column_name(name)]
    metrics = metrics or {}
    for key in METRIC_KEYS:
        row[key] = json_safe(metrics.get(key))
    for key, value in metrics.items():  # metrics added to cosim --json later still get a column
        if key not in row:
            row[key] = json_safe(value)
    row.update(wall_time_s=wall, status=status, error=error)
    return row


def _message(exc: BaseException) -> str:
    text = str(exc).strip().replace("\n", " ")
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def library_metrics(scenario) -> dict:
    """The metrics of a scenario from the planner library alone (no FMU, no plant)."""
    from cranebrake import EStopState, Rig, plan_stop
    rig = Rig(scenario.length, scenario.accel, scenario.gravity, scenario.vmax or None, scenario.rear_limit)
    plan = plan_stop(rig, EStopState(scenario.speed), scenario.shaper, scenario.inputs,
                     cycle_time=scenario.step)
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
        final_trolley_velocity=value(lambda: plan.final_velocity),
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
        scenario = _scenario_class()(**values)
    except (TypeError, ValueError) as exc:
        return _row(values, None, time.perf_counter() - t0, ERROR, _message(exc))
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
        return _row(full, None, time.perf_counter() - t0, ERROR, _message(exc))
    return _row(full, metrics, time.perf_counter() - t0, row_status(metrics), "")


def _warm(build_dir: str, engine: str) -> str:
    """Load the FMUs in this worker now (used once per worker before timing, and to fail early)."""
    _session(build_dir, engine)
    return f"{os.getpid()}"


# ------------------------------------------------------------------------------------------ the sweep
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


def _serial(scenarios, build_dir, library_only, engine, bar, rows):
    for i, values in enumerate(scenarios):
        rows[i] = run_scenario(values, build_dir, library_only, engine)
        bar.update()


def _distributed(client, scenarios, build_dir, library_only, engine, bar, rows, window):
    """Keep at most `window` scenarios in flight; collect them as they complete."""
    from distributed import as_completed

    pending = iter(enumerate(scenarios))
    inflight = {}  # future key -> (scenario index, future)
    tag = f"{os.getpid()}-{time.monotonic_ns()}"

    def submit_next():
        try:
            i, values = next(pending)
        except StopIteration:
            return None
        fut = client.submit(run_scenario, values, build_dir, library_only, engine, pure=False,
                            key=f"cranebrake-scenario-{i}-{tag}")
        inflight[fut.key] = (i, fut)
        return fut

    ac = as_completed([f for f in (submit_next() for _ in range(window)) if f is not None])
    try:
        for fut in ac:
            i, _ = inflight.pop(fut.key)
            try:
                rows[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the scenario crashed its worker
                rows[i] = _row(scenarios[i], None, float("nan"), ERROR, _message(exc))
            fut.release()
            bar.update()
            nxt = submit_next()
            if nxt is not None:
                ac.add(nxt)
    finally:
        if inflight:  # interrupted: drop what is still queued or running
            try:
                client.cancel([f for _, f in inflight.values()])
            except BaseException:  # noqa: BLE001
                pass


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
            _distributed(client, scenarios, build_dir, library_only, engine, bar, rows,
                         window or max(2, 2 * n_workers))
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


def _connect(workers, scheduler):
    import logging
    import warnings

    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None  # connect timeout: dask config distributed.comm.timeouts.connect
    n = workers or os.cpu_count() or 1
    with warnings.catch_warnings():
        # with the dashboard off the scheduler still serves /health on 8787, or a free port when that
        # one is taken (another cluster), saying so in a UserWarning: not the sweep's business
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        with _sigint_ignored():  # the worker processes inherit it: Ctrl-C reaches only this process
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


def _shutdown(client, cluster):
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            thing.close()
        except BaseException:  # noqa: BLE001 - shutting down after Ctrl-C must not raise again
            pass


# -------------------------------------------------------------------------------------------- output
def _arrow_table(rows: list[dict]):
    import pyarrow as pa

    names = columns()
    for r in rows:
        for k in r:
            if k not in names:
                names.append(k)
    fields = scenario_fields()
    types = {}
    for name, default in fields.items():
        if isinstance(default, bool):
            types[column_name(name)] = pa.bool_()
        elif isinstance(default, int):
            types[column_name(name)] = pa.int64()
        elif isinstance(default, float) or default is None:
            types[column_name(name)] = pa.float64()
            if name in DEPRECATED_COLUMNS:
                types[DEPRECATED_COLUMNS[name]] = pa.float64()
        elif isinstance(default, str):
            types[column_name(name)] = pa.string()
    types.update({k: pa.float64() for k in METRIC_KEYS})
    types.update(engine=pa.string(), shaper_active=pa.string(), wall_time_s=pa.float64(), status=pa.string(),
                 error=pa.string())
    types.update({k: pa.bool_() for k in FLAG_KEYS})
    arrays = []
    for name in names:
        col = [r.get(name) for r in rows]
        typ = types.get(name)
        try:
            arrays.append(pa.array(col, type=typ) if typ is not None else pa.array(col))
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError):
            # an error row can hold a value of the wrong type (e.g. shaper = 3): keep it as text
            arrays.append(pa.array([None if v is None else str(v) for v in col], type=pa.string()))
    return pa.Table.from_arrays(arrays, names=names)


def write_table(rows: list[dict], path) -> Path:
    """Write the rows as CSV or Parquet, chosen by the file's extension."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet", ".pq"):
        raise ValueError(f"--out {path}: the extension must be .csv or .parquet")
    table = _arrow_table(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".csv":
        import pyarrow.csv as pacsv
        pacsv.write_csv(table, path)
    else:
        import pyarrow.parquet as pq
        pq.write_table(table, path)
    return path


def read_table(path) -> list[dict]:
    """Rows of a table written by `write_table` (for tests and plots of an earlier sweep)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        import pyarrow.csv as pacsv
        # write_csv writes nulls unquoted and strings quoted: keep null as null and "" as ""
        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            strings_can_be_null=True, quoted_strings_can_be_null=False))
    else:
        import pyarrow.parquet as pq
        table = pq.read_table(path)
    return table.to_pylist()


# ---------------------------------------------------------------------------------------------- CLI
def add_sweep_command(sub) -> argparse.ArgumentParser:
    """Register `sweep` on the `cranebrake` subparsers object."""
    p = sub.add_parser(
        "sweep", help="run a TOML-defined sweep of co-simulated e-stops in parallel (Dask)",
        description="Cartesian product of the [sweep] lists over the [scenario] values, one co-simulation "
                    "(planner + plant FMUs, FMPy) per scenario on a Dask cluster; one table row per scenario. "
                    "Exit status: 0 every scenario ok, 1 some scenarios are error rows, 2 invalid config or "
                    "arguments, 3 the sweep could not run (FMUs missing and not buildable, no scheduler), "
                    "130 interrupted (the finished rows are still written).")
    p.add_argument("config", metavar="CONFIG.toml", help="sweep definition ([scenario] fixed values, [sweep] lists)")
    p.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes (default: CPU count; 0 = run in this process, no Dask)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="use an existing Dask scheduler instead of a local cluster")
    p.add_argument("--out", metavar="FILE.csv|FILE.parquet", default=None, help="write the table (by extension)")
    p.add_argument("--plot", metavar="DIR", default=None, help="write the sweep figures into DIR")
    p.add_argument("--library-only", action="store_true",
                   help="plan with the cranebrake library only (no FMU): same columns, much faster")
    p.add_argument("--build-dir", default=DEFAULT_BUILD_DIR, help="folder holding the FMUs (default build)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object (summary and rows) on stdout")
    p.set_defaults(run=cmd_sweep)
    return p


def scenario_warnings(scenarios: list[dict]) -> list[str]:
    """The plausibility warnings (cranebrake/plausibility.py) of the scenarios' values, each once, naming
    the TOML key."""
    from cranebrake.plausibility import plausibility_warnings
    from cranebrake.schema import QUANTITIES

    from .scenario import SCENARIO_KEYS

    out: dict[str, None] = {}
    for values in scenarios:
        named = {SCENARIO_KEYS[k]: (v or None) if k == "vmax" else v for k, v in values.items() if k in SCENARIO_KEYS}
        out.update(dict.fromkeys(plausibility_warnings(named, {n: QUANTITIES[n].toml for n in named})))
    return list(out)


def cmd_sweep(args) -> int:
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    if args.scheduler and args.workers:
        raise ValueError("--workers and --scheduler exclude each other")
    if args.out and Path(args.out).suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise ValueError(f"--out {args.out}: the extension must be .csv or .parquet")
    fixed, axes = load_config(args.config)
    scenarios = expand(fixed, axes)
    warnings = scenario_warnings(scenarios)
    from cranebrake.cli import print_warnings
    print_warnings("cranebrake sweep", warnings)
    try:
        if not args.library_only:
            from .engines import ensure_built
            ensure_built(args.build_dir)  # like `cosim`: build the FMUs when the folder lacks them
        result = run_sweep(scenarios, workers=args.workers, scheduler=args.scheduler, build_dir=args.build_dir,
                           library_only=args.library_only, progress=not args.no_progress)
    except (RuntimeError, FileNotFoundError, OSError) as exc:  # CosimError is a RuntimeError
        print(f"cranebrake sweep: {exc}", file=sys.stderr)
        return 3
    out = write_table(result.rows, args.out) if args.out else None
    plots = []
    if args.plot and result.rows:
        from .sweep_plots import plot_sweep
        plots = plot_sweep(result.rows, args.plot, swept=list(axes))
    if result.interrupted:
        print(f"cranebrake sweep: interrupted: {len(result.rows)} of {result.total} scenarios finished"
              + (f" and written to {out}" if out else ""), file=sys.stderr)
    counts = result.counts()
    summary = {"scenarios": result.total, "finished": len(result.rows), "ok": counts[OK],
               "fallback": counts[FALLBACK], "no_shaped_stop": counts[NO_SHAPED_STOP], "errors": result.errors,
               "status_counts": counts, "interrupted": result.interrupted, "workers": result.workers,
               "library_only": bool(args.library_only), "wall_time_s": result.wall_time_s,
               "out": str(out) if out else None, "plots": [str(p) for p in plots], "warnings": warnings}
    if args.json:
        summary["rows"] = result.rows
        emit_json(summary)
    else:
        print(_text(summary, result.rows, show_rows=out is None))
    if result.interrupted:
        return 130
    return 1 if result.errors else 0


def _text(summary: dict, rows: list[dict], show_rows: bool) -> str:
    lines = [f"{summary['finished']} of {summary['scenarios']} scenarios finished: {summary['ok']} ok, "
             f"{summary['fallback']} fallback, {summary['no_shaped_stop']} no-shaped-stop, "
             f"{summary['errors']} errors, {summary['wall_time_s']:.2f} s on {summary['workers'] or 'no'} "
             f"worker(s){' (library only)' if summary['library_only'] else ''}"]
    if summary["out"]:
        lines.append(f"table written to {summary['out']}")
    for p in summary["plots"]:
        lines.append(f"plot written to {p}")
    if show_rows:
        fmt = lambda v: "-" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))  # noqa: E731
        lines.append(f"{'length':>8s} {'speed':>7s} {'shaper':>6s} {'N':>3s} {'stop [s]':>9s} "
                     f"{'excursion [m]':>13s} {'X [m]':>9s} {'residual [rad]':>14s}  status")
        for r in rows:
            lines.append(f"{fmt(r.get('length')):>8s} {fmt(r.get('speed')):>7s} {fmt(r.get('shaper')):>6s} "
                         f"{fmt(r.get('inputs')):>3s} {fmt(r.get('stop_time')):>9s} "
                         f"{fmt(r.get('payload_max_excursion')):>13s} {fmt(r.get('safety_limit')):>9s} "
                         f"{fmt(r.get('residual_swing_amplitude')):>14s}  "
                         f"{r['status']}{(': ' + r['error']) if r['error'] else ''}")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Stand-alone entry point (`python -m cranebrake_fmi.sweep`), same as `cranebrake sweep`."""
    parser = argparse.ArgumentParser(prog="cranebrake")
    sub = parser.add_subparsers(dest="command", required=True)
    add_sweep_command(sub)
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.run(args)
    except ValueError as exc:
        print(f"cranebrake: invalid argument: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

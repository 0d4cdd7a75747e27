"""A sweep's rows and what is made of them: the columns, the CSV / Parquet table, the text summary.

Rows: the scenario's values under their TOML keys (every key of `scenario.SWEEP_KEYS`, defaults filled
in; v_max 0 = no limit, as in TOML), every metric of ``cosim --json`` under its JSON name, then
``wall_time_s`` (time of this scenario on its worker), ``status`` and ``error`` (the message, empty
unless status is "error"). ``status``: "ok" (the requested family ran), "fallback" (it was infeasible
and another shaping family ran), "no-shaped-stop" (no shaping family met the limits: full deceleration,
swing left; with --library-only: the requested family is infeasible) or "error".
"""
from __future__ import annotations

from pathlib import Path

from cranebrake.output import json_safe
from cranebrake.schema import QUANTITIES

from .metrics import METRIC_KEYS

FLAG_KEYS = ("plan_feasible", "excursion_above_limit", "excursion_within_steps", "excursion_between_steps_unchecked",
             "reverses_faster_than_travel", "fallback")
TAIL_COLUMNS = ("wall_time_s", "status", "error")
OK, FALLBACK, NO_SHAPED_STOP, ERROR = "ok", "fallback", "no-shaped-stop", "error"
STATUSES = (OK, FALLBACK, NO_SHAPED_STOP, ERROR)


def scenario_defaults() -> dict:
    """{sweep key: the Scenario's default}, in column order (v_max: 0 = no limit)."""
    import dataclasses

    from .scenario import SWEEP_KEYS, Scenario

    defaults = {f.name: f.default for f in dataclasses.fields(Scenario)}
    return {key: column_value(key, defaults[key]) for key in SWEEP_KEYS}


def column_value(key: str, value):
    """A scenario value as its column holds it: v_max None (no limit) is 0, as TOML writes it."""
    return 0.0 if key == "v_max" and value is None else value


def columns() -> list[str]:
    return [*scenario_defaults(), *METRIC_KEYS, *TAIL_COLUMNS]


def row(values: dict, metrics: dict | None, wall: float, status: str, error: str) -> dict:
    """One table row: the scenario's `values` (Scenario fields; defaults fill the rest), the metrics."""
    out = {key: column_value(key, values.get(key, default)) for key, default in scenario_defaults().items()}
    metrics = metrics or {}
    for key in METRIC_KEYS:
        out[key] = json_safe(metrics.get(key))
    for key, value in metrics.items():  # metrics added to cosim --json later still get a column
        if key not in out:
            out[key] = json_safe(value)
    out.update(wall_time_s=wall, status=status, error=error)
    return out


def _arrow_table(rows: list[dict]):
    import pyarrow as pa

    names = columns()
    for r in rows:
        for k in r:
            if k not in names:
                names.append(k)
    kinds = {"Boolean": pa.bool_(), "Int32": pa.int64(), "Float64": pa.float64(), "String": pa.string()}
    types = {key: kinds[QUANTITIES[key].type] for key in scenario_defaults()}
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
            # an error row can hold a value of the wrong type (e.g. family = 3): keep it as text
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



def summary_text(summary: dict, rows: list[dict], show_rows: bool) -> str:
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
        lines.append(f"{'length':>8s} {'speed':>7s} {'family':>12s} {'N':>3s} {'stop [s]':>9s} "
                     f"{'excursion [m]':>13s} {'X [m]':>9s} {'residual [rad]':>14s}  status")
        for r in rows:
            lines.append(f"{fmt(r.get('length')):>8s} {fmt(r.get('speed')):>7s} {fmt(r.get('family')):>12s} "
                         f"{fmt(r.get('inputs')):>3s} {fmt(r.get('stop_time')):>9s} "
                         f"{fmt(r.get('payload_max_excursion')):>13s} {fmt(r.get('safety_limit')):>9s} "
                         f"{fmt(r.get('residual_swing_amplitude')):>14s}  "
                         f"{r['status']}{(': ' + r['error']) if r['error'] else ''}")
    return "\n".join(lines)

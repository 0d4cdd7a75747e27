"""The figures read as they say (issue 23): each limit line where its label puts it, legends that name
every line and cover no data, a residual-swing colour scale only above the at-rest tolerance."""
import re
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from matplotlib.colors import LogNorm, Normalize, to_rgba  # noqa: E402

from cranebrake import EStopState, Rig, plan_stop  # noqa: E402
from cranebrake.braking import braking_stage  # noqa: E402
from cranebrake.cli import compare_plans  # noqa: E402
from cranebrake.plan import AT_REST_TOL  # noqa: E402
from cranebrake.plots import FASTEST_LABEL, compare_figure, plan_figure, pyplot  # noqa: E402
from cranebrake.verify import simulate  # noqa: E402

RIG, STATE = Rig(0.5, 0.9), EStopState(0.27)
AGREE = 1e-9   # m: drawn value vs the number it stands for


def _style(line):
    return line.get_color(), line.get_linestyle(), line.get_linewidth(), line.get_marker()


def assert_legends_clear(fig):
    """Every line is named in a legend (or drawn in the style of one that is), every bar's colour is in a
    legend, and no legend covers a data point or overlaps any axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None] + list(fig.legends)
    assert legends
    names = {t.get_text() for lg in legends for t in lg.get_texts()}
    legend_colours = {to_rgba(h.get_facecolor()) for lg in legends for h in lg.legend_handles
                      if hasattr(h, "get_hatch")}
    boxes = [lg.get_window_extent(renderer) for lg in legends]
    for a in fig.axes:
        lines = a.get_lines()
        named = [_style(line) for line in lines if line.get_label() in names]
        for line in lines:
            assert line.get_label() in names or _style(line) in named, (line.get_label(), a.get_ylabel())
        points = [line.get_transform().transform(line.get_xydata()) for line in lines]
        points = np.concatenate(points) if points else np.empty((0, 2))
        points = points[np.isfinite(points).all(axis=1)]
        for patch in a.patches:  # bars
            assert to_rgba(patch.get_facecolor()) in legend_colours, a.get_xlabel()
        for box in boxes:
            assert not box.overlaps(a.get_window_extent(renderer)), a.get_ylabel() or a.get_title()
            inside = (points[:, 0] >= box.x0) & (points[:, 0] <= box.x1) & (points[:, 1] >= box.y0) & \
                     (points[:, 1] <= box.y1)
            assert not inside.any()
            for patch in a.patches:
                assert not box.overlaps(patch.get_window_extent(renderer))


def line_labelled(fig, prefix):
    hits = [line for a in fig.axes for line in a.get_lines() if line.get_label().startswith(prefix)]
    assert hits, prefix
    return hits


def label_number(line):
    """The number after '=' in a line's label."""
    return float(re.search(r"= *(-?[0-9.]+)", line.get_label()).group(1))


@pytest.fixture
def closing():
    figures = []
    yield figures.append
    for fig in figures:
        pyplot().close(fig)


# ---------------------------------------------------------------------------------------------- plan
@pytest.mark.parametrize("speed", [0.27, -0.27])
def test_plan_figure_draws_x_where_its_label_says(speed, closing):
    plan = plan_stop(RIG, EStopState(speed), "steps", 4)
    fig = plan_figure(plan)
    closing(fig)
    (limit,) = line_labelled(fig, "safety limit X")
    X = plan.safety_limit
    assert np.all(np.abs(np.asarray(limit.get_ydata(), float) - X) <= AGREE)
    assert abs(label_number(limit) - X) <= 5e-5                           # printed to 0.1 mm
    # the drawn payload curve reaches the line and never crosses it, as the independent ODE says
    (payload,) = line_labelled(fig, "payload")
    tr = simulate(plan.segments, RIG.length, RIG.gravity, speed=abs(speed), t_end=plan.duration)
    drawn = np.max(payload.get_ydata())
    assert drawn <= X + AGREE and drawn == pytest.approx(tr.x_payload.max(), abs=1e-5)
    for t_d in line_labelled(fig, "end of braking stage t_d"):
        assert np.all(np.asarray(t_d.get_xdata(), float) == plan.stage.duration_applied)
    assert [a.get_ylabel().split("\n")[0] for a in fig.axes] == [
        "trolley acceleration", "trolley velocity", "swing angle", "position past the"]
    assert_legends_clear(fig)


def test_plan_figure_with_v_max_and_rear_limit(closing):
    rig = Rig(0.5, 0.9, v_max=0.3, rear_limit=0.2)
    plan = plan_stop(rig, STATE, "steps", 5)
    assert plan.feasible
    fig = plan_figure(plan)
    closing(fig)
    (rear,) = line_labelled(fig, "rear limit -R")
    assert np.all(np.asarray(rear.get_ydata(), float) == -0.2)
    assert_legends_clear(fig)


# ------------------------------------------------------------------------------------------- compare
def test_compare_figure(closing):
    plans = [p for p in compare_plans(RIG, STATE) if p.feasible]
    fig = compare_figure(plans)
    closing(fig)
    X = braking_stage(RIG, STATE).safety_limit
    (limit,) = line_labelled(fig, "safety limit X")
    assert np.all(np.abs(np.asarray(limit.get_xdata(), float) - X) <= AGREE)
    (fastest,) = line_labelled(fig, FASTEST_LABEL)
    best = next(p for p in plans if p.name == "time-optimal")
    assert np.all(np.asarray(fastest.get_xdata(), float) == best.duration)
    # stops that end sooner than the fastest within X go beyond X (their bars hatched), by the ODE
    stop_axes = fig.axes[0]
    for plan, bar in zip(plans, stop_axes.patches):
        hatched = bool(bar.get_hatch())
        tr = simulate(plan.segments, RIG.length, RIG.gravity, speed=STATE.speed, t_end=plan.duration + 2 * RIG.period)
        assert hatched is bool(tr.x_payload.max() > X + 1e-6), plan.name
        if plan.at_rest and plan.duration < best.duration - 1e-9:
            assert hatched, plan.name
    assert {"zv", "time-optimal-zv"} <= {p.name for p, b in zip(plans, stop_axes.patches) if b.get_hatch()}
    assert_legends_clear(fig)


def _compare_cli(*extra):
    proc = subprocess.run([sys.executable, "-m", "cranebrake.cli", "compare", "--length", "0.5", "--speed", "0.27",
                           "--a-max", "0.9", *extra], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_compare_prints_x_and_where_the_plot_went(tmp_path):
    png = tmp_path / "compare.png"
    out = _compare_cli("--plot", str(png))
    X = braking_stage(RIG, STATE).safety_limit
    assert f"safety limit X = {X:.6f} m" in out
    assert out.rstrip().splitlines()[-1] == f"plot written to {png}"
    assert png.stat().st_size > 10_000
    assert "plot written to" not in _compare_cli()


# --------------------------------------------------------------------------------------------- cosim
@pytest.fixture(scope="module")
def session(fmu_build):
    from cranebrake_fmi.cosim import CosimSession

    with CosimSession(fmu_build) as s:
        yield s


@pytest.mark.parametrize("speed", [0.27, -0.6])
def test_cosim_figure_draws_x_where_its_label_says(session, speed, closing):
    from cranebrake_fmi.cosim import Scenario

    r = session.run(Scenario(step=0.01, speed=speed))
    fig = r.figure()
    closing(fig)
    (limit,) = line_labelled(fig, "safety limit X")
    X = r.metrics()["safety_limit"]
    y = np.asarray(limit.get_ydata(), float)
    assert np.all(np.abs(y - X) <= AGREE) and abs(label_number(limit) - X) <= 5e-5
    # y is measured from the trolley at the plan start in the direction of travel: back in the plant's
    # axis the line is the run's absolute safety limit, and the drawn payload stays below it
    origin = r.x_trolley[r.plan_start_index]
    assert np.all(np.abs(origin + r.direction * y - r.safety_limit_position) <= AGREE)
    (payload,) = line_labelled(fig, "payload")
    assert np.allclose(origin + r.direction * np.asarray(payload.get_ydata()), r.x_payload, atol=AGREE)
    assert np.max(payload.get_ydata()) <= X + AGREE
    (estop, *_) = line_labelled(fig, "e-stop requested")
    assert np.all(np.asarray(estop.get_xdata(), float) == r.t[r.estop_index])
    (rest, *_) = line_labelled(fig, "at rest")
    assert np.all(np.asarray(rest.get_xdata(), float) == r.t[r.rest_index])
    assert_legends_clear(fig)


# --------------------------------------------------------------------------------------------- sweep
@pytest.fixture(scope="module")
def sweep_rows():
    from cranebrake_fmi import sweep

    scenarios = sweep.expand({"a_max": 0.9, "inputs": 4},
                             {"length": [0.3, 0.6, 0.9], "speed": [0.2, 0.4], "family": ["steps", "poly"]})
    rows = sweep.run_sweep(scenarios, workers=0, library_only=True, progress=False).rows
    assert all(r["status"] == "ok" for r in rows)
    return rows


def test_sweep_figures_legends_and_shared_axes(sweep_rows, closing):
    from cranebrake_fmi.sweep_plots import sweep_figures

    figs = sweep_figures(sweep_rows)
    for fig in figs.values():
        closing(fig)
    for name in ("vs_length.png", "vs_speed.png"):
        fig = figs[name]
        axes = np.array([a for a in fig.axes]).reshape(2, -1)
        for row in axes:
            assert all(row[0].get_shared_y_axes().joined(row[0], a) for a in row[1:])
        for a in axes[0]:   # X drawn over (not under) the excursion lines
            limits = [line for line in a.get_lines() if line.get_label() == "safety limit X"]
            others = [line for line in a.get_lines() if line.get_label() != "safety limit X"]
            assert limits and min(x.get_zorder() for x in limits) > max(x.get_zorder() for x in others)
        assert_legends_clear(fig)
    env = figs["safety_envelope.png"]
    (top,) = line_labelled(env, "max payload excursion")
    families = [line for line in env.axes[0].get_lines() if line.get_label() in ("steps-4", "poly-4")]
    assert len(families) == 2 and all(f.get_zorder() > top.get_zorder() for f in families)
    assert len({(f.get_marker(), f.get_markersize()) for f in families}) == 2
    assert_legends_clear(env)
    assert_legends_clear(figs["residual_swing_heatmap.png"])


def test_heatmap_colours_only_swing_above_the_at_rest_tolerance(sweep_rows, closing):
    from cranebrake_fmi.sweep_plots import REST_TOL, sweep_figures

    assert all(r["residual_swing_amplitude"] <= AT_REST_TOL for r in sweep_rows)   # the library's stops rest
    fig = sweep_figures(sweep_rows)["residual_swing_heatmap.png"]
    closing(fig)
    for a in fig.axes:
        assert len(a.images) <= 1   # only the "at rest" layer: no colour scale over round-off
    # one cell swinging (a row made up for the figure): only it is coloured, on a scale above the tolerance
    rows = [dict(r) for r in sweep_rows]
    moved = next(r for r in rows if r["family"] == "steps" and r["length"] == 0.6 and r["speed"] == 0.4)
    moved["residual_swing_amplitude"] = 2e-3
    fig = sweep_figures(rows)["residual_swing_heatmap.png"]
    closing(fig)
    panels = {a.get_title(): a for a in fig.axes if a.get_title()}
    rest, swing = (np.ma.filled(np.ma.masked_invalid(im.get_array()), np.nan) for im in panels["steps-4"].images)
    assert np.isnan(rest[1, 1]) and np.isfinite(rest).sum() == 5       # speed 0.4 (row 1) x L 0.6 (column 1)
    assert np.isfinite(swing).sum() == 1 and swing[1, 1] == pytest.approx(2.0)
    norm = panels["steps-4"].images[1].norm       # one value: linear from 0, colour proportional to it
    assert type(norm) is Normalize and (norm.vmin, norm.vmax) == (0.0, pytest.approx(2.0))
    assert len(panels["poly-4"].images) == 1
    assert_legends_clear(fig)
    # swing over more than two decades: a log scale from the smallest value above the tolerance
    next(r for r in rows if r["family"] == "poly" and r["length"] == 0.3)["residual_swing_amplitude"] = 5e-6
    fig = sweep_figures(rows)["residual_swing_heatmap.png"]
    closing(fig)
    (norm,) = {id(im.norm): im.norm for a in fig.axes for im in a.images[1:]}.values()
    assert isinstance(norm, LogNorm) and norm.vmin == pytest.approx(5e-3) and norm.vmax == pytest.approx(2.0)
    assert norm.vmin >= REST_TOL

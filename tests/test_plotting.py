"""Content checks of the figures and the animation (Agg backend, short runs of the compiled core)."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import dataclasses
from pathlib import Path
from typing import Any

import craneopt
import numpy as np
import pytest
from craneopt import plotting
from craneopt.animation import animate_crane, auto_stride, figure_of, save_animation
from craneopt.sweep import (
    SweepRow,
    horizon_steps_for,
    read_sweep_json,
    resolve_budget,
    rows_from_reference_runs,
    run_sweep,
    summarize_run,
    write_sweep_csv,
    write_sweep_json,
)

REF_RUNS = Path(__file__).parent / "data" / "rhc_runs.json"


@pytest.fixture(autouse=True)
def low_dpi(monkeypatch: pytest.MonkeyPatch) -> None:
    """Small raster files keep the tests fast; content checks do not depend on the dpi."""
    monkeypatch.setattr(plotting, "DEFAULT_DPI", 50)


def _dashed(lines):
    return [ln for ln in lines if ln.get_linestyle() in ("--", "dashed")]


def closed_loop(freq: float = 10.0, horizon_steps: int = 5, t_final: float = 2.0,
                robot_height: float = 1.0, **kw: Any) -> craneopt.SimulationResult:
    """A short closed loop of the compiled core along the superellipse (a few ms)."""
    return craneopt.simulate_rhc(craneopt.PlanarCrane(robot_height=robot_height),
                                 craneopt.Superellipse(robot_height=robot_height), freq=freq,
                                 horizon_steps=horizon_steps, t_final=t_final, tolerance=1e-6, **kw)


@pytest.fixture(scope="module")
def run10() -> craneopt.SimulationResult:
    return closed_loop(10.0, 5)


@pytest.fixture(scope="module")
def run30() -> craneopt.SimulationResult:
    return closed_loop(30.0, 30)


@pytest.fixture(scope="module")
def solution() -> craneopt.Solution:
    """One window's optimization: a steepest step, then Newton to |dcost| < 1e-6."""
    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt=0.1)
    X_ref, U_ref = craneopt.Superellipse().window(np.arange(21) * 0.1)
    Q = np.diag([20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0])
    R = np.diag([0.1, 0.1])
    return craneopt.optimize(vi, X_ref[0], X_ref, U_ref, Q, R, tolerance=1e-6)


@pytest.fixture(scope="module")
def sweep_rows() -> list[SweepRow]:
    return run_sweep(craneopt.PlanarCrane(), craneopt.Superellipse(), freqs=(10, 30),
                     horizons_s=(0.2, 0.5, 1.0), t_final=2.0)


def test_sweep_rows_shape(sweep_rows: list[SweepRow]) -> None:
    assert [(r.freq, r.horizon_steps) for r in sweep_rows] == [
        (10.0, 2), (10.0, 5), (10.0, 10), (30.0, 6), (30.0, 15), (30.0, 30)]
    r = sweep_rows[0]
    assert r.period_s == pytest.approx(0.1)
    assert r.horizon_s == pytest.approx(0.2)
    assert r.time_std_s >= 0 and r.time_max_s >= r.time_median_s
    assert r.n_converged == r.n_steps == 21
    assert r.feasible and r.feasible_max


def test_sweep_helpers() -> None:
    assert horizon_steps_for(0.2, 30) == 6
    assert horizon_steps_for(0.01, 10) == 1
    assert resolve_budget("realtime", 30) == pytest.approx(1 / 30)
    assert resolve_budget("none", 10) is None
    assert resolve_budget("0.05", 10) == 0.05
    with pytest.raises(ValueError, match="budget"):
        resolve_budget("fast", 10)
    with pytest.raises(ValueError, match="horizon_s"):
        horizon_steps_for(-1, 10)


def test_sweep_io_roundtrip(sweep_rows: list[SweepRow], tmp_path: Path) -> None:
    csv_p = write_sweep_csv(sweep_rows, tmp_path / "s.csv")
    lines = csv_p.read_text().strip().splitlines()
    assert len(lines) == 1 + len(sweep_rows) and lines[0].startswith("freq,horizon_steps")
    js = write_sweep_json(sweep_rows, tmp_path / "s.json", meta={"x": 1})
    back = read_sweep_json(js)
    assert [b.as_dict() for b in back] == [r.as_dict() for r in sweep_rows]


def test_fig2_content(sweep_rows: list[SweepRow], tmp_path: Path) -> None:
    out = tmp_path / "fig2.png"
    fig = plotting.plot_cost_and_time_vs_horizon(sweep_rows, path=out)
    assert out.stat().st_size > 2000
    ax_cost, ax_time = fig.axes
    assert ax_cost.get_yscale() == "log"
    assert "horizon" in ax_cost.get_xlabel() and "J_norm" in ax_cost.get_ylabel()
    assert "time" in ax_time.get_ylabel()
    assert len(ax_cost.get_lines()) == 2
    # per frequency: one mean line + one dashed period line
    dashed = _dashed(ax_time.get_lines())
    assert sorted(ln.get_ydata()[0] for ln in dashed) == pytest.approx([1000 / 30, 100.0])
    assert len(ax_time.get_lines()) == 4
    # std bands (fill_between) and feasible regions (axhspan), two of each
    assert len(ax_time.collections) == 2
    assert len(ax_time.patches) == 2
    labels = ax_time.get_legend_handles_labels()[1]
    assert any("feasible" in s for s in labels)
    # mean line at the rows' mean solve time, in ms
    r10 = [r for r in sweep_rows if r.freq == 10.0]
    np.testing.assert_allclose(ax_time.get_lines()[0].get_ydata(), [1e3 * r.time_mean_s for r in r10])
    fig2 = plotting.plot_cost_and_time_vs_horizon(sweep_rows, timing="ctrl_time")
    np.testing.assert_allclose(fig2.axes[1].get_lines()[0].get_ydata(),
                               [1e3 * r.ctrl_time_mean_s for r in r10])
    with pytest.raises(ValueError, match="timing"):
        plotting.plot_cost_and_time_vs_horizon(sweep_rows, timing="cpu")


def test_fig2_pdf_and_reference_overlay(sweep_rows: list[SweepRow], tmp_path: Path) -> None:
    ref_rows = rows_from_reference_runs(REF_RUNS)
    assert {r.freq for r in ref_rows} == {10.0, 30.0}
    assert len(ref_rows) == 17
    fig = plotting.plot_cost_and_time_vs_horizon(sweep_rows, reference_rows=ref_rows,
                                                 path=tmp_path / "f.pdf", time_unit="s")
    assert (tmp_path / "f.pdf").read_bytes()[:4] == b"%PDF"
    assert len(fig.axes[0].get_lines()) == 4


def test_fig2_from_reference_data(tmp_path: Path) -> None:
    rows = rows_from_reference_runs(REF_RUNS, tolerance=0.1)
    fig = plotting.plot_cost_and_time_vs_horizon(rows, path=tmp_path / "ref.png")
    assert len(fig.axes[1].get_lines()) == 4
    r10 = [r for r in rows if r.freq == 10 and r.horizon_steps == 19][0]
    assert r10.J_norm == pytest.approx(0.04429085546384108)


def test_fig2_rejects_empty() -> None:
    with pytest.raises(ValueError, match="sweep_rows"):
        plotting.plot_cost_and_time_vs_horizon([])


def test_tracking_content(tmp_path: Path) -> None:
    run = closed_loop(noise_std=0.01)
    assert np.max(np.abs(run.X_est - run.X)) > 1e-3  # the estimate is drawn separately
    fig = plotting.plot_tracking(run, path=tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 2000
    ax_x, ax_y = fig.axes
    assert "x" in ax_x.get_ylabel() and "y" in ax_y.get_ylabel() and "time" in ax_y.get_xlabel()
    # reference dashed, closed loop solid, estimate dotted
    assert len(ax_x.get_lines()) == 3
    assert len(_dashed(ax_x.get_lines())) == 1
    np.testing.assert_allclose(_dashed(ax_y.get_lines())[0].get_ydata(), run.X_ref[:, 1])


def test_tracking_without_estimate_and_many_runs(run10, run30) -> None:  # type: ignore[no-untyped-def]
    runs = [run10, run30]
    fig = plotting.plot_tracking(runs, show_robot=True)
    # 2 runs x (ref + loop) + robot line per run on the x panel; estimate == state: not drawn
    assert len(fig.axes[0].get_lines()) == 6
    assert len(fig.axes[1].get_lines()) == 4


def test_convergence_content(solution, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    sol = solution
    fig = plotting.plot_convergence(sol, tolerance=1e-6, path=tmp_path / "c.png")
    ax_c, ax_d = fig.axes
    assert ax_c.get_yscale() == "log" and ax_d.get_yscale() == "log"
    assert ax_c.get_xlabel() == "iteration"
    np.testing.assert_allclose(ax_d.get_lines()[0].get_ydata(),
                               [abs(r.dcost) for r in sol.history])
    assert len(_dashed(ax_d.get_lines())) == 1
    labels = ax_c.get_legend_handles_labels()[1]
    assert labels == ["steepest", "newton"]


def test_history_records_accepts_tuples_and_dicts() -> None:
    recs = plotting.history_records([(3.0, -1.0, "steepest", 0), {"cost": 2.0, "dcost": -0.1,
                                                                   "method": "newton"}])
    assert recs[0] == {"cost": 3.0, "dcost": -1.0, "method": "steepest", "armijo": 0}
    assert recs[1]["method"] == "newton" and recs[1]["armijo"] is None
    with pytest.raises(ValueError, match="empty"):
        plotting.plot_convergence([])


def test_path_content(run10, run30, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    runs = [run10, run30]
    fig = plotting.plot_path(runs, path=tmp_path / "p.svg")
    assert (tmp_path / "p.svg").stat().st_size > 1000
    ax_rob, ax = fig.axes
    labels = ax.get_legend_handles_labels()[1]
    assert labels[0] == "reference"
    assert sum(s.startswith("mass") for s in labels) == 2
    assert ax.get_lines()[0].get_linestyle() == ":"
    rob_labels = ax_rob.get_legend_handles_labels()[1]
    assert sum("robot xr" in s for s in rob_labels) == 2
    np.testing.assert_allclose(ax_rob.get_lines()[0].get_xdata(), runs[0].X[:, 2])
    assert "rail" in ax_rob.get_title()
    fig1 = plotting.plot_path(runs[0], show_robot=False)
    assert len(fig1.axes) == 1 and len(fig1.axes[0].get_lines()) == 3


def test_infer_robot_height() -> None:
    run = closed_loop(robot_height=1.7, t_final=1.0)
    assert plotting.infer_robot_height(run.X) == pytest.approx(1.7, abs=1e-8)


def test_animation_gif(run10, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    run = run10
    assert len(run.X) == 22
    anim = animate_crane(run, tmp_path / "a.gif", stride=2)
    p = anim.saved_path
    assert p == tmp_path / "a.gif"
    data = p.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a")
    from PIL import Image

    with Image.open(p) as im:
        assert im.n_frames == 12  # 0, 2, ..., 20 and the last state 21
    fig = figure_of(anim)
    (ax,) = fig.axes
    assert len(ax.patches) == 1  # trolley


def test_animation_mp4_fallback_and_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import craneopt.animation as anim_mod

    run = closed_loop(t_final=0.5)
    monkeypatch.setattr(anim_mod, "ffmpeg_available", lambda: False)
    anim = animate_crane(run)
    with pytest.warns(RuntimeWarning, match="ffmpeg"):
        p = save_animation(anim, tmp_path / "a.mp4")
    assert p.suffix == ".gif" and p.stat().st_size > 0
    with pytest.raises(ValueError, match="gif or .mp4"):
        save_animation(anim, tmp_path / "a.avi")
    with pytest.raises(ValueError, match="stride"):
        animate_crane(run, stride=0)
    assert auto_stride(301, 120) == 3 and auto_stride(50, 120) == 1


def test_summarize_run_counts_statuses() -> None:
    run = closed_loop(t_final=1.0)
    assert len(run.statuses) == 11
    run = dataclasses.replace(run, statuses=["CONVERGED", "TIME_LIMIT"] + ["Status.CONVERGED"] * 9)
    row = summarize_run(run, plant="vi")
    assert row.n_converged == 10 and row.n_steps == 11


# ------------------------------------------------------------------------------------------
# figure data against the runs they were drawn from


@pytest.fixture(scope="module")
def real_run() -> craneopt.SimulationResult:
    return closed_loop(10.0, 6, t_final=3.0)


def test_real_tracking_path_animation(real_run, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    fig = plotting.plot_tracking(real_run, path=tmp_path / "t.png")
    ax_x, ax_y = fig.axes
    solid = [ln for ln in ax_x.get_lines() if ln.get_linestyle() == "-"]
    np.testing.assert_array_equal(solid[0].get_ydata(), real_run.X[:, 0])
    np.testing.assert_array_equal(_dashed(ax_y.get_lines())[0].get_ydata(), real_run.X_ref[:, 1])
    assert len(ax_x.get_lines()) == 2  # ideal measurement: no separate estimate line
    fig = plotting.plot_path(real_run, path=tmp_path / "p.png")
    assert plotting.infer_robot_height(real_run.X) == pytest.approx(1.0, abs=1e-8)
    anim = animate_crane(real_run, tmp_path / "a.gif", stride=3)
    assert anim.saved_path.stat().st_size > 0


def test_real_convergence_history(solution, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    sol = solution
    recs = plotting.history_records(sol)
    assert len(recs) == len(sol.history) >= 2
    assert recs[0]["method"] == "steepest" and recs[1]["method"] == "newton"
    assert recs[-1]["armijo"] is None  # the final convergence check takes no step
    fig = plotting.plot_convergence(sol, tolerance=1e-6, path=tmp_path / "c.png")
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), [r["cost"] for r in recs])
    assert abs(recs[-1]["dcost"]) < 1e-6


def test_real_sweep_rows(tmp_path: Path) -> None:
    rows = run_sweep(craneopt.PlanarCrane(), craneopt.Superellipse(targets="paper"), freqs=(10,),
                     horizons_s=(0.2, 0.6), t_final=10.0, warm_start=False,
                     first_input="reference")  # the paper's protocol
    ref = {r.horizon_steps: r for r in rows_from_reference_runs(REF_RUNS) if r.freq == 10}
    for r in rows:  # the closed loop reproduces the trep reference runs (MODEL_SPEC §7)
        assert r.J_norm == pytest.approx(ref[r.horizon_steps].J_norm, rel=1e-6)
        assert r.n_converged == r.n_steps == 102
        assert r.ctrl_time_mean_s >= r.time_mean_s > 0
    fig = plotting.plot_cost_and_time_vs_horizon(rows, reference_rows=ref.values(),
                                                 path=tmp_path / "f.png")
    assert len(_dashed(fig.axes[1].get_lines())) == 1


def test_save_animation_generic_and_mp4(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A FuncAnimation not made by animate_crane goes through matplotlib's writers."""
    import craneopt.animation as anim_mod
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    ax = fig.add_subplot()
    (ln,) = ax.plot([], [])
    anim = FuncAnimation(fig, lambda k: [ln.set_data([0, k], [0, k]) or ln], frames=3)
    p = save_animation(anim, tmp_path / "g.gif", fps=5)
    assert p.read_bytes()[:3] == b"GIF"
    if anim_mod.ffmpeg_available():
        assert save_animation(anim, tmp_path / "g.mp4", fps=5).suffix == ".mp4"
    monkeypatch.setattr(anim_mod, "ffmpeg_available", lambda: False)
    with pytest.warns(RuntimeWarning):
        assert save_animation(anim, tmp_path / "h.mp4", fps=5).suffix == ".gif"


def test_path_is_not_cropped() -> None:
    """A tall path (a circle spanning y -0.6..-0.2 m) is drawn whole, with the robot panel on
    the same x range (it used to be drawn as -0.49..-0.31 m)."""
    from dataclasses import replace

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    base = closed_loop(10.0, 5, t_final=6.0)
    th = np.linspace(0.0, 2 * np.pi, base.X.shape[0])
    X = base.X.copy()
    X[:, 0], X[:, 1] = 0.2 * np.sin(th), -0.4 + 0.2 * np.cos(th)
    X[:, 2], X[:, 3] = X[:, 0], 1.0 - X[:, 1]
    run = replace(base, X=X, X_ref=X.copy())
    for show_robot in (True, False):
        fig = plotting.plot_path(run, show_robot=show_robot)
        FigureCanvasAgg(fig).draw()
        ax = fig.axes[-1]
        y0, y1 = ax.get_ylim()
        x0, x1 = ax.get_xlim()
        assert y0 <= -0.6 and y1 >= -0.2, (y0, y1)
        assert x0 <= -0.2 and x1 >= 0.2, (x0, x1)
        if show_robot:
            np.testing.assert_allclose(fig.axes[0].get_xlim(), ax.get_xlim())


def test_titles_and_sweep_csv_record_the_settings(tmp_path: Path) -> None:
    """Figures and the sweep CSV state the budget, the noise level and the estimator."""
    import csv

    import craneopt

    crane, ref = craneopt.PlanarCrane(), craneopt.Superellipse()
    run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=4, t_final=1.0,
                                noise_std=1e-3, estimator="ekf", budget_s=0.05)
    label = plotting.settings_label(run)
    assert label == ("vi plant, budget 50 ms, noise 1 mm, estimator EKF, warm start, "
                     "first input solve, consistent targets")
    assert label in plotting.plot_tracking(run).axes[0].get_title()
    assert label in plotting.plot_path(run).get_suptitle()
    rows = run_sweep(crane, ref, freqs=(10,), horizons_s=(0.2,), t_final=1.0, noise_std=1e-3,
                     estimator="ekf")
    assert rows[0].estimator == "ekf" and rows[0].warm_start is True
    assert rows[0].first_input == "solve" and rows[0].targets == "consistent"
    fig = plotting.plot_cost_and_time_vs_horizon(rows)
    assert "no budget, noise 1 mm, estimator EKF" in fig.get_suptitle()
    with open(write_sweep_csv(rows, tmp_path / "s.csv"), newline="") as fh:
        (line,) = list(csv.DictReader(fh))
    assert line["budget_s"] == "none" and line["noise_std"] == "0.001" and line["estimator"] == "ekf"

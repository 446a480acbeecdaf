"""The interactive loop without a display: streaming reference, replay determinism, handlers."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
from pathlib import Path
from types import SimpleNamespace

import craneopt
import numpy as np
import pytest
from craneopt import interactive as ia


def circle_points(n: int = 30, t_end: float = 1.5, h0: float = 1.0) -> list[tuple[float, float, float]]:
    ts = np.linspace(0.05, t_end, n)
    return [(float(t), 0.2 * np.sin(2 * t), h0 - 1.0 - 0.1 * (1 - np.cos(2 * t))) for t in ts]


def test_loop_shapes_and_delay() -> None:
    pts = circle_points()
    run = ia.run_points(pts, crane=craneopt.PlanarCrane(), freq=10.0, horizon_steps=5, settle_s=0.5,
                        start=(0.0, 0.0))
    n = int(np.ceil((1.5 + 0.5 + 0.5) * 10 - 1e-9))
    assert run.X.shape == (n + 1, 8) and run.U.shape == (n, 2) and run.X_ref.shape == (n + 1, 8)
    assert run.delay_s == pytest.approx(0.5)
    assert run.t[-1] == pytest.approx(n * 0.1)
    # the reference at t is the drawn path at t - w (linear interpolation of the points)
    P = np.array(pts)
    k = 15
    expect_x = np.interp(run.t[k] - 0.5, np.r_[0.0, P[:, 0]], np.r_[0.0, P[:, 1]])
    assert run.X_ref[k, 0] == pytest.approx(expect_x)
    assert run.X_ref[k, 2] == run.X_ref[k, 0]  # robot above the mass
    # the plant is the VI driven by the applied inputs; the controller converged every period
    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt=0.1)
    np.testing.assert_allclose(vi.rollout(run.X[0], run.U), run.X, rtol=0, atol=1e-12)
    assert run.statuses == ["CONVERGED"] * n
    err = np.hypot(run.X[:, 0] - run.X_ref[:, 0], run.X[:, 1] - run.X_ref[:, 1])
    assert run.rms_error_m == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-12)
    # measured 84 mm with the default consistent targets (53 mm with targets="paper"): the
    # mass lags a 0.2 m circle drawn in 1.5 s that starts and stops abruptly; on smooth paths
    # the consistent targets track better (tests/test_simulate.py)
    assert run.rms_error_m < 0.10
    assert len(run.statuses) == n and len(run.solve_times_s) == n
    assert run.X[0, 0] == 0.0 and run.X[0, 3] == pytest.approx(1.0)


def test_points_become_visible_only_at_their_time() -> None:
    loop = ia.StreamingLoop(craneopt.PlanarCrane(), freq=10.0, horizon_steps=2)
    loop.push(0.25, 0.3, -0.1)
    loop.advance()  # period 0 -> t1 = 0.1: nothing visible yet
    assert loop.points == []
    loop.advance()  # period 1 -> t2 = 0.2
    assert loop.points == [] and loop.time == pytest.approx(0.2)
    loop.advance()  # period 2 -> t3 = 0.3 >= 0.25
    assert [p.t for p in loop.points] == [0.25]
    with pytest.raises(ValueError, match="before the previous"):
        loop.push(0.1, 0.0, 0.0)


def test_replay_is_deterministic() -> None:
    pts = circle_points(20, 1.0)
    a = ia.run_points(pts, crane=craneopt.PlanarCrane(), freq=10.0, horizon_steps=4)
    b = ia.run_points(pts, crane=craneopt.PlanarCrane(), freq=10.0, horizon_steps=4)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.U, b.U)
    assert a.to_json_dict() == b.to_json_dict()


def test_record_roundtrip(tmp_path: Path) -> None:
    pts = circle_points(5)
    p = ia.save_record(tmp_path / "r.json", pts, freq=30.0, horizon_steps=3, delay=0.1,
                       robot_height=1.0, duration=2.0, start=[0.0, 0.0])
    doc = ia.load_record(p)
    assert doc["freq"] == 30.0 and doc["horizon_steps"] == 3
    assert [(q.t, q.x, q.y) for q in doc["points"]] == pts
    # the StreamingReference reader accepts the same file
    from craneopt.reference import StreamingReference

    ref = StreamingReference.load(p)
    assert len(ref) == 5 and ref.delay == 0.1
    # bare list and CSV forms
    (tmp_path / "l.json").write_text(json.dumps([list(q) for q in pts]))
    assert len(ia.load_record(tmp_path / "l.json")["points"]) == 5
    ref.save(tmp_path / "r.csv")
    assert len(ia.load_record(tmp_path / "r.csv")["points"]) == 5
    with pytest.raises(FileNotFoundError):
        ia.load_record(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{\"format\": \"other\", \"points\": []}")
    with pytest.raises(ValueError, match="format"):
        ia.load_record(tmp_path / "bad.json")
    (tmp_path / "bad2.json").write_text("[[0, 1]]")
    with pytest.raises(ValueError):
        ia.load_record(tmp_path / "bad2.json")


def test_display_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    ok, why = ia.display_available()
    assert not ok and "display" in why.lower()
    monkeypatch.setenv("DISPLAY", ":99")
    ok, why = ia.display_available()  # MPLBACKEND=Agg in the tests
    assert not ok and "not interactive" in why


def test_app_handlers_on_agg_figure() -> None:
    from matplotlib.figure import Figure

    clock = {"t": 0.0}
    loop = ia.StreamingLoop(craneopt.PlanarCrane(), freq=10.0, horizon_steps=3)
    fig = Figure()
    app = ia.InteractiveApp(loop, fig, clock=lambda: clock["t"], duration_s=0.5)
    ax = app.ax
    app.elapsed()  # start the session clock at 0
    for i in range(8):
        clock["t"] = 0.05 * (i + 1)
        app.on_motion(SimpleNamespace(inaxes=ax, xdata=0.05 * i, ydata=5.0))  # y clamped
        app.on_timer()
    app.on_motion(SimpleNamespace(inaxes=None, xdata=None, ydata=None))  # outside: ignored
    assert len(app.recorded) == 8
    assert all(p.y <= loop.robot_height - loop.min_string for p in app.recorded)
    assert loop.k == 4
    clock["t"] = 2.0
    n = app.on_timer(max_catch_up=3)
    assert n == 1 and app.done  # duration 0.5 s reached
    assert app.on_timer() == 0
    fig.canvas.draw()


def test_app_timer_and_close() -> None:
    from matplotlib.figure import Figure

    loop = ia.StreamingLoop(craneopt.PlanarCrane(), freq=20.0, horizon_steps=2)
    app = ia.InteractiveApp(loop, Figure())
    app.start()
    assert app.timer is not None and app.timer.interval == 50
    # the registered callback must not return 0 (matplotlib would drop it)
    (func, fargs, fkw), = app.timer.callbacks
    assert func(*fargs, **fkw) is None
    app.on_close(None)
    assert app.done
    app.on_motion(SimpleNamespace(inaxes=app.ax, xdata=0.1, ydata=-0.1))
    assert app.recorded == []


def test_replay_starts_at_the_first_point(tmp_path: Path) -> None:
    """A recording that does not begin at the default start (a CSV of a circle 10 cm to the
    side): the crane starts at rest below its first point, and the reference holds there
    until the path moves, so there is no jump in the first period."""
    import craneopt
    from craneopt.reference import StreamingReference

    ts = np.linspace(0.0, 2.0, 41)
    P = np.column_stack([ts, 0.1 + 0.05 * np.sin(np.pi * ts), -0.2 - 0.05 * (1 - np.cos(np.pi * ts))])
    StreamingReference.from_points(P).save(tmp_path / "c.csv")
    rec = ia.load_record(tmp_path / "c.csv")
    run = ia.run_points(rec["points"], crane=craneopt.PlanarCrane(), freq=10.0, horizon_steps=5)
    np.testing.assert_allclose(run.X[0, :4], [0.1, -0.2, 0.1, 1.2], atol=1e-15)
    np.testing.assert_allclose(run.X_ref[:6, :2], [[0.1, -0.2]] * 6, atol=1e-15)  # delay w = 0.5 s
    # the recorded rows carry the path's own (consistent) kinematic velocities
    np.testing.assert_allclose(run.X_ref[1:, 6:], np.diff(run.X_ref[:, 2:4], axis=0) / 0.1, atol=1e-12)
    assert np.ptp(run.X_ref[:, 6]) > 0.1
    err = np.hypot(*(run.X[:, :2] - run.X_ref[:, :2]).T)
    assert float(np.max(err[:5])) < 1e-3  # measured 0.2 mm: the path is followed from its start
    # the old start (the rail's default point) is 10 cm away and reached by a jump
    old = ia.run_points(rec["points"], crane=craneopt.PlanarCrane(), freq=10.0, horizon_steps=5,
                        start=(0.0, 0.0))
    assert float(np.hypot(*(old.X[1, :2] - old.X_ref[1, :2]))) > 0.09

"""Every ``craneopt`` subcommand at small sizes: exit status and the files it writes."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from craneopt import cli
from craneopt import interactive as ia


def _nonempty(p: Path) -> bool:
    return p.is_file() and p.stat().st_size > 0


def test_help_lists_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for name in ("demo", "sweep", "interactive"):
        assert name in out
    assert cli.main([]) == 2


def test_python_m_help() -> None:
    r = subprocess.run([sys.executable, "-m", "craneopt", "sweep", "--help"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "--horizons" in r.stdout and "--budget" in r.stdout


def test_demo_quick(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    rc = cli.main(["demo", "--quick", "--out", str(out), "--no-progress", "--t-final", "1.5",
                   "--sweep-t-final", "1.0", "--dpi", "50"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "J_norm" in text and "period" in text
    summary = json.loads((out / "demo_summary.json").read_text())
    for f in summary["files"]:
        assert _nonempty(Path(f)), f
    names = {Path(f).name for f in summary["files"]}
    assert {"tracking_10hz.png", "tracking_30hz.png", "path.png", "fig2_sweep.png",
            "sweep.csv", "sweep.json", "convergence.png", "crane.gif"} <= names
    assert [r["freq"] for r in summary["runs"]] == [10.0, 30.0]


def test_sweep_small(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    rc = cli.main(["sweep", "--freqs", "10", "--horizons", "0.2", "0.4", "--t-final", "1.0",
                   "--budget", "realtime", "--out", str(out), "-q", "--format", "pdf", "--dpi", "50",
                   "--compare-reference", str(Path(__file__).parent / "data" / "rhc_runs.json")])
    assert rc == 0
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [r["horizon_steps"] for r in rows] == [2, 4]
    assert rows[0]["budget_s"] == pytest.approx(0.1)
    assert len((out / "sweep.csv").read_text().strip().splitlines()) == 3
    assert (out / "fig2_sweep.pdf").read_bytes()[:4] == b"%PDF"


def test_sweep_of_other_systems(tmp_path: Path) -> None:
    """``--system spatial`` and ``--system FILE.py``; the file's reference pickles as its
    path, so process workers rebuild it and give the serial rows."""
    import pickle

    from craneopt.cli.demo import load_system_file
    from craneopt.cli.sweep import FileReference

    example = Path(__file__).parents[1] / "examples" / "frames" / "cart_double_pendulum.py"
    rows = {}
    for name, extra in (("spatial", ["--system", "spatial"]),
                        ("file", ["--system", str(example), "--plant", "continuous"]),
                        ("file2", ["--system", str(example), "--plant", "continuous",
                                   "--workers", "2"])):
        out = tmp_path / name
        assert cli.main(["sweep", "--freqs", "20", "--horizons", "0.25", "0.5", "--t-final",
                         "1.0", "--out", str(out), "-q", "--dpi", "50", *extra]) == 0
        data = json.loads((out / "sweep.json").read_text())
        rows[name] = data["rows"]
        assert data["meta"]["system"] == extra[1]
        assert [r["horizon_steps"] for r in rows[name]] == [5, 10]
    assert all(r["n_converged"] == r["n_steps"] for r in rows["spatial"] + rows["file"])
    assert [r["J_norm"] for r in rows["file2"]] == [r["J_norm"] for r in rows["file"]]
    ref = load_system_file(example)["reference"]
    back = pickle.loads(pickle.dumps(FileReference(example, ref)))
    t = np.linspace(0.0, 1.0, 6)
    for a, b in zip(back.window(t), ref.window(t), strict=True):
        np.testing.assert_array_equal(a, b)
    for bad, what in ((["--protocol", "paper"], "protocol"), (["--rail", "-1", "1"], "rail")):
        assert cli.main(["sweep", "--system", str(example), "--out", str(tmp_path / "x"),
                         "-q", *bad]) == 2, what


def test_sweep_bad_budget(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        cli.main(["sweep", "--budget", "soon"])
    assert e.value.code == 2
    assert "budget" in capsys.readouterr().err


def test_interactive_without_display_fails_clearly(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc = cli.main(["interactive", "--out", str(tmp_path)])
    assert rc != 0
    err = capsys.readouterr().err
    assert "cannot open a window" in err and "--replay" in err
    # the same with a display variable but a non-interactive backend (Agg)
    monkeypatch.setenv("DISPLAY", ":0")
    assert cli.main(["interactive", "--out", str(tmp_path)]) != 0
    assert "not interactive" in capsys.readouterr().err


def test_interactive_replay_reproduces_the_run(tmp_path: Path) -> None:
    ts = np.linspace(0.1, 1.2, 25)
    pts = [(float(t), 0.25 * np.sin(2.5 * t), -0.1 * (1 - np.cos(2.5 * t))) for t in ts]
    rec = ia.save_record(tmp_path / "mouse.json", pts, freq=10.0, horizon_steps=4,
                         robot_height=1.0, duration=2.0)
    outs = []
    for i in range(2):
        out = tmp_path / f"r{i}"
        extra = [] if i == 0 else ["--no-animation"]
        rc = cli.main(["interactive", "--replay", str(rec), "--out", str(out), "-q", "--dpi", "50",
                       "--record", str(out / "again.json")] + extra)
        assert rc == 0
        for name in ("replay_tracking.png", "replay_path.png", "replay_run.json",
                     "replay_timing.json", "again.json") + (("replay.gif",) if i == 0 else ()):
            assert _nonempty(out / name), name
        outs.append(out)
    a = (outs[0] / "replay_run.json").read_bytes()
    b = (outs[1] / "replay_run.json").read_bytes()
    assert a == b
    run = json.loads(a)
    assert len(run["t"]) == 21 and run["freq"] == 10.0 and run["horizon_steps"] == 4
    assert run["delay_s"] == pytest.approx(0.4)
    # re-recorded points replay to the same states
    rc = cli.main(["interactive", "--replay", str(outs[0] / "again.json"),
                   "--out", str(tmp_path / "r2"), "-q", "--no-animation", "--dpi", "50"])
    assert rc == 0
    assert json.loads((tmp_path / "r2" / "replay_run.json").read_text())["X"] == run["X"]


def test_interactive_replay_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli.main(["interactive", "--replay", str(tmp_path / "nope.json"), "--out", str(tmp_path)])
    assert rc == 2
    assert "not found" in capsys.readouterr().err


def test_progress_fallback_without_tqdm(monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    import importlib

    from craneopt import sweep

    real_import = importlib.import_module

    def no_tqdm(name: str, *a: object) -> object:
        if name == "tqdm":
            raise ImportError("no tqdm here")
        return real_import(name, *a)  # type: ignore[arg-type]

    monkeypatch.setattr(sweep.importlib, "import_module", no_tqdm)
    assert list(sweep.progress_iter([1, 2], desc="runs")) == [1, 2]
    err = capsys.readouterr().err
    assert "runs [1/2] 1" in err and "runs [2/2] 2" in err
    assert list(sweep.progress_iter([3], enabled=False)) == [3]


def test_demo_shows_both_protocols(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The demo prints and records both protocols and the true-plant RMS of each."""
    out = tmp_path / "demo"
    rc = cli.main(["demo", "--quick", "--out", str(out), "--no-progress", "--t-final", "1.0",
                   "--sweep-t-final", "1.0", "--sweep-horizons", "0.2", "--dpi", "40",
                   "--no-animation"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Default protocol" in text and "Paper's protocol" in text and "True continuous plant" in text
    summary = json.loads((out / "demo_summary.json").read_text())
    rms = summary["true_plant_rms_mm"]
    assert set(rms) == {"default", "paper"}
    for case in ("10Hz_N10", "30Hz_N30"):
        assert rms["default"][case] <= 23.0 < rms["paper"][case]
    names = {Path(f).name for f in summary["files"]}
    assert {"tracking_paper_10hz.png", "fig2_sweep_paper.png", "path_paper.png"} <= names


def test_demo_spatial_with_limits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    """``craneopt demo --system spatial --rail --rail-y --string --max-speed``: the limits
    are the spatial crane's [xr, yr, r] (the robot speed on each horizontal axis), every
    input stays inside them while they bind, and the summary records the periods at a limit."""
    from typing import Any

    import craneopt
    from craneopt.cli import demo as cli_demo
    from craneopt.studies import limit_record

    runs: list[Any] = []

    def recording(*a: Any, **kw: Any) -> Any:
        runs.append(craneopt.simulate_rhc(*a, **kw))
        return runs[-1]

    monkeypatch.setattr(cli_demo, "simulate_rhc", recording)
    out = tmp_path / "sp"
    rc = cli.main(["demo", "--system", "spatial", "--quick", "--freqs", "10", "--t-final", "2",
                   "--no-animation", "--dpi", "40", "-q", "--out", str(out),
                   "--rail", "-0.3", "0.3", "--rail-y", "-0.08", "0.08", "--string", "0.9",
                   "1.05", "--max-speed", "0.4", "0.2"])
    assert rc == 0 and len(runs) == 1
    run = runs[0]
    U, U_ref = np.asarray(run.U), np.asarray(run.U_ref)
    assert U.shape[1] == 3
    assert np.max(np.abs(U_ref[:, 1])) > 0.1  # the reference leaves the robot's box in y
    assert np.all(np.abs(U[:, 0]) <= 0.3) and np.all(np.abs(U[:, 1]) <= 0.08)
    assert np.all((U[:, 2] >= 0.9) & (U[:, 2] <= 1.05))
    q = np.vstack([run.X[0, 3:6], U])
    assert np.all(np.abs(np.diff(q, axis=0)) <= np.array([0.4, 0.4, 0.2]) * 0.1 * (1 + 1e-12))
    lim = run.limits
    np.testing.assert_array_equal(lim.u_lower, [-0.3, -0.08, 0.9])
    np.testing.assert_array_equal(lim.rate_max, [0.4, 0.4, 0.2])
    summary = json.loads((out / "demo_summary.json").read_text())
    rec = summary["limits"]["per_run"]["10Hz"]
    n_bound = limit_record(run, lim)[3]
    assert rec["limit_bound_periods"] == n_bound > 0 and rec["input_violation_max"] == 0.0
    assert summary["limits"]["rail_y"] == [-0.08, 0.08]
    # --rail-y is the spatial crane's; bad bounds name the options
    assert cli.main(["demo", "--quick", "--rail-y", "-1", "1", "-q", "--out", str(out)]) == 2
    assert "--rail-y" in capsys.readouterr().err
    assert cli.main(["demo", "--system", "spatial", "--quick", "--rail-y", "1", "-1", "-q",
                     "--out", str(out)]) == 2
    assert "--rail-y" in capsys.readouterr().err

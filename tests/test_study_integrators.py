"""The integrator study: a tiny run of ``craneopt study integrators --quick``, the open-loop
measures against known behaviour of each scheme (RK4's period error falls like dt⁴, explicit
Euler gains energy, the VI's energy error stays bounded), and bad input."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from craneopt import cli
from craneopt.studies.integrators import (
    exact_pendulum_period,
    open_loop_swing,
    study_integrators,
)


def test_exact_period_against_small_angle_and_numeric() -> None:
    pytest.importorskip("scipy")
    # Small swings: 2 pi sqrt(r/g) (1 + theta0²/16).
    t = exact_pendulum_period(0.01, 1.0, 9.81)
    assert t == pytest.approx(2 * math.pi * math.sqrt(1 / 9.81) * (1 + 1e-4 / 16), rel=1e-9)
    from scipy.integrate import solve_ivp

    def f(_t: float, y: np.ndarray) -> list[float]:
        return [y[1], -9.81 * math.sin(y[0])]

    def cross(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    cross.direction = 1  # type: ignore[attr-defined]
    sol = solve_ivp(f, (0, 10), [0.8, 0.0], events=cross, rtol=1e-12, atol=1e-12)
    tc = sol.t_events[0]
    assert tc[1] - tc[0] == pytest.approx(exact_pendulum_period(0.8, 1.0, 9.81), rel=1e-8)


def test_open_loop_measures_follow_each_scheme() -> None:
    pytest.importorskip("scipy")
    rows = {(r.freq_hz, r.label): r for f in (10.0, 20.0) for r in open_loop_swing(f, 30.0)}
    # RK4: fourth order, so its period error falls by about 2⁴ when dt halves.
    ratio = rows[(10.0, "rk4")].period_error_rel / rows[(20.0, "rk4")].period_error_rel
    assert 10 < ratio < 25
    # It dissipates (not symplectic), more at the larger step.
    assert rows[(10.0, "rk4")].energy_secular_rel < rows[(20.0, "rk4")].energy_secular_rel < 0
    # Forward Euler gains energy.
    assert rows[(10.0, "euler")].energy_secular_rel > 1.0
    # The VI: a second-order period error, an energy error that oscillates without a trend.
    vi10, vi20 = rows[(10.0, "vi")], rows[(20.0, "vi")]
    assert 3 < vi10.period_error_rel / vi20.period_error_rel < 5
    assert abs(vi10.energy_secular_rel) < 0.2 * vi10.energy_drift_rel


def test_tiny_study_and_cli(tmp_path: Path) -> None:
    pytest.importorskip("scipy")
    pytest.importorskip("matplotlib")
    s = study_integrators([5.0], variants=(("vi", "vi", 1), ("rk4", "rk4", 2)),
                          conditions=("ideal", "noise_ekf"), horizon_s=1.0, t_final=1.0,
                          open_loop_t_final=5.0)
    assert [(r.condition, r.label) for r in s.closed_loop] == [
        ("ideal", "vi"), ("ideal", "rk4"), ("noise_ekf", "vi"), ("noise_ekf", "rk4")]
    for r in s.closed_loop:
        assert r.horizon_steps == 5 and r.periods > 0 and r.error == ""
        assert r.converged_frac == 1.0 and math.isfinite(r.J_norm)
    out = tmp_path / "int"
    rc = cli.main(["study", "integrators", "--quick", "--rates", "5", "--out", str(out),
                   "--quiet"])
    assert rc == 0
    for name in ("integrators.csv", "integrators_open_loop.csv", "integrators_meta.json",
                 "integrators_closed_loop.png", "integrators_open_loop.png"):
        assert (out / name).stat().st_size > 0
    with (out / "integrators.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["label"] for r in rows} == {"vi", "rk4", "rk4x4", "euler", "eulerx4"}


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="conditions"):
        study_integrators([5.0], conditions=("windy",))
    with pytest.raises(ValueError, match="rates_hz"):
        study_integrators([-1.0])
    with pytest.raises(ValueError, match="horizon_s"):
        study_integrators([5.0], horizon_s=0.0)

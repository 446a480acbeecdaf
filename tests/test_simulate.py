"""Tests of the closed-loop simulation (MODEL_SPEC §7)."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import craneopt._core as _core
import numpy as np
import pytest
from craneopt.reference import ReferenceUnavailableError, StreamingReference, Superellipse
from craneopt.simulate import (
    DEFAULT_Q,
    DEFAULT_R,
    SimulationResult,
    closed_loop_cost,
    number_of_periods,
    run_closed_loop,
    simulate_rhc,
)
from pysim_vi_double import PyMidpointVI, seed_crane

DATA = Path(__file__).parent / "data"


@cache
def _rhc_runs() -> list[dict[str, Any]]:
    runs = json.loads((DATA / "rhc_runs.json").read_text())["runs"]
    return [r for r in runs if r["descent_tolerance"] == 1e-6 and not r["realtime_cutoff"]]


class OpenLoop:
    """A controller that returns the reference input: the loop must reproduce the open loop."""

    def __init__(self) -> None:
        self.calls: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.last_solution = None

    def step(self, x_est: np.ndarray, Xw: np.ndarray, Uw: np.ndarray, u_now: np.ndarray | None = None) -> np.ndarray:
        assert u_now is not None
        self.calls.append((x_est.copy(), Xw.copy(), Uw.copy(), np.array(u_now)))
        return np.asarray(Uw[0], dtype=np.float64)


def test_number_of_periods() -> None:
    assert number_of_periods(10.0, 10.0) == 102
    assert number_of_periods(30.0, 10.0) == 301


def test_bookkeeping_reproduces_open_loop() -> None:
    data = json.loads((DATA / "open_loop.json").read_text())
    run = next(r for r in data["runs"] if len(r["U"]) == 100)
    ctrl = OpenLoop()
    res = run_closed_loop(seed_crane(), Superellipse(), PyMidpointVI(seed_crane(), 0.1), ctrl, freq=10.0, horizon_steps=5)
    assert isinstance(res, SimulationResult)
    L = 102
    assert res.t.shape == (L + 1,) and res.X.shape == (L + 1, 8) and res.U.shape == (L, 2)
    assert res.X_ref.shape == (L + 1, 8) and res.U_ref.shape == (L, 2) and res.X_est.shape == (L + 1, 8)
    assert res.solve_times_s.shape == (L,) and res.iterations.shape == (L,) and len(res.statuses) == L
    np.testing.assert_array_equal(res.t, np.arange(L + 1) * 0.1)
    np.testing.assert_allclose(res.U, res.U_ref, rtol=0, atol=1e-12)  # open loop: u_i = q_ref(t_{i+1})
    np.testing.assert_allclose(res.X[:101], np.asarray(run["X"]), atol=1e-9)
    np.testing.assert_array_equal(res.X_est, res.X)
    # the controller is called at k = 1..L with the window at twin + (k+1) dt
    assert len(ctrl.calls) == L
    x1, Xw, Uw, u_now = ctrl.calls[0]
    np.testing.assert_array_equal(x1, res.X[1])
    assert Xw.shape == (6, 8) and Uw.shape == (5, 2)
    X_exp, U_exp = Superellipse().window(np.arange(6) * 0.1 + 2 * 0.1)
    np.testing.assert_array_equal(Xw, X_exp)
    np.testing.assert_array_equal(Uw, U_exp)
    np.testing.assert_array_equal(u_now, res.U[1])
    with pytest.raises(ValueError):
        res.X[0, 0] = 1.0  # read-only
    assert np.all(np.isfinite(res.overhead_s))


def test_closed_loop_cost_matches_reference_data() -> None:
    ref = Superellipse()
    for run in _rhc_runs():
        X = np.asarray(run["X"])
        U = np.asarray(run["U"])
        X_ref, U_ref = ref.window(np.arange(len(X)) * run["dt"])
        J, J_alt = closed_loop_cost(X, U, X_ref, U_ref, DEFAULT_Q, DEFAULT_R)
        assert J == pytest.approx(run["J_norm"], rel=1e-12)
        assert J_alt == pytest.approx(run["J_norm_alt"], rel=1e-12)


def test_noise_and_streaming_reference_plumbing() -> None:
    ref = Superellipse()
    pts = np.column_stack([np.arange(0, 12, 0.05), ref.mass_position(np.arange(0, 12, 0.05))])
    sref = StreamingReference.from_points(pts, hold=True)
    res = run_closed_loop(seed_crane(), sref, PyMidpointVI(seed_crane(), 0.1), OpenLoop(), noise_std=1e-3, seed=4)
    assert np.max(np.abs(res.Z - res.X[:, :4])) > 1e-4
    np.testing.assert_array_equal(res.X_est[:, :4], res.Z)
    np.testing.assert_array_equal(res.X_est[:, 4:], res.X[:, 4:])
    # open-loop path is unaffected by measurement noise
    np.testing.assert_allclose(res.X_ref, ref.window(res.t)[0], atol=1e-12 + 1e-3)


def test_validation() -> None:
    vi = PyMidpointVI(seed_crane(), 0.1)
    with pytest.raises(ValueError, match="plant"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), plant="exact")
    with pytest.raises(ValueError, match="freq"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), freq=0.0)
    with pytest.raises(ValueError, match="horizon_steps"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), horizon_steps=0)
    with pytest.raises(ValueError, match="noise_std"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), noise_std=-1.0)
    with pytest.raises(ValueError, match="estimator"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), estimator="ukf")
    with pytest.raises(ValueError, match="Q"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), Q=np.eye(3))
    with pytest.raises(ValueError, match="t_final"):
        run_closed_loop(seed_crane(), Superellipse(), vi, OpenLoop(), t_final=-1.0)
    with pytest.raises(ValueError, match="budget_s"):
        simulate_rhc(seed_crane(), Superellipse(), budget_s="fast")
    with pytest.raises(ValueError, match="budget_s"):
        simulate_rhc(seed_crane(), Superellipse(), budget_s=0.0)
    with pytest.raises(ValueError, match="tolerance"):
        simulate_rhc(seed_crane(), Superellipse(), tolerance=0.0)
    with pytest.raises(ValueError, match="max_iterations"):
        simulate_rhc(seed_crane(), Superellipse(), max_iterations=0)


# ------------------------------------------------------------------ with the compiled core


def _crane() -> Any:
    return _core.PlanarCrane(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)


_RUN_KEYS = [(r["freq"], r["nsteps"]) for r in _rhc_runs()]


@pytest.mark.parametrize("freq, nsteps", _RUN_KEYS, ids=[f"{f:g}Hz-N{n}" for f, n in _RUN_KEYS])
def test_reproduces_rhc_runs(freq: float, nsteps: int) -> None:
    """simulate_rhc(plant="vi", budget_s=None, tolerance=1e-6) reproduces every 10 and 30 Hz
    run of rhc_runs.json with descent_tolerance 1e-6 (measured: states to ~1e-14)."""
    run = next(r for r in _rhc_runs() if r["freq"] == freq and r["nsteps"] == nsteps)
    res = simulate_rhc(_crane(), Superellipse(), freq=run["freq"], horizon_steps=run["nsteps"], tolerance=1e-6)
    assert res.X.shape == (run["M"] + 1, 8)
    np.testing.assert_allclose(res.t, np.asarray(run["t"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.X, np.asarray(run["X"]), rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.U, np.asarray(run["U"]), rtol=0, atol=1e-7)
    assert res.J_norm == pytest.approx(run["J_norm"], rel=1e-6)
    assert all(s == "CONVERGED" for s in res.statuses)
    # the reference counts every direction computation, including the final check
    # (measured: equal at every step of every run)
    np.testing.assert_array_equal(res.directions, np.asarray(run["per_step"]["iterations"]))


def _run(kind: str, **kw: Any) -> SimulationResult:
    """simulate_rhc with the compiled controller ("core"), or the same loop with the Python
    optimizer double ("double", MODEL_SPEC §6 on the core VI)."""
    if kind == "core":
        return simulate_rhc(_crane(), Superellipse(), tolerance=1e-6, **kw)
    from pysim_opt_double import PyController

    freq = kw.pop("freq", 10.0)
    vi = _core.MidpointVI(_crane(), dt=1.0 / freq)
    ctrl = PyController(vi, _core.tv_lqr, np.array(DEFAULT_Q), np.array(DEFAULT_R), tolerance=1e-6)
    return run_closed_loop(_crane(), Superellipse(), vi, ctrl, freq=freq, **kw)


@pytest.mark.parametrize("kind", ["double", "core"])
def test_continuous_plant_tracks(kind: str) -> None:
    res = _run(kind, freq=10.0, horizon_steps=10, plant="continuous")
    assert res.plant == "continuous"
    # measured: 28.86 mm (the ideal VI plant gives 29.08 mm: the lag of the tracking itself)
    assert res.rms_error_m < 0.030, res.rms_error_m
    # the continuous plant keeps the string constraint exactly
    d = np.hypot(res.X[:, 0] - res.X[:, 2], 1.0 - res.X[:, 1])
    np.testing.assert_allclose(d, res.X[:, 3], atol=1e-12)
    assert all(s == "CONVERGED" for s in res.statuses)


@pytest.mark.parametrize("kind", ["double", "core"])
def test_noisy_closed_loop_with_ekf_tracks(kind: str) -> None:
    ideal = _run(kind, freq=10.0, horizon_steps=10)
    noisy = _run(kind, freq=10.0, horizon_steps=10, noise_std=2e-3, estimator="ekf", seed=1)
    assert noisy.estimator == "ekf" and noisy.noise_std == 2e-3
    # stated bound: with 2 mm measurement noise and the EKF, the RMS tracking error is within
    # 2 mm of the ideal-measurement run (measured: +0.03 mm)
    assert noisy.rms_error_m < ideal.rms_error_m + 0.002, (noisy.rms_error_m, ideal.rms_error_m)
    # the estimate the controller used is much better than the raw measurement
    est_err = np.sqrt(np.mean((noisy.X_est[10:, :2] - noisy.X[10:, :2]) ** 2))
    meas_err = np.sqrt(np.mean((noisy.Z[10:, :2] - noisy.X[10:, :2]) ** 2))
    assert est_err < 0.3 * meas_err, (est_err, meas_err)


def test_realtime_budget() -> None:
    res = simulate_rhc(_crane(), Superellipse(), freq=10.0, horizon_steps=10, tolerance=1e-6, budget_s="realtime")
    assert res.budget_s == pytest.approx(0.1)
    # the budget is honoured (percentile: robust to preemption on a loaded machine)
    assert float(np.percentile(res.solve_times_s, 95)) < 0.1 + 0.01
    assert set(res.statuses) <= {"CONVERGED", "TIME_LIMIT"}
    assert res.rms_error_m < 0.030


def test_warm_start_runs() -> None:
    res = simulate_rhc(_crane(), Superellipse(), freq=10.0, horizon_steps=10, tolerance=1e-6, warm_start=True)
    assert res.warm_start is True
    cold = simulate_rhc(_crane(), Superellipse(), freq=10.0, horizon_steps=10, tolerance=1e-6)
    # both converge every window to the same optimum, so the closed loops agree closely
    assert res.J_norm == pytest.approx(cold.J_norm, rel=1e-3)


def test_python_overhead_below_optimizer_time() -> None:
    res = simulate_rhc(_crane(), Superellipse(), freq=30.0, horizon_steps=30, tolerance=1e-6)
    assert float(np.median(res.overhead_s)) < float(np.median(res.solve_times_s))


def test_to_dict_is_json() -> None:
    res = run_closed_loop(seed_crane(), Superellipse(), PyMidpointVI(seed_crane(), 0.1), OpenLoop(), t_final=1.0)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["plant"] == "vi" and len(d["X"]) == res.L + 1 and len(d["statuses"]) == res.L
    assert "J_norm" in res.summary()


@pytest.mark.parametrize("freq, nsteps", [(10.0, 10), (10.0, 2), (30.0, 6)])
def test_loop_with_python_optimizer_double_reproduces_rhc_runs(freq: float, nsteps: int) -> None:
    """The closed-loop protocol (run_closed_loop) with an independent Python implementation of
    MODEL_SPEC §6 on the core's VI primitives reproduces rhc_runs.json: this checks the
    bookkeeping of the loop independently of the compiled optimizer."""
    from pysim_opt_double import PyController

    run = next(r for r in _rhc_runs() if r["freq"] == freq and r["nsteps"] == nsteps)
    crane = _core.PlanarCrane(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)
    vi = _core.MidpointVI(crane, dt=1.0 / freq)
    ctrl = PyController(vi, _core.tv_lqr, np.array(DEFAULT_Q), np.array(DEFAULT_R), tolerance=1e-6)
    res = run_closed_loop(crane, Superellipse(), vi, ctrl, freq=freq, horizon_steps=nsteps)
    np.testing.assert_allclose(res.X, np.asarray(run["X"]), rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.U, np.asarray(run["U"]), rtol=0, atol=1e-7)
    assert res.J_norm == pytest.approx(run["J_norm"], rel=1e-6)
    np.testing.assert_array_equal(res.directions, np.asarray(run["per_step"]["iterations"]))
    assert all(s == "CONVERGED" for s in res.statuses)


def test_streaming_reference_replay_closed_loop(tmp_path: Path) -> None:
    """A recorded (sampled) superellipse replayed through StreamingReference tracks like the
    parametric reference; with the paper's delay w = N dt it tracks the same path w late."""
    ref = Superellipse()
    ts = np.arange(0.0, 10.0 + 1e-9, 0.01)
    pts = np.column_stack([ts, ref.mass_position(ts)])
    path = tmp_path / "drawn.json"
    StreamingReference.from_points(pts).save(path)
    base = simulate_rhc(_crane(), ref, horizon_steps=10, tolerance=1e-6)
    replay = simulate_rhc(_crane(), StreamingReference.load(path), horizon_steps=10, tolerance=1e-6)
    assert replay.J_norm == pytest.approx(base.J_norm, rel=0.02)
    np.testing.assert_allclose(replay.X[:, :2], base.X[:, :2], atol=2e-3)
    delayed = StreamingReference.load(path, delay=10 * 0.1)
    res = simulate_rhc(_crane(), delayed, horizon_steps=10, tolerance=1e-6, t_final=11.0)
    # the delayed run holds the start for w = 1 s, then tracks the path shifted by w
    np.testing.assert_allclose(res.X_ref[:10, :2], 0.0, atol=1e-12)
    k = np.arange(10, 100)
    np.testing.assert_allclose(res.X_ref[k, :2], ref.mass_position(k * 0.1 - 1.0), atol=1e-3)
    assert res.rms_error_m < 0.030


def test_continuous_plant_with_noise_and_ekf_runs() -> None:
    res = simulate_rhc(
        _crane(), Superellipse(), horizon_steps=10, tolerance=1e-6, plant="continuous",
        noise_std=2e-3, estimator="ekf", seed=2, budget_s="realtime",
    )
    assert res.plant == "continuous" and res.estimator == "ekf" and res.budget_s == pytest.approx(0.1)
    assert res.rms_error_m < 0.035, res.rms_error_m


def test_live_stream_causal_feed() -> None:
    """Points drawn while the loop runs, causally: when callback k (time t_k) asks for its
    window, only t <= t_k has been drawn. With delay (N+1)·dt and hold=False every window is
    fully drawn, so no ReferenceUnavailableError is raised; with the paper's N·dt the last
    window point is one period ahead of the drawing."""
    N, dt = 10, 0.1
    path = Superellipse()
    stream = StreamingReference((N + 1) * dt, hold=False)
    drawn_to = [0.0]

    def draw_until(t_now: float) -> None:
        while drawn_to[0] <= t_now + 1e-12:
            stream.add_point(drawn_to[0], *path.mass_position(drawn_to[0]))
            drawn_to[0] = round(drawn_to[0] + 0.02, 10)

    class LiveWindows:
        def window(self, times: Any) -> tuple[np.ndarray, np.ndarray]:
            draw_until(float(np.asarray(times)[0]) - dt)  # callback k asks from t_{k+1}
            return stream.window(times)

        def configuration(self, t: Any) -> np.ndarray:  # pragma: no cover - protocol
            return stream.configuration(t)

    draw_until(0.0)
    vi = _core.MidpointVI(_crane(), dt=dt)
    ctrl = _core.RecedingHorizonController(vi, DEFAULT_Q, DEFAULT_R, horizon_steps=N, budget_s=None, tolerance=1e-6)
    res = run_closed_loop(_crane(), LiveWindows(), vi, ctrl, freq=1 / dt, horizon_steps=N, t_final=9.0)
    assert all(s == "CONVERGED" for s in res.statuses)
    kk = np.arange(12, 80)  # tracks the drawn path (N+1)·dt late
    np.testing.assert_allclose(res.X_ref[kk, :2], path.mass_position(kk * dt - (N + 1) * dt), atol=2e-3)
    assert res.rms_error_m < 0.030
    strict = StreamingReference(N * dt, hold=False)
    strict.add_points(stream.points()[stream.points()[:, 0] <= 1.0 + 1e-12])
    strict.window(np.arange(N + 1) * dt + 1.0)  # ends at path time 1.0: drawn
    with pytest.raises(ReferenceUnavailableError):
        strict.window(np.arange(N + 1) * dt + 1.0 + dt)  # callback at t_k = 1.0

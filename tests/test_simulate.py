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

# The paper's protocol (MODEL_SPEC §5 and §7), which the reference data was made with: zero
# momentum/velocity targets, reference inputs in the first two periods, cold starts.
PAPER = {"warm_start": False, "first_input": "reference"}


def paper_ref() -> Superellipse:
    return Superellipse(targets="paper")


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
    res = run_closed_loop(
        seed_crane(), paper_ref(), PyMidpointVI(seed_crane(), 0.1), ctrl, freq=10.0, horizon_steps=5,
        first_input="reference",
    )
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
    X_exp, U_exp = paper_ref().window(np.arange(6) * 0.1 + 2 * 0.1)
    np.testing.assert_array_equal(Xw, X_exp)
    np.testing.assert_array_equal(Uw, U_exp)
    np.testing.assert_array_equal(u_now, res.U[1])
    with pytest.raises(ValueError):
        res.X[0, 0] = 1.0  # read-only
    assert np.all(np.isfinite(res.overhead_s))


def test_closed_loop_cost_matches_reference_data() -> None:
    ref = paper_ref()
    for run in _rhc_runs():
        X = np.asarray(run["X"])
        U = np.asarray(run["U"])
        X_ref, U_ref = ref.window(np.arange(len(X)) * run["dt"])
        J, J_alt = closed_loop_cost(X, U, X_ref, U_ref, DEFAULT_Q, DEFAULT_R)
        assert J == pytest.approx(run["J_norm"], rel=1e-12)
        assert J_alt == pytest.approx(run["J_norm_alt"], rel=1e-12)


def test_noise_and_streaming_reference_plumbing() -> None:
    ref = paper_ref()
    pts = np.column_stack([np.arange(0, 12, 0.05), ref.mass_position(np.arange(0, 12, 0.05))])
    sref = StreamingReference.from_points(pts, hold=True, targets="paper")
    res = run_closed_loop(
        seed_crane(), sref, PyMidpointVI(seed_crane(), 0.1), OpenLoop(), noise_std=1e-3, seed=4,
        first_input="reference",
    )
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
    """The paper's protocol, simulate_rhc(Superellipse(targets="paper"), plant="vi",
    budget_s=None, tolerance=1e-6, warm_start=False, first_input="reference"), reproduces
    every 10 and 30 Hz run of rhc_runs.json with descent_tolerance 1e-6 (measured: states to ~1e-14)."""
    run = next(r for r in _rhc_runs() if r["freq"] == freq and r["nsteps"] == nsteps)
    res = simulate_rhc(
        _crane(), paper_ref(), freq=run["freq"], horizon_steps=run["nsteps"], tolerance=1e-6,
        resolve_stages=True, **PAPER
    )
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
    """The paper's protocol with the compiled controller ("core"), or the same loop with the
    Python optimizer double ("double", MODEL_SPEC §6 on the core VI)."""
    if kind == "core":
        return simulate_rhc(_crane(), paper_ref(), tolerance=1e-6, **PAPER, **kw)
    from pysim_opt_double import PyController

    freq = kw.pop("freq", 10.0)
    vi = _core.MidpointVI(_crane(), dt=1.0 / freq)
    ctrl = PyController(vi, _core.tv_lqr, np.array(DEFAULT_Q), np.array(DEFAULT_R), tolerance=1e-6)
    return run_closed_loop(_crane(), paper_ref(), vi, ctrl, freq=freq, first_input="reference", **kw)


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
    res = simulate_rhc(
        _crane(), paper_ref(), freq=10.0, horizon_steps=10, tolerance=1e-6, budget_s="realtime", **PAPER
    )
    assert res.budget_s == pytest.approx(0.1)
    # the budget is honoured (percentile: robust to preemption on a loaded machine)
    assert float(np.percentile(res.solve_times_s, 95)) < 0.1 + 0.01
    assert set(res.statuses) <= {"CONVERGED", "TIME_LIMIT"}
    assert res.rms_error_m < 0.030


def test_warm_start_runs() -> None:
    kw: dict[str, Any] = {"freq": 10.0, "horizon_steps": 10, "tolerance": 1e-6, "first_input": "reference"}
    res = simulate_rhc(_crane(), paper_ref(), warm_start=True, **kw)
    assert res.warm_start is True
    cold = simulate_rhc(_crane(), paper_ref(), warm_start=False, **kw)
    # both converge every window to the same optimum, so the closed loops agree closely
    assert res.J_norm == pytest.approx(cold.J_norm, rel=1e-3)


def test_python_overhead_below_optimizer_time() -> None:
    res = simulate_rhc(_crane(), paper_ref(), freq=30.0, horizon_steps=30, tolerance=1e-6, **PAPER)
    assert float(np.median(res.overhead_s)) < float(np.median(res.solve_times_s))


def test_to_dict_is_json() -> None:
    res = run_closed_loop(
        seed_crane(), paper_ref(), PyMidpointVI(seed_crane(), 0.1), OpenLoop(), t_final=1.0,
        first_input="reference",
    )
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
    res = run_closed_loop(crane, paper_ref(), vi, ctrl, freq=freq, horizon_steps=nsteps, first_input="reference")
    np.testing.assert_allclose(res.X, np.asarray(run["X"]), rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.U, np.asarray(run["U"]), rtol=0, atol=1e-7)
    assert res.J_norm == pytest.approx(run["J_norm"], rel=1e-6)
    np.testing.assert_array_equal(res.directions, np.asarray(run["per_step"]["iterations"]))
    assert all(s == "CONVERGED" for s in res.statuses)


def test_streaming_reference_replay_closed_loop(tmp_path: Path) -> None:
    """A recorded (sampled) superellipse replayed through StreamingReference tracks like the
    parametric reference; with the paper's delay w = N dt it tracks the same path w late."""
    ref = paper_ref()
    ts = np.arange(0.0, 10.0 + 1e-9, 0.01)
    pts = np.column_stack([ts, ref.mass_position(ts)])
    path = tmp_path / "drawn.json"
    StreamingReference.from_points(pts).save(path)
    base = simulate_rhc(_crane(), ref, horizon_steps=10, tolerance=1e-6, **PAPER)
    replay = simulate_rhc(
        _crane(), StreamingReference.load(path, targets="paper"), horizon_steps=10, tolerance=1e-6, **PAPER
    )
    assert replay.J_norm == pytest.approx(base.J_norm, rel=0.02)
    np.testing.assert_allclose(replay.X[:, :2], base.X[:, :2], atol=2e-3)
    delayed = StreamingReference.load(path, delay=10 * 0.1, targets="paper")
    res = simulate_rhc(_crane(), delayed, horizon_steps=10, tolerance=1e-6, t_final=11.0, **PAPER)
    # the delayed run holds the start for w = 1 s, then tracks the path shifted by w
    np.testing.assert_allclose(res.X_ref[:10, :2], 0.0, atol=1e-12)
    k = np.arange(10, 100)
    np.testing.assert_allclose(res.X_ref[k, :2], ref.mass_position(k * 0.1 - 1.0), atol=1e-3)
    assert res.rms_error_m < 0.030


def test_continuous_plant_with_noise_and_ekf_runs() -> None:
    res = simulate_rhc(
        _crane(), paper_ref(), horizon_steps=10, tolerance=1e-6, plant="continuous",
        noise_std=2e-3, estimator="ekf", seed=2, budget_s="realtime", **PAPER,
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
    stream = StreamingReference((N + 1) * dt, hold=False, targets="paper")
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
    ctrl = _core.RecedingHorizonController(
        vi, DEFAULT_Q, DEFAULT_R, horizon_steps=N, budget_s=None, tolerance=1e-6, warm_start=False
    )
    res = run_closed_loop(
        _crane(), LiveWindows(), vi, ctrl, freq=1 / dt, horizon_steps=N, t_final=9.0, first_input="reference"
    )
    assert all(s == "CONVERGED" for s in res.statuses)
    kk = np.arange(12, 80)  # tracks the drawn path (N+1)·dt late
    np.testing.assert_allclose(res.X_ref[kk, :2], path.mass_position(kk * dt - (N + 1) * dt), atol=2e-3)
    assert res.rms_error_m < 0.030
    strict = StreamingReference(N * dt, hold=False)
    strict.add_points(stream.points()[stream.points()[:, 0] <= 1.0 + 1e-12])
    strict.window(np.arange(N + 1) * dt + 1.0)  # ends at path time 1.0: drawn
    with pytest.raises(ReferenceUnavailableError):
        strict.window(np.arange(N + 1) * dt + 1.0 + dt)  # callback at t_k = 1.0


# ------------------------------------------------------------------ correct by default


def test_rhc_defaults_are_one_set() -> None:
    """The compiled controller and simulate_rhc take their defaults from RHC_DEFAULTS."""
    import inspect

    from craneopt.simulate import RHC_DEFAULTS

    ctrl = inspect.signature(_core.RecedingHorizonController).parameters
    sim = inspect.signature(simulate_rhc).parameters
    for name in ("budget_s", "tolerance", "max_iterations", "warm_start"):
        want = getattr(RHC_DEFAULTS, name)
        assert ctrl[name].default == want, name
        assert sim[name].default == want, name
    assert sim["first_input"].default == "solve"
    # and the compiled default really is the one used: no budget
    vi = _core.MidpointVI(_crane(), dt=0.1)
    assert _core.RecedingHorizonController(vi, DEFAULT_Q, DEFAULT_R).budget_s is None


@pytest.mark.parametrize("freq, nsteps", [(10.0, 10), (30.0, 30)])
def test_defaults_track_the_true_plant(freq: float, nsteps: int) -> None:
    """The issue's harness (continuous plant, 12 s, converged solves): the defaults reach
    <= 23.0 mm RMS (measured 22.18 mm at both; the paper's protocol gives 26.51 / 24.39 mm,
    acados 22.6 / 22.25 mm in the peers' harness)."""
    kw: dict[str, Any] = {"freq": freq, "horizon_steps": nsteps, "plant": "continuous", "t_final": 12.0}
    res = simulate_rhc(_crane(), Superellipse(), **kw)
    assert res.first_input == "solve" and res.targets == "consistent" and res.warm_start
    assert all(s == "CONVERGED" for s in res.statuses)
    assert res.rms_error_m <= 0.0230, res.rms_error_m
    paper = simulate_rhc(_crane(), paper_ref(), **PAPER, **kw)
    assert paper.rms_error_m > res.rms_error_m + 0.002, (paper.rms_error_m, res.rms_error_m)


def test_first_input_solve_uses_the_setup_plan() -> None:
    """u_0 and u_1 are the first two inputs of the setup window [0, (N+1) dt] optimized from
    the initial state (the mass at rest at the reference start)."""
    N, dt = 5, 0.1
    ref = Superellipse()
    res = simulate_rhc(_crane(), ref, horizon_steps=N, t_final=1.0)
    vi = _core.MidpointVI(_crane(), dt=dt)
    Xw, Uw = ref.window(np.arange(N + 2) * dt)
    x0 = np.concatenate([Xw[0, :4], np.zeros(4)])
    np.testing.assert_array_equal(res.X[0], x0)
    sol = _core.optimize(vi, x0, Xw, Uw, DEFAULT_Q, DEFAULT_R, tolerance=1e-6, max_iterations=100)
    np.testing.assert_array_equal(res.U[:2], sol.U[:2])
    ref_first = simulate_rhc(_crane(), ref, horizon_steps=N, t_final=1.0, first_input="reference")
    np.testing.assert_array_equal(ref_first.U[:2], Uw[:2])
    with pytest.raises(ValueError, match="first_input"):
        simulate_rhc(_crane(), ref, first_input="plan")


def test_parts_that_disagree_are_refused() -> None:
    vi = _core.MidpointVI(_crane(), dt=0.1)
    ctrl = _core.RecedingHorizonController(vi, DEFAULT_Q, DEFAULT_R, horizon_steps=10)
    with pytest.raises(ValueError, match=r"vi\.dt = 0\.1 .*freq = 30 Hz"):
        run_closed_loop(_crane(), Superellipse(), vi, ctrl, freq=30.0, horizon_steps=10)
    with pytest.raises(ValueError, match=r"controller\.horizon_steps = 10 but horizon_steps = 5"):
        run_closed_loop(_crane(), Superellipse(), vi, ctrl, freq=10.0, horizon_steps=5)
    tall = _core.PlanarCrane(robot_height=2.0)
    with pytest.raises(ValueError, match=r"ref\.robot_height = 1\.0 but crane\.robot_height = 2\.0"):
        simulate_rhc(tall, Superellipse(robot_height=1.0))
    with pytest.raises(ValueError, match=r"ref\.robot_height = 1\.0 but crane\.robot_height = 2\.0"):
        run_closed_loop(tall, Superellipse(), _core.MidpointVI(tall, dt=0.1), ctrl)
    with pytest.raises(ValueError, match=r"ref\.mass = 0\.2 but crane\.mass = 0\.1244"):
        simulate_rhc(_crane(), Superellipse(mass=0.2))
    # matching parts run; a reference without its own mass follows the crane's
    heavy = _core.PlanarCrane(mass=0.3, robot_height=2.0)
    res = simulate_rhc(heavy, Superellipse(robot_height=2.0), t_final=1.0)
    np.testing.assert_array_equal(
        res.X_ref, Superellipse(robot_height=2.0, mass=0.3).window(res.t)[0]
    )


def test_argument_types_and_bounds() -> None:
    """Issue 8: named errors instead of ZeroDivisionError/AttributeError, and bounded runs."""
    crane, ref = _crane(), Superellipse()
    with pytest.raises(ValueError, match="freq"):
        simulate_rhc(crane, ref, freq=0, budget_s="realtime")
    with pytest.raises(TypeError, match="ref"):
        simulate_rhc(crane, None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="tolerance"):
        simulate_rhc(crane, ref, tolerance="1e-6")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="freq"):
        simulate_rhc(crane, ref, freq="10")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="budget_s"):
        simulate_rhc(crane, ref, budget_s=[0.1])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="warm_start"):
        simulate_rhc(crane, ref, warm_start="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="freq"):
        simulate_rhc(crane, ref, plant="continuous", freq=1e-12)
    with pytest.raises(ValueError, match="freq"):
        simulate_rhc(crane, ref, freq=1e9)
    with pytest.raises(ValueError, match="t_final"):
        simulate_rhc(crane, ref, t_final=1e7)
    with pytest.raises(ValueError, match="control periods"):
        simulate_rhc(crane, ref, freq=1e4, t_final=3600.0)
    vi = _core.MidpointVI(crane, dt=0.1)
    with pytest.raises(TypeError, match="ref"):
        run_closed_loop(crane, object(), vi, OpenLoop())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="freq"):
        run_closed_loop(crane, ref, vi, OpenLoop(), freq=1e-12)


def test_dropouts_and_delay_ekf_keeps_tracking() -> None:
    """20 % lost measurements and a one-period delay (seeded): the EKF, predicting through
    the gaps and replaying the delayed updates, tracks as well as without them (RMS within
    1 %); the raw stale measurements cost more than 4 % RMS."""
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=10, noise_std=0.002, seed=3)
    lossy: dict[str, Any] = dict(dropout_rate=0.2, measurement_delay_steps=1)
    base = simulate_rhc(_crane(), Superellipse(), estimator="ekf", **kw)
    ekf = simulate_rhc(_crane(), Superellipse(), estimator="ekf", **kw, **lossy)
    raw = simulate_rhc(_crane(), Superellipse(), **kw, **lossy)
    assert ekf.measurement_delay_steps == 1 and ekf.dropout_rate == 0.2
    # The same seeded losses for both runs; none arrives at t_1 (the delay), ~20 % lost.
    np.testing.assert_array_equal(ekf.received, raw.received)
    assert not ekf.received[1] and 0.1 < 1.0 - ekf.received[2:].mean() < 0.3
    assert ekf.error is None and raw.error is None
    assert ekf.rms_error_m < 1.01 * base.rms_error_m
    assert raw.rms_error_m > 1.04 * ekf.rms_error_m
    with pytest.raises(ValueError, match="dropout_rate"):
        simulate_rhc(_crane(), Superellipse(), t_final=0.5, dropout_rate=1.0)
    with pytest.raises(ValueError, match="measurement_delay_steps"):
        simulate_rhc(_crane(), Superellipse(), t_final=0.5, measurement_delay_steps=-1)

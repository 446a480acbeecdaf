"""Tests of the EKF (VI prediction, VI linearization)."""

from __future__ import annotations

from typing import Any

import craneopt._core as _core
import numpy as np
import pytest
from craneopt.estimation import MEASUREMENT_MATRIX, ExtendedKalmanFilter, process_noise
from craneopt.reference import Superellipse
from pysim_vi_double import PyMidpointVI, seed_crane
from scipy.stats import chi2  # type: ignore[import-untyped]


def _vis(dt: float) -> list[Any]:
    """The core VI and the pure-Python double (test_estimation runs the EKF on both)."""
    crane = _core.PlanarCrane(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)
    return [_core.MidpointVI(crane, dt=dt), PyMidpointVI(seed_crane(), dt)]


def _noisy_run(vi: Any, dt: float, Qn: np.ndarray, sigma_meas: float, n: int, seed: int) -> dict[str, np.ndarray]:
    """Truth with process noise Qn, measurements with std sigma_meas, EKF on top."""
    rng = np.random.default_rng(seed)
    ref = Superellipse()
    _, U = ref.window(np.arange(n + 1) * dt)
    Rn = sigma_meas**2 * np.eye(4)
    x = np.array([0, 0, 0, 1, 0, 0, 0, 0], float)
    P0 = np.diag([1e-6] * 4 + [1e-6] * 2 + [1e-4] * 2)
    xhat0 = x + rng.multivariate_normal(np.zeros(8), P0)
    ekf = ExtendedKalmanFilter(vi, Qn, Rn, xhat0, P0)
    Lq = np.linalg.cholesky(Qn + 1e-30 * np.eye(8)) if np.all(np.linalg.eigvalsh(Qn) > 0) else None
    truth, est, meas, nees, nees_q = [], [], [], [], []
    for k in range(n):
        w = Lq @ rng.normal(size=8) if Lq is not None else rng.multivariate_normal(np.zeros(8), Qn)
        x = vi.step(x, U[k]) + w
        z = x[:4] + sigma_meas * rng.normal(size=4)
        ekf.filter(z, U[k])
        truth.append(x.copy())
        est.append(ekf.x)
        meas.append(z)
        nees.append(ekf.nees(x))
        nees_q.append(ekf.nees(x, [0, 1, 2, 3]))
    return dict(truth=np.array(truth), est=np.array(est), meas=np.array(meas), nees=np.array(nees), nees_q=np.array(nees_q))


@pytest.mark.parametrize("vi_index", [0, 1])
def test_nees_consistency(vi_index: int) -> None:
    dt = 0.1
    vis = _vis(dt)
    Qn = np.diag([1e-8, 1e-8, 1e-8, 1e-8, 1e-8, 1e-8, 1e-6, 1e-6])
    out = _noisy_run(vis[vi_index], dt, Qn, 2e-3, 300, seed=7)
    lo, hi = chi2.ppf(0.025, 8), chi2.ppf(0.975, 8)
    inside = np.mean((out["nees"] > lo) & (out["nees"] < hi))
    assert inside >= 0.90, inside
    lo4, hi4 = chi2.ppf(0.025, 4), chi2.ppf(0.975, 4)
    inside4 = np.mean((out["nees_q"] > lo4) & (out["nees_q"] < hi4))
    assert inside4 >= 0.90, inside4
    # average NEES close to the dimension
    assert 6.0 < float(np.mean(out["nees"])) < 10.0


@pytest.mark.parametrize("vi_index", [0, 1])
def test_estimate_beats_raw_measurements(vi_index: int) -> None:
    dt = 0.1
    vis = _vis(dt)
    sigma = 5e-3
    Qn = process_noise(dt, sigma_position=1e-5, sigma_momentum=1e-5, sigma_robot=1e-5)
    out = _noisy_run(vis[vi_index], dt, Qn, sigma, 200, seed=3)
    tr, es, zs = out["truth"][20:], out["est"][20:], out["meas"][20:]
    rms_pos_est = np.sqrt(np.mean((es[:, :2] - tr[:, :2]) ** 2))
    rms_pos_meas = np.sqrt(np.mean((zs[:, :2] - tr[:, :2]) ** 2))
    assert rms_pos_est < 0.5 * rms_pos_meas
    # momenta implied by differencing the raw positions vs the estimated momenta
    m = 0.1244
    p_fd = m * np.diff(out["meas"][:, :2], axis=0) / dt
    p_true = m * np.diff(out["truth"][:, :2], axis=0) / dt
    rms_p_fd = np.sqrt(np.mean((p_fd[19:] - p_true[19:]) ** 2))
    # the VI momentum p(k+1) = m (q(k+1) - q(k))/dt - (0, dt m g / 2): compare like with like
    p_est = es[:, 4:6].copy()
    p_est[:, 1] += 0.5 * dt * m * 9.81
    rms_p_est = np.sqrt(np.mean((p_est - p_true[19:]) ** 2))
    assert rms_p_est < 0.2 * rms_p_fd


def test_linear_system_matches_kalman() -> None:
    """With a linear 'VI' the EKF is the Kalman filter: compare with the textbook recursion."""

    rng = np.random.default_rng(0)
    A = np.eye(8) + 0.05 * rng.normal(size=(8, 8))
    Bm = rng.normal(size=(8, 2))

    class Lin:
        def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            return np.asarray(A @ x + Bm @ u, dtype=np.float64)

        def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return A, Bm

    Qn = 0.01 * np.eye(8)
    Rn = 0.1 * np.eye(4)
    ekf = ExtendedKalmanFilter(Lin(), Qn, Rn, np.zeros(8), np.eye(8))
    x, P = np.zeros(8), np.eye(8)
    H = MEASUREMENT_MATRIX
    for _ in range(10):
        u = rng.normal(size=2)
        z = rng.normal(size=4)
        ekf.filter(z, u)
        x = A @ x + Bm @ u
        P = A @ P @ A.T + Qn
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rn)
        x = x + K @ (z - H @ x)
        P = (np.eye(8) - K @ H) @ P
    np.testing.assert_allclose(ekf.x, x, atol=1e-10)
    np.testing.assert_allclose(ekf.P, P, atol=1e-10)


def test_process_noise_structure() -> None:
    Qn = process_noise(0.1, 1e-3, 2e-3, 1e-2)
    assert Qn.shape == (8, 8)
    np.testing.assert_allclose(Qn, Qn.T)
    assert np.min(np.linalg.eigvalsh(Qn)) > -1e-15
    assert Qn[2, 6] == pytest.approx(1e-4 / 0.1)
    assert Qn[6, 6] == pytest.approx(1e-4 / 0.01)
    with pytest.raises(ValueError, match="dt"):
        process_noise(0.0)
    with pytest.raises(ValueError, match="sigma_robot"):
        process_noise(0.1, sigma_robot=-1.0)


def test_validation() -> None:
    vi = PyMidpointVI(seed_crane(), 0.1)
    with pytest.raises(ValueError, match="Qn"):
        ExtendedKalmanFilter(vi, np.eye(7), np.eye(4), np.zeros(8))
    with pytest.raises(ValueError, match="Rn"):
        ExtendedKalmanFilter(vi, np.eye(8), np.zeros((4, 4)), np.zeros(8))
    with pytest.raises(ValueError, match="Qn"):
        ExtendedKalmanFilter(vi, -np.eye(8), np.eye(4), np.zeros(8))
    with pytest.raises(ValueError, match="x0"):
        ExtendedKalmanFilter(vi, np.eye(8), np.eye(4), np.zeros(3))
    with pytest.raises(TypeError, match="vi"):
        ExtendedKalmanFilter(object(), np.eye(8), np.eye(4), np.zeros(8))
    ekf = ExtendedKalmanFilter(vi, np.ones(8), np.ones(4), [0, 0, 0, 1, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="z"):
        ekf.update([0.0, 0.0, float("nan"), 1.0])


def test_delayed_update_equals_timely_filtering() -> None:
    """A measurement applied d predictions late, with the stored inputs replayed, gives what
    filtering it on time gives; a lost measurement is a prediction only."""
    crane = _core.PlanarCrane(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)
    vi = _core.MidpointVI(crane, dt=0.1)
    Qn = process_noise(0.1)
    x0 = np.array([0.1, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 0.0])
    us = [np.array([0.02 * k, 1.0 - 0.01 * k]) for k in range(1, 5)]
    z1 = np.array([0.12, 0.005, 0.02, 0.99])
    on_time = ExtendedKalmanFilter(vi, Qn, 1e-6 * np.ones(4), x0)
    late = ExtendedKalmanFilter(vi, Qn, 1e-6 * np.ones(4), x0, max_delay_steps=3)
    on_time.filter(z1, us[0])
    for u in us[1:]:
        on_time.predict(u)
    for u in us:
        late.filter(None, u)  # lost now, arrives 3 periods later
    late.update_delayed(z1, 3)
    np.testing.assert_allclose(late.x, on_time.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(late.P, on_time.P, rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="delay_steps"):
        late.update_delayed(z1, 4)

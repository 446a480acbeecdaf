"""tv_lqr against an independent numpy recursion and dare against scipy."""

from __future__ import annotations

import craneopt
import numpy as np
import pytest
import scipy.linalg
from conftest import Q_SEED, R_SEED


def numpy_tv_lqr(A, B, Q, R, Qf):  # type: ignore[no-untyped-def]
    """The textbook backward recursion, written independently with numpy.linalg.solve."""
    N = len(A)
    P = [None] * (N + 1)
    K = [None] * N
    P[N] = Qf
    for k in range(N - 1, -1, -1):
        Pn = P[k + 1]
        K[k] = np.linalg.solve(R + B[k].T @ Pn @ B[k], B[k].T @ Pn @ A[k])
        Pk = Q + A[k].T @ Pn @ (A[k] - B[k] @ K[k])
        P[k] = 0.5 * (Pk + Pk.T)
    return np.array(K), np.array(P)


@pytest.fixture
def crane_linearization(crane):  # type: ignore[no-untyped-def]
    """A, B along a swinging crane trajectory at 10 Hz."""
    vi = craneopt.MidpointVI(crane, dt=0.1)
    x = np.array([0.2, 0.05, 0.0, 0.98, 0.01, -0.06, 0.0, 0.0])
    U = np.column_stack([0.1 * np.sin(np.arange(30) * 0.2), np.full(30, 0.98)])
    X = vi.rollout(x, U)
    AB = [vi.linearize(X[k], U[k]) for k in range(30)]
    return np.array([a for a, _ in AB]), np.array([b for _, b in AB])


def test_tv_lqr_matches_numpy_recursion(crane_linearization) -> None:  # type: ignore[no-untyped-def]
    A, B = crane_linearization
    K, P = craneopt.tv_lqr(A, B, Q_SEED, R_SEED, 2 * Q_SEED)
    K_ref, P_ref = numpy_tv_lqr(A, B, Q_SEED, R_SEED, 2 * Q_SEED)
    assert K.shape == (30, 2, 8) and P.shape == (31, 8, 8)
    np.testing.assert_allclose(K, K_ref, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(P, P_ref, rtol=1e-9, atol=1e-11)
    np.testing.assert_array_equal(P[-1], 2 * Q_SEED)


def test_dare_matches_scipy(crane_linearization) -> None:  # type: ignore[no-untyped-def]
    A, B = crane_linearization[0][0], crane_linearization[1][0]
    K, P = craneopt.dare(A, B, Q_SEED, R_SEED)
    P_ref = scipy.linalg.solve_discrete_are(A, B, Q_SEED, R_SEED)
    K_ref = np.linalg.solve(R_SEED + B.T @ P_ref @ B, B.T @ P_ref @ A)
    np.testing.assert_allclose(P, P_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(K, K_ref, rtol=1e-7, atol=1e-9)
    # The closed loop is stable.
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


def test_long_horizon_tv_lqr_approaches_dare(crane_linearization) -> None:  # type: ignore[no-untyped-def]
    A0, B0 = crane_linearization[0][0], crane_linearization[1][0]
    N = 2000
    K, P = craneopt.tv_lqr(np.repeat(A0[None], N, 0), np.repeat(B0[None], N, 0), Q_SEED, R_SEED, Q_SEED)
    K_inf, P_inf = craneopt.dare(A0, B0, Q_SEED, R_SEED)
    np.testing.assert_allclose(P[0], P_inf, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(K[0], K_inf, rtol=1e-8, atol=1e-10)


def test_scalar_dare_closed_form() -> None:
    # x' = a x + b u, cost q x^2 + r u^2, embedded in an 8-state, 2-input problem with
    # decoupled other states (tests/test_lqr_any_size.py solves it at size (1, 1)).
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    A = np.eye(8) * 0.5
    A[0, 0] = a
    B = np.zeros((8, 2))
    B[0, 0] = b
    B[1, 1] = 1.0
    Q = np.eye(8)
    Q[0, 0] = q
    R = np.diag([r, 1.0])
    K, P = craneopt.dare(A, B, Q, R)
    # p solves p = q + a^2 p - a^2 b^2 p^2 / (r + b^2 p).
    c2, c1, c0 = b**2, r - a**2 * r - q * b**2, -q * r
    p = (-c1 + np.sqrt(c1**2 - 4 * c2 * c0)) / (2 * c2)
    assert P[0, 0] == pytest.approx(p, rel=1e-10)
    assert K[0, 0] == pytest.approx(a * b * p / (r + b**2 * p), rel=1e-10)


def test_dare_reports_non_convergence() -> None:
    # An unstable mode the input cannot reach: no stabilizing solution.
    A = np.eye(8) * 1.5
    B = np.zeros((8, 2))
    with pytest.raises(craneopt.LqrError):
        craneopt.dare(A, B, np.eye(8), np.eye(2), max_iterations=1000)

"""tv_lqr and dare for any size 1 <= nx <= 30, 1 <= nu <= 8 (issue 11).

The references are independent of the compiled code: a numpy backward Riccati recursion
written here (LU solves, the textbook update), scipy's solve_discrete_are (a generalized
eigenvalue method, not an iteration), the closed-form gain K = (R + B'PB)^-1 B'PA, and the
scalar Riccati equation solved by hand. A problem smaller than its compiled size class is
padded inertly; that its blocks equal the unpadded solve *exactly* is checked by solving
one problem in two size classes (a user-side inert padding moves it into the next class).
"""

from __future__ import annotations

import craneopt
import numpy as np
import pytest
import scipy.linalg

# (nx, nu): 1x1, 3x1, the RK4 crane size 6x3, 7x2, 13x5 and the largest 30x8, the
# built-in sizes 8x2 and 12x3, the frames class sizes 12x4 and 20x6, and pairs on and
# across the other class boundaries.
SIZES = [
    (1, 1), (2, 2), (3, 1), (5, 8), (6, 3), (7, 2), (8, 1), (8, 2), (9, 2), (12, 3),
    (12, 4), (13, 5), (16, 6), (20, 6), (21, 2), (25, 7), (30, 8),
]
HORIZON = 20


def problem(nx: int, nu: int, seed: int, n: int = HORIZON) -> tuple[np.ndarray, ...]:
    """A seeded time-varying LQR problem: stabilizable (B has full column rank, A mildly
    unstable), Q positive semidefinite of rank nx - 1 (nx > 1), R and Qf positive definite."""
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((nx, nx))
    A0 *= 1.05 / max(abs(np.linalg.eigvals(A0)))
    A = A0 + 0.02 * rng.standard_normal((n, nx, nx))
    B = np.broadcast_to(rng.standard_normal((nx, nu)), (n, nx, nu)) + 0.02 * rng.standard_normal((n, nx, nu))
    G = rng.standard_normal((nx, max(nx - 1, 1)))
    Q = G @ G.T / nx
    M = rng.standard_normal((nu, nu))
    R = M @ M.T / nu + 0.5 * np.eye(nu)
    F = rng.standard_normal((nx, nx))
    Qf = F @ F.T / nx + np.eye(nx)
    Q, R, Qf = (0.5 * (W + W.T) for W in (Q, R, Qf))
    return A, B, Q, R, Qf


def numpy_tv_lqr(A, B, Q, R, Qf):  # type: ignore[no-untyped-def]
    """The textbook backward recursion, written independently with numpy.linalg.solve."""
    N = len(A)
    P = np.empty((N + 1, *Q.shape))
    K = np.empty((N, R.shape[0], Q.shape[0]))
    P[N] = Qf
    for k in range(N - 1, -1, -1):
        Pn = P[k + 1]
        K[k] = np.linalg.solve(R + B[k].T @ Pn @ B[k], B[k].T @ Pn @ A[k])
        Pk = Q + A[k].T @ Pn @ (A[k] - B[k] @ K[k])
        P[k] = 0.5 * (Pk + Pk.T)
    return K, P


def rel_err(x: np.ndarray, ref: np.ndarray) -> float:
    """Largest entry error relative to the largest reference entry."""
    return float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))


@pytest.mark.parametrize(("nx", "nu"), SIZES)
def test_tv_lqr_matches_numpy_recursion(nx: int, nu: int) -> None:
    A, B, Q, R, Qf = problem(nx, nu, seed=100 * nx + nu)
    K, P = craneopt.tv_lqr(A, B, Q, R, Qf)
    assert K.shape == (HORIZON, nu, nx) and P.shape == (HORIZON + 1, nx, nx)
    K_ref, P_ref = numpy_tv_lqr(A, B, Q, R, Qf)
    np.testing.assert_array_equal(P[-1], Qf)
    for k in range(HORIZON):
        assert rel_err(P[k], P_ref[k]) < 1e-12, k
        assert rel_err(K[k], K_ref[k]) < 1e-12, k
        # The gain in closed form from the returned cost-to-go of the next stage.
        K_cf = np.linalg.solve(R + B[k].T @ P[k + 1] @ B[k], B[k].T @ P[k + 1] @ A[k])
        assert rel_err(K[k], K_cf) < 1e-12, k
        np.testing.assert_array_equal(P[k], P[k].T)


@pytest.mark.parametrize(("nx", "nu"), SIZES)
def test_dare_matches_scipy(nx: int, nu: int) -> None:
    A, B, Q, R, _ = problem(nx, nu, seed=7 * nx + nu, n=1)
    A, B = A[0], B[0]
    K, P = craneopt.dare(A, B, Q, R)
    assert K.shape == (nu, nx) and P.shape == (nx, nx)
    P_ref = scipy.linalg.solve_discrete_are(A, B, Q, R)
    assert rel_err(P, P_ref) < 1e-10
    K_ref = np.linalg.solve(R + B.T @ P_ref @ B, B.T @ P_ref @ A)
    assert rel_err(K, K_ref) < 1e-10
    # P solves the Riccati equation, and the closed loop is stable although A is not.
    residual = Q + A.T @ P @ A - A.T @ P @ B @ K - P
    assert np.max(np.abs(residual)) < 1e-10 * np.max(np.abs(P))
    assert max(abs(np.linalg.eigvals(A))) > 1.0
    assert max(abs(np.linalg.eigvals(A - B @ K))) < 1.0


def test_scalar_closed_form() -> None:
    # x' = a x + b u, cost q x^2 + r u^2, now at its own size (1, 1).
    a, b, q, r, qf, n = 1.2, 0.5, 2.0, 0.3, 4.0, 6
    K, P = craneopt.tv_lqr(np.full((n, 1, 1), a), np.full((n, 1, 1), b), [[q]], [[r]], [[qf]])
    p = qf
    for k in range(n - 1, -1, -1):
        gain = a * b * p / (r + b * b * p)
        p = q + a * a * p * r / (r + b * b * p)
        assert K[k, 0, 0] == pytest.approx(gain, rel=1e-14)
        assert P[k, 0, 0] == pytest.approx(p, rel=1e-14)
    Kd, Pd = craneopt.dare([[a]], [[b]], [[q]], [[r]])
    # p solves b^2 p^2 + (r - a^2 r - q b^2) p - q r = 0 (the positive root).
    c2, c1, c0 = b**2, r - a**2 * r - q * b**2, -q * r
    p_inf = (-c1 + np.sqrt(c1**2 - 4 * c2 * c0)) / (2 * c2)
    assert Pd[0, 0] == pytest.approx(p_inf, rel=1e-12)
    assert Kd[0, 0] == pytest.approx(a * b * p_inf / (r + b**2 * p_inf), rel=1e-12)


def pad(A, B, Q, R, Qf, nx: int, nu: int):  # type: ignore[no-untyped-def]
    """The problem with inert components appended up to (nx, nu): zero dynamics and state
    weight for the extra states, zero B columns and identity R for the extra inputs."""
    n, mx, mu = B.shape
    Ap = np.zeros((n, nx, nx))
    Ap[:, :mx, :mx] = A
    Bp = np.zeros((n, nx, nu))
    Bp[:, :mx, :mu] = B
    Qp, Qfp = np.zeros((nx, nx)), np.zeros((nx, nx))
    Qp[:mx, :mx], Qfp[:mx, :mx] = Q, Qf
    Rp = np.eye(nu)
    Rp[:mu, :mu] = R
    return Ap, Bp, Qp, Rp, Qfp


# (user size, padded size): the padded one runs in a larger compiled size class, with the
# user-side padding followed by the class's own.
PADDINGS = [
    ((8, 2), (9, 2)),  # (8, 2) -> (12, 3)
    ((8, 2), (8, 3)),  # (8, 2) -> (12, 3)
    ((8, 2), (30, 8)),
    ((12, 3), (12, 4)),  # (12, 3) -> (12, 4)
    ((12, 3), (13, 3)),  # (12, 3) -> (20, 6)
    ((1, 1), (12, 4)),  # padded (8, 2) -> (12, 4)
    ((6, 3), (20, 6)),  # padded (12, 3) -> (20, 6)
    ((13, 5), (21, 5)),  # padded (20, 6) -> (30, 8)
]


@pytest.mark.parametrize(("small", "big"), PADDINGS)
def test_padding_is_exact(small: tuple[int, int], big: tuple[int, int]) -> None:
    (mx, mu), (nx, nu) = small, big
    A, B, Q, R, Qf = problem(mx, mu, seed=mx * mu)
    K, P = craneopt.tv_lqr(A, B, Q, R, Qf)
    Kp, Pp = craneopt.tv_lqr(*pad(A, B, Q, R, Qf, nx, nu))
    # The user's blocks to the last bit, exact zeros in the padding.
    np.testing.assert_array_equal(Kp[:, :mu, :mx], K)
    np.testing.assert_array_equal(Pp[:, :mx, :mx], P)
    Kp[:, :mu, :mx] = 0.0
    Pp[:, :mx, :mx] = 0.0
    assert not Kp.any() and not Pp.any()
    A1, B1 = A[0], B[0]
    Kd, Pd = craneopt.dare(A1, B1, Q, R)
    Ap, Bp, Qp, Rp, _ = pad(A[:1], B[:1], Q, R, Qf, nx, nu)
    Kdp, Pdp = craneopt.dare(Ap[0], Bp[0], Qp, Rp)
    np.testing.assert_array_equal(Kdp[:mu, :mx], Kd)
    np.testing.assert_array_equal(Pdp[:mx, :mx], Pd)
    Kdp[:mu, :mx] = 0.0
    Pdp[:mx, :mx] = 0.0
    assert not Kdp.any() and not Pdp.any()


def test_empty_horizon() -> None:
    A, B, Q, R, Qf = problem(5, 2, seed=1)
    K, P = craneopt.tv_lqr(A[:0], B[:0], Q, R, Qf)
    assert K.shape == (0, 2, 5) and P.shape == (1, 5, 5)
    np.testing.assert_array_equal(P[0], Qf)


def lqr_args(nx: int, nu: int, n: int = 3) -> dict[str, np.ndarray]:
    return {
        "A": np.tile(0.5 * np.eye(nx), (n, 1, 1)),
        "B": np.ones((n, nx, nu)),
        "Q": np.eye(nx),
        "R": np.eye(nu),
        "Qf": np.eye(nx),
    }


def dare_args(nx: int, nu: int) -> dict[str, np.ndarray]:
    args = lqr_args(nx, nu)
    return {"A": args["A"][0], "B": args["B"][0], "Q": args["Q"], "R": args["R"]}


@pytest.mark.parametrize(
    ("which", "value", "message"),
    [
        ("A", np.tile(np.eye(31), (3, 1, 1)), r"^A: expected shape \(N, nx, nx\) with 1 <= nx <= 30, got \(3, 31, 31\)"),
        ("A", np.zeros((3, 0, 0)), r"^A: expected shape \(N, nx, nx\) with 1 <= nx <= 30, got \(3, 0, 0\)"),
        ("A", np.float64(1.0), r"^A: expected shape \(N, nx, nx\) with 1 <= nx <= 30, got \(\)"),
        ("A", np.eye(5), r"^A: expected shape \(N, 5, 5\), got \(5, 5\)"),
        ("A", np.zeros((3, 4, 5)), r"^A: expected shape \(N, 5, 5\), got \(3, 4, 5\)"),
        ("B", np.ones((3, 5, 9)), r"^B: expected shape \(N, nx, nu\) with 1 <= nu <= 8, got \(3, 5, 9\)"),
        ("B", np.ones((3, 5, 0)), r"^B: expected shape \(N, nx, nu\) with 1 <= nu <= 8, got \(3, 5, 0\)"),
        ("B", np.ones((3, 6, 2)), r"^B: expected shape \(3, 5, 2\), got \(3, 6, 2\)"),
        ("B", np.ones((4, 5, 2)), r"^B: expected shape \(3, 5, 2\), got \(4, 5, 2\)"),
        ("Q", np.eye(6), r"^Q: expected shape \(5, 5\), got \(6, 6\)"),
        ("R", np.eye(3), r"^R: expected shape \(2, 2\), got \(3, 3\)"),
        ("Qf", np.eye(4), r"^Qf: expected shape \(5, 5\), got \(4, 4\)"),
        ("A", np.full((3, 5, 5), np.nan), "^A: all values must be finite"),
        ("B", np.full((3, 5, 2), np.inf), "^B: all values must be finite"),
        ("Q", np.diag([1.0, 1.0, np.nan, 1.0, 1.0]), "^Q: all values must be finite"),
        ("R", np.diag([1.0, np.nan]), "^R: all values must be finite"),
        ("Qf", np.diag([1.0, 1.0, 1.0, 1.0, np.nan]), "^Qf: all values must be finite"),
        ("Q", np.eye(5) + np.eye(5, k=1), "^Q: must be symmetric"),
        ("Q", np.diag([1.0, 1.0, 1.0, 1.0, -1.0]), "^Q: must be positive semidefinite"),
        ("R", np.array([[1.0, 0.5], [0.0, 1.0]]), "^R: must be symmetric"),
        ("R", np.diag([1.0, 0.0]), "^R: must be positive definite"),
        ("Qf", np.eye(5) - 2 * np.eye(5, k=4) - 2 * np.eye(5, k=-4), "^Qf: must be positive semidefinite"),
    ],
)
def test_tv_lqr_bad_inputs_name_the_argument(which: str, value: np.ndarray, message: str) -> None:
    # (5, 2) runs padded in the (8, 2) class: the errors speak of the user's sizes.
    args = lqr_args(5, 2)
    args[which] = value
    with pytest.raises(ValueError, match=message):
        craneopt.tv_lqr(**args)


@pytest.mark.parametrize(
    ("which", "value", "message"),
    [
        ("A", np.eye(31), r"^A: expected shape \(nx, nx\) with 1 <= nx <= 30, got \(31, 31\)"),
        ("A", np.float64(1.0), r"^A: expected shape \(nx, nx\) with 1 <= nx <= 30, got \(\)"),
        ("A", np.eye(5)[None], r"^A: expected shape \(5, 5\), got \(1, 5, 5\)"),
        ("A", np.zeros((4, 5)), r"^A: expected shape \(5, 5\), got \(4, 5\)"),
        ("B", np.ones((5, 9)), r"^B: expected shape \(nx, nu\) with 1 <= nu <= 8, got \(5, 9\)"),
        ("B", 1.0, r"^B: expected shape \(nx, nu\) with 1 <= nu <= 8, got \(\)"),
        ("B", np.ones((6, 2)), r"^B: expected shape \(5, 2\), got \(6, 2\)"),
        ("Q", np.eye(6), r"^Q: expected shape \(5, 5\), got \(6, 6\)"),
        ("R", np.eye(3), r"^R: expected shape \(2, 2\), got \(3, 3\)"),
        ("A", np.full((5, 5), np.nan), "^A: all values must be finite"),
        ("B", np.full((5, 2), -np.inf), "^B: all values must be finite"),
        ("Q", np.diag([1.0, 1.0, np.nan, 1.0, 1.0]), "^Q: all values must be finite"),
        ("R", np.diag([1.0, np.nan]), "^R: all values must be finite"),
        ("Q", np.eye(5) + np.eye(5, k=1), "^Q: must be symmetric"),
        ("Q", np.diag([1.0, 1.0, 1.0, 1.0, -1.0]), "^Q: must be positive semidefinite"),
        ("R", np.array([[1.0, 0.5], [0.0, 1.0]]), "^R: must be symmetric"),
        ("R", np.diag([1.0, 0.0]), "^R: must be positive definite"),
    ],
)
def test_dare_bad_inputs_name_the_argument(which: str, value: np.ndarray, message: str) -> None:
    args = dare_args(5, 2)
    args[which] = value
    with pytest.raises(ValueError, match=message):
        craneopt.dare(**args)


def test_bad_dtype_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="^B: expected an array of real numbers"):
        craneopt.dare(np.eye(4), np.ones((4, 1), dtype=complex), np.eye(4), np.eye(1))
    with pytest.raises(TypeError, match="^A: expected an array of real numbers"):
        craneopt.tv_lqr(np.ones((2, 4, 4), dtype=bool), np.ones((2, 4, 1)), np.eye(4), np.eye(1), np.eye(4))


def test_largest_sizes_are_accepted_at_the_boundary() -> None:
    # 30 states and 8 inputs pass, one more of either is refused by name.
    A, B, Q, R, Qf = problem(30, 8, seed=3, n=2)
    K, P = craneopt.tv_lqr(A, B, Q, R, Qf)
    assert K.shape == (2, 8, 30) and P.shape == (3, 30, 30)
    with pytest.raises(ValueError, match="^A: "):
        craneopt.tv_lqr(*pad(A, B, Q, R, Qf, 31, 8))
    with pytest.raises(ValueError, match="^B: "):
        craneopt.tv_lqr(*pad(A, B, Q, R, Qf, 30, 9))

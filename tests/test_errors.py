"""Bad input raises a clear ValueError/TypeError naming the argument; numerical failure
raises ConvergenceError; nothing panics across the FFI boundary."""

from __future__ import annotations

import craneopt
import numpy as np
import pytest

X = np.array([0.1, 0.0, 0.0, 0.99, 0.0, -0.06, 0.0, 0.0])
U = np.array([0.05, 0.99])


@pytest.fixture
def vi(crane):  # type: ignore[no-untyped-def]
    return craneopt.MidpointVI(crane, dt=0.1)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"gravity": float("inf")}, "gravity"),
        ({"damping": -0.1}, "damping"),
        ({"robot_height": float("nan")}, "robot_height"),
    ],
)
def test_crane_parameters_are_validated(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        craneopt.PlanarCrane(**kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.1}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"dt": 0.1, "tolerance": 0.0}, "tolerance"),
        ({"dt": 0.1, "max_iterations": 0}, "max_iterations"),
    ],
)
def test_integrator_settings_are_validated(crane, kwargs: dict, name: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=name):
        craneopt.MidpointVI(crane, **kwargs)


def bad(arr: np.ndarray, i: int, v: float) -> np.ndarray:
    out = arr.copy()
    out[i] = v
    return out


@pytest.mark.parametrize(
    "x, u, name, what",
    [
        (bad(X, 0, np.nan), U, "x", "finite"),
        (bad(X, 5, np.inf), U, "x", "finite"),
        (X, bad(U, 0, np.nan), "u", "finite"),
        (X[:7], U, "x", r"shape \(8,\)"),
        (X.reshape(2, 4), U, "x", r"shape \(8,\)"),
        (X, np.array([0.1, 1.0, 2.0]), "u", r"shape \(2,\)"),
        (bad(X, 3, 0.0), U, "x", "string length"),
        (bad(X, 3, -1.0), U, "x", "string length"),
        (X, bad(U, 1, 0.0), "u", "string length"),
    ],
)
def test_step_arguments_are_validated(vi, x, u, name: str, what: str) -> None:  # type: ignore[no-untyped-def]
    for method in (vi.step, vi.linearize, vi.step_info):
        with pytest.raises(ValueError, match=f"^{name}: .*{what}"):
            method(x, u)
    with pytest.raises(ValueError, match=f"^{name}: .*{what}"):
        vi.second_order(x, u, np.zeros(8))


def test_wrong_type_is_a_type_error(vi) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TypeError, match="x"):
        vi.step("not an array", U)
    with pytest.raises(TypeError, match="system"):
        craneopt.MidpointVI("crane", dt=0.1)  # type: ignore[arg-type]


def test_lists_and_other_dtypes_are_accepted(vi) -> None:  # type: ignore[no-untyped-def]
    ref = vi.step(X, U)
    np.testing.assert_array_equal(vi.step(list(X), list(U)), ref)
    np.testing.assert_array_equal(vi.step(X.astype(np.float32).astype(np.float64), U), vi.step(X.astype(np.float32), U))
    # A Fortran-ordered or strided input is read by logical index.
    Xs = np.tile(X, (4, 1)).T.copy(order="F")[:, 2]
    np.testing.assert_array_equal(vi.step(Xs, U), ref)


def test_rollout_validation(vi) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"^U: expected shape \(N, 2\)"):
        vi.rollout(X, np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"^U\[2\]: string length"):
        vi.rollout(X, np.array([U, U, [0.0, -1.0]]))
    with pytest.raises(ValueError, match="^x0: "):
        vi.rollout(X[:4], np.array([U]))


def test_newton_failure_raises_convergence_error_with_residual(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.1, max_iterations=1)
    # A large jump of the robot needs more than one Newton update.
    with pytest.raises(craneopt.ConvergenceError, match=r"residual [0-9.]+e"):
        vi.step(X, np.array([0.6, 0.7]))
    assert issubclass(craneopt.ConvergenceError, craneopt.CraneoptError)


def test_unreachable_constraint_raises_convergence_error(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.1)
    # The robot jumps 50 m in one step: no real root of the DEL equations exists.
    with pytest.raises(craneopt.ConvergenceError):
        vi.step(X, np.array([50.0, 0.5]))


@pytest.mark.parametrize(
    "which, value, name, what",
    [
        ("Q", np.diag([1, 1, 1, 1, 1, 1, 1, -1.0]), "Q", "positive semidefinite"),
        ("Qf", np.diag([1, 1, 1, 1, 1, 1, 1, -1.0]), "Qf", "positive semidefinite"),
        ("R", np.diag([1.0, 0.0]), "R", "positive definite"),
        ("R", np.array([[1.0, 0.5], [0.0, 1.0]]), "R", "symmetric"),
        ("Q", np.eye(8) + np.eye(8, k=1) * 1e-6, "Q", "symmetric"),
        ("Q", np.eye(7), "Q", r"shape \(8, 8\)"),
        ("R", np.full((2, 2), np.nan), "R", "finite"),
    ],
)
def test_lqr_weights_are_validated(which: str, value: np.ndarray, name: str, what: str) -> None:
    args = {"A": np.tile(np.eye(8), (3, 1, 1)), "B": np.zeros((3, 8, 2)), "Q": np.eye(8), "R": np.eye(2), "Qf": np.eye(8)}
    args[which] = value
    with pytest.raises(ValueError, match=f"^{name}: .*{what}"):
        craneopt.tv_lqr(**args)
    if which != "Qf":
        dargs = {k: v for k, v in args.items() if k != "Qf"}
        dargs["A"], dargs["B"] = np.eye(8) * 0.5, np.zeros((8, 2))
        with pytest.raises(ValueError, match=f"^{name}: .*{what}"):
            craneopt.dare(**dargs)


def test_lqr_horizons_must_agree() -> None:
    with pytest.raises(ValueError, match="^B: "):
        craneopt.tv_lqr(np.tile(np.eye(8), (3, 1, 1)), np.zeros((4, 8, 2)), np.eye(8), np.eye(2), np.eye(8))
    with pytest.raises(ValueError, match=r"^A: expected shape \(N, 8, 8\)"):
        craneopt.tv_lqr(np.eye(8), np.zeros((1, 8, 2)), np.eye(8), np.eye(2), np.eye(8))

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


# --- Hardening (issue 8): the probes that used to abort, panic, or drop data silently. ---

Q8 = np.eye(8)
R2 = np.eye(2)
XW = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0], (11, 1))
UW = np.tile([0.0, 1.0], (10, 1))


@pytest.mark.parametrize(
    "call, name",
    [
        # Used to abort the process (SIGABRT, "memory allocation failed").
        (lambda vi: craneopt.optimize(vi, X, XW, UW, Q8, R2, max_iterations=10**9), "max_iterations"),
        (lambda vi: craneopt.RecedingHorizonController(vi, Q8, R2, horizon_steps=10**9), "horizon_steps"),
        # Used to raise PanicException (a BaseException).
        (lambda vi: craneopt.optimize(vi, X, XW, UW, Q8, R2, budget_s=1.85e19), "budget_s"),
        (lambda vi: craneopt.optimize(vi, X, XW, UW, Q8, R2, max_iterations=2**62), "max_iterations"),
        (lambda vi: craneopt.RecedingHorizonController(vi, Q8, R2, budget_s=1e300), "budget_s"),
        (lambda vi: craneopt.RecedingHorizonController(vi, Q8, R2, max_iterations=2**64), "max_iterations"),
        # Used to raise OverflowError.
        (lambda vi: craneopt.optimize(vi, X, XW, UW, Q8, R2, armijo_max_steps=2**80), "armijo_max_steps"),
        (lambda vi: craneopt.MidpointVI(vi.system, dt=0.1, max_iterations=-1), "max_iterations"),
        (lambda vi: craneopt.dare(Q8 * 0.5, np.zeros((8, 2)), Q8, R2, max_iterations=10**30), "max_iterations"),
        (lambda vi: craneopt.PlanarCrane(mass=10**400), "mass"),
    ],
)
def test_absurd_sizes_raise_value_error(vi, call, name: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=f"^{name}: "):
        call(vi)


def test_budget_setter_is_bounded(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q8, R2, budget_s=0.1)
    for b in (1.85e19, float("inf"), float("nan"), 0.0, -1.0):
        with pytest.raises(ValueError, match="^budget_s: "):
            ctrl.budget_s = b
    with pytest.raises(TypeError, match="^budget_s: must be a real number, not str"):
        ctrl.budget_s = "1"  # type: ignore[assignment]
    assert ctrl.budget_s == 0.1
    ctrl.budget_s = 1e9
    assert ctrl.budget_s == 1e9
    ctrl.budget_s = None
    assert ctrl.budget_s is None


@pytest.mark.parametrize(
    "value, what",
    [
        ("0.1", "str"),
        (True, "bool"),
        (1 + 0j, "complex"),
        (np.complex128(0.1), "complex128"),
        (None, "NoneType"),
        (np.array([0.1]), "ndarray"),
        (object(), "object"),
    ],
)
def test_wrong_scalar_types_name_the_argument(crane, value, what: str) -> None:  # type: ignore[no-untyped-def]
    msg = f"must be a real number, not {what}$"
    with pytest.raises(TypeError, match=f"^mass: {msg}"):
        craneopt.PlanarCrane(mass=value)
    with pytest.raises(TypeError, match=f"^dt: {msg}"):
        craneopt.MidpointVI(crane, dt=value)
    with pytest.raises(TypeError, match=f"^tolerance: {msg}"):
        craneopt.dare(Q8 * 0.5, np.zeros((8, 2)), Q8, R2, tolerance=value)


def test_real_scalars_of_any_real_type_are_accepted(crane) -> None:  # type: ignore[no-untyped-def]
    for mass in (1, np.int8(1), np.uint16(1), np.float32(1.0), np.float64(1.0), 1.0):
        assert craneopt.PlanarCrane(mass=mass).mass == 1.0
    vi = craneopt.MidpointVI(crane, dt=0.1, max_iterations=np.int64(7))
    assert vi.max_iterations == 7
    for bad_int, what in ((7.0, "float"), (True, "bool"), ("7", "str")):
        with pytest.raises(TypeError, match=f"^max_iterations: must be an integer, not {what}$"):
            craneopt.MidpointVI(crane, dt=0.1, max_iterations=bad_int)
    with pytest.raises(TypeError, match="^warm_start: must be a bool, not int$"):
        craneopt.RecedingHorizonController(vi, Q8, R2, warm_start=1)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="^methods: "):
        craneopt.optimize(vi, X, XW, UW, Q8, R2, methods="newton")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="^vi: must be a MidpointVI, RK4 or ExplicitEuler, not PlanarCrane$"):
        craneopt.optimize(crane, X, XW, UW, Q8, R2)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "x, what",
    [
        (X + 0j, r"dtype complex128 \(complex\)"),
        (X.astype(bool), r"dtype bool \(bool\)"),
        (X.astype(object), r"dtype object \(object\)"),
        (X.astype(str), r"\(string\)"),
        ([str(v) for v in X], r"\(string\)"),
        ([complex(v) for v in X], r"\(complex\)"),
        ([True] * 8, r"\(bool\)"),
        (None, r"\(object\)"),
        (np.ma.masked_array(X, mask=[1, 0, 0, 0, 0, 0, 0, 0]), "masked arrays are not accepted"),
        (np.ma.masked_array(X), "masked arrays are not accepted"),
    ],
)
def test_non_real_arrays_are_refused(vi, x, what: str) -> None:  # type: ignore[no-untyped-def]
    # The imaginary part or the mask is never dropped silently (no ComplexWarning either).
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(TypeError, match=f"^x: .*{what}"):
            vi.step(x, U)
        with pytest.raises(TypeError, match=f"^x0: .*{what}"):
            vi.rollout(x, np.array([U]))


def test_integer_arrays_and_lists_are_real(vi) -> None:  # type: ignore[no-untyped-def]
    x = np.array([0, 0, 0, 1, 0, 0, 0, 0])
    for xi in (x, x.astype(np.int8), x.astype(np.uint64), [0, 0, 0, 1, 0, 0, 0, 0]):
        np.testing.assert_array_equal(vi.step(xi, [0, 1]), vi.step(x.astype(float), [0.0, 1.0]))
    with pytest.raises(ValueError, match="^x: cannot be read as an array"):
        vi.step([[0.0, 1.0], [2.0]], U)


def test_overflowing_inputs_raise_instead_of_returning_inf(vi) -> None:  # type: ignore[no-untyped-def]
    A = np.tile(np.eye(8), (4, 1, 1))
    A[1, 0, 0] = 1.7e308
    B = np.tile(np.vstack([np.zeros((6, 2)), np.eye(2)]), (4, 1, 1))
    with pytest.raises(craneopt.LqrError):
        craneopt.tv_lqr(A, B, Q8, R2, Q8)
    with pytest.raises(craneopt.ConvergenceError):
        vi.second_order(X, np.array([0.05, 1e154]), np.ones(8))
    with pytest.raises(craneopt.ConvergenceError):
        vi.linearize(X, np.array([1e200, 1.0]))
    # The tracking cost of a 1e300 reference overflows: an error, not cost = inf.
    Xr = XW.copy()
    Xr[:, 0] = 1e300
    with pytest.raises(craneopt.ConvergenceError, match="not finite"):
        craneopt.optimize(vi, X, Xr, UW, Q8, R2, max_iterations=2)


def test_controller_validates_the_input_window_like_optimize(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q8, R2, horizon_steps=10)
    for r in (-1.0, 0.0):
        Ub = UW.copy()
        Ub[3, 1] = r
        with pytest.raises(ValueError, match=r"^U_ref_window\[3\]: string length"):
            ctrl.step(X, XW, Ub, u_now=U)
        with pytest.raises(ValueError, match=r"^U_ref\[3\]: string length"):
            craneopt.optimize(vi, X, XW, Ub, Q8, R2)


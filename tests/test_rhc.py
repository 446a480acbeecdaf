"""RecedingHorizonController: the Algorithm 1 step semantics through Python."""

from __future__ import annotations

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED

DT, N = 0.1, 10


def reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A slow sideways move of the mass: X_ref (len(t), 8), U_ref (len(t)-1, 2)."""
    xm = 0.2 * np.sin(0.5 * t)
    X = np.zeros((len(t), 8))
    X[:, 0], X[:, 2], X[:, 3] = xm, xm, 1.0
    return X, X[1:, 2:4].copy()


@pytest.fixture
def vi(crane):  # type: ignore[no-untyped-def]
    return craneopt.MidpointVI(crane, dt=DT)


def test_first_call_needs_u_now(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=N, budget_s=None)
    X, U = reference(DT * np.arange(1, N + 2))
    with pytest.raises(ValueError, match="u_now"):
        ctrl.step(np.array([0, 0, 0, 1.0, 0, 0, 0, 0]), X, U)
    assert ctrl.last_solution is None


def test_cold_step_is_optimize_of_the_predicted_window(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(
        vi, Q_SEED, R_SEED, horizon_steps=N, budget_s=None, tolerance=1e-6, warm_start=False
    )
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    X, U = reference(DT * np.arange(1, N + 2))
    u_now = np.array([0.01, 1.0])
    u_next = ctrl.step(x, X, U, u_now=u_now)
    x_pred = vi.step(x, u_now)
    np.testing.assert_array_equal(ctrl.predicted_state, x_pred)
    sol = craneopt.optimize(vi, x_pred, X, U, Q_SEED, R_SEED, tolerance=1e-6, max_iterations=100)
    np.testing.assert_allclose(u_next, sol.U[0], rtol=0, atol=1e-12)
    last = ctrl.last_solution
    assert last is not None and last.status == craneopt.Status.CONVERGED
    np.testing.assert_allclose(last.X, sol.X, atol=1e-12)
    assert ctrl.last_start_was_cold


def test_closed_loop_tracks_with_warm_and_cold_starts(vi) -> None:  # type: ignore[no-untyped-def]
    results = {}
    for warm in (True, False):
        ctrl = craneopt.RecedingHorizonController(
            vi, Q_SEED, R_SEED, horizon_steps=N, budget_s=None, tolerance=1e-6, warm_start=warm
        )
        x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, -0.5 * DT * vi.system.mass * 9.81, 0.0, 0.0])
        u = np.array([0.0, 1.0])
        errs, iters = [], []
        for k in range(40):
            X, U = reference(DT * np.arange(k + 1, k + N + 2))
            u_next = ctrl.step(x, X, U, u_now=u if k == 0 else None)
            x = vi.step(x, u)  # the plant applies u_now over [t_k, t_k+1]
            u = u_next
            errs.append(abs(x[0] - reference(np.array([DT * (k + 1)]))[0][0, 0]))
            iters.append(ctrl.last_solution.iterations)
        worst = np.max(errs[10:])  # NaN-propagating, unlike max()
        assert worst < 0.02, f"warm={warm}: tracking error {worst}"
        results[warm] = (errs, iters)
        assert ctrl.last_start_was_cold is (not warm)
    # Warm starts need no more iterations in total than the paper's cold starts.
    assert sum(results[True][1]) <= sum(results[False][1])


def test_time_limited_steps_still_return_inputs(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=N, budget_s=1e-9)
    X, U = reference(DT * np.arange(1, N + 2))
    u = ctrl.step(np.array([0, 0, 0, 1.0, 0, 0, 0, 0]), X, U, u_now=np.array([0.0, 1.0]))
    assert u.shape == (2,) and np.all(np.isfinite(u))
    assert ctrl.last_solution.status == craneopt.Status.TIME_LIMIT
    ctrl.budget_s = None
    ctrl.step(np.array([0, 0, 0, 1.0, 0, 0, 0, 0]), X, U)
    assert ctrl.last_solution.status != craneopt.Status.TIME_LIMIT


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"horizon_steps": 0}, "horizon_steps"),
        ({"budget_s": -0.1}, "budget_s"),
        ({"tolerance": -1.0}, "tolerance"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"Q": np.eye(8) * -1}, "Q"),
        ({"R": np.eye(3)}, "R"),
    ],
)
def test_bad_construction(vi, kwargs: dict, name: str) -> None:  # type: ignore[no-untyped-def]
    args = {"Q": Q_SEED, "R": R_SEED, **kwargs}
    with pytest.raises(ValueError, match=name):
        craneopt.RecedingHorizonController(vi, **args)


def test_bad_window_shapes(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=N)
    X, U = reference(DT * np.arange(1, N + 2))
    x = np.array([0, 0, 0, 1.0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="X_ref_window"):
        ctrl.step(x, X[:-1], U, u_now=U[0])
    with pytest.raises(ValueError, match="U_ref_window"):
        ctrl.step(x, X, U[:-1], u_now=U[0])
    with pytest.raises(ValueError, match="x_est"):
        ctrl.step(x[:5], X, U, u_now=U[0])
    with pytest.raises(ValueError, match="u_now"):
        ctrl.step(x, X, U, u_now=np.array([0.0, np.nan]))

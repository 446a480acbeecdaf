"""optimize() against the reference optimizer runs, and the anytime contract."""

from __future__ import annotations

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED, load

CASES = load("window_opt.json")["cases"]


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def solve_case(case: dict, crane: craneopt.PlanarCrane, **kw) -> craneopt.Solution:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=case["dt"])
    return craneopt.optimize(
        vi, np.array(case["X0"]), np.array(case["Xref"]), np.array(case["Uref"]),
        Q_SEED, R_SEED, U_init=np.array(case["U_init"]),
        armijo_alpha=case["armijo_alpha"], armijo_beta=case["armijo_beta"],
        armijo_max_steps=case["armijo_max_iterations"], **{"tolerance": case["descent_tolerance"], **kw},
    )


def rollout_error(vi: craneopt.MidpointVI, sol: craneopt.Solution) -> float:
    return float(np.max(np.abs(vi.rollout(sol.X[0], sol.U) - sol.X)))


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_matches_reference_run(case: dict, crane: craneopt.PlanarCrane) -> None:
    sol = solve_case(case, crane)
    ref = case["iterations"]
    assert len(sol.history) == len(ref)
    for mine, theirs in zip(sol.history, ref):
        assert mine.requested_method == theirs["requested_method"]
        assert mine.method == theirs["methods_tried"][-1]
        assert rel(mine.cost, theirs["cost"]) < 1e-8
        assert rel(mine.dcost, theirs["dcost"]) < 1e-8
        assert mine.armijo_exponent == theirs["armijo_m"]
    assert sol.status == craneopt.Status.CONVERGED and sol.converged == case["converged"]
    assert rel(sol.cost, case["final_cost"]) < 1e-9
    assert sol.iterations == sum(1 for it in ref if it["armijo_m"] is not None)
    assert np.max(np.abs(sol.X - np.array(case["X_final"]))) < 1e-8
    assert np.max(np.abs(sol.U - np.array(case["U_final"]))) < 1e-8
    assert rollout_error(craneopt.MidpointVI(crane, dt=case["dt"]), sol) < 1e-10
    assert sol.K.shape == (case["N"], 2, 8) and sol.has_gains


def test_cost_decreases_and_newton_converges_fast(crane: craneopt.PlanarCrane) -> None:
    case = CASES[3]
    sol = solve_case(case, crane, tolerance=1e-12, max_iterations=20)
    costs = [h.cost for h in sol.history]
    assert all(b < a for a, b in zip(costs, costs[1:]))
    d = [abs(h.dcost) for h in sol.history]
    print("\n|dcost| per iteration:", " ".join(f"{v:.2e}" for v in d))
    # Quadratic convergence of the Newton tail: each |dcost| is at most a modest multiple
    # of the square of the one before (dcost ~ |step|^2, so the ratio tests |e_{k+1}| ~ |e_k|^2).
    newton = [v for h, v in zip(sol.history, d) if h.method == "newton" and v > 1e-20]
    assert len(newton) >= 3
    for a, b in zip(newton, newton[1:]):
        assert b < 10 * a**1.8 + 1e-14


@pytest.mark.parametrize("max_iterations", [1, 2])
def test_iteration_cap_returns_feasible_trajectory(crane, max_iterations: int) -> None:  # type: ignore[no-untyped-def]
    case = CASES[0]
    sol = solve_case(case, crane, max_iterations=max_iterations)
    assert sol.status == craneopt.Status.MAX_ITERATIONS and not sol.converged
    assert sol.iterations == max_iterations
    assert rel(sol.history[max_iterations - 1].cost_after, case["iterations"][max_iterations]["cost"]) < 1e-8
    assert rollout_error(craneopt.MidpointVI(crane, dt=case["dt"]), sol) < 1e-10


def test_tiny_budget_returns_projected_initial_iterate(crane) -> None:  # type: ignore[no-untyped-def]
    case = CASES[2]
    sol = solve_case(case, crane, budget_s=1e-9)
    assert sol.status == craneopt.Status.TIME_LIMIT
    assert sol.iterations == 0
    np.testing.assert_allclose(sol.X, np.array(case["X_init"]), atol=1e-9)
    np.testing.assert_allclose(sol.cost, case["initial_cost"], rtol=1e-9)
    assert rollout_error(craneopt.MidpointVI(crane, dt=case["dt"]), sol) < 1e-10


def test_real_clock_budget_is_respected_with_slack(crane) -> None:  # type: ignore[no-untyped-def]
    case = CASES[2]
    full = solve_case(case, crane, tolerance=1e-14, max_iterations=50)
    budget = max(full.solve_time_s / 3, 2e-4)
    sol = solve_case(case, crane, tolerance=1e-14, max_iterations=50, budget_s=budget)
    assert sol.solve_time_s < budget + 0.05  # one projection of overrun, plus a noisy machine
    assert sol.status in (craneopt.Status.TIME_LIMIT, craneopt.Status.LINE_SEARCH_FAILED, craneopt.Status.CONVERGED)
    assert rollout_error(craneopt.MidpointVI(crane, dt=case["dt"]), sol) < 1e-10


def test_fail_then_succeed_reports_each_status(crane) -> None:  # type: ignore[no-untyped-def]
    case = CASES[0]
    assert solve_case(case, crane, budget_s=1e-9).status == craneopt.Status.TIME_LIMIT
    assert solve_case(case, crane).status == craneopt.Status.CONVERGED


@pytest.mark.parametrize(
    "change, name",
    [
        ({"X_ref": np.zeros((20, 8))}, "X_ref"),
        ({"U_ref": np.zeros((20, 3))}, "U_ref"),
        ({"U_init": np.ones((19, 2))}, "U_init"),
        ({"X_ref": np.full((21, 8), np.nan)}, "X_ref"),
        ({"Q": -np.eye(8)}, "Q"),
        ({"R": np.zeros((2, 2))}, "R"),
        ({"Qf": np.eye(8) + np.eye(8, k=2)}, "Qf"),
        ({"budget_s": -1.0}, "budget_s"),
        ({"budget_s": 0.0}, "budget_s"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"methods": ("steepest", "newtn")}, "methods"),
        ({"armijo_beta": 1.5}, "armijo_beta"),
        ({"projection_R": -np.eye(2)}, "projection_R"),
        ({"x0": np.zeros(8)}, "x0"),
    ],
)
def test_bad_arguments_raise_value_error(crane, change: dict, name: str) -> None:  # type: ignore[no-untyped-def]
    case = CASES[0]
    args = {
        "x0": np.array(case["X0"]), "X_ref": np.array(case["Xref"]), "U_ref": np.array(case["Uref"]),
        "Q": Q_SEED, "R": R_SEED,
    }
    args.update(change)
    vi = craneopt.MidpointVI(crane, dt=case["dt"])
    with pytest.raises(ValueError, match=name):
        craneopt.optimize(vi, **args)

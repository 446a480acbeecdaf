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
    # The reference's Newton starting points exactly (it re-solves every stage before
    # linearizing): the run then matches to round-off.
    sol = solve_case(case, crane, resolve_stages=True)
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


def test_budget_stop_returns_an_iterate_of_the_unbudgeted_run(crane) -> None:  # type: ignore[no-untyped-def]
    """Wherever the wall clock stops the solve, the answer is the k-th iterate of the same
    solve without a budget (k = its iteration count): bit for bit the solution of the
    iteration cap k, with a cost between the initial and the converged cost, and the rollout
    of its inputs. The assertions hold for every k, so they do not depend on the machine's
    speed or load (the overrun of the budget is measured in benches/bench_anytime.py)."""
    case = CASES[2]
    vi = craneopt.MidpointVI(crane, dt=case["dt"])
    full = solve_case(case, crane)
    assert full.status == craneopt.Status.CONVERGED and full.iterations >= 3
    capped = {k: solve_case(case, crane, max_iterations=k) for k in range(1, full.iterations + 1)}
    # budgets from far below one projection to a few times the whole solve, and 30 s
    budgets = np.r_[1e-9, np.geomspace(1e-6, 3 * full.solve_time_s, 30), 30.0]
    stops = []
    for budget in budgets:
        sol = solve_case(case, crane, budget_s=float(budget))
        k = sol.iterations
        stops.append((k, sol.status.name[0]))
        assert sol.status in (craneopt.Status.TIME_LIMIT, craneopt.Status.CONVERGED)
        if sol.status == craneopt.Status.CONVERGED:
            assert k == full.iterations
            np.testing.assert_array_equal(sol.U, full.U)
        elif k == 0:  # stopped before the first step: the projected initial guess
            np.testing.assert_allclose(sol.X, np.array(case["X_init"]), atol=1e-9)
            assert sol.cost == full.history[0].cost
        else:
            np.testing.assert_array_equal(sol.X, capped[k].X)
            np.testing.assert_array_equal(sol.U, capped[k].U)
            assert sol.cost == full.history[k - 1].cost_after
        # the history is the unbudgeted one's, up to an iteration the clock interrupted
        for mine, ref in zip(sol.history[:k], full.history):
            assert (mine.cost, mine.dcost, mine.method, mine.armijo_exponent) == \
                (ref.cost, ref.dcost, ref.method, ref.armijo_exponent)
        assert full.cost <= sol.cost <= case["initial_cost"] * (1 + 1e-12)
        assert rollout_error(vi, sol) < 1e-10
    print("\niterations at each budget:", stops)
    # 1 ns stops at the initial iterate; 30 s on a millisecond solve lets it converge
    assert stops[0] == (0, "T") and stops[-1] == (full.iterations, "C")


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

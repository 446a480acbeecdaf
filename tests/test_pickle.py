"""Every compiled class pickles and deep-copies; a controller keeps its warm-start state."""

from __future__ import annotations

import copy
import multiprocessing as mp
import pickle
from typing import Any

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED

X0 = np.array([0.02, -0.01, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def window(k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The superellipse reference window starting at period k (N = n)."""
    ref = craneopt.Superellipse()
    t = 0.1 * (k + 1 + np.arange(n + 1))
    return ref.window(t)


def same_solution(a: Any, b: Any, same_solve: bool = True) -> None:
    """a and b are equal bit for bit (`same_solve`: copies of one solve, so their solve
    times are equal too; otherwise two solves of the same problem)."""
    for name in ("X", "U", "K"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("cost", "initial_cost", "iterations", "has_gains", "status"):
        assert getattr(a, name) == getattr(b, name), name
    if same_solve:
        assert a.solve_time_s == b.solve_time_s
    assert np.array_equal(a.dcost, b.dcost, equal_nan=True)
    assert [repr(r) for r in a.history] == [repr(r) for r in b.history]
    for ra, rb in zip(a.history, b.history, strict=True):
        for f in ("cost", "method", "requested_method", "armijo_exponent", "cost_after", "trials"):
            assert getattr(ra, f) == getattr(rb, f)
        assert np.array_equal(ra.dcost, rb.dcost, equal_nan=True)


@pytest.fixture
def vi():  # type: ignore[no-untyped-def]
    crane = craneopt.PlanarCrane(mass=0.2, gravity=9.7, damping=0.03, robot_height=1.1)
    return craneopt.MidpointVI(crane, dt=0.1, tolerance=1e-11, max_iterations=40)


@pytest.mark.parametrize("clone", [lambda o: pickle.loads(pickle.dumps(o)), copy.deepcopy,
                                   copy.copy, lambda o: pickle.loads(pickle.dumps(o, 2))])
def test_every_class_round_trips(vi, clone) -> None:  # type: ignore[no-untyped-def]
    crane = vi.system
    c2 = clone(crane)
    assert (c2.mass, c2.gravity, c2.damping, c2.robot_height) == (0.2, 9.7, 0.03, 1.1)
    vi2 = clone(vi)
    assert (vi2.dt, vi2.tolerance, vi2.max_iterations) == (0.1, 1e-11, 40)
    u = np.array([0.03, 1.0])
    assert np.array_equal(vi2.step(X0, u), vi.step(X0, u))

    _, info = vi.step_info(X0, u)
    info2 = clone(info)
    assert np.array_equal(info2.multipliers, info.multipliers)
    assert (info2.iterations, info2.residual) == (info.iterations, info.residual)

    for status in (craneopt.Status.CONVERGED, craneopt.Status.MAX_ITERATIONS,
                   craneopt.Status.TIME_LIMIT, craneopt.Status.LINE_SEARCH_FAILED):
        assert clone(status) == status

    X_ref, U_ref = window(0, 12)
    sol = craneopt.optimize(vi, X0, X_ref, U_ref, Q_SEED, R_SEED, max_iterations=5)
    assert len(sol.history) > 1
    same_solution(clone(sol), sol)
    rec = clone(sol.history[1])
    assert (rec.cost, rec.method, rec.armijo_exponent) == (
        sol.history[1].cost, sol.history[1].method, sol.history[1].armijo_exponent)

    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=12,
                                              budget_s=0.25, max_iterations=7)
    ctrl2 = clone(ctrl)
    assert (ctrl2.horizon_steps, ctrl2.budget_s, ctrl2.last_solution) == (12, 0.25, None)


def test_controller_mid_run_continues_bit_for_bit(vi) -> None:  # type: ignore[no-untyped-def]
    """A controller pickled (or deep-copied) after some steps takes the same next steps."""
    n = 15
    kwargs = dict(horizon_steps=n, budget_s=None, tolerance=1e-12, max_iterations=3)
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, **kwargs)
    x = X0.copy()
    u = np.array([0.0, 1.0])
    for k in range(3):
        X, U = window(k, n)
        u_next = ctrl.step(x, X, U, u_now=u if k == 0 else None)
        x = vi.step(x, u)
        u = u_next
    assert not ctrl.last_start_was_cold  # it is warm-starting: the state matters
    clones = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    for c in clones:
        same_solution(c.last_solution, ctrl.last_solution)
        assert np.array_equal(c.predicted_state, ctrl.predicted_state)
    # A fresh controller (same configuration, no state) would start cold and differ.
    fresh = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, **kwargs)
    for k in range(3, 6):
        X, U = window(k, n)
        u_ref = ctrl.step(x, X, U)
        for c in clones:
            assert np.array_equal(c.step(x, X, U), u_ref)
            same_solution(c.last_solution, ctrl.last_solution, same_solve=False)
            assert c.last_solution.iterations > 0
            assert c.last_start_was_cold == ctrl.last_start_was_cold
        if k == 3:
            u_fresh = fresh.step(x, X, U, u_now=u)
            assert not np.array_equal(u_fresh, u_ref)
        x = vi.step(x, u)
        u = u_ref


def _remote_step(payload: bytes) -> tuple[bytes, bytes]:
    """In a worker process: unpickle a controller and a window, step it, pickle back."""
    ctrl, x, X, U = pickle.loads(payload)
    u = ctrl.step(x, X, U)
    return pickle.dumps(u), pickle.dumps(ctrl.last_solution)


def test_pickles_cross_a_process_pool(vi) -> None:  # type: ignore[no-untyped-def]
    n = 10
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=n,
                                              budget_s=None, max_iterations=4)
    X, U = window(0, n)
    ctrl.step(X0, X, U, u_now=np.array([0.0, 1.0]))
    X, U = window(1, n)
    x1 = vi.step(X0, np.array([0.0, 1.0]))
    payload = pickle.dumps((ctrl, x1, X, U))
    with mp.get_context("spawn").Pool(2) as pool:
        results = pool.map(_remote_step, [payload, payload])
    u_local = ctrl.step(x1, X, U)
    for u_bytes, sol_bytes in results:
        assert np.array_equal(pickle.loads(u_bytes), u_local)
        same_solution(pickle.loads(sol_bytes), ctrl.last_solution, same_solve=False)


def test_bad_pickled_state_is_a_value_error(vi) -> None:  # type: ignore[no-untyped-def]
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=5)
    fn, (state,) = ctrl.__reduce__()
    state = dict(state)
    state["state"] = dict(state["state"], x=[0.0] * 3)
    with pytest.raises(ValueError):
        fn(state)
    with pytest.raises(ValueError, match="status"):
        craneopt.Solution._from_state(((8, 2), [0.0] * 16, [0.0] * 2, [0.0] * 16,
                                       ("NOPE", 0, 0, 0.0, 0.0, 0.0, 0, (0, 0), False), []))
    with pytest.raises(ValueError, match="inconsistent"):
        craneopt.Solution._from_state(((12, 3), [0.0] * 16, [0.0] * 2, [0.0] * 16,
                                       ("CONVERGED", 0, 0, 0.0, 0.0, 0.0, 0, (0, 0), False), []))


def test_controller_after_a_fallback_keeps_its_plan(vi) -> None:  # type: ignore[no-untyped-def]
    """The fallback state (the last plan, its next index, the fallback kind) is pickled: a
    restored controller degrades and recovers exactly like the original."""
    n = 10
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=n,
                                              max_iterations=3)
    X, U = window(0, n)
    ctrl.step(X0, X, U, u_now=np.array([0.0, 1.0]))
    # u_now jumps the robot 50 m: the prediction fails, the step returns the plan's input.
    jump = np.array([50.0, 0.5])
    u_fb = ctrl.step(X0, X, U, u_now=jump)
    assert ctrl.last_fallback == "prediction_failed:shifted_plan"
    clones = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    for c in clones:
        assert c.last_fallback == ctrl.last_fallback and c.last_solution is None
    # The next fallback takes the plan's following input (the index is state) ...
    u_fb2 = ctrl.step(X0, X, U, u_now=jump)
    assert not np.array_equal(u_fb2, u_fb)
    # ... and the recovery starts cold from the reference.
    u_rec = ctrl.step(X0, X, U)
    for c in clones:
        assert np.array_equal(c.step(X0, X, U, u_now=jump), u_fb2)
        assert np.array_equal(c.step(X0, X, U), u_rec)
        assert c.last_fallback is None and c.last_start_was_cold

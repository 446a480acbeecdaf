"""Worker threads of one solve (issue 15): ``threads=`` on ``optimize`` and
``RecedingHorizonController`` gives bit-identical results for any count, is validated with
errors naming it, and is pickled with the controller; ``resolve_stages=`` (trep's re-solve of
every stage before linearizing) agrees with the default within the integrator's Newton
tolerance."""

from __future__ import annotations

import copy
import pickle

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED

DT = 1 / 30


def window(n: int, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A lateral sweep with a string change (not the superellipse), N stages at 30 Hz."""
    t = t0 + DT * np.arange(n + 1)
    X = np.zeros((n + 1, 8))
    X[:, 0] = X[:, 2] = 0.3 * np.sin(0.7 * t)
    X[:, 3] = 1.0 + 0.05 * np.cos(0.4 * t)
    X[:, 1] = 1.0 - X[:, 3]
    return X, X[1:, 2:4].copy()


def solution_arrays(sol: craneopt.Solution) -> list[np.ndarray]:
    return [sol.X, sol.U, sol.K, np.array([sol.cost, sol.dcost, sol.iterations])]


@pytest.mark.parametrize("resolve", [False, True])
def test_optimize_is_bit_identical_for_any_thread_count(crane, resolve: bool) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=DT)
    n = 450  # above the threshold (200 stages), several chunks
    X, U = window(n)
    x0 = X[0].copy()
    x0[0] += 0.05
    x0[2] += 0.05
    sols = [craneopt.optimize(vi, x0, X, U, Q_SEED, R_SEED, tolerance=1e-9, threads=t,
                              resolve_stages=resolve) for t in (1, 2, 3)]
    assert sols[0].status == craneopt.Status.CONVERGED
    assert sols[0].iterations >= 2
    for other in sols[1:]:
        for a, b in zip(solution_arrays(sols[0]), solution_arrays(other), strict=True):
            assert np.array_equal(a, b)
        assert [r.cost for r in other.history] == [r.cost for r in sols[0].history]


def test_resolve_stages_agrees_within_the_newton_tolerance(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=DT)
    X, U = window(60)
    x0 = X[0] + np.array([0.03, 0, 0.03, 0, 0, 0, 0, 0])
    fast = craneopt.optimize(vi, x0, X, U, Q_SEED, R_SEED, tolerance=1e-10)
    exact = craneopt.optimize(vi, x0, X, U, Q_SEED, R_SEED, tolerance=1e-10, resolve_stages=True)
    assert fast.status == exact.status == craneopt.Status.CONVERGED
    assert fast.iterations == exact.iterations
    # The roots differ within the VI's Newton tolerance (residual 1e-10): so do the optima.
    assert np.max(np.abs(fast.X - exact.X)) < 1e-8
    assert np.max(np.abs(fast.U - exact.U)) < 1e-8
    assert fast.cost == pytest.approx(exact.cost, rel=1e-10)
    assert not np.array_equal(fast.X, exact.X)  # the option does change the computation


def test_controller_is_bit_identical_for_any_thread_count_and_pickles_threads(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=DT)
    n = 260
    plans = []
    for threads in (1, 2, 3):
        ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=n,
                                                  threads=threads)
        assert ctrl.threads == threads and ctrl.resolve_stages is False
        x = window(n)[0][0]
        u = window(n)[1][0]
        out = []
        for k in range(6):
            X, U = window(n, t0=(k + 1) * DT)
            u_next = ctrl.step(x, X, U, u_now=u)
            out.append(u_next)
            x = vi.step(x, u)
            u = u_next
        last = ctrl.last_solution
        assert last is not None
        plans.append((np.array(out), last.U.copy()))
        if threads == 2:
            for clone in (pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)):
                assert clone.threads == 2
                X, U = window(n, t0=7 * DT)
                assert np.array_equal(clone.step(x, X, U, u_now=u),
                                      copy.deepcopy(ctrl).step(x, X, U, u_now=u))
    for other in plans[1:]:
        assert np.array_equal(other[0], plans[0][0])
        assert np.array_equal(other[1], plans[0][1])
    exact = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, resolve_stages=True)
    assert exact.resolve_stages is True
    assert pickle.loads(pickle.dumps(exact)).resolve_stages is True


@pytest.mark.parametrize("bad, error", [(0, ValueError), (65, ValueError), (-1, ValueError),
                                        (1.0, TypeError), ("2", TypeError), (True, TypeError),
                                        (None, TypeError)])
def test_bad_threads_are_named(crane, bad: object, error: type[Exception]) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=DT)
    X, U = window(10)
    with pytest.raises(error, match="threads"):
        craneopt.optimize(vi, X[0], X, U, Q_SEED, R_SEED, threads=bad)  # type: ignore[arg-type]
    with pytest.raises(error, match="threads"):
        craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, threads=bad)  # type: ignore[arg-type]


def test_bad_resolve_stages_is_named(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=DT)
    X, U = window(10)
    with pytest.raises(TypeError, match="resolve_stages"):
        craneopt.optimize(vi, X[0], X, U, Q_SEED, R_SEED, resolve_stages=1)  # type: ignore[arg-type]



def _spatial_vi() -> tuple[object, np.ndarray, np.ndarray]:
    """The spatial crane's VI; the robot and the mass moved 5 cm in x (on the string)."""
    vi = craneopt.MidpointVI(craneopt.SpatialCrane(), dt=DT)
    x0 = np.zeros(12)
    x0[5] = 1.0
    start = x0.copy()
    start[[0, 3]] += 0.05
    return vi, start, np.array([0.0, 0.0, 1.0])


def _planar_rk4() -> tuple[object, np.ndarray, np.ndarray]:
    """The planar crane's RK4 (minimal coordinates); the string 0.05 rad off the vertical."""
    rk = craneopt.RK4(craneopt.PlanarCrane(), dt=DT, substeps=2)
    return rk, np.array([0.05, 0.0, 0.0, 1.0, 0.0, 0.0]), np.array([0.0, 1.0])


def _frames_cart_pendulum() -> tuple[object, np.ndarray, np.ndarray]:
    """A frames system: a pendulum on a kinematic cart with a joint torque input."""
    from craneopt import frames as tf

    system = tf.System()
    system.import_frames([
        tf.tx("xc", name="cart", kinematic=True), [
            tf.rz("th", name="joint"), [tf.ty(-0.5, name="bob", mass=0.3)]]])
    tf.Gravity(system, (0, -9.81, 0))
    tf.Damping(system, 0.02)
    tf.ConfigForce(system, "th", "torque")
    # x = [th, xc, p_th, v_xc], u = [torque, xc]; the pendulum 0.05 rad off the vertical.
    return craneopt.MidpointVI(system, dt=DT), np.array([0.05, 0, 0, 0]), np.zeros(2)


@pytest.mark.parametrize("make", [_spatial_vi, _planar_rk4, _frames_cart_pendulum],
                         ids=["spatial-vi", "planar-rk4", "frames"])
def test_other_systems_are_bit_identical_for_any_thread_count(make) -> None:  # type: ignore[no-untyped-def]
    """The same property on every kind of model: the team runs the same per-stage calls of
    whatever system it is given (the stage data differ in size and layout)."""
    model, start, u_rest = make()
    n = 320  # above the threshold (200 stages)
    t = DT * (np.arange(n) + 1)
    U = u_rest + 0.1 * np.sin(np.outer(t, 0.5 + 0.3 * np.arange(len(u_rest))))
    X = model.rollout(start, U)
    if isinstance(model, craneopt.RK4):
        X = np.array([model.output(x) for x in X])  # the cost is on the crane's output
    Q, R = np.eye(X.shape[1]), 0.1 * np.eye(len(u_rest))
    # The reference is the rollout from `start` of U shifted: the solve has work to do.
    U_ref = U + 0.02
    sols = [craneopt.optimize(model, start, X, U_ref, Q, R, tolerance=1e-9, threads=k)
            for k in (1, 2, 3)]
    assert sols[0].status == craneopt.Status.CONVERGED
    assert sols[0].iterations >= 2
    for other in sols[1:]:
        for a, b in zip(solution_arrays(sols[0]), solution_arrays(other), strict=True):
            assert np.array_equal(a, b)

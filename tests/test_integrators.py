"""The explicit integrators RK4 and ExplicitEuler through the Python API: derivatives and
the output map against finite differences, the rollout against the continuous plant (an
independent solver, scipy), the optimizer and the controller on the output cost, pickling,
limits on their own state, bad input, and ``simulate_rhc(integrator=...)``."""

from __future__ import annotations

import copy
import pickle

import craneopt
import numpy as np
import pytest

CRANE = craneopt.PlanarCrane(mass=0.2, gravity=9.81, damping=0.07, robot_height=1.1)
X = np.array([0.3, -0.8, 0.1, 0.9, 0.25, -0.15])
U = np.array([0.2, 0.85])


def _fd(f, x, h=1e-6):  # type: ignore[no-untyped-def]
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("cls", [craneopt.RK4, craneopt.ExplicitEuler])
def test_derivatives_and_output_vs_finite_differences(cls: type) -> None:
    m = cls(CRANE, 0.05, substeps=3)
    assert (m.nx, m.nu, m.nq, m.ny, m.substeps) == (6, 2, 3, 8, 3)
    assert m.state_names == ("theta", "omega", "xr", "r", "vxr", "vr")
    assert m.output_names == ("xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr")
    A, B = m.linearize(X, U)
    np.testing.assert_allclose(A, _fd(lambda x: m.step(x, U), X), atol=1e-7)
    np.testing.assert_allclose(B, _fd(lambda u: m.step(X, u), U), atol=1e-7)
    z = np.array([0.7, -0.4, 0.2, 0.1, -0.3, 0.5])
    fxx, fxu, fuu = m.second_order(X, U, z)
    np.testing.assert_allclose(fxx, _fd(lambda x: m.linearize(x, U)[0].T @ z, X), atol=1e-6)
    np.testing.assert_allclose(fuu, _fd(lambda u: m.linearize(X, u)[1].T @ z, U), atol=1e-6)
    np.testing.assert_allclose(fxu, _fd(lambda u: m.linearize(X, u)[0].T @ z, U), atol=1e-6)
    # The output: mass position and momentum from the string angle.
    th, om, xr, r, vx, vr = X
    y = m.output(X)
    mass = CRANE.mass
    xm_dot = vx + vr * np.sin(th) + r * om * np.cos(th)
    ym_dot = vr * -np.cos(th) + r * om * np.sin(th)
    expect = [xr + r * np.sin(th), 1.1 - r * np.cos(th), xr, r, mass * xm_dot, mass * ym_dot, vx, vr]
    np.testing.assert_allclose(y, expect, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(m.output_jacobian(X), _fd(m.output, X), atol=1e-8)
    np.testing.assert_allclose(m.state_from_output(y), X, atol=1e-13)


def test_rk4_rollout_matches_the_continuous_plant() -> None:
    pytest.importorskip("scipy")
    from craneopt.plant import continuous_plant

    dt, n = 0.1, 30
    rk = craneopt.RK4(CRANE, dt, substeps=40)
    t = (np.arange(n) + 1) * dt
    Us = np.stack([0.3 * np.sin(1.3 * t), 1.0 - 0.15 * np.sin(0.7 * t)], axis=1)
    y0 = rk.output(np.array([0.2, 0.0, 0.0, 1.0, 0.0, 0.0]))
    plant = continuous_plant(CRANE, dt, y0)
    Xp = plant.rollout(y0, Us)
    Xr = rk.rollout(rk.state_from_output(y0), Us)
    Y = np.array([rk.output(x) for x in Xr])
    np.testing.assert_allclose(Y, Xp, atol=2e-7)


def test_optimize_and_controller_on_the_output_cost() -> None:
    dt, n = 0.1, 12
    ref = craneopt.Superellipse()
    Xr, Ur = ref.window(np.arange(n + 1) * dt)
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1]), 0.1 * np.eye(2)
    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt)
    rk = craneopt.RK4(craneopt.PlanarCrane(), dt, substeps=2)
    x0 = rk.state_from_output(Xr[0])
    sol = craneopt.optimize(rk, x0, Xr, Ur, Q, R, tolerance=1e-10, max_iterations=100)
    assert sol.status == craneopt.Status.CONVERGED
    assert sol.X.shape == (n + 1, 6) and sol.K.shape == (n, 2, 6)
    np.testing.assert_allclose(rk.rollout(x0, sol.U), sol.X, atol=1e-12)
    # Its cost is the tracking cost of the outputs.
    Y = np.array([rk.output(x) for x in sol.X])
    E, EU = Y - Xr, sol.U - Ur
    J = 0.5 * np.einsum("ki,ij,kj->", E, Q, E) + 0.5 * np.einsum("ki,ij,kj->", EU, R, EU)
    assert sol.cost == pytest.approx(J, rel=1e-12)
    # The same problem on the VI: the optimal positions agree to the discretization error.
    sv = craneopt.optimize(vi, Xr[0], Xr, Ur, Q, R, tolerance=1e-10, max_iterations=100)
    assert np.max(np.abs(Y[:, :2] - sv.X[:, :2])) < 5e-3
    # The controller, and its pickled copy, take the same step.
    ctrl = craneopt.RecedingHorizonController(rk, Q, R, horizon_steps=n, budget_s=None)
    u1 = ctrl.step(x0, Xr, Ur, u_now=Ur[0])
    c2 = pickle.loads(pickle.dumps(ctrl))
    c3 = copy.deepcopy(ctrl)
    x1 = rk.step(x0, Ur[0])
    a, b, c = ctrl.step(x1, Xr, Ur), c2.step(x1, Xr, Ur), c3.step(x1, Xr, Ur)
    assert u1.shape == (2,)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_state_limits_apply_to_the_explicit_state() -> None:
    dt, n = 0.1, 15
    ref = craneopt.Superellipse()
    Xr, Ur = ref.window(np.arange(n + 1) * dt)
    rk = craneopt.RK4(craneopt.PlanarCrane(), dt)
    x0 = rk.state_from_output(Xr[0])
    free = craneopt.optimize(rk, x0, Xr, Ur, np.eye(8), 0.01 * np.eye(2), tolerance=1e-8)
    cap = 0.5 * np.max(np.abs(free.X[:, 0]))
    lim = craneopt.Limits(x_lower=[-cap] + [-np.inf] * 5, x_upper=[cap] + [np.inf] * 5)
    # From a start inside the limits (the crane at rest, its inputs held).
    hold = np.tile(x0[2:4], (n, 1))
    sol = craneopt.optimize(rk, x0, Xr, Ur, np.eye(8), 0.01 * np.eye(2), tolerance=1e-8, limits=lim,
                            U_init=hold, max_iterations=200)
    assert sol.max_violation == 0.0
    assert np.max(np.abs(sol.X[:, 0])) <= cap
    with pytest.raises(ValueError, match="x_lower"):
        craneopt.optimize(rk, x0, Xr, Ur, np.eye(8), np.eye(2), limits=craneopt.Limits(x_lower=np.zeros(8)))


def test_pickle_and_bad_input() -> None:
    for m in (craneopt.RK4(CRANE, 0.05, 3), craneopt.ExplicitEuler(CRANE, 0.05)):
        m2 = pickle.loads(pickle.dumps(m))
        assert repr(m2) == repr(m)
        np.testing.assert_array_equal(m2.step(X, U), m.step(X, U))
    with pytest.raises(TypeError, match="system"):
        craneopt.RK4(object(), 0.1)
    with pytest.raises(ValueError, match="substeps"):
        craneopt.RK4(CRANE, 0.1, substeps=0)
    with pytest.raises(ValueError, match="dt"):
        craneopt.ExplicitEuler(CRANE, -0.1)
    rk = craneopt.RK4(CRANE, 0.1)
    with pytest.raises(ValueError, match="x"):
        rk.step(np.zeros(8), U)
    with pytest.raises(ValueError, match="r"):
        rk.step(np.array([0, 0, 0, -1.0, 0, 0]), U)
    with pytest.raises(ValueError, match="y"):
        rk.state_from_output(np.zeros(8))
    Xr, Ur = craneopt.Superellipse().window(np.arange(4) * 0.1)
    with pytest.raises(ValueError, match="X_ref"):
        craneopt.optimize(rk, X, Xr[:, :6], Ur, np.eye(8), np.eye(2))
    with pytest.raises(ValueError, match="Q"):
        craneopt.optimize(rk, X, Xr, Ur, np.eye(6), np.eye(2))
    with pytest.raises(TypeError, match="vi"):
        craneopt.optimize(CRANE, X, Xr, Ur, np.eye(8), np.eye(2))


@pytest.mark.parametrize(("integrator", "substeps"), [("rk4", 1), ("rk4", 3), ("euler", 4)])
def test_simulate_rhc_with_an_explicit_controller_model(integrator: str, substeps: int) -> None:
    crane, ref = craneopt.PlanarCrane(), craneopt.Superellipse()
    kw = {"freq": 10.0, "horizon_steps": 10, "t_final": 3.0, "budget_s": None}
    base = craneopt.simulate_rhc(crane, ref, **kw)
    run = craneopt.simulate_rhc(crane, ref, integrator=integrator, substeps=substeps, **kw)
    assert set(run.statuses) == {"CONVERGED"} and run.fallbacks == 0
    assert run.X.shape == base.X.shape  # the plant's (crane) layout
    # The same task and cost: within a few percent of the VI's closed loop.
    assert run.J_norm == pytest.approx(base.J_norm, rel=0.1)
    with pytest.raises(ValueError, match="integrator"):
        craneopt.simulate_rhc(crane, ref, integrator="rk5", **kw)
    from craneopt import frames as tf

    s = tf.System()
    s.import_frames([tf.tx("xm", name="x-mass"), [tf.ty("ym", name="y-mass", mass=0.1244)],
                     tf.ty(1.0, name="robot_plane"), [tf.tx("xr", name="x-robot", kinematic=True)]])
    tf.Gravity(s, (0, -9.81, 0))
    with pytest.raises(ValueError, match="PlanarCrane, SpatialCrane"):
        craneopt.simulate_rhc(s, craneopt.Superellipse(), integrator="rk4", **kw)

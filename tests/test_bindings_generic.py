"""Every compiled class and function with the 3-D crane: the bindings are written once for
any system, and the sizes follow it.

Independent checks: the planar crane (the 3-D crane restricted to a vertical plane is the
planar one), finite differences of the step, repeated single steps, scipy's DARE, and the
rollout of a solution's own inputs."""

from __future__ import annotations

import copy
import pickle

import craneopt
import numpy as np
import pytest
import scipy.linalg
from conftest import Q_SEED, R_SEED

DT = 0.1
R0 = 0.99
#: Tracking weights of the 3-D crane: the seed's, with the y components added.
Q3 = np.diag([20.0, 20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0])
R3 = np.diag([0.1, 0.1, 0.1])


def spatial_state(xm: float, ym: float, xr: float = 0.0, yr: float = 0.0, r: float = R0,
                  h0: float = 1.0) -> np.ndarray:
    """A state at rest with the string taut (the constraint holds)."""
    zm = h0 - np.sqrt(r**2 - (xm - xr) ** 2 - (ym - yr) ** 2)
    return np.array([xm, ym, zm, xr, yr, r, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture
def vi3() -> craneopt.MidpointVI:
    return craneopt.MidpointVI(craneopt.SpatialCrane(), dt=DT)


@pytest.fixture
def vi2() -> craneopt.MidpointVI:
    return craneopt.MidpointVI(craneopt.PlanarCrane(), dt=DT)


X3 = spatial_state(0.1, 0.05)
U3 = np.array([0.05, -0.02, 0.98])


def test_dimensions_and_names(vi2, vi3) -> None:  # type: ignore[no-untyped-def]
    s = craneopt.SpatialCrane()
    assert (s.nx, s.nu, s.nq) == (12, 3, 6)
    assert s.state_names == ("xm", "ym", "zm", "xr", "yr", "r",
                             "pxm", "pym", "pzm", "vxr", "vyr", "vr")
    assert s.input_names == ("xr", "yr", "r")
    p = craneopt.PlanarCrane
    assert (p.nx, p.nu, p.nq) == (8, 2, 4)
    assert p.state_names == ("xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr")
    assert p.input_names == ("xr", "r")
    for vi in (vi2, vi3):
        sys = vi.system
        assert (vi.nx, vi.nu, vi.nq) == (sys.nx, sys.nu, sys.nq)
        assert vi.state_names == sys.state_names and vi.input_names == sys.input_names
        assert len(vi.state_names) == vi.nx and len(vi.input_names) == vi.nu
    assert isinstance(vi3.system, craneopt.SpatialCrane)


def test_parameters_are_validated_and_kept() -> None:
    s = craneopt.SpatialCrane(mass=0.2, gravity=9.0, damping=0.1, robot_height=1.5)
    assert (s.mass, s.gravity, s.damping, s.robot_height) == (0.2, 9.0, 0.1, 1.5)
    assert repr(s) == "SpatialCrane(mass=0.2, gravity=9, damping=0.1, robot_height=1.5)"
    for kwargs, name in [({"mass": 0.0}, "mass"), ({"damping": -1.0}, "damping"),
                         ({"gravity": float("nan")}, "gravity")]:
        with pytest.raises(ValueError, match=f"^{name}"):
            craneopt.SpatialCrane(**kwargs)
    with pytest.raises(TypeError, match="^mass: must be a real number"):
        craneopt.SpatialCrane(mass="1")  # type: ignore[arg-type]


def embed(x: np.ndarray) -> np.ndarray:
    """A planar state in the 3-D crane's plane y = 0 ((xm, ym) planar -> (xm, zm))."""
    xm, ym, xr, r, pxm, pym, vxr, vr = x
    return np.array([xm, 0.0, ym, xr, 0.0, r, pxm, 0.0, pym, vxr, 0.0, vr])


def test_the_plane_y0_is_the_planar_crane(vi2, vi3) -> None:  # type: ignore[no-untyped-def]
    x = np.array([0.1, 1.0 - np.sqrt(R0**2 - 0.01), 0.0, R0, 0.01, -0.006, 0.0, 0.0])
    U = np.column_stack([0.05 * np.sin(np.arange(15) * 0.4), 0.99 - 0.01 * np.arange(15) / 15])
    X2 = vi2.rollout(x, U)
    U3 = np.column_stack([U[:, 0], np.zeros(len(U)), U[:, 1]])
    X3 = vi3.rollout(embed(x), U3)
    np.testing.assert_allclose(X3, np.array([embed(s) for s in X2]), rtol=1e-12, atol=1e-14)
    A2, B2 = vi2.linearize(x, U[0])
    A3, B3 = vi3.linearize(embed(x), U3[0])
    rows = [0, 2, 3, 5, 6, 8, 9, 11]  # the planar components inside the 3-D state
    np.testing.assert_allclose(A3[np.ix_(rows, rows)], A2, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(B3[np.ix_(rows, [0, 2])], B2, rtol=1e-10, atol=1e-12)


def test_linearize_matches_finite_differences(vi3) -> None:  # type: ignore[no-untyped-def]
    A, B = vi3.linearize(X3, U3)
    assert A.shape == (12, 12) and B.shape == (12, 3)
    h = 1e-6
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        fd = (vi3.step(X3 + e, U3) - vi3.step(X3 - e, U3)) / (2 * h)
        np.testing.assert_allclose(A[:, j], fd, rtol=1e-5, atol=1e-6)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (vi3.step(X3, U3 + e) - vi3.step(X3, U3 - e)) / (2 * h)
        np.testing.assert_allclose(B[:, j], fd, rtol=1e-5, atol=1e-6)


def test_second_order_matches_finite_differences(vi3) -> None:  # type: ignore[no-untyped-def]
    z = np.linspace(-1.0, 1.0, 12)
    fxx, fxu, fuu = vi3.second_order(X3, U3, z)
    assert (fxx.shape, fxu.shape, fuu.shape) == ((12, 12), (12, 3), (3, 3))
    h = 1e-5

    def grads(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, B = vi3.linearize(x, u)
        return A.T @ z, B.T @ z

    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        gp, _ = grads(X3 + e, U3)
        gm, _ = grads(X3 - e, U3)
        np.testing.assert_allclose(fxx[:, j], (gp - gm) / (2 * h), rtol=1e-4, atol=1e-5)
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        gxp, gup = grads(X3, U3 + e)
        gxm, gum = grads(X3, U3 - e)
        np.testing.assert_allclose(fxu[:, j], (gxp - gxm) / (2 * h), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(fuu[:, j], (gup - gum) / (2 * h), rtol=1e-4, atol=1e-5)


def test_rollout_is_repeated_steps_and_the_root_solves_the_del(vi3) -> None:  # type: ignore[no-untyped-def]
    U = np.tile(U3, (6, 1))
    X = vi3.rollout(X3, U)
    assert X.shape == (7, 12)
    # The rollout starts each Newton solve from the previous multiplier: the same root to
    # the Newton tolerance, not bit for bit.
    x = X3
    for k in range(6):
        x = vi3.step(x, U[k])
        np.testing.assert_allclose(X[k + 1], x, rtol=1e-10, atol=1e-12)
    xn, info = vi3.step_info(X3, U3)
    assert info.multipliers.shape == (1,) and info.iterations >= 1
    res = vi3.del_residual(X3, U3, xn[:3], info.multipliers)
    assert res.shape == (4,)
    assert np.max(np.abs(res)) < 1e-9
    with pytest.raises(ValueError, match=r"^q_next: expected shape \(3,\)"):
        vi3.del_residual(X3, U3, xn[:2], info.multipliers)


def test_shapes_follow_the_system(vi2, vi3) -> None:  # type: ignore[no-untyped-def]
    x8 = np.array([0.1, 0.0, 0.0, R0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^x: expected shape \(12,\), got \(8,\)"):
        vi3.step(x8, U3)
    with pytest.raises(ValueError, match=r"^u: expected shape \(3,\), got \(2,\)"):
        vi3.step(X3, U3[:2])
    with pytest.raises(ValueError, match=r"^x: expected shape \(8,\), got \(12,\)"):
        vi2.step(X3, np.array([0.0, R0]))
    with pytest.raises(ValueError, match=r"^U: expected shape \(N, 3\)"):
        vi3.rollout(X3, np.zeros((4, 2)))
    bad = X3.copy()
    bad[5] = -0.1
    with pytest.raises(ValueError, match=r"^x: string length r = x\[5\] must be > 0"):
        vi3.linearize(bad, U3)
    with pytest.raises(ValueError, match=r"^u: string length r = u\[2\] must be > 0"):
        vi3.step(X3, np.array([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"^z: expected shape \(12,\)"):
        vi3.second_order(X3, U3, np.zeros(8))
    with pytest.raises(TypeError, match=r"^system: must be a PlanarCrane, a SpatialCrane, a FramesSystem "
                                        r"or an object with __craneopt_system__\(\) .*, not int$"):
        craneopt.MidpointVI(3, dt=0.1)  # type: ignore[arg-type]


def reference(vi: craneopt.MidpointVI, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A feasible reference (the rollout of a smooth robot motion) and a start off it."""
    t = np.arange(n) * DT
    U = np.column_stack([0.1 * np.sin(t), 0.1 * (1 - np.cos(t)), R0 - 0.02 * np.sin(t)])
    x0 = spatial_state(0.0, 0.0)
    X = vi.rollout(x0, U)
    return spatial_state(0.03, -0.02), X, U


def test_optimize_tracks_a_3d_reference(vi3) -> None:  # type: ignore[no-untyped-def]
    x0, X, U = reference(vi3, 20)
    sol = craneopt.optimize(vi3, x0, X, U, Q3, R3, max_iterations=30)
    assert sol.X.shape == (21, 12) and sol.U.shape == (20, 3) and sol.K.shape == (20, 3, 12)
    assert (sol.nx, sol.nu) == (12, 3)
    assert sol.converged and sol.cost < sol.initial_cost
    # Dynamically feasible: the trajectory is the rollout of its own inputs.
    np.testing.assert_allclose(vi3.rollout(x0, sol.U), sol.X, rtol=1e-10, atol=1e-12)
    assert np.array_equal(sol.X[0], x0)
    with pytest.raises(ValueError, match=r"^Q: expected shape \(12, 12\)"):
        craneopt.optimize(vi3, x0, X, U, Q_SEED, R3)
    with pytest.raises(ValueError, match=r"^X_ref: expected shape \(21, 12\)"):
        craneopt.optimize(vi3, x0, X[:, :8], U, Q3, R3)
    with pytest.raises(ValueError, match=r"^U_ref\[0\]: string length r = u\[2\]"):
        U_bad = U.copy()
        U_bad[0, 2] = 0.0
        craneopt.optimize(vi3, x0, X, U_bad, Q3, R3)
    back = pickle.loads(pickle.dumps(sol))
    for a in ("X", "U", "K"):
        assert np.array_equal(getattr(back, a), getattr(sol, a))
    assert (back.nx, back.nu, back.cost, back.status) == (12, 3, sol.cost, sol.status)


def test_controller_on_the_3d_crane(vi3) -> None:  # type: ignore[no-untyped-def]
    n = 10
    x0, X, U = reference(vi3, 30)
    ctrl = craneopt.RecedingHorizonController(vi3, Q3, R3, horizon_steps=n, max_iterations=20)
    u_now = U[0]
    u = ctrl.step(x0, X[1:n + 2], U[1:n + 1], u_now=u_now)
    assert u.shape == (3,)
    assert np.array_equal(ctrl.predicted_state, vi3.step(x0, u_now))
    sol = ctrl.last_solution
    assert sol is not None and sol.X.shape == (n + 1, 12)
    assert np.array_equal(u, sol.U[0])
    x1 = vi3.step(x0, u_now)
    clones = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    u2 = ctrl.step(x1, X[2:n + 3], U[2:n + 2])
    for c in clones:
        assert np.array_equal(c.step(x1, X[2:n + 3], U[2:n + 2]), u2)
    with pytest.raises(ValueError, match=r"^x_est: expected shape \(12,\)"):
        ctrl.step(x0[:8], X[1:n + 2], U[1:n + 1])
    with pytest.raises(ValueError, match=r"^U_ref_window: expected shape \(10, 3\)"):
        ctrl.step(x0, X[1:n + 2], U[1:n + 1, :2])
    with pytest.raises(ValueError, match=r"^R: expected shape \(3, 3\)"):
        craneopt.RecedingHorizonController(vi3, Q3, R_SEED)


def test_lqr_at_the_3d_sizes(vi3) -> None:  # type: ignore[no-untyped-def]
    A, B = vi3.linearize(spatial_state(0.0, 0.0), np.array([0.0, 0.0, R0]))
    K, P = craneopt.dare(A, B, Q3, R3)
    assert K.shape == (3, 12) and P.shape == (12, 12)
    P_ref = scipy.linalg.solve_discrete_are(A, B, Q3, R3)
    np.testing.assert_allclose(P, P_ref, rtol=1e-7, atol=1e-8)
    K_ref = np.linalg.solve(R3 + B.T @ P_ref @ B, B.T @ P_ref @ A)
    np.testing.assert_allclose(K, K_ref, rtol=1e-6, atol=1e-7)
    # A long time-varying recursion with constant matrices converges to the DARE.
    n = 400
    Ks, Ps = craneopt.tv_lqr(np.tile(A, (n, 1, 1)), np.tile(B, (n, 1, 1)), Q3, R3, Q3)
    assert Ks.shape == (n, 3, 12) and Ps.shape == (n + 1, 12, 12)
    np.testing.assert_allclose(Ps[0], P, rtol=1e-7, atol=1e-8)
    with pytest.raises(ValueError, match=r"^B: expected shape \(12, 3\), got \(11, 3\)"):
        craneopt.dare(A, B[:11], Q3, R3)
    # nu follows B: two inputs want a (2, 2) R.
    with pytest.raises(ValueError, match=r"^R: expected shape \(2, 2\), got \(3, 3\)"):
        craneopt.dare(A, B[:, :2], Q3, R3)
    # Other sizes are solved too (tests/test_lqr_any_size.py); beyond 30 states, refused.
    with pytest.raises(ValueError, match=r"^A: expected shape \(nx, nx\) with 1 <= nx <= 30"):
        craneopt.dare(np.eye(31), np.ones((31, 1)), np.eye(31), np.eye(1))


def test_every_3d_object_pickles(vi3) -> None:  # type: ignore[no-untyped-def]
    s = craneopt.SpatialCrane(mass=0.3)
    for obj in (s, vi3):
        for clone in (pickle.loads(pickle.dumps(obj)), copy.deepcopy(obj)):
            assert repr(clone) == repr(obj)
    back = pickle.loads(pickle.dumps(vi3))
    assert isinstance(back.system, craneopt.SpatialCrane) and back.nx == 12
    assert np.array_equal(back.step(X3, U3), vi3.step(X3, U3))
    _, info = vi3.step_info(X3, U3)
    info2 = pickle.loads(pickle.dumps(info))
    assert np.array_equal(info2.multipliers, info.multipliers)
    assert (info2.iterations, info2.residual) == (info.iterations, info.residual)

"""RK4 and ExplicitEuler of the SpatialCrane through the whole stack: the one-step map
against the continuous plant (scipy's solve_ivp), derivatives against finite differences,
optimize (every iterate a trajectory, the anytime contract), the controller with limits,
the closed loop on the 3-D reference, the EKF on the explicit state, pickling and bad
input."""

from __future__ import annotations

import pickle

import craneopt
import numpy as np
import pytest
from craneopt.systems import layout

CRANE = craneopt.SpatialCrane()
X = np.array([0.3, -0.2, 0.4, 0.5, 0.1, -0.1, 0.9, 0.2, 0.1, -0.1])
U = np.array([0.12, -0.09, 0.89])


def _window(dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    Xr, Ur = craneopt.Lissajous3D(period=4.0).window(np.arange(n + 1) * dt)
    return np.asarray(Xr), np.asarray(Ur)


@pytest.mark.parametrize("cls", [craneopt.RK4, craneopt.ExplicitEuler])
def test_sizes_names_and_layout(cls: type) -> None:
    m = cls(CRANE, 0.05, 2)
    assert (m.nx, m.nu, m.nq, m.ny, m.nd) == (10, 3, 5, 12, 2)
    assert m.state_names == ("a", "b", "wa", "wb", "xr", "yr", "r", "vxr", "vyr", "vr")
    assert m.output_names == craneopt.MidpointVI(CRANE, 0.05).state_names
    assert m.configuration_indices == (0, 1, 4, 5, 6)
    lay = layout(m)
    assert lay.order == "minimal" and lay.nx == 10 and lay.measured == (0, 1, 4, 5, 6)
    assert (lay.kinematic, lay.momenta, lay.velocities) == (slice(4, 7), slice(2, 4), slice(7, 10))
    assert lay.hangs_on_string
    planar = layout(cls(craneopt.PlanarCrane(), 0.05))
    assert planar.measured == (0, 2, 3) and planar.nx == 6


@pytest.mark.parametrize("cls", [craneopt.RK4, craneopt.ExplicitEuler])
def test_derivatives_and_output_vs_finite_differences(cls: type) -> None:
    m = cls(CRANE, 0.05, 2)
    A, B = m.linearize(X, U)
    h = 1e-6
    A_fd = np.column_stack([(m.step(X + h * e, U) - m.step(X - h * e, U)) / (2 * h) for e in np.eye(10)])
    B_fd = np.column_stack([(m.step(X, U + h * e) - m.step(X, U - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(A, A_fd, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, atol=1e-7)
    z = np.linspace(-1.0, 1.0, 10)
    fxx, fxu, fuu = m.second_order(X, U, z)
    h2 = 1e-5
    fxx_fd = np.column_stack(
        [(m.linearize(X + h2 * e, U)[0] - m.linearize(X - h2 * e, U)[0]).T @ z / (2 * h2) for e in np.eye(10)]
    )
    fuu_fd = np.column_stack(
        [(m.linearize(X, U + h2 * e)[1] - m.linearize(X, U - h2 * e)[1]).T @ z / (2 * h2) for e in np.eye(3)]
    )
    np.testing.assert_allclose(fxx, fxx_fd, atol=1e-6)
    np.testing.assert_allclose(fuu, fuu_fd, atol=1e-6)
    assert fxu.shape == (10, 3)
    J = m.output_jacobian(X)
    J_fd = np.column_stack([(m.output(X + h * e) - m.output(X - h * e)) / (2 * h) for e in np.eye(10)])
    np.testing.assert_allclose(J, J_fd, atol=1e-8)
    np.testing.assert_allclose(m.state_from_output(m.output(X)), X, atol=1e-12)


def test_rk4_rollout_matches_the_continuous_plant() -> None:
    """RK4 at 40 substeps against the continuous Cartesian plant (solve_ivp, tight
    tolerance) over 3 s of moving inputs: the outputs agree to 2e-7."""
    pytest.importorskip("scipy")
    from craneopt.plant import continuous_plant

    dt, n = 0.05, 60
    rk = craneopt.RK4(CRANE, dt, substeps=40)
    t = (np.arange(n) + 1) * dt
    Us = np.stack([0.3 * np.sin(1.3 * t), 0.2 * np.sin(0.9 * t), 1.0 - 0.15 * np.sin(0.7 * t)], axis=1)
    y0 = rk.output(np.array([0.2, -0.15, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    plant = continuous_plant(CRANE, dt, y0)
    Xp = plant.rollout(y0, Us)
    Xr = rk.rollout(rk.state_from_output(y0), Us)
    Y = np.array([rk.output(x) for x in Xr])
    np.testing.assert_allclose(Y, Xp, atol=2e-7)


def test_optimize_every_iterate_is_a_trajectory_and_the_anytime_contract() -> None:
    dt, n = 0.1, 12
    Xr, Ur = _window(dt, n)
    Q, R = np.diag([10.0] * 3 + [1.0] * 3 + [0.1] * 6), 0.1 * np.eye(3)
    rk = craneopt.RK4(CRANE, dt, substeps=2)
    x0 = rk.state_from_output(Xr[0])
    full = craneopt.optimize(rk, x0, Xr, Ur, Q, R, tolerance=1e-10, max_iterations=100)
    assert full.status == craneopt.Status.CONVERGED
    assert full.X.shape == (n + 1, 10) and full.U.shape == (n, 3)
    # Every iterate (the solve stopped after k iterations) is a trajectory of the system,
    # and its cost is the tracking cost of its outputs.
    for k in range(1, min(full.iterations, 4) + 1):
        sol = craneopt.optimize(rk, x0, Xr, Ur, Q, R, tolerance=1e-10, max_iterations=k)
        np.testing.assert_allclose(rk.rollout(x0, sol.U), sol.X, atol=1e-12)
        Y = np.array([rk.output(x) for x in sol.X])
        E, EU = Y - Xr, sol.U - Ur
        J = 0.5 * np.einsum("ki,ij,kj->", E, Q, E) + 0.5 * np.einsum("ki,ij,kj->", EU, R, EU)
        assert sol.cost == pytest.approx(J, rel=1e-12)
    # A budget of zero returns the projected initial iterate: a trajectory, no iteration.
    zero = craneopt.optimize(rk, x0, Xr, Ur, Q, R, budget_s=1e-9)
    assert zero.status == craneopt.Status.TIME_LIMIT and zero.iterations == 0
    np.testing.assert_allclose(rk.rollout(x0, zero.U), zero.X, atol=1e-12)
    assert np.isfinite(zero.cost) and zero.cost >= full.cost
    # The optimum is the VI's to the discretization error.
    sv = craneopt.optimize(craneopt.MidpointVI(CRANE, dt), Xr[0], Xr, Ur, Q, R, tolerance=1e-10,
                           max_iterations=100)
    Y = np.array([rk.output(x) for x in full.X])
    assert np.max(np.abs(Y[:, :3] - sv.X[:, :3])) < 5e-3


def test_controller_with_limits_on_the_explicit_state() -> None:
    dt, n = 0.1, 10
    Xr, Ur = _window(dt, n)
    Q, R = np.diag([10.0] * 3 + [1.0] * 3 + [0.1] * 6), 0.1 * np.eye(3)
    rk = craneopt.RK4(CRANE, dt)
    x0 = rk.state_from_output(Xr[0])
    lim = craneopt.Limits(u_lower=[-0.05, -0.05, 0.5], u_upper=[0.05, 0.05, 1.5],
                          x_lower=[-np.inf] * 10, x_upper=[np.inf] * 10)
    ctrl = craneopt.RecedingHorizonController(rk, Q, R, horizon_steps=n, budget_s=None, limits=lim)
    x, u = x0, x0[4:7]
    for _ in range(5):
        u = ctrl.step(x, Xr, Ur, u_now=u)
        assert u.shape == (3,)
        assert np.all(u[:2] >= -0.05 - 1e-12) and np.all(u[:2] <= 0.05 + 1e-12)
        x = rk.step(x, u)
    sol = ctrl.last_solution
    np.testing.assert_allclose(rk.rollout(sol.X[0], sol.U), sol.X, atol=1e-12)
    c2 = pickle.loads(pickle.dumps(ctrl))
    np.testing.assert_array_equal(c2.step(x, Xr, Ur), ctrl.step(x, Xr, Ur))
    with pytest.raises(ValueError, match="x_lower"):
        craneopt.RecedingHorizonController(rk, Q, R, horizon_steps=n,
                                           limits=craneopt.Limits(x_lower=np.zeros(12)))


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_closed_loop_tracks_the_3d_reference(integrator: str) -> None:
    ref = craneopt.Lissajous3D(period=6.0)
    kw = {"freq": 10.0, "horizon_steps": 10, "t_final": 3.0, "budget_s": None}
    base = craneopt.simulate_rhc(CRANE, ref, **kw)
    substeps = 2 if integrator == "rk4" else 8
    run = craneopt.simulate_rhc(CRANE, ref, integrator=integrator, substeps=substeps, **kw)
    assert set(run.statuses) == {"CONVERGED"} and run.fallbacks == 0
    assert run.X.shape == base.X.shape and run.X.shape[1] == 12  # the plant's (crane) layout
    print(f"{integrator}: J_norm {run.J_norm:.4g} (VI {base.J_norm:.4g}), RMS "
          f"{run.rms_error_m:.4g} m (VI {base.rms_error_m:.4g} m)")
    assert run.J_norm == pytest.approx(base.J_norm, rel=0.1)
    # The mass follows the figure-eight: its RMS position error is the VI controller's.
    assert run.rms_error_m == pytest.approx(base.rms_error_m, rel=0.1)


def test_ekf_on_the_explicit_state() -> None:
    """The EKF runs on the RK4 model's own state: shapes follow nx = 6 / 10, and with
    measurement noise the planar filter converges like the one on the VI."""
    from craneopt.estimation import ExtendedKalmanFilter, measurement_matrix, process_noise

    rng = np.random.default_rng(7)
    dt, n = 0.05, 120
    for crane, nx, nq in ((craneopt.PlanarCrane(), 6, 3), (CRANE, 10, 5)):
        rk = craneopt.RK4(crane, dt)
        lay = layout(rk)
        assert measurement_matrix(rk).shape == (nq, nx)
        Qn = process_noise(dt, 1e-6, 1e-4, 1e-6, system=rk)
        assert Qn.shape == (nx, nx)
        x_true = np.zeros(nx)
        x_true[0] = 0.25
        x_true[lay.kinematic.stop - 1] = 1.0
        hold = x_true[lay.kinematic].copy()
        x0 = x_true.copy()
        x0[0] += 0.05  # a wrong initial angle
        ekf = ExtendedKalmanFilter(rk, Qn, np.full(nq, 1e-4), x0, P0=np.full(nx, 1e-2))
        errs = []
        for k in range(n):
            u = hold + np.r_[0.1 * np.sin(0.5 * k * dt), np.zeros(len(hold) - 1)]
            x_true = rk.step(x_true, u)
            z = x_true[list(lay.measured)] + rng.normal(0.0, 1e-2, nq)
            xe = ekf.filter(z, u)
            assert xe.shape == (nx,)
            errs.append(abs(xe[0] - x_true[0]))
        # The angle error falls from 0.05 rad to the measurement-noise level.
        assert np.mean(errs[-40:]) < 0.01
        assert np.mean(errs[-40:]) < 0.25 * errs[0] + 0.01
    with pytest.raises(ValueError, match="z"):
        ekf.update(np.zeros(4))


def test_ekf_on_rk4_converges_like_on_the_vi() -> None:
    """Planar crane, the true motion from the continuous plant (solve_ivp) measured with
    noise: the EKF on RK4's state (measuring theta, xr, r computed from the noisy mass
    position) reaches the mass-position accuracy of the EKF on the VI."""
    pytest.importorskip("scipy")
    from craneopt.estimation import ExtendedKalmanFilter, process_noise
    from craneopt.plant import continuous_plant

    rng = np.random.default_rng(11)
    crane = craneopt.PlanarCrane()
    dt, n = 0.05, 160
    vi = craneopt.MidpointVI(crane, dt)
    rk = craneopt.RK4(crane, dt, substeps=2)
    # The mass swung out by 0.2 rad, at rest.
    y = np.array([np.sin(0.2), crane.robot_height - np.cos(0.2), 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    t = (np.arange(n) + 1) * dt
    Us = np.stack([0.15 * np.sin(0.6 * t), np.ones(n)], axis=1)
    Xt = continuous_plant(crane, dt, y).rollout(y, Us)
    sig = 5e-3
    ekf_vi = ExtendedKalmanFilter(vi, process_noise(dt, 1e-5, 1e-4, 1e-6), np.full(4, sig**2), y,
                                  P0=np.full(8, 1e-3))
    ekf_rk = ExtendedKalmanFilter(rk, process_noise(dt, 1e-5, 1e-3, 1e-6, system=rk),
                                  np.full(3, sig**2), rk.state_from_output(y), P0=np.full(6, 1e-3))
    e_vi, e_rk = [], []
    for k in range(n):
        x = Xt[k + 1]
        z = x[:4] + rng.normal(0.0, sig, 4)
        xe = ekf_vi.filter(z, Us[k])
        e_vi.append(np.hypot(*(xe[:2] - x[:2])))
        # The same noisy measurement, as RK4's configurations.
        th = np.arctan2(z[0] - z[2], crane.robot_height - z[1])
        ym = rk.output(ekf_rk.filter(np.array([th, z[2], z[3]]), Us[k]))
        e_rk.append(np.hypot(*(ym[:2] - x[:2])))
    a, b = np.mean(e_vi[-80:]), np.mean(e_rk[-80:])
    print(f"EKF mean position error: VI {a:.3e} m, RK4 {b:.3e} m (noise {sig} m)")
    assert a < sig and b < sig
    assert 1 / 3 < b / a < 3.0


def test_pickle_and_bad_input() -> None:
    for m in (craneopt.RK4(CRANE, 0.05, 3), craneopt.ExplicitEuler(CRANE, 0.05)):
        m2 = pickle.loads(pickle.dumps(m))
        assert repr(m2) == repr(m)
        np.testing.assert_array_equal(m2.step(X, U), m.step(X, U))
    with pytest.raises(ValueError, match="substeps"):
        craneopt.RK4(CRANE, 0.1, substeps=0)
    with pytest.raises(ValueError, match="dt"):
        craneopt.ExplicitEuler(CRANE, float("nan"))
    with pytest.raises(ValueError, match="mass"):
        craneopt.RK4(craneopt.SpatialCrane(mass=float("inf")), 0.1)
    from craneopt import frames as tf

    sysf = tf.System()
    sysf.import_frames([tf.tx("xm", name="x-mass"), [tf.ty("ym", name="y-mass", mass=0.1)],
                        tf.ty(1.0, name="robot_plane"), [tf.tx("xr", name="x-robot", kinematic=True)]])
    tf.Gravity(sysf, (0, -9.81, 0))
    with pytest.raises(TypeError, match="system.*PlanarCrane, SpatialCrane"):
        craneopt.RK4(sysf, 0.1)
    with pytest.raises(TypeError, match="system"):
        craneopt.ExplicitEuler(object(), 0.1)
    rk = craneopt.RK4(CRANE, 0.1)
    with pytest.raises(ValueError, match="x"):
        rk.step(np.zeros(6), U)
    bad = X.copy()
    bad[1] = 1.6
    with pytest.raises(ValueError, match=r"x: .*\|b\| < pi/2"):
        rk.step(bad, U)
    bad = X.copy()
    bad[6] = -1.0
    with pytest.raises(ValueError, match="r = x\\[6\\]"):
        rk.step(bad, U)
    with pytest.raises(ValueError, match="u"):
        rk.step(X, np.array([0.0, 0.0, -1.0]))
    with pytest.raises(ValueError, match="y"):
        rk.state_from_output(np.zeros(12))
    Xr, Ur = _window(0.1, 3)
    with pytest.raises(ValueError, match="Q"):
        craneopt.optimize(rk, X, Xr, Ur, np.eye(10), np.eye(3))
    with pytest.raises(ValueError, match="X_ref"):
        craneopt.optimize(rk, X, Xr[:, :10], Ur, np.eye(12), np.eye(3))

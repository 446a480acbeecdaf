"""The Python layer on the 3-D crane: layout, weights, reference, EKF, figures, animation, CLI.

The parts that need the compiled ``SpatialCrane`` (the closed loop on its VI, the CLI demo)
are skipped when the extension has none; the rest runs on numpy data of the documented
12-state layout ``[xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from craneopt import _core, cli, plotting
from craneopt.animation import animate_crane
from craneopt.estimation import ExtendedKalmanFilter, measurement_matrix, process_noise
from craneopt.reference import Lissajous3D, Superellipse, consistent_window
from craneopt.simulate import (
    DEFAULT_Q,
    DEFAULT_R,
    mass_error,
    number_of_periods,
    run_closed_loop,
    simulate_rhc,
)
from craneopt.sweep import run_sweep
from craneopt.systems import default_weights, known_layout, layout, run_layout

SPATIAL = known_layout("SpatialCrane")
PLANAR = known_layout("PlanarCrane")
M, G, H0 = 0.1244, 9.81, 1.0


class SpatialCrane:
    """A stand-in with the spatial crane's parameters and names (no dynamics)."""

    mass, gravity, damping, robot_height = M, G, 0.05, H0
    state_names = SPATIAL.state_names
    input_names = SPATIAL.input_names
    nx, nu, nq = 12, 3, 6


class Cart:
    """A stand-in for a system without a continuous plant."""

    mass, gravity, damping, robot_height = M, G, 0.0, H0
    state_names = ("x", "s", "p", "v")
    input_names = ("s",)


# ------------------------------------------------------------------------------ layout, weights


def test_layouts_follow_the_names() -> None:
    assert (SPATIAL.nx, SPATIAL.nu, SPATIAL.nq, SPATIAL.nd) == (12, 3, 6, 3)
    assert (PLANAR.nx, PLANAR.nu, PLANAR.nq, PLANAR.nd) == (8, 2, 4, 2)
    assert [SPATIAL.state_names[i] for i in range(12)[SPATIAL.momenta]] == ["pxm", "pym", "pzm"]
    assert [SPATIAL.state_names[i] for i in range(12)[SPATIAL.velocities]] == ["vxr", "vyr", "vr"]
    assert layout(SpatialCrane()) == SPATIAL
    assert layout(SimpleNamespace(system=SpatialCrane())) == SPATIAL  # an integrator
    assert layout(_core.PlanarCrane()) == PLANAR
    bad = SpatialCrane()
    bad.nx = 8  # type: ignore[misc]
    with pytest.raises(ValueError, match="nx = 8 disagrees"):
        layout(bad)
    with pytest.raises(TypeError, match="state_names"):
        layout(object())


def test_default_weights_rule() -> None:
    # the seed's planar weights, bit for bit, from the one rule
    Q, R = default_weights(PLANAR)
    np.testing.assert_array_equal(Q, np.diag([20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0]))
    np.testing.assert_array_equal(R, np.diag([0.1, 0.1]))
    np.testing.assert_array_equal(DEFAULT_Q, Q)
    np.testing.assert_array_equal(DEFAULT_R, R)
    Q3, R3 = default_weights(SpatialCrane())
    np.testing.assert_array_equal(
        np.diag(Q3), [20.0, 20, 20, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 1, 1, 1])
    np.testing.assert_array_equal(R3, 0.1 * np.eye(3))


# ------------------------------------------------------------------------------ the reference


def test_lissajous_is_closed_smooth_and_starts_at_rest_position() -> None:
    ref = Lissajous3D(period=8.0)
    np.testing.assert_allclose(ref.mass_position(0.0), [0.0, 0.0, H0 - 1.0], atol=1e-15)
    np.testing.assert_allclose(ref.mass_position(8.0), ref.mass_position(0.0), atol=1e-15)
    np.testing.assert_allclose(ref.mass_position(4.0), [0.0, 0.0, H0 - 1.0 - 0.1], atol=1e-15)
    q = ref.configuration(np.linspace(0, 8, 50))
    assert q.shape == (50, 6)
    np.testing.assert_array_equal(q[:, 3:5], q[:, 0:2])  # robot above the mass
    np.testing.assert_allclose(q[:, 5], H0 - q[:, 2], rtol=0, atol=1e-15)
    X, U = ref.window(np.arange(11) * 0.1)
    assert X.shape == (11, 12) and U.shape == (10, 3)
    np.testing.assert_array_equal(U, X[1:, 3:6])
    Xp, Up = Lissajous3D(period=8.0, targets="paper").window(np.arange(11) * 0.1)
    np.testing.assert_array_equal(Xp[:, 6:], 0.0)
    np.testing.assert_array_equal(Xp[:, :6], X[:, :6])


def test_consistent_momenta_are_the_discrete_legendre_transform() -> None:
    """p_i = D2 L_d(q_{i-1}, q_i) of the midpoint discrete Lagrangian of the 3-D crane, by
    central differences: L_d = h [½ m |(q1 − q0)/h|² − m g (z0 + z1)/2] (mass coordinates)."""
    ref = Lissajous3D(mass=0.3, gravity=9.0)
    t = np.array([0.0, 0.07, 0.2, 0.31, 0.45])  # uneven steps
    X, _ = ref.window(t)
    te = np.r_[t[0] - (t[1] - t[0]), t]
    qd = ref.mass_position(te)

    def Ld(q0: np.ndarray, q1: np.ndarray, h: float) -> float:
        v = (q1 - q0) / h
        return float(h * (0.5 * 0.3 * v @ v - 0.3 * 9.0 * 0.5 * (q0[2] + q1[2])))

    for i in range(1, len(te)):
        h = te[i] - te[i - 1]
        eps = 1e-6
        d2 = [(Ld(qd[i - 1], qd[i] + eps * e, h) - Ld(qd[i - 1], qd[i] - eps * e, h)) / (2 * eps)
              for e in np.eye(3)]
        np.testing.assert_allclose(X[i - 1, 6:9], d2, rtol=0, atol=1e-8)
        np.testing.assert_allclose(X[i - 1, 9:12],
                                   (ref.configuration(te[i]) - ref.configuration(te[i - 1]))[3:] / h,
                                   rtol=0, atol=1e-12)


def test_spatial_rows_in_the_plane_are_the_planar_rows() -> None:
    """A 3-D path in y = 0 gives the planar consistent rows of its (x, z) path."""
    te = np.linspace(-0.1, 1.0, 12)
    ref = Lissajous3D(ay=0.0)
    q3 = ref.configuration(te)
    X3, U3 = consistent_window(te, q3, M, G, n_dynamic=3)
    q2 = q3[:, [0, 2, 3, 5]]
    X2, U2 = consistent_window(te, q2, M, G)
    np.testing.assert_array_equal(X3[:, [0, 2, 3, 5, 6, 8, 9, 11]], X2)
    np.testing.assert_array_equal(X3[:, [1, 4, 7, 10]], 0.0)
    np.testing.assert_array_equal(U3[:, [0, 2]], U2)
    with pytest.raises(ValueError, match="n_dynamic"):
        consistent_window(te, q3, M, G, n_dynamic=6)


def test_known_layouts_are_the_compiled_systems() -> None:
    for cls in (_core.PlanarCrane, _core.SpatialCrane):
        lay = known_layout(cls.__name__)
        assert layout(cls()) == lay
        assert layout(_core.MidpointVI(cls(), dt=0.1)) == lay
        assert (cls.nx, cls.nu, cls.nq) == (lay.nx, lay.nu, lay.nq)


def test_vi_rollout_as_reference_gives_back_its_momenta() -> None:
    crane = _core.SpatialCrane()
    dt = 0.05
    vi = _core.MidpointVI(crane, dt=dt)
    x0 = np.zeros(12)
    x0[[2, 5]] = [0.0, 1.0]
    x0[8] = -0.5 * dt * crane.mass * crane.gravity  # the VI's rest momentum
    t = np.arange(30) * dt
    U = np.stack([0.2 * np.sin(t[1:]), 0.1 * np.sin(2 * t[1:]), 1.0 - 0.05 * t[1:]], axis=1)
    X = vi.rollout(x0, U)
    # rows t_1..t_29 from the configurations at t_0..t_29 (t_0 plays t_{-1})
    Xc, Uc = consistent_window(t, X[:, :6], crane.mass, crane.gravity, n_dynamic=3)
    np.testing.assert_allclose(Xc, X[1:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(Uc, U[1:], rtol=0, atol=1e-15)


# ------------------------------------------------------------------------------ EKF


def test_ekf_sizes_follow_the_system_and_match_a_linear_kalman_filter() -> None:
    rng = np.random.default_rng(3)
    A = np.eye(12) + 0.03 * rng.normal(size=(12, 12))
    B = rng.normal(size=(12, 3))

    class Lin:
        system = SpatialCrane()

        def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            return np.asarray(A @ x + B @ u, dtype=np.float64)

        def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return A, B

    Qn = process_noise(0.1, system=Lin())
    assert Qn.shape == (12, 12)
    # the robot's disturbance enters its velocity as w/dt (fully correlated)
    assert Qn[3, 9] == pytest.approx(1e-10 / 0.1) and Qn[9, 9] == pytest.approx(1e-10 / 0.01)
    Rn = 0.01 * np.eye(6)
    ekf = ExtendedKalmanFilter(Lin(), Qn + 1e-6 * np.eye(12), Rn, np.zeros(12), np.eye(12))
    H = measurement_matrix(SPATIAL)
    np.testing.assert_array_equal(H, np.hstack([np.eye(6), np.zeros((6, 6))]))
    x, P = np.zeros(12), np.eye(12)
    for _ in range(8):
        u, z = rng.normal(size=3), rng.normal(size=6)
        ekf.filter(z, u)
        x, P = A @ x + B @ u, A @ P @ A.T + Qn + 1e-6 * np.eye(12)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rn)
        x, P = x + K @ (z - H @ x), (np.eye(12) - K @ H) @ P
    np.testing.assert_allclose(ekf.x, x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ekf.P, P, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match=r"x0 must have shape \(12,\) for SpatialCrane"):
        ExtendedKalmanFilter(Lin(), Qn, Rn, np.zeros(8))
    with pytest.raises(ValueError, match=r"z must have shape \(6,\) for SpatialCrane"):
        ekf.update(np.zeros(4))
    with pytest.raises(ValueError, match=r"u must have shape \(3,\) for SpatialCrane"):
        ekf.predict(np.zeros(2))
    with pytest.raises(ValueError, match="Rn"):
        ExtendedKalmanFilter(Lin(), Qn, np.eye(4), np.zeros(12))


# ------------------------------------------------------------------------------ the loop: checks


def test_closed_loop_rejects_parts_of_another_system() -> None:
    with pytest.raises(ValueError, match=r"reference and the system disagree.*SpatialCrane"):
        run_closed_loop(SpatialCrane(), Superellipse(), SimpleNamespace(dt=0.1), None)
    with pytest.raises(ValueError, match="continuous.*not for Cart"):
        run_closed_loop(Cart(), Lissajous3D(), SimpleNamespace(dt=0.1), None,
                        plant="continuous")
    with pytest.raises(ValueError, match=r"Q must have shape \(12, 12\)"):
        run_closed_loop(SpatialCrane(), Lissajous3D(), SimpleNamespace(dt=0.1), None,
                        Q=DEFAULT_Q)
    with pytest.raises(ValueError, match=r"R must have shape \(3, 3\)"):
        run_closed_loop(SpatialCrane(), Lissajous3D(), SimpleNamespace(dt=0.1), None,
                        R=np.ones(2))


def test_interactive_loop_is_planar() -> None:
    from craneopt.interactive import StreamingLoop

    with pytest.raises(ValueError, match="interactive loop is planar.*SpatialCrane"):
        StreamingLoop(SpatialCrane())


def test_mass_error_is_the_3d_distance() -> None:
    X, Xr = np.zeros((2, 12)), np.zeros((2, 12))
    X[1, :3] = [1.0, 2.0, 2.0]
    X[1, 3:] = 99.0  # robot, string and momenta do not count
    np.testing.assert_array_equal(mass_error(X, Xr, SPATIAL), [0.0, 3.0])


# ------------------------------------------------------------------------------ continuous plant


def test_continuous_spatial_plant_in_the_plane_is_the_planar_plant() -> None:
    pytest.importorskip("scipy")
    from craneopt.plant import ContinuousCrane, ContinuousSpatialCrane, continuous_plant

    crane = SimpleNamespace(mass=M, gravity=G, damping=0.05, robot_height=H0)
    t = np.arange(1, 31) * 0.1
    U2 = np.stack([0.3 * np.sin(t), 1.0 - 0.2 * np.sin(0.5 * t)], axis=1)
    U3 = np.stack([U2[:, 0], 0.0 * t, U2[:, 1]], axis=1)
    x2 = np.array([0.05, H0 - np.sqrt(1 - 0.05**2), 0.0, 1.0, 0.01, 0.0, 0.0, 0.0])
    x3 = np.zeros(12)
    plane = [0, 2, 3, 5, 6, 8, 9, 11]  # (xm, zm, xr, r, pxm, pzm, vxr, vr)
    x3[plane] = x2
    X2 = ContinuousCrane(crane, 0.1).rollout(x2, U2)
    X3 = ContinuousSpatialCrane(crane, 0.1).rollout(x3, U3)
    np.testing.assert_allclose(X3[:, plane], X2, rtol=0, atol=1e-11)  # measured 1.5e-13
    np.testing.assert_array_equal(X3[:, [1, 4, 7, 10]], 0.0)
    assert isinstance(continuous_plant(SpatialCrane(), 0.1), ContinuousSpatialCrane)
    assert isinstance(continuous_plant(crane, 0.1), ContinuousCrane)
    with pytest.raises(ValueError, match=r"x0 must have shape \(12,\)"):
        ContinuousSpatialCrane(crane, 0.1, np.zeros(8))
    with pytest.raises(ValueError, match="ContinuousCrane models PlanarCrane only"):
        ContinuousCrane(SpatialCrane(), 0.1)


def test_continuous_spatial_plant_conserves_energy_and_keeps_the_string() -> None:
    pytest.importorskip("scipy")
    from craneopt.plant import ContinuousSpatialCrane

    crane = SimpleNamespace(mass=M, gravity=G, damping=0.0, robot_height=H0)
    plant = ContinuousSpatialCrane(crane, 0.1)
    x = np.zeros(12)
    x[:3] = [0.2, 0.1, H0 - np.sqrt(1 - 0.05)]
    x[5] = 1.0
    x[7] = 0.05 * M  # a sideways push: a conical swing
    plant.reset(x)
    e0 = plant.energy()
    for _ in range(50):
        xs = plant.advance([0.0, 0.0, 1.0])
        assert np.linalg.norm(xs[:3] - [0.0, 0.0, H0]) == pytest.approx(1.0, abs=1e-14)
    assert abs(plant.energy() - e0) < 1e-10 * e0  # measured 3e-13 J of 0.04 J


# ------------------------------------------------------------------------------ figures


def synthetic_run(n: int = 41) -> SimpleNamespace:
    """A 3-D 'run': the reference rows of Lissajous3D and a lagging copy on the manifold."""
    ref = Lissajous3D(period=4.0)
    t = np.arange(n) * 0.1
    X_ref, U_ref = ref.window(t)
    X = ref.window(t - 0.2)[0]  # the mass 0.2 s late, robot above it: on the manifold
    return SimpleNamespace(t=t, X=X, U=X[1:, 3:6], X_ref=X_ref, U_ref=U_ref, X_est=X,
                           J_norm=1.0, rms_error_m=0.01, solve_times_s=np.full(n - 1, 1e-4),
                           freq=10.0, dt=0.1, horizon_steps=5, plant="vi",
                           state_names=SPATIAL.state_names, input_names=SPATIAL.input_names)


def test_tracking_figure_has_a_panel_per_mass_coordinate(tmp_path: Path) -> None:
    run = synthetic_run()
    fig = plotting.plot_tracking(run, path=tmp_path / "t.png", show_robot=True)
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["mass x [m]", "mass y [m]", "mass z [m]"]
    for col, ax in enumerate(axes):
        ydata = [ln.get_ydata() for ln in ax.lines]
        assert any(np.array_equal(y, run.X[:, col]) for y in ydata)
        assert any(np.array_equal(y, run.X_ref[:, col]) for y in ydata)
    assert (tmp_path / "t.png").stat().st_size > 1000


def test_path_figure_shows_top_and_side_views(tmp_path: Path) -> None:
    run = synthetic_run()
    fig = plotting.plot_path([run, run], path=tmp_path / "p.png")
    top, side = fig.axes
    assert (top.get_title(), top.get_xlabel(), top.get_ylabel()) == ("Top view", "x [m]", "y [m]")
    assert (side.get_title(), side.get_xlabel(), side.get_ylabel()) == ("Side view", "x [m]", "z [m]")
    assert any(np.array_equal(ln.get_xdata(), run.X[:, 0]) and np.array_equal(ln.get_ydata(), run.X[:, 1])
               for ln in top.lines)
    assert any(np.array_equal(ln.get_ydata(), run.X[:, 2]) for ln in side.lines)
    assert run_layout(run).state_names == SPATIAL.state_names
    assert plotting.infer_robot_height(run.X) == pytest.approx(H0, abs=1e-12)


def test_animation_draws_the_crane_in_two_views(tmp_path: Path) -> None:
    run = synthetic_run(21)
    anim = animate_crane(run, tmp_path / "c.gif", max_frames=10)
    assert Path(anim.saved_path).stat().st_size > 1000  # type: ignore[attr-defined]
    top, side = anim.drawings  # type: ignore[attr-defined]
    assert (top.ax.get_title(), side.ax.get_title()) == ("Top view", "Side view")
    assert top.rail is None and side.rail is not None
    x = run.X[20]  # the last frame is drawn last
    np.testing.assert_allclose(np.array(top.string.get_data()), [[x[3], x[0]], [x[4], x[1]]],
                               rtol=0, atol=1e-15)  # (xr, yr) -> (xm, ym)
    np.testing.assert_allclose(np.array(side.string.get_data()), [[x[3], x[0]], [H0, x[2]]],
                               rtol=0, atol=1e-15)  # (xr, h0) -> (xm, zm)


# ------------------------------------------------------------------------------ the compiled crane


def test_simulate_rhc_tracks_the_3d_curve_on_the_vi() -> None:
    crane = _core.SpatialCrane()
    run = simulate_rhc(crane, Lissajous3D(), freq=10.0, horizon_steps=10, t_final=4.0)
    L = number_of_periods(10.0, 4.0)
    assert run.X.shape == (L + 1, 12) and run.U.shape == (L, 3) and run.Z.shape == (L + 1, 6)
    assert run.state_names == tuple(crane.state_names)
    assert set(run.statuses) == {"CONVERGED"}
    vi = _core.MidpointVI(crane, dt=0.1)
    np.testing.assert_allclose(vi.rollout(run.X[0], run.U), run.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.mass_error_m,
                               np.linalg.norm(run.X[:, :3] - run.X_ref[:, :3], axis=1), atol=1e-15)
    assert run.rms_error_m < 0.05  # measured 30 mm over 4 s (20 mm over 10 s)
    noisy = simulate_rhc(crane, Lissajous3D(), freq=10.0, horizon_steps=10, t_final=2.0,
                         noise_std=1e-3, estimator="ekf", seed=1)
    assert noisy.X_est.shape == (number_of_periods(10.0, 2.0) + 1, 12)
    assert float(np.sqrt(np.mean((noisy.X_est[:, :3] - noisy.X[:, :3]) ** 2))) < 1e-3
    with pytest.raises(ValueError, match="disagree"):
        simulate_rhc(crane, Superellipse(), t_final=1.0)
    rows = run_sweep(crane, Lissajous3D(), freqs=[10.0], horizons_s=[0.5, 1.0], t_final=2.0)
    assert [r.horizon_steps for r in rows] == [5, 10]
    # measured 55 and 42 mm over the 2 s start-up: a longer horizon tracks better (Fig. 2)
    assert rows[1].J_norm < rows[0].J_norm and rows[1].rms_error_m < rows[0].rms_error_m < 0.1
    cont = simulate_rhc(crane, Lissajous3D(), plant="continuous", t_final=2.0)
    assert cont.X.shape == (number_of_periods(10.0, 2.0) + 1, 12) and cont.error is None and cont.rms_error_m < 0.05


def test_cli_demo_spatial_quick(tmp_path: Path) -> None:
    rc = cli.main(["demo", "--system", "spatial", "--quick", "--freqs", "10", "--out",
                   str(tmp_path), "-q"])
    assert rc == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary["system"] == "spatial"
    for name in ("tracking_spatial_10hz.png", "path_spatial.png", "crane_spatial.gif"):
        assert (tmp_path / name).stat().st_size > 1000

"""craneopt.frames end to end on the compiled core: a frames system is a craneopt system.

* trep's pendulum on a force-driven cart: the step, its derivatives and a rollout against
  trep's own numbers (tests/data/frames, computed by the paper's library);
* the planar crane written in frames against the built-in PlanarCrane (an independent
  implementation of the same equations): the VI, optimize, the closed loop, the EKF and
  Limits agree to round-off;
* Limits bind on a frames system; the EKF filters a frames system; pickling; the demo CLI
  on the example system files.
"""

from __future__ import annotations

import json
import pickle
import runpy
from functools import cache
from pathlib import Path
from typing import Any

import craneopt
import numpy as np
import pytest
from conftest import frames_planar_crane
from craneopt import frames as tf

DATA = Path(__file__).parent / "data" / "frames"
EXAMPLES = Path(__file__).parent.parent / "examples" / "frames"


@cache
def trep_data() -> Any:
    with open(DATA / "trep_forced_cart_pendulum.json") as f:
        return json.load(f)


def cart_pendulum() -> tf.System:
    """trep's system of tests/data/frames/README.md, ported by changing the import."""
    s = tf.System()
    s.import_frames([
        tf.tx("xc", name="cart", mass=1.0), [
            tf.rz("th", name="pivot"), [
                tf.ty(-0.5, name="bob", mass=0.25)]]])
    tf.potentials.Gravity(s, (0, -9.81, 0))
    tf.forces.Damping(s, 0.05)
    tf.forces.ConfigForce(s, "xc", "u_xc")
    return s


def crane_states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States near the constraint manifold of the planar crane and inputs next to them."""
    rng = np.random.default_rng(seed)
    X, U = [], []
    for _ in range(n):
        xr, r = rng.uniform(-0.5, 0.5), rng.uniform(0.6, 1.4)
        th = rng.uniform(-0.5, 0.5)
        xm, ym = xr + r * np.sin(th), 1.0 - r * np.cos(th)
        x = np.array([xm, ym, xr, r, *rng.normal(0, 0.05, 2), *rng.normal(0, 0.3, 2)])
        X.append(x)
        U.append([xr + rng.normal(0, 0.03), r + rng.normal(0, 0.03)])
    return np.array(X), np.array(U)


# ----------------------------------------------------------------------------- trep


def test_compiled_system_reports_the_python_layout() -> None:
    s = cart_pendulum()
    c = s.__craneopt_system__()
    assert s.__craneopt_system__() is c  # cached
    assert tuple(c.state_names) == s.state_names == tuple(trep_data()["state_order"])
    assert tuple(c.input_names) == s.input_names == tuple(trep_data()["input_order"])
    assert (c.nx, c.nu, c.nq) == (s.nx, s.nu, s.nq) == (4, 1, 2)
    q = np.array([0.3, -0.8])
    np.testing.assert_allclose(np.asarray(c.frame_positions(q)), s.frame_positions(q), atol=1e-14)
    # a change rebuilds it
    tf.Damping(s, 0.1)
    assert s.__craneopt_system__() is not c


def test_forced_cart_pendulum_step_and_derivatives_against_trep() -> None:
    data = trep_data()
    z = np.array(data["z"])
    s = cart_pendulum()
    errs = {"f": 0.0, "A": 0.0, "B": 0.0, "xx": 0.0, "xu": 0.0, "uu": 0.0}
    vis: dict[float, Any] = {}
    for case in data["cases"]:
        dt = float(case["dt"])
        vi = vis.setdefault(dt, craneopt.MidpointVI(s, dt=dt, tolerance=1e-14))
        x, u, tight = np.array(case["X"]), np.array(case["U"]), case["tight"]
        f = vi.step(x, u)
        A, B = vi.linearize(x, u)
        fxx, fxu, fuu = vi.second_order(x, u, z)
        assert f.shape == (4,) and A.shape == (4, 4) and B.shape == (4, 1)
        assert fxx.shape == (4, 4) and fxu.shape == (4, 1) and fuu.shape == (1, 1)
        errs["f"] = max(errs["f"], float(np.max(np.abs(f - tight["f"]))))
        errs["A"] = max(errs["A"], float(np.max(np.abs(A - tight["A"]))))
        errs["B"] = max(errs["B"], float(np.max(np.abs(B - tight["B"]))))
        errs["xx"] = max(errs["xx"], float(np.max(np.abs(fxx - tight["fdxdx_z"]))))
        errs["xu"] = max(errs["xu"], float(np.max(np.abs(fxu - tight["fdxdu_z"]))))
        errs["uu"] = max(errs["uu"], float(np.max(np.abs(fuu - tight["fdudu_z"]))))
    assert len(vis) == 2
    # measured: f 3e-16, A 7e-15, B 4e-17, second derivatives 9e-16 (the data's own
    # accuracy is ~1e-14: solved at 1e-14)
    assert errs["f"] < 1e-13, errs
    assert errs["A"] < 1e-12 and errs["B"] < 1e-12, errs
    assert errs["xx"] < 1e-12 and errs["xu"] < 1e-12 and errs["uu"] < 1e-12, errs


def test_forced_cart_pendulum_rollout_against_trep() -> None:
    ro = trep_data()["rollout"]
    vi = craneopt.MidpointVI(cart_pendulum(), dt=float(ro["dt"]), tolerance=1e-14)
    X_tight = np.array(ro["X_tight"])
    X = vi.rollout(X_tight[0], np.array(ro["U"]))
    assert X.shape == X_tight.shape == (int(ro["N"]) + 1, 4)
    np.testing.assert_allclose(X, X_tight, rtol=0, atol=1e-12)  # measured 1.6e-14


# ----------------------------------------------------------------------------- the crane


def test_frames_planar_crane_equals_planar_crane_in_the_vi() -> None:
    for params in ({}, {"mass": 0.3, "gravity": 9.7, "damping": 0.2, "height": 1.3}):
        s = frames_planar_crane(**params)
        crane = craneopt.PlanarCrane(mass=params.get("mass", 0.1244),
                                     gravity=params.get("gravity", 9.81),
                                     damping=params.get("damping", 0.05),
                                     robot_height=params.get("height", 1.0))
        for dt in (0.1, 1 / 30):
            vf = craneopt.MidpointVI(s, dt=dt)
            vc = craneopt.MidpointVI(crane, dt=dt)
            X, U = crane_states(6, seed=int(1000 * dt))
            X[:, 1] += params.get("height", 1.0) - 1.0
            z = np.linspace(-1.0, 1.0, 8)
            for x, u in zip(X, U):
                np.testing.assert_allclose(vf.step(x, u), vc.step(x, u), rtol=1e-12, atol=1e-12)
                for a, b in zip(vf.linearize(x, u), vc.linearize(x, u)):
                    np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-12)
                for a, b in zip(vf.second_order(x, u, z), vc.second_order(x, u, z)):
                    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-11)
            U_seq = U[0] + np.cumsum(np.full((20, 2), [0.01, -0.005]), axis=0)
            np.testing.assert_allclose(vf.rollout(X[0], U_seq), vc.rollout(X[0], U_seq),
                                       rtol=1e-11, atol=1e-11)


def test_frames_planar_crane_closed_loop_equals_planar_crane() -> None:
    ref = craneopt.Superellipse(targets="paper")
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=8, t_final=2.0, warm_start=False,
                              first_input="reference")
    run_f = craneopt.simulate_rhc(frames_planar_crane(), ref, **kw)
    run_c = craneopt.simulate_rhc(craneopt.PlanarCrane(), ref, **kw)
    assert run_f.X.shape == run_c.X.shape == (22, 8)
    np.testing.assert_allclose(run_f.X, run_c.X, rtol=0, atol=1e-12)  # measured 1e-15
    np.testing.assert_allclose(run_f.U, run_c.U, rtol=0, atol=1e-12)
    assert run_f.J_norm == pytest.approx(run_c.J_norm, rel=1e-8)
    assert run_f.state_names == frames_planar_crane().state_names


def test_frames_optimize_equals_planar_crane() -> None:
    ref = craneopt.Superellipse()
    s = frames_planar_crane()
    t = 2.0 + 0.1 * np.arange(16)
    X_ref, U_ref = tf.TrajectoryReference(s, ref.configuration).window(t)
    Q, R = craneopt.systems.default_weights(s)
    x0 = X_ref[0].copy()
    x0[0] += 0.05
    sols = [craneopt.optimize(craneopt.MidpointVI(sys, dt=0.1), x0, X_ref, U_ref, Q, R)
            for sys in (s, craneopt.PlanarCrane())]
    assert sols[0].status == sols[1].status
    assert sols[0].cost == pytest.approx(sols[1].cost, rel=1e-9)
    np.testing.assert_allclose(sols[0].X, sols[1].X, atol=1e-9)
    np.testing.assert_allclose(sols[0].U, sols[1].U, atol=1e-9)
    assert sols[0].K.shape == (15, 2, 8)


# ----------------------------------------------------------------------------- limits, EKF


def test_limits_bind_on_the_forced_cart() -> None:
    s = cart_pendulum()
    vi = craneopt.MidpointVI(s, dt=0.05)
    N = 20
    t = 0.05 * np.arange(N + 1)
    X_ref = np.zeros((N + 1, 4))
    X_ref[:, 0] = 0.3  # move the cart 0.3 m
    U_ref = np.zeros((N, 1))
    Q = np.diag([20.0, 20.0, 0.1, 0.1])
    R = np.diag([0.01])
    x0 = np.zeros(4)
    free = craneopt.optimize(vi, x0, X_ref, U_ref, Q, R)
    assert float(np.max(np.abs(free.U))) > 1.0  # the limit below binds
    lim = craneopt.Limits(u_lower=[-1.0], u_upper=[1.0])
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q, R, limits=lim)
    assert float(np.max(np.abs(sol.U))) <= 1.0 + 1e-12
    assert sol.cost > free.cost
    np.testing.assert_allclose(vi.rollout(x0, sol.U), sol.X, atol=1e-10)  # a trajectory
    del t


def test_limits_on_the_frames_crane_equal_planar_crane() -> None:
    lim = craneopt.Limits(u_lower=[-0.2, 0.8], u_upper=[0.35, 1.2], rate_max=[0.6, 0.4])
    ref = craneopt.Superellipse()
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=8, t_final=2.0, limits=lim)
    run_f = craneopt.simulate_rhc(frames_planar_crane(), tf.TrajectoryReference(
        frames_planar_crane(), ref.configuration), **kw)
    run_c = craneopt.simulate_rhc(craneopt.PlanarCrane(), ref, **kw)
    assert float(run_f.U[:, 0].max()) <= 0.35 + 1e-12
    np.testing.assert_allclose(run_f.U, run_c.U, atol=1e-6)
    np.testing.assert_allclose(run_f.X, run_c.X, atol=1e-6)


def test_ekf_on_a_frames_system() -> None:
    """The EKF on the forced cart: its estimate is much closer to the truth than the
    noisy measurements (and the momenta, which are not measured, are estimated)."""
    s = cart_pendulum()
    ref = tf.TrajectoryReference(s, lambda t: np.stack([0.2 * np.sin(t), 0 * t], axis=1),
                                 forces=lambda t: (-1.25 * 0.2 * np.sin(t))[:, None])
    sigma = 0.005
    run = craneopt.simulate_rhc(s, ref, freq=20.0, horizon_steps=10, t_final=4.0,
                                noise_std=sigma, estimator="ekf", seed=3,
                                Q=np.diag([20.0, 20.0, 0.1, 0.1]), R=np.diag([0.01]))
    assert run.error is None and run.fallbacks == 0
    meas = np.sqrt(np.mean((run.Z[1:] - run.X[1:, :2]) ** 2))
    est = np.sqrt(np.mean((run.X_est[1:, :2] - run.X[1:, :2]) ** 2))
    assert meas == pytest.approx(sigma, rel=0.25)
    assert est < 0.6 * meas, (est, meas)
    # the same run on the frames crane and on PlanarCrane: identical estimates
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=6, t_final=1.5, noise_std=0.002,
                              estimator="ekf", seed=1, warm_start=False, first_input="reference")
    sref = craneopt.Superellipse(targets="paper")
    a = craneopt.simulate_rhc(frames_planar_crane(), sref, **kw)
    b = craneopt.simulate_rhc(craneopt.PlanarCrane(), sref, **kw)
    np.testing.assert_allclose(a.X_est, b.X_est, atol=1e-8)


# ----------------------------------------------------------------------------- pickling, CLI


def test_pickled_system_and_vi_give_the_same_steps() -> None:
    s = cart_pendulum()
    vi = craneopt.MidpointVI(s, dt=0.05)
    x, u = np.array([0.1, 0.4, 0.0, 0.02]), np.array([0.7])
    s2 = pickle.loads(pickle.dumps(s))
    vi2 = pickle.loads(pickle.dumps(vi))
    np.testing.assert_array_equal(craneopt.MidpointVI(s2, dt=0.05).step(x, u), vi.step(x, u))
    np.testing.assert_array_equal(vi2.step(x, u), vi.step(x, u))


@pytest.mark.parametrize("name", ["planar_crane", "spatial_crane", "cart_double_pendulum",
                                  "forced_cart_pendulum"])
def test_example_systems_track_their_reference(name: str) -> None:
    """Each example's closed loop (its own settings, 4 s) runs without fallbacks: the
    cranes exactly as the built-in ones on the library's references, the pendulums within
    3 cm / 0.03 rad RMS (17 and 20 mm measured)."""
    ns = runpy.run_path(str(EXAMPLES / f"{name}.py"))
    kw: dict[str, Any] = dict(freq=ns["freq"], horizon_steps=ns["horizon_steps"], t_final=4.0)
    run = craneopt.simulate_rhc(ns["system"], ns["reference"], Q=ns.get("Q"), R=ns.get("R"), **kw)
    assert run.error is None and run.fallbacks == 0
    assert run.X.shape[1] == ns["system"].nx
    builtin = {"planar_crane": (craneopt.PlanarCrane, craneopt.Superellipse),
               "spatial_crane": (craneopt.SpatialCrane, craneopt.Lissajous3D)}.get(name)
    if builtin is not None:
        ref_run = craneopt.simulate_rhc(builtin[0](), builtin[1](), **kw)
        assert run.rms_error_m == pytest.approx(ref_run.rms_error_m, rel=1e-6)
        np.testing.assert_allclose(run.U, ref_run.U, atol=1e-7)
    else:
        assert run.rms_error_m < 0.03


def test_demo_cli_on_a_system_file(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from craneopt.cli import main

    out = tmp_path / "demo"
    rc = main(["demo", "--system", str(EXAMPLES / "forced_cart_pendulum.py"), "--quick",
               "--out", str(out), "--quiet"])
    assert rc == 0
    summary = json.loads((out / "demo_summary.json").read_text())
    assert summary["state_names"] == ["xc", "th", "p_xc", "p_th"]
    assert summary["fallbacks"] == 0 and summary["error"] is None
    for f in summary["files"]:
        assert Path(f).is_file() and Path(f).stat().st_size > 0
    assert sorted(Path(f).name for f in summary["files"]) == [
        "frames_forced_cart_pendulum.gif", "frames_forced_cart_pendulum.png",
        "tracking_forced_cart_pendulum.png"]
    with pytest.raises(SystemExit):
        main(["demo", "--system", "nothing.txt", "--out", str(out)])
    assert main(["demo", "--system", str(tmp_path / "missing.py"), "--out", str(out)]) == 2


# ----------------------------------------------------------------------------- numpy vs compiled


def test_numpy_momenta_are_the_vi_momenta_on_its_own_trajectories() -> None:
    """p_{k+1} = D2 L_d(q_k, q_{k+1}) holds on every VI trajectory (the forcing enters on
    the other side): System.discrete_momenta (numpy, numerical) against the compiled VI,
    for the forced cart and a spinning rigid body on a kinematic arm."""
    body = tf.System()
    body.import_frames([
        tf.tx("s", kinematic=True), [
            tf.rx("a"), [
                tf.ry("b", name="body", mass=[0.5, 0.02, 0.03, 0.04]), [
                    tf.tz(-0.3, name="tip", mass=0.1)]]]])
    tf.Gravity(body, (0, 0, -9.81))
    tf.Damping(body, 0.01, {"b": 0.02})
    for s, x0, U in (
        (cart_pendulum(), np.array([0.0, 0.4, 0.0, 0.0]), np.sin(np.arange(30))[:, None]),
        (body, np.array([0.3, -0.2, 0.0, 0.0, 0.0, 0.0]),
         0.05 * np.sin(0.3 * np.arange(30))[:, None]),
    ):
        dt = 0.02
        X = craneopt.MidpointVI(s, dt=dt, tolerance=1e-14).rollout(x0, U)
        nq, nd = s.nq, s.nd
        p = s.discrete_momenta(X[:-1, :nq], X[1:, :nq], dt)
        np.testing.assert_allclose(p, X[1:, nq:nq + nd], rtol=1e-6, atol=1e-8)


def test_compiled_frame_positions_equal_numpy_on_a_rich_tree() -> None:
    s = tf.System()
    s.import_frames([
        tf.ty(0.2), [
            tf.rz("a", name="A"), [
                tf.tx(0.5, name="B"), [
                    tf.ry("b"), [tf.tz(-0.4, name="C", mass=1.0)]],
                tf.rx("c"), [tf.ty("d", name="D", mass=[1.0, 0.1, 0.1, 0.1])]]],
        tf.tz("k", kinematic=True, name="K")])
    tf.Distance(s, "C", "K", 0.7)
    c = s.__craneopt_system__()
    rng = np.random.default_rng(4)
    for q in rng.uniform(-2.0, 2.0, (10, s.nq)):
        np.testing.assert_allclose(np.asarray(c.frame_positions(q)), s.frame_positions(q),
                                   rtol=0, atol=1e-14)

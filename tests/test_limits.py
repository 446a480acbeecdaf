"""Actuator and state limits (issue 10): the constrained optimum against scipy's SLSQP on
the same discrete problem, hard input limits for every status, the tracking cost, the
closed loop, errors and pickling."""

from __future__ import annotations

import copy
import json
import os
import pickle
from pathlib import Path
from typing import Any

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED

DT = 0.1
RAIL = craneopt.Limits(u_lower=[-0.42, 0.5], u_upper=[0.42, 1.5])


def window(t0: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0 (the reference row at t0) and the superellipse window on [t0, t0 + n dt]."""
    X, U = craneopt.Superellipse().window(t0 + DT * np.arange(n + 1))
    return X[0].copy(), X, U


def tracking_cost(X: np.ndarray, U: np.ndarray, X_ref: np.ndarray, U_ref: np.ndarray) -> float:
    """J of MODEL_SPEC §4 (Qf = Q) in numpy."""
    dx, du = X - X_ref, U - U_ref
    return float(0.5 * np.einsum("ki,ij,kj->", dx, Q_SEED, dx)
                 + 0.5 * np.einsum("ki,ij,kj->", du, R_SEED, du))


def slsqp(vi: craneopt.MidpointVI, x0: np.ndarray, X_ref: np.ndarray, U_ref: np.ndarray,
          lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
    """min J(U) over the box with the VI rollout as the dynamics (scipy SLSQP, adjoint
    gradient from vi.linearize)."""
    optimize = pytest.importorskip("scipy.optimize")
    n, nu = U_ref.shape

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        U = z.reshape(n, nu)
        try:
            X = vi.rollout(x0, U)
        except craneopt.ConvergenceError:  # a wild trial step: make the line search back off
            return 1e6, np.zeros_like(z)
        lam = Q_SEED @ (X[n] - X_ref[n])
        g = np.empty_like(U)
        for k in range(n - 1, -1, -1):
            A, B = vi.linearize(X[k], U[k])
            g[k] = R_SEED @ (U[k] - U_ref[k]) + B.T @ lam
            lam = Q_SEED @ (X[k] - X_ref[k]) + A.T @ lam
        return tracking_cost(X, U, X_ref, U_ref), g.ravel()

    z0 = np.clip(U_ref, lo, hi).ravel()
    bounds = list(zip(np.tile(lo, n), np.tile(hi, n), strict=True))
    res = optimize.minimize(fun, z0, jac=True, method="SLSQP", bounds=bounds,
                            options={"ftol": 1e-14, "maxiter": 1000})
    assert res.success, res.message
    return float(res.fun), res.x.reshape(n, nu)


@pytest.mark.parametrize(("t0", "lo", "hi"), [
    (1.8, [-0.42, 0.5], [0.42, 1.5]),   # the rail: the reference reaches xr = -0.5
    (4.3, [-0.6, 0.9], [0.6, 1.15]),     # the string: the reference reaches r = 1.25
], ids=["rail", "string"])
def test_constrained_optimum_matches_slsqp(crane: craneopt.PlanarCrane, t0: float,
                                           lo: list[float], hi: list[float]) -> None:
    vi = craneopt.MidpointVI(crane, dt=DT)
    x0, X_ref, U_ref = window(t0, 15)
    lo_a, hi_a = np.array(lo), np.array(hi)
    assert np.any(U_ref < lo_a) or np.any(U_ref > hi_a)  # the limits bind
    limits = craneopt.Limits(u_lower=lo, u_upper=hi)
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=limits,
                            tolerance=1e-10, max_iterations=300)
    free = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, tolerance=1e-10,
                             max_iterations=300)
    j_s, U_s = slsqp(vi, x0, X_ref, U_ref, lo_a, hi_a)
    assert np.all(sol.U >= lo_a) and np.all(sol.U <= hi_a)
    assert sol.max_violation == 0.0
    assert abs(sol.cost - j_s) / j_s < 2e-3, (sol.cost, j_s)
    # the unconstrained optimum leaves the box and is cheaper: the limits matter
    assert np.any(free.U < lo_a) or np.any(free.U > hi_a)
    assert free.cost < j_s
    # SLSQP's optimum touches the bounds where craneopt's does
    assert np.max(np.abs(sol.U - U_s)) < 0.05


def slsqp_state_floor(vi: craneopt.MidpointVI, x0: np.ndarray, X_ref: np.ndarray,
                      U_ref: np.ndarray, i: int, floor: float) -> tuple[float, np.ndarray]:
    """min J(U) subject to X[k, i] >= floor for k >= 1 (scipy SLSQP; the constraint's
    Jacobian from the forward sensitivities dX/dU of vi.linearize)."""
    optimize = pytest.importorskip("scipy.optimize")
    n, nu = U_ref.shape
    nx = X_ref.shape[1]

    def rollout(z: np.ndarray) -> np.ndarray:
        return np.asarray(vi.rollout(x0, z.reshape(n, nu)))

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        U = z.reshape(n, nu)
        try:
            X = rollout(z)
        except craneopt.ConvergenceError:
            return 1e6, np.zeros_like(z)
        lam = Q_SEED @ (X[n] - X_ref[n])
        g = np.empty_like(U)
        for k in range(n - 1, -1, -1):
            A, B = vi.linearize(X[k], U[k])
            g[k] = R_SEED @ (U[k] - U_ref[k]) + B.T @ lam
            lam = Q_SEED @ (X[k] - X_ref[k]) + A.T @ lam
        return tracking_cost(X, U, X_ref, U_ref), g.ravel()

    def con(z: np.ndarray) -> np.ndarray:
        return rollout(z)[1:, i] - floor

    def con_jac(z: np.ndarray) -> np.ndarray:
        U = z.reshape(n, nu)
        X = rollout(z)
        S = np.zeros((nx, n * nu))  # dX_k / dU
        J = np.empty((n, n * nu))
        for k in range(n):
            A, B = vi.linearize(X[k], U[k])
            S = A @ S
            S[:, k * nu:(k + 1) * nu] += B
            J[k] = S[i]
        return J

    res = optimize.minimize(fun, U_ref.ravel(), jac=True, method="SLSQP",
                            constraints=[{"type": "ineq", "fun": con, "jac": con_jac}],
                            options={"ftol": 1e-14, "maxiter": 1000})
    assert res.success, res.message
    return float(res.fun), res.x.reshape(n, nu)


def test_state_constrained_optimum_matches_slsqp(crane: craneopt.PlanarCrane) -> None:
    """A floor under the mass's horizontal position that the unconstrained optimum goes
    below, from a start above it: the barrier's optimum is SLSQP's with the state constraints, to 0.2 % in cost,
    and the floor holds at every stage."""
    vi = craneopt.MidpointVI(crane, dt=DT)
    x0, X_ref, U_ref = window(1.8, 15)
    free = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, tolerance=1e-10,
                             max_iterations=300)
    # a strictly feasible start: the optimum with the rail at -0.42 m (its mass stays
    # above -0.48 m, the free optimum's goes to -0.505 m)
    start = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=RAIL,
                              tolerance=1e-10, max_iterations=300).U
    floor = float(np.min(free.X[1:, 0])) + 0.015
    assert np.min(np.asarray(vi.rollout(x0, start))[1:, 0]) > floor + 5e-3
    x_lo = np.full(8, -np.inf)
    x_lo[0] = floor
    limits = craneopt.Limits(x_lower=x_lo)
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=limits, U_init=start,
                            tolerance=1e-10, max_iterations=300)
    j_s, U_s = slsqp_state_floor(vi, x0, X_ref, U_ref, 0, floor)
    X_s = np.asarray(vi.rollout(x0, U_s))
    assert np.min(X_s[1:, 0]) > floor - 1e-6  # SLSQP's answer is feasible
    assert sol.converged
    assert sol.max_violation == 0.0
    assert np.all(sol.X[1:, 0] > floor)
    assert free.cost < j_s  # the floor matters
    assert abs(sol.cost - j_s) / j_s < 2e-3, (sol.cost, j_s)
    # the floor binds where SLSQP's does, with the same inputs
    assert np.min(sol.X[1:, 0]) - floor < 1e-3
    assert np.max(np.abs(sol.U - U_s)) < 0.05


@pytest.mark.parametrize("kw", [dict(budget_s=1e-9), dict(max_iterations=1),
                                dict(tolerance=1e-9, max_iterations=200)],
                         ids=["time_limit", "one_iteration", "converged"])
def test_inputs_inside_for_every_status(crane: craneopt.PlanarCrane, kw: dict) -> None:
    vi = craneopt.MidpointVI(crane, dt=DT)
    x0, X_ref, U_ref = window(1.8, 20)
    rate = np.array([0.6, 0.3])
    limits = craneopt.Limits(u_lower=[-0.42, 0.5], u_upper=[0.42, 1.5], rate_max=rate)
    # the initial iterate (U_ref) leaves the box: the returned U never does
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=limits, **kw)
    assert np.all(sol.U[:, 0] >= -0.42) and np.all(sol.U[:, 0] <= 0.42)
    q = np.vstack([x0[2:4], sol.U])
    assert np.all(np.abs(np.diff(q, axis=0)) <= rate * DT * (1 + 1e-12))
    assert np.max(np.abs(vi.rollout(x0, sol.U) - sol.X)) < 1e-9
    assert sol.max_violation == 0.0
    if "budget_s" in kw:
        assert sol.status == craneopt.Status.TIME_LIMIT
    if kw.get("tolerance") == 1e-9:
        assert sol.converged


def test_cost_is_the_tracking_cost(crane: craneopt.PlanarCrane) -> None:
    vi = craneopt.MidpointVI(crane, dt=DT)
    x0, X_ref, U_ref = window(1.8, 15)
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=RAIL, tolerance=1e-9)
    j = tracking_cost(sol.X, sol.U, X_ref, U_ref)
    assert abs(sol.cost - j) <= 1e-12 * j


def test_max_violation_reports_the_states(crane: craneopt.PlanarCrane) -> None:
    """A state box the start violates: max_violation is the worst excess, from numpy."""
    vi = craneopt.MidpointVI(crane, dt=DT)
    x0, X_ref, U_ref = window(1.8, 15)
    x_lo = np.full(8, -np.inf)
    x_hi = np.full(8, np.inf)
    x_lo[0] = x0[0] + 0.01  # x0 itself is outside by 0.01 m
    limits = craneopt.Limits(x_lower=x_lo, x_upper=x_hi)
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=limits, max_iterations=5)
    excess = float(np.max(np.maximum(x_lo - sol.X, 0.0)))
    assert excess >= 0.01 - 1e-15
    assert sol.max_violation == pytest.approx(excess, rel=1e-12, abs=1e-15)
    assert pickle.loads(pickle.dumps(sol)).max_violation == sol.max_violation


def test_closed_loop_never_leaves_the_rail() -> None:
    run = craneopt.simulate_rhc(craneopt.PlanarCrane(), craneopt.Superellipse(),
                                plant="continuous", limits=RAIL)
    assert run.limits is RAIL
    d = json.loads(json.dumps(run.to_dict()))
    assert d["limits"] == {"u_lower": [-0.42, 0.5], "u_upper": [0.42, 1.5], "rate_max": None,
                           "x_lower": None, "x_upper": None}
    assert run.error is None and len(run.U) > 100
    assert np.max(np.abs(run.U_ref[:, 0])) > 0.49  # the reference asks for ±0.5 m
    assert np.all(np.abs(run.U[:, 0]) <= 0.42)
    assert np.all((run.U[:, 1] >= 0.5) & (run.U[:, 1] <= 1.5))
    assert np.max(np.abs(run.U[:, 0])) > 0.41  # it rides the limit
    # the figures draw the rail and shade where the robot rides it
    pytest.importorskip("matplotlib")
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib.pyplot as plt
    from craneopt import plotting

    at_limit = np.abs(np.abs(run.U[:, 0]) - 0.42) <= 1e-3 * 0.84
    for fig, ax, horizontal in ((plotting.plot_tracking(run), 0, True),
                                (plotting.plot_path(run), 0, False)):
        a = fig.axes[ax]
        pos = [ln.get_ydata()[0] if horizontal else ln.get_xdata()[0]
               for ln in a.lines if ln.get_label() == "rail limit" or ln.get_linestyle() == "-."]
        assert sorted(pos) == [-0.42, 0.42]
        spans = [p for p in a.patches if p.get_facecolor()[3] == pytest.approx(0.12)]
        assert len(spans) >= 1 and at_limit.any()
        plt.close(fig)


def test_reference_first_inputs_are_saturated(crane: craneopt.PlanarCrane) -> None:
    rate = np.array([0.2, 1.0])
    limits = craneopt.Limits(rate_max=rate)
    run = craneopt.simulate_rhc(crane, craneopt.Superellipse(), t_final=1.0,
                                first_input="reference", limits=limits)
    q = np.vstack([run.X[0, 2:4], run.U])
    assert np.all(np.abs(np.diff(q, axis=0)) <= rate * DT * (1 + 1e-12))


@pytest.mark.parametrize(("kw", "name"), [
    (dict(u_lower=[0.0, 1.0], u_upper=[0.0, 2.0]), "u_lower"),
    (dict(x_lower=np.zeros(8), x_upper=-np.ones(8)), "x_lower"),
    (dict(rate_max=[1.0, 0.0]), "rate_max"),
    (dict(rate_max=[1.0, -np.inf]), "rate_max"),
    (dict(u_lower=[np.nan, 0.5]), "u_lower"),
    (dict(u_upper=[[0.4, 1.5]]), "u_upper"),
    (dict(u_lower=[-0.4, 0.5], u_upper=[0.4, 1.5, 2.0]), "u_upper"),
    (dict(u_lower=[np.inf, 0.5]), "u_lower"),
], ids=["u_order", "x_order", "rate_zero", "rate_neg", "nan", "shape", "pair_size", "inf"])
def test_bad_limits_are_named(kw: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        craneopt.Limits(**kw)


def test_limits_of_the_wrong_system_are_named(crane: craneopt.PlanarCrane) -> None:
    x0, X_ref, U_ref = window(1.8, 10)
    vi = craneopt.MidpointVI(crane, dt=DT)
    with pytest.raises(ValueError, match="u_lower.*nu = 2"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED,
                          limits=craneopt.Limits(u_lower=[-1.0, -1.0, 0.5]))
    with pytest.raises(ValueError, match="x_upper.*nx = 8"):
        craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, limits=craneopt.Limits(x_upper=np.ones(12)))
    spatial = craneopt.MidpointVI(craneopt.SpatialCrane(), dt=DT)
    with pytest.raises(ValueError, match="u_lower.*nu = 3"):
        craneopt.RecedingHorizonController(spatial, np.eye(12), np.eye(3), limits=RAIL)
    with pytest.raises(ValueError, match="u_lower.*nu = 3"):
        craneopt.simulate_rhc(craneopt.SpatialCrane(), craneopt.Lissajous3D(), limits=RAIL)
    with pytest.raises(TypeError, match="limits"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=[0.0, 1.0])
    # a box the start cannot reach within one period at rate_max
    far = craneopt.Limits(u_lower=[0.8, 0.5], u_upper=[0.9, 1.5], rate_max=[0.1, 1.0])
    with pytest.raises(ValueError, match="u_lower"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, limits=far)


@pytest.mark.parametrize("clone", [lambda o: pickle.loads(pickle.dumps(o)), copy.deepcopy])
def test_limits_pickle(clone) -> None:  # type: ignore[no-untyped-def]
    lim = craneopt.Limits(u_lower=[-0.42, -np.inf], u_upper=[0.42, 1.5], rate_max=[np.inf, 2.0],
                          x_upper=np.full(8, np.inf))
    lim2 = clone(lim)
    for name in ("u_lower", "u_upper", "rate_max", "x_upper"):
        assert np.array_equal(getattr(lim2, name), getattr(lim, name))
    assert lim2.x_lower is None
    assert repr(lim2) == repr(lim)


def test_controller_with_limits_pickles_bit_for_bit(crane: craneopt.PlanarCrane) -> None:
    vi = craneopt.MidpointVI(crane, dt=DT)
    n = 12
    limits = craneopt.Limits(u_lower=[-0.42, 0.5], u_upper=[0.42, 1.5], rate_max=[0.8, 0.5])
    kw = dict(horizon_steps=n, budget_s=None, tolerance=1e-12, max_iterations=3, limits=limits)
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, **kw)
    ref = craneopt.Superellipse()
    x = ref.window(np.arange(2) * DT)[0][0].copy()
    u = x[2:4].copy()

    def win(k: int) -> tuple[np.ndarray, np.ndarray]:
        return ref.window(DT * (k + 1 + np.arange(n + 1)))

    for k in range(3):
        u_next = ctrl.step(x, *win(k), u_now=u if k == 0 else None)
        x, u = vi.step(x, u), u_next
    clones = [pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)]
    for c in clones:
        assert c.limits is not None and np.array_equal(c.limits.rate_max, [0.8, 0.5])
    for k in range(3, 6):
        u_ref = ctrl.step(x, *win(k))
        assert np.all(np.abs(u_ref - u) <= np.array([0.8, 0.5]) * DT * (1 + 1e-12))
        assert abs(u_ref[0]) <= 0.42
        for c in clones:
            assert np.array_equal(c.step(x, *win(k)), u_ref)
            assert np.array_equal(c.last_solution.U, ctrl.last_solution.U)
            assert c.last_solution.max_violation == ctrl.last_solution.max_violation
        x, u = vi.step(x, u), u_ref


def test_cli_sweep_with_limits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    """``craneopt sweep --rail --string --max-speed``: every run's inputs stay inside."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    pytest.importorskip("matplotlib")
    from craneopt import cli
    from craneopt.cli import sweep as cli_sweep

    runs: list[Any] = []

    def recording(*a: Any, **kw: Any) -> Any:
        runs.append(craneopt.simulate_rhc(*a, **kw))
        return runs[-1]

    monkeypatch.setattr(cli_sweep, "simulate_rhc", recording)
    out = tmp_path / "sw"
    rc = cli.main(["sweep", "--freqs", "10", "--horizons", "0.5", "--t-final", "3.0", "-q",
                   "--out", str(out), "--dpi", "40", "--rail", "-0.2", "0.2",
                   "--string", "0.9", "1.1", "--max-speed", "0.5", "0.2"])
    assert rc == 0 and len(runs) == 1
    U = runs[0].U
    assert np.min(runs[0].U_ref[:, 0]) < -0.4  # the reference leaves the rail
    assert np.all(np.abs(U[:, 0]) <= 0.2) and np.all((U[:, 1] >= 0.9) & (U[:, 1] <= 1.1))
    q = np.vstack([runs[0].X[0, 2:4], U])
    assert np.all(np.abs(np.diff(q, axis=0)) <= np.array([0.5, 0.2]) * DT * (1 + 1e-12))
    meta = json.loads((out / "sweep.json").read_text())["meta"]
    assert meta["rail"] == [-0.2, 0.2] and meta["max_speed"] == [0.5, 0.2]
    assert cli.main(["sweep", "--rail", "0.2", "-0.2", "-q", "--out", str(out)]) == 2
    assert "--rail" in capsys.readouterr().err

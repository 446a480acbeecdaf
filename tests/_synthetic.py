"""Synthetic stand-ins for craneopt result objects (same fields, no compiled core needed)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


def superellipse_xy(t: np.ndarray, rx: float = 0.5, ry: float = 0.125, n: float = 2.5,
                    period: float = 10.0, h0: float = 1.0, r0: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    th = np.where(t <= period, 2 * np.pi * t / period + np.pi / 2, 2.5 * np.pi)
    c, s = np.cos(th), np.sin(th)
    x = rx * np.abs(c) ** (2 / n) * np.sign(c)
    y = ry * np.abs(s) ** (2 / n) * np.sign(s) + (h0 - r0) - ry
    return x, y


@dataclass(frozen=True)
class FakeRun:
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    X_ref: np.ndarray
    U_ref: np.ndarray
    X_est: np.ndarray
    J_norm: float
    rms_error_m: float
    solve_times_s: np.ndarray
    controller_times_s: np.ndarray
    iterations: np.ndarray
    statuses: list[str]
    freq: float
    dt: float
    horizon_steps: int
    plant: str = "vi"
    budget_s: float | None = None


def fake_run(freq: float = 10.0, horizon_steps: int = 10, t_final: float = 10.0,
             h0: float = 1.0, lag: float = 0.2, noise: float = 0.0, seed: int = 0) -> FakeRun:
    rng = np.random.default_rng(seed)
    dt = 1.0 / freq
    L = len(np.arange(0, dt * (int(t_final / dt) + 1), dt))
    t = np.arange(L + 1) * dt
    xr_, yr_ = superellipse_xy(t, h0=h0)
    xm, ym = superellipse_xy(np.maximum(t - lag, 0.0), h0=h0)
    xr = xm + 0.02 * np.sin(t)
    r = np.sqrt((xm - xr) ** 2 + (ym - h0) ** 2)
    X = np.zeros((L + 1, 8))
    X[:, 0], X[:, 1], X[:, 2], X[:, 3] = xm, ym, xr, r
    Xref = np.zeros((L + 1, 8))
    Xref[:, 0], Xref[:, 1], Xref[:, 2], Xref[:, 3] = xr_, yr_, xr_, h0 - yr_
    X_est = X + noise * rng.standard_normal(X.shape)
    err = np.hypot(xm - xr_, ym - yr_)
    base = 2e-4 * horizon_steps
    times = base * (1 + 0.2 * rng.standard_normal(L)).clip(0.1)
    return FakeRun(
        t=t, X=X, U=X[1:, 2:4].copy(), X_ref=Xref, U_ref=Xref[1:, 2:4].copy(), X_est=X_est,
        J_norm=float(np.mean(err**2) * 10 + 1.0 / horizon_steps), rms_error_m=float(np.sqrt(np.mean(err**2))),
        solve_times_s=times, controller_times_s=times * 1.2 + 1e-4, iterations=rng.integers(1, 6, L), statuses=["CONVERGED"] * L,
        freq=freq, dt=dt, horizon_steps=horizon_steps,
    )


def fake_simulate(crane: Any, ref: Any, freq: float = 10.0, horizon_steps: int = 10,
                  tolerance: float = 1e-6, plant: str = "vi", budget_s: float | None = None,
                  t_final: float = 10.0, **kw: Any) -> FakeRun:
    return fake_run(freq=freq, horizon_steps=horizon_steps, t_final=t_final)


@dataclass(frozen=True)
class FakeRecord:
    cost: float
    dcost: float
    method: str
    armijo_exponent: int | None


@dataclass(frozen=True)
class FakeSolution:
    history: list[FakeRecord] = field(default_factory=list)


def fake_solution(n: int = 6) -> FakeSolution:
    recs = []
    for i in range(n):
        recs.append(FakeRecord(cost=10.0 * 0.3**i + 1.0, dcost=-(10.0 ** (1 - 2 * i)),
                               method="steepest" if i == 0 else "newton",
                               armijo_exponent=None if i == n - 1 else i % 3))
    return FakeSolution(history=recs)


# ------------------------------------------------------------------------------------------
# a stand-in for the compiled core (used only while craneopt._core lacks the real classes)


class FakeCrane:
    def __init__(self, mass: float = 0.1244, gravity: float = 9.81, damping: float = 0.05,
                 robot_height: float = 1.0) -> None:
        self.mass, self.gravity, self.damping, self.robot_height = mass, gravity, damping, robot_height


class FakeVI:
    """The mass lags the robot by one step (enough to exercise the plumbing)."""

    def __init__(self, crane: FakeCrane, dt: float = 0.1, **kw: Any) -> None:
        self.crane, self.dt = crane, dt

    def step(self, x: Any, u: Any) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        h0 = self.crane.robot_height
        out = np.zeros(8)
        out[0] = 0.5 * (x[0] + x[2])
        out[2], out[3] = u
        out[1] = h0 - np.sqrt(max(u[1] ** 2 - (out[0] - u[0]) ** 2, 1e-12))
        return out


class FakeController:
    def __init__(self, vi: FakeVI, Q: Any, R: Any, horizon_steps: int = 10, budget_s: Any = None,
                 tolerance: float = 0.1, max_iterations: int = 100, warm_start: bool = True) -> None:
        self.vi, self.N = vi, horizon_steps
        self.last_solution: Any = None

    def step(self, x_est: Any, X_ref_window: Any, U_ref_window: Any, u_now: Any = None) -> np.ndarray:
        assert np.shape(X_ref_window) == (self.N + 1, 8)
        assert np.shape(U_ref_window) == (self.N, 2)
        self.last_solution = type("S", (), {"iterations": 2, "status": "CONVERGED"})()
        return np.asarray(U_ref_window[0], dtype=float).copy()


def fake_optimize(vi: Any, x0: Any, X_ref: Any, U_ref: Any, Q: Any, R: Any, **kw: Any) -> Any:
    sol = fake_solution(5)
    return type("Sol", (), {"history": sol.history, "iterations": 4, "cost": 1.0,
                            "status": "CONVERGED", "solve_time_s": 1e-3})()


def has_real_core() -> bool:
    try:
        import craneopt
    except ImportError:
        return False
    return all(hasattr(craneopt, n) for n in
               ("PlanarCrane", "MidpointVI", "optimize", "RecedingHorizonController", "simulate_rhc"))


def fake_backend() -> Any:
    from types import SimpleNamespace

    from craneopt.reference import Superellipse

    return SimpleNamespace(PlanarCrane=FakeCrane, MidpointVI=FakeVI, optimize=fake_optimize,
                           Superellipse=Superellipse, simulate_rhc=fake_simulate)

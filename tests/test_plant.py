"""Tests of the continuous crane plant."""

from __future__ import annotations

import math
from types import SimpleNamespace

import craneopt._core as _core
import numpy as np
import pytest
from craneopt.plant import ContinuousCrane, crane_parameters
from craneopt.reference import Superellipse
from scipy.integrate import solve_ivp  # type: ignore[import-untyped]


def _crane(damping: float = 0.05, robot_height: float = 1.0, mass: float = 0.1244) -> SimpleNamespace:
    return SimpleNamespace(mass=mass, gravity=9.81, damping=damping, robot_height=robot_height)


def _state_at_angle(theta: float, r: float = 1.0, xr: float = 0.0, h0: float = 1.0) -> np.ndarray:
    return np.array([xr + r * math.sin(theta), h0 - r * math.cos(theta), xr, r, 0, 0, 0, 0], float)


def test_state_roundtrip_and_constraint() -> None:
    plant = ContinuousCrane(_crane(), 0.1)
    x = np.array([0.3, 0.1, 0.05, 0.0, 0.02, -0.01, 0.4, 0.2])
    x[3] = math.hypot(x[0] - x[2], 1.0 - x[1])
    # a consistent momentum: radial part = m (vxr sin + vr) ...
    th = math.atan2(x[0] - x[2], 1.0 - x[1])
    w = 0.7
    vmass = np.array([x[6] + x[7] * math.sin(th) + w * math.cos(th), -x[7] * math.cos(th) + w * math.sin(th)])
    x[4:6] = 0.1244 * vmass
    plant.reset(x)
    np.testing.assert_allclose(plant.state(), x, atol=1e-14)
    for _ in range(5):
        y = plant.advance([0.1, 1.1])
        assert math.hypot(y[0] - y[2], 1.0 - y[1]) == pytest.approx(y[3], abs=1e-14)


def test_energy_conserved_without_damping_fixed_robot() -> None:
    plant = ContinuousCrane(_crane(damping=0.0), 0.1, _state_at_angle(0.6))
    e0 = plant.energy()
    # analytic invariant: E = 1/2 m r^2 thdot^2 + m g (h0 - r cos th)
    for _ in range(100):
        plant.advance([0.0, 1.0])
        e = 0.5 * 0.1244 * plant.omega**2 + 0.1244 * 9.81 * (1.0 - math.cos(plant.theta))
        assert e == pytest.approx(plant.energy(), abs=1e-13)
        assert plant.energy() == pytest.approx(e0, abs=1e-10)


def test_damping_dissipates() -> None:
    plant = ContinuousCrane(_crane(damping=0.05), 0.1, _state_at_angle(0.3))
    e_prev = plant.energy()
    for _ in range(30):
        plant.advance([0.0, 1.0])
        assert plant.energy() < e_prev
        e_prev = plant.energy()


def test_small_angle_period() -> None:
    r, g = 0.8, 9.81
    T = 2 * math.pi * math.sqrt(r / g)
    th0 = 1e-3
    dt = T / 40
    plant = ContinuousCrane(_crane(damping=0.0), dt, _state_at_angle(th0, r=r))
    for k in range(1, 81):
        plant.advance([0.0, r])
        # theta(t) = th0 cos(2 pi t / T) up to O(th0^3) amplitude effects
        assert plant.theta == pytest.approx(th0 * math.cos(2 * math.pi * k * dt / T), abs=1e-8)


def test_tolerance_convergence() -> None:
    ref = Superellipse()
    t = np.arange(101) * 0.1
    _, U = ref.window(t)
    x0 = np.array([0, 0, 0, 1, 0, 0, 0, 0], float)
    X1 = ContinuousCrane(_crane(), 0.1, rtol=1e-11, atol=1e-12).rollout(x0, U)
    X2 = ContinuousCrane(_crane(), 0.1, rtol=5e-12, atol=5e-13).rollout(x0, U)
    assert np.max(np.abs(X1 - X2)) < 1e-8


def _cartesian_rollout(crane: SimpleNamespace, x0: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
    """Independent check: Cartesian mass with the string tension from the constraint."""
    m, g, c, h0 = crane.mass, crane.gravity, crane.damping, crane.robot_height
    pos = x0[:2].copy()
    vel = x0[4:6] / m
    xr, r = x0[2], x0[3]
    out = [np.concatenate([pos, [xr, r], m * vel, x0[6:8]])]
    for u in U:
        vxr, vr = (u[0] - xr) / dt, (u[1] - r) / dt
        d = pos - np.array([xr, h0])
        # impulse along the string so that d . (v - robot velocity) = r * rdot
        alpha = (r * vr - d @ (vel - np.array([vxr, 0.0]))) / (d @ d)
        vel = vel + alpha * d
        xr0, r0 = xr, r

        def rhs(t: float, y: np.ndarray, xr0: float = xr0, r0: float = r0, vxr: float = vxr, vr: float = vr) -> np.ndarray:
            p, v = y[:2], y[2:]
            rr = r0 + vr * t
            dd = p - np.array([xr0 + vxr * t, h0])
            dv = v - np.array([vxr, 0.0])
            free = -(c / m) * v - np.array([0.0, g])
            T = (m / rr) * (dd @ free - vr**2 + dv @ dv)
            a = free - (T / m) * dd / rr
            return np.concatenate([v, a])

        sol = solve_ivp(rhs, (0.0, dt), np.concatenate([pos, vel]), method="DOP853", rtol=1e-12, atol=1e-13)
        pos, vel = sol.y[:2, -1], sol.y[2:, -1]
        xr, r = u
        out.append(np.concatenate([pos, [xr, r], m * vel, [vxr, vr]]))
    return np.array(out)


def test_matches_independent_cartesian_model() -> None:
    crane = _crane(damping=0.05, robot_height=1.3)
    rng = np.random.default_rng(3)
    dt = 0.1
    x0 = _state_at_angle(0.2, r=0.9, xr=0.1, h0=1.3)
    U = np.column_stack([0.1 + np.cumsum(rng.normal(0, 0.03, 30)), 0.9 + np.cumsum(rng.normal(0, 0.01, 30))])
    X = ContinuousCrane(crane, dt).rollout(x0, U)
    Xc = _cartesian_rollout(crane, x0, U, dt)
    np.testing.assert_allclose(X, Xc, atol=1e-7)


def test_parameters_from_crane_and_validation() -> None:
    assert crane_parameters(_crane(robot_height=2.0)) == (0.1244, 9.81, 0.05, 2.0)
    with pytest.raises(TypeError, match="robot_height"):
        crane_parameters(SimpleNamespace(mass=1.0, gravity=9.81, damping=0.0))
    with pytest.raises(ValueError, match="mass"):
        crane_parameters(_crane(mass=-1.0))
    with pytest.raises(ValueError, match="damping"):
        crane_parameters(_crane(damping=-1.0))
    with pytest.raises(ValueError, match="dt"):
        ContinuousCrane(_crane(), 0.0)
    plant = ContinuousCrane(_crane(), 0.1)
    with pytest.raises(ValueError, match="u"):
        plant.advance([0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="string length"):
        plant.advance([0.0, -1.0])
    with pytest.raises(ValueError, match="x0"):
        plant.reset(np.zeros(7))


def test_agrees_with_vi_to_second_order() -> None:
    """The VI converges to the continuous crane: O(dt^2) without damping.

    With damping the reference VI (trep's convention: all of the damping in the left force,
    f- = dt F(q_mid, qdot_mid), f+ = 0, MODEL_SPEC §2) evaluates the force half a step late,
    which is a first-order error: there the convergence is O(dt), and this test checks that.
    """
    ref = Superellipse()
    x0 = np.array([0, 0, 0, 1, 0, 0, 0, 0], float)
    for damping, order, bound in ((0.0, 2, 1e-4), (0.05, 1, 1e-3)):
        crane = _core.PlanarCrane(mass=0.1244, gravity=9.81, damping=damping, robot_height=1.0)
        e = []
        for dt in (0.04, 0.02, 0.01):
            n = int(round(4.0 / dt))
            _, U = ref.window(np.arange(n + 1) * dt)
            Xv = _core.MidpointVI(crane, dt=dt).rollout(x0, U)
            Xc = ContinuousCrane(crane, dt).rollout(x0, U)
            e.append(np.max(np.abs(Xv[:, :2] - Xc[:, :2])))
        assert e[-1] < bound, (damping, e)
        for a, b in zip(e, e[1:]):
            assert 2**order * 0.85 < a / b < 2**order * 1.15, (damping, e)

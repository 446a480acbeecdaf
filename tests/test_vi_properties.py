"""Property tests: exact derivatives vs central finite differences at random states."""

from __future__ import annotations

import craneopt
import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

CRANE = craneopt.PlanarCrane(mass=0.2, gravity=9.81, damping=0.1, robot_height=1.2)


def states() -> st.SearchStrategy[tuple[np.ndarray, np.ndarray, float]]:
    f = st.floats
    return st.tuples(
        f(-0.5, 0.5),  # robot position
        f(0.4, 1.5),  # string length
        f(-0.6, 0.6),  # string angle (rad)
        f(-0.3, 0.3),  # pxm
        f(-0.3, 0.3),  # pym
        f(-0.1, 0.1),  # robot move in one step
        f(-0.1, 0.1),  # string length change
        st.sampled_from([0.1, 1 / 30, 0.02]),
    ).map(_build)


def _build(v: tuple) -> tuple[np.ndarray, np.ndarray, float]:
    xr, r, th, px, py, dxr, dr, dt = v
    # Where the DEL Newton solve must converge: the mass moves at most half a string length
    # per step (crates/vi_core/tests/common: `crane_step_in_newton_domain`); hypothesis
    # counts the rejected draws and fails its health check if they are too many.
    assume((np.hypot(px, py) / CRANE.mass * dt + np.hypot(dxr, dr)) / r <= 0.5)
    x = np.array([xr + r * np.sin(th), 1.2 - r * np.cos(th), xr, r, px, py, 0.0, 0.0])
    return x, np.array([xr + dxr, r + dr]), dt


def jacobian_fd(f, x: np.ndarray, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@settings(max_examples=40, deadline=None)
@given(states(), st.lists(st.floats(-1, 1), min_size=8, max_size=8))
def test_derivatives_match_finite_differences(sample, zlist) -> None:  # type: ignore[no-untyped-def]
    x, u, dt = sample
    z = np.array(zlist)
    vi = craneopt.MidpointVI(CRANE, dt=dt, tolerance=1e-13)
    A, B = vi.linearize(x, u)
    h = 1e-6
    A_fd = jacobian_fd(lambda xx: vi.step(xx, u), x, h)
    B_fd = jacobian_fd(lambda uu: vi.step(x, uu), u, h)
    scale = max(1.0, np.abs(A).max())
    # Central differences: O(h^2) truncation plus solve noise ~ 1e-13 / h.
    assert np.abs(A - A_fd).max() < 1e-6 * scale / dt
    assert np.abs(B - B_fd).max() < 1e-6 * max(1.0, np.abs(B).max()) / dt
    fxx, fxu, fuu = vi.second_order(x, u, z)
    # Second order: differences of the exact first derivatives contracted with z.
    fxx_fd = jacobian_fd(lambda xx: z @ vi.linearize(xx, u)[0], x, 1e-5)
    fxu_fd = jacobian_fd(lambda uu: z @ vi.linearize(x, uu)[0], u, 1e-5)  # d/du (z.A) = fxu^T
    fuu_fd = jacobian_fd(lambda uu: z @ vi.linearize(x, uu)[1], u, 1e-5)
    tol = 1e-5 * max(1.0, np.abs(fxx).max(), np.abs(fuu).max()) / dt**2
    assert np.abs(fxx - fxx_fd).max() < tol
    assert np.abs(fxu - fxu_fd).max() < tol
    assert np.abs(fuu - fuu_fd).max() < tol
    assert np.allclose(fxx, fxx.T, atol=1e-12 * max(1.0, np.abs(fxx).max()))


@settings(max_examples=30, deadline=None)
@given(states())
def test_step_satisfies_the_constraint_and_del(sample) -> None:  # type: ignore[no-untyped-def]
    x, u, dt = sample
    vi = craneopt.MidpointVI(CRANE, dt=dt)
    xn, info = vi.step_info(x, u)
    h = (xn[0] - xn[2]) ** 2 + (xn[1] - 1.2) ** 2 - xn[3] ** 2
    assert abs(h) < 1e-10
    np.testing.assert_array_equal(xn[2:4], u)
    np.testing.assert_allclose(xn[6:8], (u - x[2:4]) / dt, rtol=1e-12, atol=1e-12)
    res = vi.del_residual(x, u, xn[:2], info.multipliers)
    assert np.linalg.norm(res[:2]) < 1e-10

"""Tests of the superellipse reference (MODEL_SPEC §5)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from craneopt.reference import Superellipse
from hypothesis import given, settings
from hypothesis import strategies as st

DATA = Path(__file__).parent / "data"


def test_start_point_and_inverse_kinematics() -> None:
    ref = Superellipse()
    q = ref.configuration(0.0)
    assert q.shape == (4,)
    np.testing.assert_allclose(q, [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(ref.mass_position(0.0), [0.0, 0.0], atol=1e-12)


def test_bottom_left_right_points() -> None:
    ref = Superellipse()
    np.testing.assert_allclose(ref.mass_position(5.0), [0.0, -0.25], atol=1e-12)
    np.testing.assert_allclose(ref.mass_position(2.5), [-0.5, -0.125], atol=1e-12)
    np.testing.assert_allclose(ref.mass_position(7.5), [0.5, -0.125], atol=1e-12)
    # counter-clockwise: top -> left -> bottom -> right
    assert ref.mass_position(1.0)[0] < 0.0 and ref.mass_position(6.0)[0] > 0.0


def test_hold_after_period_and_before_start() -> None:
    ref = Superellipse()
    for t in (10.0, 10.1, 12.0, 100.0, -1.0):
        np.testing.assert_allclose(ref.configuration(t), [0.0, 0.0, 0.0, 1.0], atol=1e-12)


def test_robot_height_and_r0() -> None:
    ref = Superellipse(r0=0.8, robot_height=1.5)
    np.testing.assert_allclose(ref.configuration(0.0), [0.0, 0.7, 0.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(ref.mass_position(5.0), [0.0, 0.7 - 0.25], atol=1e-12)


def test_window_layout() -> None:
    ref = Superellipse(targets="paper")
    times = np.arange(11) * 0.1 + 0.3
    X, U = ref.window(times)
    assert X.shape == (11, 8) and U.shape == (10, 2)
    assert np.all(X[:, 4:] == 0.0)
    np.testing.assert_array_equal(X[:, :4], ref.configuration(times))
    np.testing.assert_array_equal(U, ref.configuration(times[1:])[:, 2:4])
    np.testing.assert_array_equal(X[:, 2], X[:, 0])
    np.testing.assert_allclose(X[:, 3], 1.0 - X[:, 1])


def test_matches_open_loop_reference_data() -> None:
    data = json.loads((DATA / "open_loop.json").read_text())
    ref = Superellipse(targets="paper")  # the reference data's rows: MODEL_SPEC §5
    for run in data["runs"]:
        t = np.asarray(run["t"])
        X, U = ref.window(t)
        np.testing.assert_allclose(X, np.asarray(run["Xref"]), rtol=0, atol=1e-14)
        np.testing.assert_allclose(U, np.asarray(run["Uref"]), rtol=0, atol=1e-14)


def test_lead_in() -> None:
    ref = Superellipse(lead_in=1.0)
    plain = Superellipse()
    np.testing.assert_allclose(ref.mass_position(0.0), [0.0, 0.0], atol=1e-15)
    # amplitude of the excursion ramps as 1 - exp(-t/tau)
    t = 2.5
    s = 1.0 - math.exp(-t / 1.0)
    np.testing.assert_allclose(ref.mass_position(t), s * plain.mass_position(t), atol=1e-14)
    # tends to the plain curve
    np.testing.assert_allclose(
        Superellipse(lead_in=1e-3).mass_position(5.0), plain.mass_position(5.0), atol=1e-12
    )
    assert Superellipse(lead_in=0.0).lead_in is None


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"rx": 0.0}, "rx"),
        ({"ry": -1.0}, "ry"),
        ({"power": float("nan")}, "power"),
        ({"period": 0.0}, "period"),
        ({"r0": -0.1}, "r0"),
        ({"robot_height": float("inf")}, "robot_height"),
        ({"lead_in": -1.0}, "lead_in"),
    ],
)
def test_invalid_parameters(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=name):
        Superellipse(**kwargs)


def test_invalid_times() -> None:
    ref = Superellipse()
    with pytest.raises(ValueError, match="times"):
        ref.window([0.0])
    with pytest.raises(ValueError, match="times"):
        ref.window([[0.0, 1.0]])
    with pytest.raises(ValueError, match="times"):
        ref.window([0.0, float("nan")])
    with pytest.raises(ValueError, match="times"):
        ref.window([0.0, 0.2, 0.1])
    with pytest.raises(TypeError, match="rx"):
        Superellipse(rx="a")  # type: ignore[arg-type]


@settings(max_examples=200, deadline=None)
@given(
    t=st.floats(0.0, 10.0),
    rx=st.floats(0.05, 2.0),
    ry=st.floats(0.05, 2.0),
    n=st.floats(1.0, 6.0),
)
def test_on_the_curve(t: float, rx: float, ry: float, n: float) -> None:
    ref = Superellipse(rx=rx, ry=ry, power=n, r0=1.0, robot_height=1.0)
    xm, ym = ref.mass_position(t)
    val = abs(xm / rx) ** n + abs((ym + ry) / ry) ** n
    assert val == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    t0=st.floats(-2.0, 15.0),
    n=st.integers(1, 60),
    dt=st.floats(1e-3, 0.5),
)
def test_windows_shape_consistent(t0: float, n: int, dt: float) -> None:
    ref = Superellipse()
    times = t0 + np.arange(n + 1) * dt
    X, U = ref.window(times)
    assert X.shape == (n + 1, 8) and U.shape == (n, 2)
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(U))
    np.testing.assert_array_equal(U, X[1:, 2:4])
    assert np.all(X[:, 3] >= 1.0 - 1e-12)  # r in [r0, r0 + 2 ry]
    assert np.all(X[:, 3] <= 1.25 + 1e-12)


# ------------------------------------------------------------------ consistent targets


def _random_vi_trajectory(crane, dt: float, n: int, seed: int):  # type: ignore[no-untyped-def]
    import craneopt

    vi = craneopt.MidpointVI(crane, dt=dt)
    rng = np.random.default_rng(seed)
    h0 = crane.robot_height
    x0 = np.array([0.1, h0 - 0.95, 0.05, 0.96, 0.02, -0.03, 0.3, 0.1])
    U = np.column_stack([0.05 + np.cumsum(rng.normal(0, 0.02, n)), 0.96 + np.cumsum(rng.normal(0, 0.01, n))])
    return vi.rollout(x0, U), U


@pytest.mark.parametrize(
    "params, dt",
    [({}, 0.1), ({"mass": 0.3, "gravity": 9.7, "damping": 0.4, "robot_height": 1.5}, 1 / 30)],
)
def test_consistent_rows_of_a_vi_trajectory_are_its_states(params: dict, dt: float) -> None:
    """Independent check of the derivation: when the path IS a VI trajectory, the consistent
    rows are the VI's own momenta and kinematic velocities (and its inputs)."""
    import craneopt
    from craneopt.reference import consistent_window

    crane = craneopt.PlanarCrane(**params)
    X, U = _random_vi_trajectory(crane, dt, 30, seed=3)
    times = (np.arange(31) - 1) * dt  # t_{-1} = -dt: row i is X[i + 1]
    Xc, Uc = consistent_window(times, X[:, :4], crane.mass, crane.gravity)
    np.testing.assert_allclose(Xc, X[1:], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(Uc, U[1:])


def test_superellipse_consistent_window() -> None:
    from craneopt.reference import DEFAULT_GRAVITY, DEFAULT_MASS, consistent_window

    ref = Superellipse()
    assert ref.targets == "consistent"
    dt = 0.1
    times = np.arange(11) * dt
    X, U = ref.window(times)
    te = np.arange(-1, 11) * dt
    Xc, Uc = consistent_window(te, ref.configuration(te), DEFAULT_MASS, DEFAULT_GRAVITY)
    np.testing.assert_array_equal(X, Xc)
    np.testing.assert_array_equal(U, Uc)
    np.testing.assert_array_equal(X[:, :4], Superellipse(targets="paper").window(times)[0][:, :4])
    # at the start the path arrives from rest: the VI's rest momentum (0, -dt m g / 2), v = 0
    np.testing.assert_allclose(X[0, 4:], [0.0, -0.5 * dt * 0.1244 * 9.81, 0.0, 0.0], atol=1e-12)
    # the crane's mass and gravity override the defaults; p scales, v does not
    X2, _ = ref.window(times, mass=2 * DEFAULT_MASS, gravity=DEFAULT_GRAVITY)
    np.testing.assert_allclose(X2[:, 4:6], 2 * X[:, 4:6], rtol=1e-14, atol=1e-16)
    np.testing.assert_array_equal(X2[:, 6:], X[:, 6:])
    assert Superellipse(mass=0.2).window(times)[0][3, 4] == pytest.approx(0.2 / DEFAULT_MASS * X[3, 4])


def test_consistent_momenta_approach_the_path_derivative() -> None:
    """Independent of the formula: for a small dt the momentum arriving at t_i is m times the
    path's velocity at the middle of the step (a central difference of the path), minus
    the VI's ½ dt m g."""
    ref = Superellipse()
    dt = 1e-3
    times = 0.5 + np.arange(1501) * dt  # away from the non-smooth top and left points
    X, _ = ref.window(times)
    h = 1e-6
    tm = times - dt / 2
    v = (ref.mass_position(tm + h) - ref.mass_position(tm - h)) / (2 * h)
    np.testing.assert_allclose(X[:, 4], 0.1244 * v[:, 0], rtol=0, atol=1e-7)
    np.testing.assert_allclose(X[:, 5] + 0.5 * dt * 0.1244 * 9.81, 0.1244 * v[:, 1], rtol=0, atol=1e-7)
    np.testing.assert_allclose(X[:, 6], v[:, 0], rtol=0, atol=1e-6)  # the robot is above the mass
    np.testing.assert_allclose(X[:, 7], -v[:, 1], rtol=0, atol=1e-6)


def test_targets_validation() -> None:
    with pytest.raises(ValueError, match="targets"):
        Superellipse(targets="zero")
    with pytest.raises(ValueError, match="mass"):
        Superellipse(mass=-1.0)
    with pytest.raises(TypeError, match="gravity"):
        Superellipse(gravity="9.81")  # type: ignore[arg-type]
    assert "targets='paper'" in repr(Superellipse(targets="paper"))

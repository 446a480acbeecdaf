"""Tests of the streaming (live-drawn) reference."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from craneopt.reference import ReferenceUnavailableError, StreamingReference


def _line(targets: str = "paper") -> StreamingReference:
    ref = StreamingReference(delay=0.0, robot_height=1.0, targets=targets)
    ref.add_point(0.0, 0.0, 0.0)
    ref.add_point(1.0, 1.0, -0.5)
    ref.add_point(2.0, 1.0, -0.5)
    return ref


def test_linear_interpolation_and_inverse_kinematics() -> None:
    ref = _line()
    np.testing.assert_allclose(ref.mass_position(0.25), [0.25, -0.125])
    np.testing.assert_allclose(ref.configuration(0.5), [0.5, -0.25, 0.5, 1.25])
    X, U = ref.window([0.0, 0.5, 1.0])
    assert X.shape == (3, 8) and U.shape == (2, 2)
    np.testing.assert_allclose(X[:, :4], np.array([[0, 0, 0, 1], [0.5, -0.25, 0.5, 1.25], [1, -0.5, 1, 1.5]], float))
    assert np.all(X[:, 4:] == 0.0)
    np.testing.assert_allclose(U, [[0.5, 1.25], [1.0, 1.5]])


def test_delay_is_n_dt() -> None:
    ref = StreamingReference.for_horizon(10, 0.1)
    assert ref.delay == pytest.approx(1.0)
    ref.add_point(0.0, 0.0, 0.0)
    ref.add_point(2.0, 2.0, 0.0)
    # controller time 1.5 tracks the drawn path at 0.5
    np.testing.assert_allclose(ref.mass_position(1.5), [0.5, 0.0])
    # before the first point (controller time < delay): first point held
    np.testing.assert_allclose(ref.mass_position(0.2), [0.0, 0.0])
    assert ref.available_until() == pytest.approx(3.0)
    with pytest.raises(ValueError, match="horizon_steps"):
        StreamingReference.for_horizon(0, 0.1)
    with pytest.raises(ValueError, match="dt"):
        StreamingReference.for_horizon(3, -0.1)


def test_out_of_order_rejected() -> None:
    ref = _line()
    with pytest.raises(ValueError, match="older"):
        ref.add_point(1.5, 0.0, 0.0)
    assert len(ref) == 3
    with pytest.raises(ValueError, match="non-decreasing"):
        ref.add_points([[3.0, 0, 0], [2.5, 0, 0]])
    with pytest.raises(ValueError, match="older"):
        ref.add_points([[1.0, 0, 0], [5.0, 0, 0]])
    assert len(ref) == 3  # a rejected batch stores nothing


def test_duplicate_timestamp_replaces() -> None:
    ref = _line()
    ref.add_point(2.0, 0.5, -0.1)
    assert len(ref) == 3
    np.testing.assert_allclose(ref.points()[-1], [2.0, 0.5, -0.1])
    np.testing.assert_allclose(ref.mass_position(1.5), [0.75, -0.3])


@pytest.mark.parametrize("bad", [(float("nan"), 0.0, 0.0), (1.0, float("nan"), 0.0), (1.0, 0.0, float("inf"))])
def test_nan_rejected(bad: tuple[float, float, float]) -> None:
    ref = StreamingReference()
    with pytest.raises(ValueError, match="finite"):
        ref.add_point(*bad)
    assert len(ref) == 0
    with pytest.raises(ValueError, match="finite"):
        ref.add_points([bad])


def test_past_the_data_hold_and_error() -> None:
    ref = _line()
    X, _ = ref.window([1.5, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(X[2:, :4], [[1.0, -0.5, 1.0, 1.5]] * 2)
    strict = StreamingReference(hold=False)
    strict.add_points(ref.points())
    strict.window([1.0, 2.0])  # exactly up to the last point is fine
    with pytest.raises(ReferenceUnavailableError, match="hold=False"):
        strict.window([1.5, 2.0, 2.5])
    with pytest.raises(ReferenceUnavailableError, match="no points"):
        StreamingReference().window([0.0, 1.0])
    with pytest.raises(ReferenceUnavailableError):
        StreamingReference().available_until()


def test_min_string_length() -> None:
    ref = StreamingReference(robot_height=1.0, min_string_length=0.2)
    ref.add_point(0.0, 0.3, 0.95)  # would need r = 0.05
    q = ref.configuration(0.0)
    np.testing.assert_allclose(q, [0.3, 0.8, 0.3, 0.2])
    with pytest.raises(ValueError, match="min_string_length"):
        StreamingReference(min_string_length=0.0)
    with pytest.raises(ValueError, match="delay"):
        StreamingReference(delay=-1.0)


def test_growth_and_threads() -> None:
    ref = StreamingReference()
    n_writers, per = 4, 2000
    lock = threading.Lock()
    counter = [0]

    def writer() -> None:
        for _ in range(per):
            with lock:  # one global clock: timestamps issued in order
                counter[0] += 1
                c = counter[0]
                ref.add_point(c * 1e-3, np.sin(c), -0.1)

    def reader() -> None:
        for _ in range(500):
            if len(ref) > 1:
                X, U = ref.window(np.linspace(0.0, 1.0, 11))
                assert np.all(np.isfinite(X))

    threads = [threading.Thread(target=writer) for _ in range(n_writers)]
    threads.append(threading.Thread(target=reader))
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    pts = ref.points()
    assert pts.shape == (n_writers * per, 3)
    assert np.all(np.diff(pts[:, 0]) > 0)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_save_load_roundtrip(tmp_path: Path, suffix: str) -> None:
    ref = StreamingReference(delay=0.7, robot_height=1.2, min_string_length=0.1, hold=False)
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.01, 0.1, 50))
    ref.add_points(np.column_stack([t, rng.normal(size=50), rng.normal(size=50) * 0.1]))
    path = tmp_path / f"points{suffix}"
    ref.save(path)
    back = StreamingReference.load(path, robot_height=1.2, min_string_length=0.1)
    np.testing.assert_array_equal(back.points(), ref.points())
    if suffix == ".json":
        assert back.delay == 0.7 and back.hold is False
    else:
        assert back.delay == 0.0 and back.hold is True
    times = np.linspace(0.8, 2.0, 7)
    back2 = StreamingReference.load(path, delay=0.7, robot_height=1.2, min_string_length=0.1, hold=True)
    np.testing.assert_array_equal(back2.window(times)[0], ref.window(times)[0])


def test_from_points_sorts() -> None:
    ref = StreamingReference.from_points([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(ref.points()[:, 0], [0.0, 1.0])
    with pytest.raises(ValueError, match="points"):
        StreamingReference.from_points([[1.0, 2.0]])


def test_clock_and_add_point_now() -> None:
    fake = [100.0]
    ref = StreamingReference(clock=lambda: fake[0])
    ref.start_clock()
    fake[0] = 100.25
    assert ref.add_point_now(0.1, -0.1) == pytest.approx(0.25)
    fake[0] = 100.5
    ref.add_point_now(0.2, -0.2)
    np.testing.assert_allclose(ref.points(), [[0.25, 0.1, -0.1], [0.5, 0.2, -0.2]])


def test_replay_thread() -> None:
    ref = StreamingReference()
    pts = np.column_stack([np.linspace(0, 0.2, 11), np.linspace(0, 1, 11), np.zeros(11)])
    th = ref.replay(pts, speed=2.0)
    th.join(timeout=5.0)
    assert not th.is_alive()
    got = ref.points()
    np.testing.assert_allclose(got[:, 0], pts[:, 0] / 2.0)
    np.testing.assert_allclose(got[:, 1:], pts[:, 1:])
    assert ref.now() >= 0.1
    with pytest.raises(ValueError, match="speed"):
        ref.replay(pts, speed=0.0)


def test_time_slack_for_rounding() -> None:
    strict = StreamingReference(delay=1.1, hold=False)
    strict.add_point(0.0, 0.0, 0.0)
    strict.add_point(0.6, 0.1, 0.0)
    # 1.7000000000000002 - 1.1 = 0.6000000000000001 > 0.6 by rounding only: served
    np.testing.assert_allclose(strict.mass_position(0.1 * 17), [0.1, 0.0])
    with pytest.raises(ReferenceUnavailableError):
        strict.mass_position(1.7 + 1e-6)


def test_consistent_targets_follow_the_served_path() -> None:
    from craneopt.reference import consistent_window

    ref = _line("consistent")
    assert StreamingReference().targets == "consistent"
    times = np.array([0.5, 0.75, 1.0, 1.25])
    X, U = ref.window(times, mass=0.2, gravity=10.0)
    te = np.array([0.25, 0.5, 0.75, 1.0, 1.25])
    Xc, Uc = consistent_window(te, ref.configuration(te), 0.2, 10.0)
    np.testing.assert_array_equal(X, Xc)
    # on the first segment the mass moves at (1, -0.5) m/s; after t = 1 it holds
    np.testing.assert_allclose(X[1, 4:], [0.2, -0.1 - 0.5 * 0.25 * 0.2 * 10.0, 1.0, 0.5])
    np.testing.assert_allclose(X[3, 4:], [0.0, -0.5 * 0.25 * 0.2 * 10.0, 0.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="targets"):
        StreamingReference(targets="p=0")
    assert StreamingReference.for_horizon(3, 0.1, targets="paper").targets == "paper"

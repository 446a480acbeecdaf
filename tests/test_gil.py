"""The compiled calls release the GIL: another Python thread makes progress meanwhile."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

import craneopt
import numpy as np

T = TypeVar("T")


def ticks_during(call: Callable[[], T]) -> tuple[T, int, float]:
    """Runs `call` while a Python thread counts; returns its result, the counter's progress
    during the call and the call's wall time (s)."""
    done = threading.Event()
    ticks = 0

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0)

    th = threading.Thread(target=count)
    th.start()
    try:
        time.sleep(0.01)
        before = ticks
        start = time.perf_counter()
        result = call()
        elapsed = time.perf_counter() - start
        during = ticks - before
    finally:
        done.set()
        th.join()
    return result, during, elapsed


def test_rollout_releases_the_gil(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.01)
    n = 400_000
    U = np.column_stack([0.05 * np.sin(np.arange(n) * 0.01), np.ones(n)])
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    _, during, elapsed = ticks_during(lambda: vi.rollout(x0, U))
    # Holding the GIL for the whole call would leave the counter at (almost) zero; with the
    # GIL released it runs freely for the whole call.
    assert elapsed > 0.02, "the rollout is too short to measure the GIL"
    assert during > 100, f"counter advanced only {during} times in {elapsed:.3f} s"


def test_optimize_releases_the_gil(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.01)
    n = 3000
    t = 0.01 * np.arange(n + 1)
    X_ref = np.zeros((n + 1, 8))
    X_ref[:, 0] = X_ref[:, 2] = 0.2 * np.sin(t)
    X_ref[:, 3] = 1.0
    U_ref = X_ref[1:, 2:4].copy()
    Q = np.diag([20.0, 20, 0.1, 0.1, 0.1, 0.1, 1, 1])
    R = np.diag([0.1, 0.1])
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    sol, during, _ = ticks_during(
        lambda: craneopt.optimize(vi, x0, X_ref, U_ref, Q, R, tolerance=1e-10, max_iterations=5)
    )
    assert sol.solve_time_s > 0.02, "the solve is too short to measure the GIL"
    assert during > 100, f"counter advanced only {during} times in {sol.solve_time_s:.3f} s"

"""The compiled calls release the GIL: another Python thread makes progress meanwhile.

A thread spins on a counter. Its rate during a compiled call is compared with its rate over
the same wall time while the main thread sleeps (GIL free) just before and after the call:
a call that holds the GIL stops the counter (ratio ~0), one that releases it lets it run at
about its free rate (ratio ~1 on an idle machine, ~0.7 with a CPU burner on every core). A
ratio, not a count, so a busy machine slows both rates alike. The control test checks that
the measure does see a held GIL.
"""

from __future__ import annotations

import random
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import craneopt
import numpy as np

T = TypeVar("T")

#: Measured with a CPU burner on each of 2 cores, one attempt each: rollout 0.39-0.61,
#: optimize 0.46-0.95, and a GIL-holding call (the control) 0.02-0.08 (what leaks through
#: at the call's entry, when a GIL hand-off waits for the OS scheduler).
RELEASED = 0.25


def _rates(call: Callable[[], T]) -> tuple[T, float, float]:
    """Runs `call` while a thread counts; returns its result, the counter's rate during the
    call and its rate while the main thread sleeps (ticks per second)."""
    done = threading.Event()
    ticks = 0

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1

    def sleeping(dt: float) -> float:
        t0, c0 = time.perf_counter(), ticks
        time.sleep(dt)
        return (ticks - c0) / (time.perf_counter() - t0)

    th = threading.Thread(target=count)
    th.start()
    try:
        time.sleep(0.01)  # the counter is running
        free_before = sleeping(0.05)
        t0, c0 = time.perf_counter(), ticks
        result = call()
        elapsed = time.perf_counter() - t0
        during = (ticks - c0) / elapsed
        free_after = sleeping(max(elapsed, 0.02))
    finally:
        done.set()
        th.join()
    return result, during, 0.5 * (free_before + free_after)


def progress_ratio(call: Callable[[], T], attempts: int = 3) -> tuple[T, float]:
    """The counter's rate during `call` over its free rate (the best of `attempts`: a held
    GIL gives ~0 on every attempt, so a retry cannot hide it)."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-3)  # bounds what a GIL-holding call lets through at its ends
    try:
        best = -1.0
        for _ in range(attempts):
            result, during, free = _rates(call)
            assert free > 0, "the counter thread never ran"
            best = max(best, during / free)
            if best > RELEASED:
                break
    finally:
        sys.setswitchinterval(old)
    return result, best


def test_the_measure_sees_a_held_gil() -> None:
    rng = random.Random(1)
    data = [rng.random() for _ in range(600_000)]
    _, ratio = progress_ratio(lambda: sorted(data))  # list.sort holds the GIL throughout
    # so the tests below would fail for a call that held the GIL
    assert ratio < RELEASED, f"counter ran at {ratio:.2f} of its free rate while the GIL was held"


def test_rollout_releases_the_gil(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.01)
    n = 400_000
    U = np.column_stack([0.05 * np.sin(np.arange(n) * 0.01), np.ones(n)])
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    _, ratio = progress_ratio(lambda: vi.rollout(x0, U))
    assert ratio > RELEASED, f"counter ran at only {ratio:.2f} of its free rate"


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
    sol, ratio = progress_ratio(
        lambda: craneopt.optimize(vi, x0, X_ref, U_ref, Q, R, tolerance=1e-10, max_iterations=5)
    )
    assert sol.iterations >= 1
    assert ratio > RELEASED, f"counter ran at only {ratio:.2f} of its free rate"

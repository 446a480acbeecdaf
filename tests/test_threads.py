"""Thread safety as documented: immutable classes are shared freely; a controller that is
busy in one thread refuses a second thread with a clear RuntimeError."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED

X0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def window(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = 0.01 * np.arange(n + 1)
    X = np.zeros((n + 1, 8))
    X[:, 0] = X[:, 2] = 0.2 * np.sin(t)
    X[:, 3] = 1.0
    return X, X[1:, 2:4].copy()


def test_shared_integrator_gives_the_serial_results(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.01)
    rng = np.random.default_rng(7)
    Us = [np.column_stack([0.05 * rng.standard_normal(2000), 1 + 0.01 * rng.standard_normal(2000)])
          for _ in range(6)]
    serial = [vi.rollout(X0, U) for U in Us]
    with ThreadPoolExecutor(3) as ex:
        threaded = list(ex.map(lambda U: vi.rollout(X0, U), Us))
    for a, b in zip(serial, threaded, strict=True):
        assert np.array_equal(a, b)


def test_busy_controller_refuses_another_thread(crane) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(crane, dt=0.01)
    n = 50_000
    X, U = window(n)
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=n,
                                              budget_s=None, tolerance=1e-300,
                                              max_iterations=3)
    started = threading.Event()
    finished = threading.Event()
    errors: list[BaseException] = []

    def run() -> None:
        started.set()
        try:
            ctrl.step(X0, X, U, u_now=U[0])
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)
        finished.set()

    th = threading.Thread(target=run)
    th.start()
    started.wait()
    time.sleep(0.05)
    try:
        if finished.is_set():
            pytest.skip("the step finished before the second thread tried (machine too fast)")
        with pytest.raises(RuntimeError, match="RecedingHorizonController is in use by another thread"):
            ctrl.step(X0, X, U, u_now=U[0])
        with pytest.raises(RuntimeError, match="in use by another thread"):
            _ = ctrl.budget_s
    finally:
        th.join()
    assert not errors
    # Once the first thread is done the controller serves the next caller.
    assert ctrl.last_solution is not None
    ctrl.budget_s = 1.0
    assert ctrl.budget_s == 1.0

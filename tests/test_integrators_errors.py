"""craneopt's exception types pickle: across a process pool a ConvergenceError raised in a
worker arrives as a ConvergenceError with its message (the types live in craneopt._core,
where pickle finds them)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import craneopt
import numpy as np
import pytest
from craneopt import _core


@pytest.mark.parametrize("cls", [_core.CraneoptError, _core.ConvergenceError, _core.LqrError])
def test_exceptions_pickle_with_type_and_message(cls: type) -> None:
    assert cls.__module__ == "craneopt._core"
    err = cls("something failed: 1.5e-3")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is cls
    assert str(back) == str(err) and back.args == err.args


def _failing_step(dt: float) -> None:
    """A step whose Newton solve cannot converge in one update (raises ConvergenceError)."""
    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt, tolerance=1e-14, max_iterations=1)
    x = np.array([0.5, 0.2, 0.0, 1.0, 0.3, 0.1, 0.0, 0.0])
    vi.step(x, np.array([0.4, 0.9]))


def test_convergence_error_crosses_a_process_pool() -> None:
    with pytest.raises(craneopt.ConvergenceError) as local:
        _failing_step(0.1)
    with ProcessPoolExecutor(max_workers=1) as pool:
        fut = pool.submit(_failing_step, 0.1)
        with pytest.raises(craneopt.ConvergenceError) as remote:
            fut.result(timeout=60)
    assert type(remote.value) is _core.ConvergenceError
    assert str(remote.value) == str(local.value)
    assert "converge" in str(remote.value)

"""The integrator through the Python API against the reference library's numbers."""

from __future__ import annotations

import craneopt
import numpy as np
import pytest
from conftest import load

CASES = load("vi_steps.json")["cases"]
Z = np.array(load("vi_steps.json")["z"])


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


@pytest.mark.parametrize("case", CASES, ids=[f"{c['name']}-dt{c['dt']:.4g}" for c in CASES])
def test_step_and_derivatives_match_reference(case: dict, crane: craneopt.PlanarCrane) -> None:
    vi = craneopt.MidpointVI(crane, dt=case["dt"])
    x, u, tight = np.array(case["X"]), np.array(case["U"]), case["tight"]
    x_next, info = vi.step_info(x, u)
    assert rel_err(x_next, tight["f"]) < 1e-9
    assert np.allclose(info.multipliers, case["lambda1"], rtol=1e-8, atol=1e-9)
    assert info.iterations == case["newton_iterations"]
    np.testing.assert_array_equal(vi.step(x, u), x_next)
    A, B = vi.linearize(x, u)
    assert A.shape == (8, 8) and B.shape == (8, 2)
    assert rel_err(A, tight["A"]) < 1e-8
    assert rel_err(B, tight["B"]) < 1e-8
    fxx, fxu, fuu = vi.second_order(x, u, Z)
    assert rel_err(fxx, tight["fdxdx_z"]) < 1e-7
    assert rel_err(fxu, tight["fdxdu_z"]) < 1e-7
    assert rel_err(fuu, tight["fdudu_z"]) < 1e-7
    # The DEL residual at the returned root vanishes, and the constraint holds.
    res = vi.del_residual(x, u, x_next[:2], info.multipliers)
    assert np.linalg.norm(res[:2]) < 1e-10 and abs(res[2]) < 1e-10


@pytest.mark.parametrize("run", load("open_loop.json")["runs"], ids=lambda r: f"{r['freq']}Hz")
def test_open_loop_rollout_matches_reference(run: dict, crane: craneopt.PlanarCrane) -> None:
    t = np.array(run["t"])
    vi = craneopt.MidpointVI(crane, dt=float(t[1] - t[0]))
    X = vi.rollout(np.array(run["X"][0]), np.array(run["U"]))
    assert X.shape == (len(t), 8)
    assert np.max(np.abs(X - np.array(run["X"]))) < 1e-8

"""Fuzz suite of the compiled API (``craneopt._core``).

Every compiled function, constructor, method and setter is called with arguments drawn
from valid values mutated one or two at a time into arbitrary shapes, dtypes, values and
sizes: NaN, ±inf, 1e308, huge integers (10**9, 2**62, 10**30, ...), complex numbers,
strings, bools, None, objects, object/bool/complex/string arrays, numpy masked arrays and
lists. The property: every call either returns finite outputs of the documented shape or
raises ValueError, TypeError, MemoryError or a CraneoptError subclass - never
PanicException (a BaseException), never another exception type, never a crash. Huge
sizes must be rejected by validation before any allocation, so they are cheap.

Runs:
    python -m pytest -q tests/test_fuzz_api.py                       # CI: fixed examples
    CRANEOPT_FUZZ=long python -m pytest -q tests/test_fuzz_api.py    # opt-in long run

The "ci" hypothesis profile (tests/conftest.py, the default) is derandomized and runs 100
examples per test (well under a minute in all); "long" draws 3000 fresh random examples
per test.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import craneopt
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

ALLOWED = (ValueError, TypeError, MemoryError, craneopt.CraneoptError)

X0 = np.array([0.02, -0.01, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
U0 = np.array([0.05, 1.0])
Q = np.diag([20.0, 20, 0.1, 0.1, 0.1, 0.1, 1, 1])
R = np.diag([0.1, 0.1])

# --- value strategies --------------------------------------------------------------------

ODD_FLOATS = st.sampled_from(
    [np.nan, np.inf, -np.inf, 1e308, -1e308, 1.7e308, 1e154, 5e-324, 0.0, -0.0, 1e-300]
)
ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True), ODD_FLOATS)
HUGE_INTS = st.sampled_from(
    [10**9, 2**31, 2**62, 2**63 - 1, 2**63, 2**64, 10**30, 10**400, -1, -(2**70)]
)
JUNK = st.one_of(
    st.none(),
    st.text(max_size=3),
    st.booleans(),
    st.complex_numbers(allow_nan=True, allow_infinity=True),
    st.builds(object),
    st.lists(st.text(max_size=2), max_size=3),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.sampled_from([np.complex128(1 + 1j), np.bool_(True), np.str_("1"), np.float32(np.nan)]),
)
REAL = st.one_of(
    ANY_FLOAT,
    st.integers(-(2**80), 2**80),
    HUGE_INTS,
    st.sampled_from([np.float32(0.5), np.int8(3), np.uint64(2**63), np.float64(1e308)]),
    JUNK,
)
INT = st.one_of(st.integers(-5, 60), HUGE_INTS, st.floats(-10, 10), JUNK)


def arraylike(shape: tuple[int, ...], base: np.ndarray) -> st.SearchStrategy[Any]:
    """Mutations of an array argument of documented shape `shape` whose valid value is
    `base`: odd values at valid shape, other real and non-real dtypes, wrong shapes,
    masked arrays, lists and junk."""
    wrong_shapes = hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=4)
    return st.one_of(
        # Plausible values: the numerical paths (Newton failures, overflow) get exercised.
        hnp.arrays(np.float64, shape, elements=st.floats(-3, 3)).map(lambda a: base + a),
        hnp.arrays(np.float64, shape, elements=ANY_FLOAT),
        # One odd entry in an otherwise valid value.
        st.tuples(st.integers(0, max(base.size - 1, 0)), ODD_FLOATS).map(
            lambda iv: np.where(np.arange(base.size).reshape(base.shape) == iv[0], iv[1], base)
        ),
        hnp.arrays(st.sampled_from([np.float32, np.int64, np.uint8, np.int8]), shape),
        hnp.arrays(st.sampled_from([np.bool_, np.complex128]), shape),
        hnp.arrays(np.float64, shape, elements=st.floats(-3, 3)).map(lambda a: a.astype(object)),
        hnp.arrays(np.float64, shape, elements=st.floats(-3, 3)).map(lambda a: a.astype(str)),
        hnp.arrays(np.float64, wrong_shapes, elements=st.floats(-3, 3)),
        st.booleans().map(lambda m: np.ma.masked_array(base, mask=np.full(base.shape, m))),
        st.just(base.tolist()),
        st.just((base + 0j).tolist()),
        JUNK,
        REAL,
    )


def apply_mutations(
    draw: Callable[..., Any], base: dict[str, Any], mutations: dict[str, st.SearchStrategy[Any]]
) -> dict[str, Any]:
    """`base` with up to two of its arguments replaced by a draw of their mutation."""
    names = draw(st.lists(st.sampled_from(sorted(mutations)), max_size=2, unique=True))
    args = dict(base)
    for name in names:
        args[name] = draw(mutations[name], label=name)
    return args


def check(call: Callable[[], Any], validate: Callable[[Any], None]) -> None:
    """The property: an allowed exception, or a result that `validate` accepts."""
    try:
        result = call()
    except ALLOWED:
        return
    except BaseException as e:  # PanicException, OverflowError, SystemError, ...
        pytest.fail(f"{type(e).__module__}.{type(e).__name__} escaped: {e}")
    validate(result)


def finite(a: Any, shape: tuple[int, ...]) -> None:
    a = np.asarray(a)
    assert a.dtype == np.float64
    assert a.shape == shape, (a.shape, shape)
    assert np.all(np.isfinite(a)), a


def window(n: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.tile(X0, (n + 1, 1))
    X[:, 2] = np.linspace(0.0, 0.05, n + 1)
    return X, X[1:, 2:4].copy()


HORIZONS = st.sampled_from([1, 2, 3, 5])

# --- the compiled API --------------------------------------------------------------------


@given(st.data())
def test_planar_crane(data: st.DataObject) -> None:
    base = {"mass": 0.1244, "gravity": 9.81, "damping": 0.05, "robot_height": 1.0}
    args = apply_mutations(data.draw, base, dict.fromkeys(base, REAL))

    def validate(c: Any) -> None:
        for name in base:
            v = getattr(c, name)
            assert isinstance(v, float) and np.isfinite(v)

    check(lambda: craneopt.PlanarCrane(**args), validate)


@given(st.data())
def test_midpoint_vi(data: st.DataObject) -> None:
    crane = craneopt.PlanarCrane()
    base: dict[str, Any] = {"system": crane, "dt": 0.1, "tolerance": 1e-10, "max_iterations": 50}
    mutations = {"system": JUNK, "dt": REAL, "tolerance": REAL, "max_iterations": INT}
    args = apply_mutations(data.draw, base, mutations)

    def validate(vi: Any) -> None:
        assert np.isfinite(vi.dt) and vi.dt > 0
        assert 1 <= vi.max_iterations <= 10_000

    check(lambda: craneopt.MidpointVI(**args), validate)


def vi_fixture(data: st.DataObject) -> Any:
    dt = data.draw(st.sampled_from([0.01, 0.1, 0.5]), label="dt")
    return craneopt.MidpointVI(craneopt.PlanarCrane(), dt=dt)


XU = {"x": arraylike((8,), X0), "u": arraylike((2,), U0)}


@given(st.data())
def test_step_and_step_info(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    args = apply_mutations(data.draw, {"x": X0, "u": U0}, XU)
    check(lambda: vi.step(**args), lambda r: finite(r, (8,)))

    def validate(r: Any) -> None:
        finite(r[0], (8,))
        finite(r[1].multipliers, (1,))
        assert np.isfinite(r[1].residual) and r[1].iterations >= 0

    check(lambda: vi.step_info(**args), validate)


@given(st.data())
def test_linearize_and_second_order(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    z = np.ones(8)
    mutations = dict(XU, z=arraylike((8,), z))
    args = apply_mutations(data.draw, {"x": X0, "u": U0, "z": z}, mutations)
    xu = {k: args[k] for k in ("x", "u")}

    def lin(r: Any) -> None:
        finite(r[0], (8, 8))
        finite(r[1], (8, 2))

    def so(r: Any) -> None:
        finite(r[0], (8, 8))
        finite(r[1], (8, 2))
        finite(r[2], (2, 2))

    check(lambda: vi.linearize(**xu), lin)
    check(lambda: vi.second_order(**args), so)


@given(st.data())
def test_del_residual(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    q_next = np.array([0.02, -0.01])
    lam = np.array([0.1])
    mutations = dict(XU, q_next=arraylike((2,), q_next), multipliers=arraylike((1,), lam))
    args = apply_mutations(data.draw, {"x": X0, "u": U0, "q_next": q_next, "multipliers": lam}, mutations)
    check(lambda: vi.del_residual(**args), lambda r: finite(r, (3,)))


@given(st.data())
def test_rollout(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    n = data.draw(HORIZONS, label="N")
    _, U = window(n)
    args = apply_mutations(data.draw, {"x0": X0, "U": U}, {"x0": arraylike((8,), X0), "U": arraylike((n, 2), U)})

    def validate(r: Any) -> None:
        finite(r, (np.asarray(args["U"]).shape[0] + 1, 8))

    check(lambda: vi.rollout(**args), validate)


X0_3D = np.array([0.02, -0.01, 1.0 - np.sqrt(1.0 - 0.0005), 0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0])
U0_3D = np.array([0.05, -0.02, 1.0])


@given(st.data())
def test_spatial_crane_and_its_vi(data: st.DataObject) -> None:
    """The 3-D crane through the same generic bindings: its constructor and every method
    of its integrator, with shapes that follow it (12 states, 3 inputs, 3 + 1 DEL unknowns)."""
    base = {"mass": 0.1244, "gravity": 9.81, "damping": 0.05, "robot_height": 1.0}
    args = apply_mutations(data.draw, base, dict.fromkeys(base, REAL))
    check(lambda: craneopt.SpatialCrane(**args), lambda c: None)
    dt = data.draw(st.sampled_from([0.01, 0.1, 0.5]), label="dt")
    vi = craneopt.MidpointVI(craneopt.SpatialCrane(), dt=dt)
    z = np.ones(12)
    q_next = X0_3D[:3].copy()
    lam = np.array([0.1])
    n = data.draw(HORIZONS, label="N")
    U = np.tile(U0_3D, (n, 1))
    base3: dict[str, Any] = {"x": X0_3D, "u": U0_3D, "z": z, "q_next": q_next,
                             "multipliers": lam, "U": U}
    mutations = {"x": arraylike((12,), X0_3D), "u": arraylike((3,), U0_3D),
                 "z": arraylike((12,), z), "q_next": arraylike((3,), q_next),
                 "multipliers": arraylike((1,), lam), "U": arraylike((n, 3), U)}
    a = apply_mutations(data.draw, base3, mutations)
    check(lambda: vi.step(a["x"], a["u"]), lambda r: finite(r, (12,)))
    check(lambda: vi.step_info(a["x"], a["u"]), lambda r: finite(r[1].multipliers, (1,)))
    check(lambda: vi.linearize(a["x"], a["u"]),
          lambda r: (finite(r[0], (12, 12)), finite(r[1], (12, 3))))
    check(lambda: vi.second_order(a["x"], a["u"], a["z"]),
          lambda r: (finite(r[0], (12, 12)), finite(r[1], (12, 3)), finite(r[2], (3, 3))))
    check(lambda: vi.del_residual(a["x"], a["u"], a["q_next"], a["multipliers"]),
          lambda r: finite(r, (4,)))
    check(lambda: vi.rollout(a["x"], a["U"]),
          lambda r: finite(r, (np.asarray(a["U"]).shape[0] + 1, 12)))


@given(st.data())
def test_tv_lqr(data: st.DataObject) -> None:
    n = data.draw(HORIZONS, label="N")
    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt=0.1)
    A1, B1 = vi.linearize(X0, U0)
    A, B = np.tile(A1, (n, 1, 1)), np.tile(B1, (n, 1, 1))
    base = {"A": A, "B": B, "Q": Q, "R": R, "Qf": Q}
    mutations = {
        "A": arraylike((n, 8, 8), A),
        "B": arraylike((n, 8, 2), B),
        "Q": arraylike((8, 8), Q),
        "R": arraylike((2, 2), R),
        "Qf": arraylike((8, 8), Q),
    }
    args = apply_mutations(data.draw, base, mutations)

    def validate(r: Any) -> None:
        m = np.asarray(args["A"]).shape[0]
        finite(r[0], (m, 2, 8))
        finite(r[1], (m + 1, 8, 8))

    check(lambda: craneopt.tv_lqr(**args), validate)


@given(st.data())
def test_dare(data: st.DataObject) -> None:
    A = np.eye(8) * 0.9
    B = np.vstack([np.zeros((6, 2)), np.eye(2)])
    base = {"A": A, "B": B, "Q": Q, "R": R, "tolerance": 1e-10, "max_iterations": 2000}
    mutations = {
        "A": arraylike((8, 8), A),
        "B": arraylike((8, 2), B),
        "Q": arraylike((8, 8), Q),
        "R": arraylike((2, 2), R),
        "tolerance": REAL,
        # Valid iteration caps stay small, so that a tiny tolerance cannot run long.
        "max_iterations": st.one_of(st.integers(-3, 3000), HUGE_INTS, JUNK),
    }
    args = apply_mutations(data.draw, base, mutations)

    def validate(r: Any) -> None:
        finite(r[0], (2, 8))
        finite(r[1], (8, 8))

    check(lambda: craneopt.dare(**args), validate)


def optimizer_mutations() -> dict[str, st.SearchStrategy[Any]]:
    """Mutations of the settings shared by optimize and the controller."""
    return {
        "tolerance": REAL,
        "max_iterations": INT,
        "methods": st.one_of(
            st.tuples(st.sampled_from(["steepest", "quasi", "newton", "x", ""]),
                      st.sampled_from(["steepest", "quasi", "newton", "NEWTON"])),
            JUNK,
        ),
        "projection_Q": arraylike((8, 8), np.eye(8)),
        "projection_R": arraylike((2, 2), np.eye(2)),
        "armijo_alpha": REAL,
        "armijo_beta": REAL,
        "armijo_max_steps": st.one_of(st.integers(-3, 1000), HUGE_INTS, JUNK),
        "Qf": arraylike((8, 8), Q),
    }


def valid_solution(sol: Any, n: int) -> None:
    finite(sol.X, (n + 1, 8))
    finite(sol.U, (n, 2))
    finite(sol.K, (n, 2, 8))
    assert np.isfinite(sol.cost) and np.isfinite(sol.initial_cost)
    assert sol.status in (craneopt.Status.CONVERGED, craneopt.Status.MAX_ITERATIONS,
                          craneopt.Status.TIME_LIMIT, craneopt.Status.LINE_SEARCH_FAILED)


@given(st.data())
def test_optimize(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    n = data.draw(HORIZONS, label="N")
    X, U = window(n)
    base: dict[str, Any] = {"vi": vi, "x0": X0, "X_ref": X, "U_ref": U, "Q": Q, "R": R,
                            "max_iterations": 5}
    mutations = dict(
        optimizer_mutations(),
        vi=JUNK,
        x0=arraylike((8,), X0),
        X_ref=arraylike((n + 1, 8), X),
        U_ref=arraylike((n, 2), U),
        Q=arraylike((8, 8), Q),
        R=arraylike((2, 2), R),
        U_init=arraylike((n, 2), U),
        budget_s=REAL,
    )
    args = apply_mutations(data.draw, base, mutations)
    check(lambda: craneopt.optimize(**args), lambda s: valid_solution(s, len(s.U)))


@given(st.data())
def test_receding_horizon_controller(data: st.DataObject) -> None:
    vi = vi_fixture(data)
    n = data.draw(HORIZONS, label="N")
    base: dict[str, Any] = {"vi": vi, "Q": Q, "R": R, "horizon_steps": n, "budget_s": None,
                            "max_iterations": 5}
    mutations = dict(
        optimizer_mutations(),
        vi=JUNK,
        Q=arraylike((8, 8), Q),
        R=arraylike((2, 2), R),
        horizon_steps=st.one_of(HORIZONS, st.integers(-3, 0), HUGE_INTS, JUNK),
        budget_s=REAL,
        warm_start=st.one_of(st.booleans(), JUNK, REAL),
    )
    args = apply_mutations(data.draw, base, mutations)
    try:
        ctrl = craneopt.RecedingHorizonController(**args)
    except ALLOWED:
        return
    except BaseException as e:
        pytest.fail(f"{type(e).__name__} escaped the constructor: {e}")
    m = ctrl.horizon_steps
    assert m == args["horizon_steps"]
    X, U = window(m)
    step_base = {"x_est": X0, "X_ref_window": X, "U_ref_window": U, "u_now": U0}
    step_mutations = {
        "x_est": arraylike((8,), X0),
        "X_ref_window": arraylike((m + 1, 8), X),
        "U_ref_window": arraylike((m, 2), U),
        "u_now": arraylike((2,), U0),
    }
    # A valid first step half of the time, so that later calls meet a warm controller.
    if data.draw(st.booleans(), label="warm up"):
        check(lambda: ctrl.step(**step_base), lambda u: finite(u, (2,)))
    step_args = apply_mutations(data.draw, step_base, step_mutations)

    def validate(u: Any) -> None:
        finite(u, (2,))
        finite(ctrl.predicted_state, (8,))
        # A step that degraded to a fallback input has no solution of its own.
        fallback = ctrl.last_fallback
        if fallback in (None, "rollout_failed:optimized_from_hold"):
            valid_solution(ctrl.last_solution, m)
        else:
            assert isinstance(fallback, str) and ctrl.last_solution is None

    check(lambda: ctrl.step(**step_args), validate)
    budget = data.draw(REAL, label="budget_s setter")

    def set_budget() -> None:
        ctrl.budget_s = budget

    check(set_budget, lambda _: None)
    b = ctrl.budget_s
    assert b is None or 1e-9 <= b <= 1e9
    check(lambda: ctrl.step(X0, X, U), lambda u: finite(u, (2,)))

"""The compiled frames systems (``craneopt._core.FramesSystem``) through every binding.

Independent checks: the planar crane written as a frames spec is the built-in
``PlanarCrane`` (its own hand-written mechanics), so every result must agree to round-off
at the user's sizes (8 states, 2 inputs, although it runs in a padded size class); a
pendulum on a force-driven cart against trep's numbers
(``tests/data/frames/trep_forced_cart_pendulum.json``, copied from the shared reference);
rollouts against repeated steps; pickles against the originals bit for bit."""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path
from typing import Any

import craneopt
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED
from craneopt import _core

DT = 0.05
REF = json.loads(
    (Path(__file__).parent / "data" / "frames" / "trep_forced_cart_pendulum.json").read_text()
)


def frame(name: str, parent: int | None, kind: str, value: int | float,
          mass: float = 0.0) -> dict[str, Any]:
    return {"name": name, "parent": parent, "kind": kind, "value": value, "mass": mass,
            "inertia": [0.0, 0.0, 0.0]}


def crane_spec(mass: float = 0.1244, g: float = 9.81, c: float = 0.05,
               h0: float = 1.0) -> dict[str, Any]:
    """The planar crane (MODEL_SPEC) as frames: a mass at (xm, ym) on a string of length r
    from a robot at (xr, h0)."""
    return {
        "configs": [{"name": "xm", "kinematic": False}, {"name": "ym", "kinematic": False},
                    {"name": "xr", "kinematic": True}, {"name": "r", "kinematic": True}],
        "frames": [frame("x-mass", None, "tx", 0), frame("y-mass", 0, "ty", 1, mass),
                   frame("robot_plane", None, "ty", h0), frame("x-robot", 2, "tx", 2)],
        "gravity": [0.0, -g, 0.0],
        "damping": [c, c, 0.0, 0.0],
        "distances": [{"frame_a": 1, "frame_b": 3, "length": 3}],
        "forces": [],
    }


def cart_pendulum_spec() -> dict[str, Any]:
    """trep's forced cart pendulum (tests/data/frames/README of the shared reference)."""
    return {
        "configs": [{"name": "xc", "kinematic": False}, {"name": "th", "kinematic": False}],
        "frames": [frame("cart", None, "tx", 0, 1.0), frame("pivot", 0, "rz", 1),
                   frame("bob", 1, "ty", -0.5, 0.25)],
        "gravity": [0.0, -9.81, 0.0],
        "damping": [0.05, 0.05],
        "forces": [{"config": 0, "name": "u_xc"}],
    }


@pytest.fixture(scope="module")
def crane_pair() -> tuple[craneopt.MidpointVI, craneopt.MidpointVI]:
    frames = craneopt.MidpointVI(_core.FramesSystem(crane_spec()), DT)
    builtin = craneopt.MidpointVI(craneopt.PlanarCrane(), DT)
    return frames, builtin


def crane_state(xm: float, xr: float, r: float, pxm: float = 0.0, pym: float = 0.0,
                vxr: float = 0.0, vr: float = 0.0) -> np.ndarray:
    ym = 1.0 - np.sqrt(r**2 - (xm - xr) ** 2)
    return np.array([xm, ym, xr, r, pxm, pym, vxr, vr])


CRANE_CASES = [
    (crane_state(0.0, 0.0, 0.99), np.array([0.0, 0.99])),
    (crane_state(0.1, 0.02, 0.8, 0.01, -0.003, 0.2, -0.1), np.array([0.05, 0.78])),
    (crane_state(-0.3, 0.1, 0.6, -0.02, 0.01, -0.4, 0.3), np.array([0.2, 0.65])),
]

# Round-off between two implementations of the same equations.
CLOSE = {"rtol": 1e-9, "atol": 1e-12}


def test_sizes_and_names() -> None:
    s = _core.FramesSystem(crane_spec())
    assert (s.nx, s.nu, s.nq, s.nd, s.nk, s.nc, s.nf) == (8, 2, 4, 2, 2, 1, 0)
    assert s.state_names == ("xm", "ym", "xr", "r", "p_xm", "p_ym", "v_xr", "v_r")
    assert s.input_names == ("xr", "r")
    assert s.config_names == ("xm", "ym", "xr", "r")
    assert s.frame_names == ("x-mass", "y-mass", "robot_plane", "x-robot")
    vi = craneopt.MidpointVI(s, DT)
    assert (vi.nx, vi.nu, vi.nq) == (8, 2, 4)
    assert vi.state_names == s.state_names and vi.input_names == s.input_names
    p = _core.FramesSystem(cart_pendulum_spec())
    assert (p.nx, p.nu, p.nq, p.nd, p.nk, p.nc, p.nf) == (4, 1, 2, 2, 0, 0, 1)
    assert p.state_names == tuple(REF["state_order"])
    assert p.input_names == tuple(REF["input_order"])


@pytest.mark.parametrize("case", range(len(CRANE_CASES)))
def test_crane_step_derivatives_match_builtin(crane_pair, case: int) -> None:  # type: ignore[no-untyped-def]
    vf, vc = crane_pair
    x, u = CRANE_CASES[case]
    xf = vf.step(x, u)
    assert xf.shape == (8,)
    np.testing.assert_allclose(xf, vc.step(x, u), **CLOSE)
    (_, info_f), (_, info_c) = vf.step_info(x, u), vc.step_info(x, u)
    assert info_f.multipliers.shape == (1,)
    np.testing.assert_allclose(info_f.multipliers, info_c.multipliers, **CLOSE)
    assert info_f.iterations == info_c.iterations
    (af, bf), (ac, bc) = vf.linearize(x, u), vc.linearize(x, u)
    assert af.shape == (8, 8) and bf.shape == (8, 2)
    np.testing.assert_allclose(af, ac, **CLOSE)
    np.testing.assert_allclose(bf, bc, **CLOSE)
    z = np.linspace(-1.0, 1.5, 8)
    for mf, mc, shape in zip(vf.second_order(x, u, z), vc.second_order(x, u, z),
                             [(8, 8), (8, 2), (2, 2)], strict=True):
        assert mf.shape == shape
        np.testing.assert_allclose(mf, mc, rtol=1e-9, atol=1e-10)
    q_next = xf[:2] + 1e-3
    lam = info_f.multipliers + 0.01
    rf = vf.del_residual(x, u, q_next, lam)
    assert rf.shape == (3,)
    np.testing.assert_allclose(rf, vc.del_residual(x, u, q_next, lam), **CLOSE)


def test_crane_rollout_matches_builtin_and_steps(crane_pair) -> None:  # type: ignore[no-untyped-def]
    vf, vc = crane_pair
    t = DT * np.arange(60)
    U = np.column_stack([0.3 * np.sin(1.5 * t), 0.9 + 0.05 * np.cos(t)])
    x0 = crane_state(0.0, 0.0, 0.9)
    Xf = vf.rollout(x0, U)
    assert Xf.shape == (61, 8)
    np.testing.assert_allclose(Xf, vc.rollout(x0, U), rtol=1e-8, atol=1e-11)
    # Repeated steps (each cold-started, so equal to round-off: the rollout continues
    # each Newton solve from the previous stage).
    x = x0
    for k in range(5):
        x = vf.step(x, U[k])
    np.testing.assert_allclose(Xf[5], x, rtol=1e-12, atol=1e-15)


def crane_problem(vi: craneopt.MidpointVI, n: int = 20) -> dict[str, Any]:
    t = DT * np.arange(n)
    U_ref = np.column_stack([0.4 * t / t[-1], 0.9 - 0.1 * t / t[-1]])
    x0 = crane_state(0.0, 0.0, 0.9)
    X_ref = vi.rollout(x0, U_ref)
    X_ref[:, 0] += 0.05  # a reference the inputs cannot follow exactly
    return {"x0": x0, "X_ref": X_ref, "U_ref": U_ref, "Q": Q_SEED, "R": R_SEED}


def test_crane_optimize_matches_builtin(crane_pair) -> None:  # type: ignore[no-untyped-def]
    vf, vc = crane_pair
    p = crane_problem(vc)
    sf = craneopt.optimize(vf, **p, tolerance=1e-9)
    sc = craneopt.optimize(vc, **p, tolerance=1e-9)
    assert sf.X.shape == (21, 8) and sf.U.shape == (20, 2) and sf.K.shape == (20, 2, 8)
    assert (sf.nx, sf.nu) == (8, 2)
    assert sf.status == sc.status and sf.iterations == sc.iterations
    np.testing.assert_allclose(sf.cost, sc.cost, rtol=1e-9)
    np.testing.assert_allclose(sf.X, sc.X, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(sf.U, sc.U, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(sf.K, sc.K, rtol=1e-6, atol=1e-8)
    # Dynamically feasible at the user's sizes: X is the rollout of U.
    np.testing.assert_allclose(vf.rollout(p["x0"], sf.U), sf.X, rtol=1e-9, atol=1e-12)


def test_crane_optimize_with_limits_matches_builtin(crane_pair) -> None:  # type: ignore[no-untyped-def]
    vf, vc = crane_pair
    p = crane_problem(vc)
    lim = craneopt.Limits(u_lower=[-np.inf, 0.85], u_upper=[0.3, np.inf], rate_max=[2.0, 1.0],
                          x_upper=[np.inf] * 8)
    sf = craneopt.optimize(vf, **p, limits=lim)
    sc = craneopt.optimize(vc, **p, limits=lim)
    assert sf.U[:, 0].max() <= 0.3 and sf.U[:, 1].min() >= 0.85
    np.testing.assert_allclose(sf.cost, sc.cost, rtol=1e-8)
    np.testing.assert_allclose(sf.U, sc.U, rtol=1e-6, atol=1e-9)
    assert sf.max_violation == pytest.approx(sc.max_violation, abs=1e-12)
    with pytest.raises(ValueError, match=r"^u_lower: .*the system has nu = 2: expected shape \(2,\)"):
        craneopt.optimize(vf, **p, limits=craneopt.Limits(u_lower=[0.0, 0.0, 0.0, 0.0]))


def test_crane_controller_matches_builtin_and_pickles(crane_pair) -> None:  # type: ignore[no-untyped-def]
    vf, vc = crane_pair
    n = 10
    p = crane_problem(vc, 40)
    cf = craneopt.RecedingHorizonController(vf, Q_SEED, R_SEED, horizon_steps=n)
    cc = craneopt.RecedingHorizonController(vc, Q_SEED, R_SEED, horizon_steps=n)
    x_f = x_c = p["x0"]
    u_f = u_c = p["U_ref"][0]
    for k in range(4):
        window = (p["X_ref"][k + 1:k + n + 2], p["U_ref"][k + 1:k + n + 1])
        un_f = cf.step(x_f, *window, u_now=u_f if k == 0 else None)
        un_c = cc.step(x_c, *window, u_now=u_c if k == 0 else None)
        assert un_f.shape == (2,)
        np.testing.assert_allclose(un_f, un_c, rtol=1e-7, atol=1e-10)
        assert cf.predicted_state.shape == (8,)
        np.testing.assert_allclose(cf.predicted_state, cc.predicted_state, rtol=1e-9, atol=1e-12)
        sol = cf.last_solution
        assert sol is not None and sol.X.shape == (n + 1, 8) and sol.K.shape == (n, 2, 8)
        x_f, x_c = vf.step(x_f, u_f), vc.step(x_c, u_c)
        u_f, u_c = un_f, un_c
    # The warm-start state survives pickling: the next step is the same, bit for bit.
    clone = pickle.loads(pickle.dumps(cf))
    deep = copy.deepcopy(cf)
    window = (p["X_ref"][5:n + 6], p["U_ref"][5:n + 5])
    expected = cf.step(x_f, *window)
    np.testing.assert_array_equal(clone.step(x_f, *window), expected)
    np.testing.assert_array_equal(deep.step(x_f, *window), expected)


def test_pickle_and_copy_round_trip() -> None:
    s = _core.FramesSystem(crane_spec())
    for t in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s), copy.copy(s)):
        assert isinstance(t, _core.FramesSystem)
        assert t.spec() == s.spec()
        assert t.state_names == s.state_names and t.frame_names == s.frame_names
    # The spec read back is the one given (missing optional keys filled in).
    spec = crane_spec()
    assert s.spec() == spec
    assert _core.FramesSystem(s.spec()).spec() == spec
    vi = craneopt.MidpointVI(s, DT, tolerance=1e-12)
    vi2 = pickle.loads(pickle.dumps(vi))
    assert isinstance(vi2.system, _core.FramesSystem) and vi2.tolerance == 1e-12
    x, u = CRANE_CASES[1]
    np.testing.assert_array_equal(vi2.step(x, u), vi.step(x, u))
    sol = craneopt.optimize(vi, **crane_problem(vi, 8))
    sol2 = pickle.loads(pickle.dumps(sol))
    np.testing.assert_array_equal(sol2.X, sol.X)
    np.testing.assert_array_equal(sol2.K, sol.K)
    assert sol2.X.shape == (9, 8)


def test_frame_positions_energy_constraints() -> None:
    s = _core.FramesSystem(crane_spec())
    q = np.array([0.2, 0.3, -0.1, 0.8])
    pos = s.frame_positions(q)
    assert pos.shape == (4, 3)
    np.testing.assert_allclose(pos, [[0.2, 0, 0], [0.2, 0.3, 0], [0, 1, 0], [-0.1, 1, 0]])
    h = s.constraints(q)
    np.testing.assert_allclose(h, [0.3**2 + 0.7**2 - 0.8**2])
    v = np.array([0.5, -0.2, 1.0, 0.0])
    energy = 0.5 * 0.1244 * (0.5**2 + 0.2**2) + 0.1244 * 9.81 * 0.3
    assert s.energy(q, v) == pytest.approx(energy, rel=1e-14)
    with pytest.raises(ValueError, match=r"^q: expected shape \(4,\), got \(3,\)"):
        s.frame_positions(q[:3])


# ---------------------------------------------------------------- trep's cart pendulum


@pytest.fixture(scope="module")
def cart() -> _core.FramesSystem:
    return _core.FramesSystem(cart_pendulum_spec())


@pytest.mark.parametrize("i", range(len(REF["cases"])))
def test_cart_pendulum_against_trep(cart, i: int) -> None:  # type: ignore[no-untyped-def]
    c = REF["cases"][i]
    tight = c["tight"]
    vi = craneopt.MidpointVI(cart, c["dt"], tolerance=1e-13)
    x, u = np.array(c["X"]), np.array(c["U"])
    xn, info = vi.step_info(x, u)
    assert xn.shape == (4,) and info.multipliers.shape == (0,)
    np.testing.assert_allclose(xn, tight["f"], rtol=1e-10, atol=1e-11)
    a, b = vi.linearize(x, u)
    assert a.shape == (4, 4) and b.shape == (4, 1)
    np.testing.assert_allclose(a, tight["A"], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(b, tight["B"], rtol=1e-8, atol=1e-10)
    fxx, fxu, fuu = vi.second_order(x, u, np.array(REF["z"]))
    assert fxx.shape == (4, 4) and fxu.shape == (4, 1) and fuu.shape == (1, 1)
    np.testing.assert_allclose(fxx, tight["fdxdx_z"], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(fxu, tight["fdxdu_z"], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(fuu, tight["fdudu_z"], rtol=1e-7, atol=1e-8)
    # The DEL residual vanishes at the step's root.
    r = vi.del_residual(x, u, xn[:2], info.multipliers)
    assert r.shape == (2,)
    assert np.abs(r).max() < 1e-11


def test_cart_pendulum_rollout_and_energy_against_trep(cart) -> None:  # type: ignore[no-untyped-def]
    ro = REF["rollout"]
    vi = craneopt.MidpointVI(cart, ro["dt"], tolerance=1e-13)
    X = vi.rollout(np.array(ro["X"][0]), np.array(ro["U"]))
    assert X.shape == (ro["N"] + 1, 4)
    np.testing.assert_allclose(X, ro["X_tight"], rtol=1e-8, atol=1e-10)
    q = X[:, :2]
    mid = [cart.energy(0.5 * (q[k] + q[k + 1]), (q[k + 1] - q[k]) / ro["dt"])
           for k in range(ro["N"])]
    np.testing.assert_allclose(mid, ro["E_trep_total_energy_mid"], rtol=1e-9, atol=1e-10)


def test_cart_pendulum_optimize_and_controller_at_user_sizes(cart) -> None:  # type: ignore[no-untyped-def]
    vi = craneopt.MidpointVI(cart, 0.05)
    n = 30
    x0 = np.array([0.0, 0.3, 0.0, 0.0])
    X_ref = np.zeros((n + 1, 4))
    U_ref = np.zeros((n, 1))
    Q, R = np.diag([10.0, 10.0, 0.1, 0.1]), np.array([[0.01]])
    lim = craneopt.Limits(u_lower=[-2.0], u_upper=[2.0])
    sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q, R, limits=lim, max_iterations=100)
    assert sol.X.shape == (n + 1, 4) and sol.U.shape == (n, 1) and sol.K.shape == (n, 1, 4)
    assert np.abs(sol.U).max() <= 2.0
    assert sol.cost < 0.5 * sol.initial_cost  # damping the swing pays
    np.testing.assert_allclose(vi.rollout(x0, sol.U), sol.X, rtol=1e-9, atol=1e-12)
    c = craneopt.RecedingHorizonController(vi, Q, R, horizon_steps=10, limits=lim)
    u = c.step(x0, X_ref[:11], U_ref[:10], u_now=[0.0])
    assert u.shape == (1,) and abs(u[0]) <= 2.0
    assert c.predicted_state.shape == (4,)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(c)).step(x0, X_ref[:11], U_ref[:10]),
                                  c.step(x0, X_ref[:11], U_ref[:10]))
    with pytest.raises(ValueError, match=r"^x0: expected shape \(4,\), got \(12,\)"):
        craneopt.optimize(vi, np.zeros(12), X_ref, U_ref, Q, R)
    with pytest.raises(ValueError, match=r"^R: expected shape \(1, 1\)"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q, np.eye(4))
    with pytest.raises(ValueError, match=r"^R: must be positive definite"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q, np.array([[0.0]]))
    with pytest.raises(ValueError, match=r"^rate_max: entry 0 is the force input 'u_xc'"):
        craneopt.optimize(vi, x0, X_ref, U_ref, Q, R, limits=craneopt.Limits(rate_max=[1.0]))


# ---------------------------------------------------------------- the system protocol


class UserSystem:
    """A stand-in for craneopt.frames.System: anything with __craneopt_system__()."""

    def __init__(self, spec: dict[str, Any]) -> None:
        self.spec = spec

    def __craneopt_system__(self) -> _core.FramesSystem:
        return _core.FramesSystem(self.spec)


class Liar:
    def __craneopt_system__(self) -> object:
        return craneopt.PlanarCrane()


def test_system_protocol() -> None:
    user = UserSystem(crane_spec())
    vi = craneopt.MidpointVI(user, DT)
    assert vi.system is user and vi.nx == 8
    x, u = CRANE_CASES[1]
    np.testing.assert_array_equal(vi.step(x, u), craneopt.MidpointVI(_core.FramesSystem(crane_spec()), DT).step(x, u))
    s = _core.FramesSystem(crane_spec())
    assert s.__craneopt_system__() is s
    with pytest.raises(TypeError, match=r"__craneopt_system__\(\) must return a craneopt._core.FramesSystem, not PlanarCrane"):
        craneopt.MidpointVI(Liar(), DT)
    with pytest.raises(TypeError, match=r"^system: must be a PlanarCrane, a SpatialCrane, a FramesSystem"):
        craneopt.MidpointVI(object(), DT)


# ---------------------------------------------------------------- bad specs


def with_(spec: dict[str, Any], path: list[Any], value: Any) -> dict[str, Any]:
    spec = copy.deepcopy(spec)
    d = spec
    for k in path[:-1]:
        d = d[k]
    if value is KeyError:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return spec


BAD = [
    (["configs"], KeyError, r"spec: missing key 'configs'"),
    (["colour"], "red", r"spec: unknown key 'colour'"),
    (["frames", 1, "kind"], "tw", r"spec\['frames'\]\[1\] \(frame 'y-mass'\)\['kind'\]: must be one of"),
    (["frames", 1, "value"], "ym", r"\['value'\]: must be a configuration index \(int\) or a fixed value"),
    (["frames", 1, "value"], 7, r"frame 'y-mass'"),
    (["frames", 1, "value"], -1, r"\['value'\]: must be an index"),
    (["frames", 1, "value"], 2**80, r"\['value'\]: must be an index"),
    (["frames", 1, "parent"], 3, r"frame 'y-mass'"),
    (["frames", 1, "parent"], 10**30, r"\['parent'\]: must be an index"),
    (["frames", 1, "mass"], -1.0, r"frame 'y-mass'"),
    (["frames", 1, "mass"], float("nan"), r"\['mass'\]: must be finite"),
    (["frames", 1, "inertia"], [1.0, 2.0], r"\['inertia'\]: must have 3 entries"),
    (["frames", 3, "name"], "y-mass", r"y-mass"),
    (["configs", 1, "kinematic"], 1, r"spec\['configs'\]\[1\]\['kinematic'\]: must be a bool"),
    (["configs", 3, "kinematic"], False, r"'r'"),
    (["distances", 0, "length"], 0, r"xm"),
    (["distances", 0, "frame_b"], 1, r"distance"),
    (["forces"], [{"config": 2, "name": "u"}], r"xr"),
    (["gravity"], [0.0, float("inf"), 0.0], r"spec\['gravity'\]\[1\]: must be finite"),
    (["damping"], [0.05], r"damping"),
]


@pytest.mark.parametrize(("path", "value", "match"), BAD)
def test_bad_specs_raise_named_value_errors(path: list[Any], value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        _core.FramesSystem(with_(crane_spec(), path, value))


def test_absurd_specs_do_not_panic() -> None:
    with pytest.raises(TypeError, match=r"^spec: must be a dict, not list"):
        _core.FramesSystem([])  # type: ignore[arg-type]
    # Too large for every size class: 20 dynamic configurations.
    n = 20
    big = {
        "configs": [{"name": f"q{i}"} for i in range(n)],
        "frames": [frame(f"f{i}", i - 1 if i else None, "tx", i, 1.0) for i in range(n)],
    }
    with pytest.raises(ValueError, match=r"too large: 20 dynamic"):
        _core.FramesSystem(big)
    # Too many frames.
    many = {"configs": [{"name": "q"}],
            "frames": [frame("f0", None, "tx", 0, 1.0)]
            + [frame(f"f{i}", i - 1, "ty", 0.1) for i in range(1, 10_000)]}
    with pytest.raises(ValueError):
        _core.FramesSystem(many)
    with pytest.raises(ValueError, match=r"at least one dynamic"):
        _core.FramesSystem({"configs": [{"name": "q", "kinematic": True}],
                            "frames": [frame("f", None, "tx", 0, 1.0)]})


# ---------------------------------------------------------------- other shapes and classes


def spatial_spec(mass: float = 0.1244, g: float = 9.81, c: float = 0.05,
                 h0: float = 1.0) -> dict[str, Any]:
    """The 3-D crane as frames (z up): the mass at (xm, ym, zm), the robot at (xr, yr, h0)."""
    names = ["xm", "ym", "zm", "xr", "yr", "r"]
    return {
        "configs": [{"name": n, "kinematic": i >= 3} for i, n in enumerate(names)],
        "frames": [frame("mx", None, "tx", 0), frame("my", 0, "ty", 1),
                   frame("mass", 1, "tz", 2, mass), frame("plane", None, "tz", h0),
                   frame("rx", 3, "tx", 3), frame("robot", 4, "ty", 4)],
        "gravity": [0.0, 0.0, -g],
        "damping": [c, c, c, 0.0, 0.0, 0.0],
        "distances": [{"frame_a": 2, "frame_b": 5, "length": 5}],
    }


def test_spatial_crane_matches_builtin() -> None:
    vf = craneopt.MidpointVI(_core.FramesSystem(spatial_spec()), DT)
    vc = craneopt.MidpointVI(craneopt.SpatialCrane(), DT)
    assert (vf.nx, vf.nu) == (12, 3)
    r, xm, ym, xr, yr = 0.9, 0.1, -0.05, 0.02, 0.01
    zm = 1.0 - np.sqrt(r**2 - (xm - xr) ** 2 - (ym - yr) ** 2)
    x = np.array([xm, ym, zm, xr, yr, r, 0.01, 0.02, 0.0, 0.1, -0.1, 0.05])
    u = np.array([0.03, 0.0, 0.92])
    np.testing.assert_allclose(vf.step(x, u), vc.step(x, u), **CLOSE)
    for mf, mc in zip(vf.linearize(x, u), vc.linearize(x, u), strict=True):
        np.testing.assert_allclose(mf, mc, **CLOSE)
    z = np.linspace(-1.0, 1.0, 12)
    for mf, mc in zip(vf.second_order(x, u, z), vc.second_order(x, u, z), strict=True):
        np.testing.assert_allclose(mf, mc, rtol=1e-9, atol=1e-10)


def forced_double_pendulum_spec() -> dict[str, Any]:
    """A double pendulum on a cart with forces on the cart and the first joint (nf 2:
    the medium class)."""
    return {
        "configs": [{"name": "xc"}, {"name": "th1"}, {"name": "th2"}],
        "frames": [frame("cart", None, "tx", 0, 1.0), frame("j1", 0, "rz", 1),
                   frame("b1", 1, "ty", -0.4, 0.3), frame("j2", 2, "rz", 2),
                   {**frame("b2", 3, "ty", -0.3, 0.2), "inertia": [0.0, 0.0, 0.01]}],
        "gravity": [0.0, -9.81, 0.0],
        "damping": [0.1, 0.02, 0.02],
        "forces": [{"config": 0, "name": "F"}, {"config": 1, "name": "tau"}],
    }


def chain_spec() -> dict[str, Any]:
    """Four free particles in a vertical plane, the first three joined by two rods and the
    first tied to a kinematic anchor by a third, forces on four coordinates (nd 8, nc 3,
    nf 4, nk 1: the large class)."""
    configs = [{"name": f"{a}{i}"} for i in range(4) for a in "xy"]
    configs.append({"name": "anchor", "kinematic": True})
    frames = []
    for i in range(4):
        frames.append(frame(f"px{i}", None, "tx", 2 * i))
        frames.append(frame(f"p{i}", 2 * i, "ty", 2 * i + 1, 0.1 + 0.05 * i))
    frames.append(frame("anchor", None, "tx", 8))
    return {
        "configs": configs,
        "frames": frames,
        "gravity": [0.0, -9.81, 0.0],
        "damping": [0.01] * 8 + [0.0],
        "distances": [{"frame_a": 2 * i + 1, "frame_b": 2 * i + 3, "length": 0.3}
                      for i in range(2)] + [{"frame_a": 1, "frame_b": 8, "length": 0.3}],
        "forces": [{"config": j, "name": f"f{j}"} for j in (0, 1, 6, 7)],
    }


def chain_state() -> np.ndarray:
    # Particles hanging below the anchor at x = 0 (the rods taut), the free one moving.
    q = np.array([0.0, -0.3, 0.0, -0.6, 0.0, -0.9, 0.1, -1.2, 0.0])
    p = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02, -0.01])
    return np.concatenate([q, p, [0.0]])


@pytest.mark.parametrize(("spec", "x", "u", "cls"), [
    (forced_double_pendulum_spec(), np.array([0.1, 0.4, -0.3, 0.2, 0.05, -0.01]),
     np.array([0.5, -0.2]), "medium"),
    (chain_spec(), chain_state(), np.array([0.1, -0.2, 0.05, 0.3, 0.02]), "large"),
])
def test_larger_classes_derivatives_against_finite_differences(
        spec: dict[str, Any], x: np.ndarray, u: np.ndarray, cls: str) -> None:
    s = _core.FramesSystem(spec)
    assert s.size_class == cls
    vi = craneopt.MidpointVI(s, 0.02, tolerance=1e-13)
    nx, nu = s.nx, s.nu
    assert (x.size, u.size) == (nx, nu)
    assert vi.step(x, u).shape == (nx,)
    a, b = vi.linearize(x, u)
    assert a.shape == (nx, nx) and b.shape == (nx, nu)
    eps = 1e-6
    fd_a = np.column_stack([(vi.step(x + eps * e, u) - vi.step(x - eps * e, u)) / (2 * eps)
                            for e in np.eye(nx)])
    fd_b = np.column_stack([(vi.step(x, u + eps * e) - vi.step(x, u - eps * e)) / (2 * eps)
                            for e in np.eye(nu)])
    np.testing.assert_allclose(a, fd_a, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(b, fd_b, rtol=1e-5, atol=1e-7)
    z = np.linspace(-1.0, 1.0, nx)
    fxx, fxu, fuu = vi.second_order(x, u, z)
    assert fxx.shape == (nx, nx) and fxu.shape == (nx, nu) and fuu.shape == (nu, nu)
    fd_fxu = np.column_stack([(z @ vi.linearize(x, u + eps * e)[0] - z @ vi.linearize(x, u - eps * e)[0])
                              / (2 * eps) for e in np.eye(nu)])
    np.testing.assert_allclose(fxu, fd_fxu, rtol=1e-5, atol=1e-6)
    fd_fuu = np.column_stack([(z @ vi.linearize(x, u + eps * e)[1] - z @ vi.linearize(x, u - eps * e)[1])
                              / (2 * eps) for e in np.eye(nu)])
    np.testing.assert_allclose(fuu, fd_fuu, rtol=1e-5, atol=1e-6)
    (_, info) = vi.step_info(x, u)
    assert info.multipliers.shape == (s.nc,)
    U = np.tile(u, (10, 1))
    X = vi.rollout(x, U)
    assert X.shape == (11, nx)
    sol = craneopt.optimize(vi, x, X, U, np.eye(nx), np.eye(nu), max_iterations=3)
    assert sol.X.shape == (11, nx) and sol.U.shape == (10, nu) and sol.K.shape == (10, nu, nx)

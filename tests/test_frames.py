"""craneopt.frames in pure Python: trep's ordering and nesting, validation, the spec dict,
frame positions (analytic cases and invariants) and pickling. No compiled system needed."""

from __future__ import annotations

import copy
import math
import pickle
from typing import Any

import numpy as np
import pytest
from conftest import frames_planar_crane as planar_crane
from craneopt import frames as tf
from hypothesis import given
from hypothesis import strategies as st


def cart_pendulum() -> tf.System:
    """The pendulum on a force-driven cart of reference/frames (trep's numbers)."""
    s = tf.System()
    s.import_frames([
        tf.tx("xc", name="cart", mass=1.0), [
            tf.rz("th", name="pivot"), [
                tf.ty(-0.5, name="bob", mass=0.25)]]])
    tf.Gravity(s, (0, -9.81, 0))
    tf.Damping(s, 0.05)
    tf.ConfigForce(s, "xc", "u_xc")
    return s


# ----------------------------------------------------------------------------- ordering


def test_planar_crane_order_names_and_sizes() -> None:
    s = planar_crane()
    assert [q.name for q in s.configs] == ["xm", "ym", "xr", "r"]
    assert [q.name for q in s.dyn_configs] == ["xm", "ym"]
    assert [q.name for q in s.kin_configs] == ["xr", "r"]
    assert (s.nq, s.nd, s.nk, s.nc, s.nf, s.nx, s.nu) == (4, 2, 2, 1, 0, 8, 2)
    assert (s.nQ, s.nQd, s.nQk) == (4, 2, 2)
    assert s.state_names == ("xm", "ym", "xr", "r", "p_xm", "p_ym", "v_xr", "v_r")
    assert s.input_names == ("xr", "r")
    assert [q.index for q in s.configs] == [0, 1, 2, 3]
    # the Distance made "r": kinematic, no frame
    r = s.get_config("r")
    assert r.kinematic and r.frame is None and s.constraints[0].config is r
    assert s.get_config("xr").frame is s.get_frame("x-robot")
    assert [f.name for f in s.masses] == ["y-mass"]


def test_dynamic_before_kinematic_whatever_the_creation_order() -> None:
    s = tf.System()
    s.import_frames([tf.tx("k1", kinematic=True), [tf.ty("d1", mass=1.0), [tf.rz("k2", kinematic=True)]],
                     tf.tz("d2", mass=2.0)])
    tf.Distance(s, 0, 3, "k3")
    tf.ConfigForce(s, "d2", "u2")
    tf.ConfigForce(s, "d1", "u1")
    assert s.config_names == ("d1", "d2", "k1", "k2", "k3")
    assert s.input_names == ("u2", "u1", "k1", "k2", "k3")  # forces in creation order first
    assert s.inputs == ("u2", "u1")
    assert s.state_names == ("d1", "d2", "k1", "k2", "k3", "p_d1", "p_d2", "v_k1", "v_k2", "v_k3")
    assert (s.nx, s.nu, s.nf) == (10, 5, 2)
    # the spec keeps creation order and indexes into it
    spec = s.spec()
    assert [c["name"] for c in spec["configs"]] == ["k1", "d1", "k2", "d2", "k3"]
    assert spec["forces"] == [{"config": 3, "name": "u2"}, {"config": 1, "name": "u1"}]
    assert spec["distances"] == [{"frame_a": 0, "frame_b": 3, "length": 4}]


def test_forced_cart_pendulum_layout() -> None:
    s = cart_pendulum()
    assert s.state_names == ("xc", "th", "p_xc", "p_th")
    assert s.input_names == ("u_xc",)
    assert (s.nx, s.nu, s.nq, s.nd, s.nk, s.nf) == (4, 1, 2, 2, 0, 1)


def test_nesting_parents_and_children() -> None:
    s = tf.System()
    s.import_frames([
        tf.ty(-0.5, name="base"),
        tf.ty(-0.2, name="a"), [
            tf.ry("J", name="J"), [
                tf.tz(-0.5, name="I", mass=1),
                tf.tz(-1, name="b"), [
                    tf.ry("H", name="H")]]],
        tf.tx(1.0, name="c")])
    names = [f.name for f in s.frames]
    assert names == ["base", "a", "J", "I", "b", "H", "c"]  # parents before children
    parent = {f.name: (f.parent.name if f.parent is not None and f.parent is not s.world_frame
                       else None) for f in s.frames}
    assert parent == {"base": None, "a": None, "J": "a", "I": "J", "b": "J", "H": "b", "c": None}
    assert [c.name for c in s.world_frame.children] == ["base", "a", "c"]
    assert [c.name for c in s.get_frame("J").children] == ["I", "b"]
    assert [f["parent"] for f in s.spec()["frames"]] == [None, None, 1, 2, 2, 4, None]
    # a frame can import more children later (trep's Frame.import_frames)
    s.get_frame("H").import_frames([tf.tz(-1.0, name="G", mass=1.0)])
    assert s.get_frame("G").parent is s.get_frame("H")
    assert s.frames[-1].name == "G"
    assert s.get_frame("World") is s.world_frame
    assert "J" in s.tree_view() and s.tree_view().startswith("World")


def test_lookups_by_name_index_and_object() -> None:
    s = planar_crane()
    f = s.get_frame("y-mass")
    assert s.get_frame(1) is f and s.get_frame(f) is f and s.get_frame(-3) is f
    assert s.get_config(3) is s.get_config("r")
    with pytest.raises(ValueError, match="unknown frame 'nope'"):
        s.get_frame("nope")
    with pytest.raises(KeyError):  # trep raises KeyError: both catch it
        s.get_config("nope")
    with pytest.raises(ValueError, match="index 9 out of range"):
        s.get_config(9)
    with pytest.raises(TypeError, match="identified by its name"):
        s.get_frame(1.5)  # type: ignore[arg-type]
    other = planar_crane()
    with pytest.raises(ValueError, match="another system"):
        s.get_frame(other.get_frame("y-mass"))


# ----------------------------------------------------------------------------- validation


def test_frame_definition_validation() -> None:
    with pytest.raises(ValueError, match="kinematic=True needs a configuration name"):
        tf.tx(1.0, kinematic=True)
    with pytest.raises(ValueError, match=r"mass\[1\] must be >= 0"):
        tf.ty("y", mass=[1.0, -1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"\[m, Ixx, Iyy, Izz\]"):
        tf.ty("y", mass=[1.0, 2.0])
    with pytest.raises(ValueError, match="mass must be >= 0"):
        tf.rz("t", mass=-0.1)
    with pytest.raises(ValueError, match="finite"):
        tf.tx(float("nan"))
    with pytest.raises(TypeError, match="a configuration name or a fixed value"):
        tf.tx(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="non-empty"):
        tf.tx("")
    with pytest.raises(TypeError, match="name must be a str"):
        tf.tx("x", name=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="kind must be one of"):
        tf.FrameDef("tw", "x")
    d = tf.rz("th", name="p", mass=[1.0, 0.1, 0.2, 0.3])
    assert d.mass == (1.0, 0.1, 0.2, 0.3) and d.kind == "rz" and d.param == "th"


def test_tree_validation_leaves_the_system_unchanged() -> None:
    s = planar_crane()
    before = s.spec()
    with pytest.raises(ValueError, match="a frame named 'y-mass' already exists"):
        s.import_frames([tf.tx("new", name="ok"), [tf.ty(1.0, name="y-mass")]])
    with pytest.raises(ValueError, match="configuration .* named 'xm' already exists"):
        s.import_frames([tf.tx("xm")])
    with pytest.raises(ValueError, match="'q' already exists"):
        s.import_frames([tf.tx("q"), tf.ty("q")])
    with pytest.raises(ValueError, match=r"children\[0\]: a list of children must follow"):
        s.import_frames([[tf.tx("z")]])
    with pytest.raises(TypeError, match=r"children\[1\]\[0\] must be a frame definition"):
        s.import_frames([tf.tx("z"), ["not a frame"]])
    with pytest.raises(TypeError, match="must be a list of frame definitions"):
        s.import_frames(tf.tx("z"))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'World' already exists"):
        s.import_frames([tf.tx(1.0, name="World")])
    assert s.spec() == before
    assert s.config_names == ("xm", "ym", "xr", "r")


def test_component_validation() -> None:
    s = planar_crane()
    with pytest.raises(ValueError, match="ConfigForce: configuration 'xr' is kinematic"):
        tf.ConfigForce(s, "xr", "u")
    with pytest.raises(ValueError, match="unknown configuration 'zz'"):
        tf.ConfigForce(s, "zz", "u")
    tf.ConfigForce(s, "xm", "u_x")
    with pytest.raises(ValueError, match="finput 'u_x' is already an input"):
        tf.ConfigForce(s, "ym", "u_x")
    with pytest.raises(ValueError, match="finput 'ym' is the name of a configuration"):
        tf.ConfigForce(s, "ym", "ym")
    with pytest.raises(ValueError, match="Damping: configuration 'r' is kinematic"):
        tf.Damping(s, 0.1, {"r": 1.0})
    with pytest.raises(ValueError, match="Damping: default must be >= 0"):
        tf.Damping(s, -1.0)
    with pytest.raises(TypeError, match="coefficients must be a dict"):
        tf.Damping(s, 0.1, [1.0])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown frame 'nowhere'"):
        tf.Distance(s, "y-mass", "nowhere", 1.0)
    with pytest.raises(ValueError, match="the same frame"):
        tf.Distance(s, "y-mass", "y-mass", 1.0)
    with pytest.raises(ValueError, match="distance must be > 0"):
        tf.Distance(s, "y-mass", "x-mass", 0.0)
    with pytest.raises(ValueError, match="configuration 'xm' is dynamic"):
        tf.Distance(s, "y-mass", "x-robot", "xm")
    with pytest.raises(ValueError, match="name of a force input"):
        tf.Distance(s, "y-mass", "x-robot", "u_x")
    with pytest.raises(ValueError, match="gravity must be a vector of 3"):
        tf.Gravity(s, (0.0, -9.81))
    with pytest.raises(ValueError, match="gravity must be finite"):
        tf.Gravity(s, (0.0, math.inf, 0.0))
    with pytest.raises(TypeError, match="system must be a craneopt.frames.System"):
        tf.Gravity(object(), (0, 0, -1))  # type: ignore[arg-type]
    # a Distance to an existing kinematic configuration reuses it
    tf.Distance(s, "x-mass", "x-robot", "r")
    assert s.config_names == ("xm", "ym", "xr", "r") and s.nc == 2
    with pytest.raises(ValueError, match="configuration .* named 'r' already exists"):
        s.import_frames([tf.tx("r")])


def test_damping_default_overrides_and_sums() -> None:
    s = cart_pendulum()  # Damping 0.05 on xc and th
    d = tf.Damping(s, 0.0, {"th": 0.3})
    assert s.damping_coefficients() == pytest.approx({"xc": 0.05, "th": 0.35})
    assert d.get_damping_coefficient("xc") == 0.0 and d.get_damping_coefficient("th") == 0.3
    d.set_damping_coefficient("th", None)
    assert s.damping_coefficients() == pytest.approx({"xc": 0.05, "th": 0.05})
    # the default covers configurations created after the Damping
    s.get_frame("bob").import_frames([tf.rz("phi", name="spin", mass=[0.1, 0.0, 0.0, 0.01])])
    assert s.damping_coefficients()["phi"] == pytest.approx(0.05)
    spec = s.spec()
    assert spec["damping"] == pytest.approx([0.05, 0.05, 0.05])
    assert spec["frames"][-1]["inertia"] == [0.0, 0.0, 0.01]
    # trep's namespaces
    assert tf.forces.Damping is tf.Damping and tf.potentials.Gravity is tf.Gravity
    assert tf.constraints.Distance is tf.Distance and tf.forces.ConfigForce is tf.ConfigForce


def test_gravity_sums_and_default() -> None:
    s = tf.System()
    s.import_frames([tf.tz("z", mass=1.0)])
    assert s.gravity == (0.0, 0.0, 0.0)
    tf.Gravity(s)  # trep's default: -9.8 along z
    tf.Gravity(s, (1.0, 0.0, 0.0))
    assert s.gravity == (1.0, 0.0, -9.8)
    assert s.spec()["gravity"] == [1.0, 0.0, -9.8]


def test_spec_values_and_unnamed_frames() -> None:
    s = tf.System()
    s.import_frames([tf.tx(1), [tf.ty("y", mass=2)], tf.tz(-0.5, name="frame0")])
    spec = s.spec()
    fr = spec["frames"]
    assert isinstance(fr[0]["value"], float) and fr[0]["value"] == 1.0  # a fixed int -> float
    assert isinstance(fr[1]["value"], int) and fr[1]["value"] == 0  # a config index
    assert [f["name"] for f in fr] == ["", "", "frame0"]  # unnamed: ""
    assert s.frame_names == (None, None, "frame0")
    assert spec["configs"] == [{"name": "y", "kinematic": False}]
    assert spec["damping"] == [0.0] and spec["forces"] == [] and spec["distances"] == []


def test_no_dynamic_configuration_is_a_clear_error() -> None:
    s = tf.System()
    s.import_frames([tf.tx("x", kinematic=True, mass=1.0)])
    with pytest.raises(ValueError, match="no dynamic configuration"):
        s.__craneopt_system__()


# ----------------------------------------------------------------------------- geometry


def test_frame_positions_cart_pendulum_analytic() -> None:
    s = cart_pendulum()
    xc, th = 0.3, 0.7
    P = s.frame_positions([xc, th])
    assert P.shape == (3, 3)
    np.testing.assert_allclose(P[0], [xc, 0, 0], atol=1e-15)
    np.testing.assert_allclose(P[1], [xc, 0, 0], atol=1e-15)
    np.testing.assert_allclose(P[2], [xc + 0.5 * math.sin(th), -0.5 * math.cos(th), 0], atol=1e-15)
    batch = s.frame_positions([[xc, th], [0.0, 0.0]])
    assert batch.shape == (2, 3, 3)
    np.testing.assert_allclose(batch[1, 2], [0.0, -0.5, 0.0])
    with pytest.raises(ValueError, match=r"q must have shape \(2,\)"):
        s.frame_positions([1.0, 2.0, 3.0])


def test_frame_positions_rotations_compose_about_the_parents_axes() -> None:
    # rx(a) then ry(b) then tz(1): the point R_x(a) R_y(b) e_z
    s = tf.System()
    s.import_frames([tf.rx("a"), [tf.ry("b"), [tf.tz(1.0, name="p", mass=1.0)]]])
    a, b = 0.4, -1.1
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    np.testing.assert_allclose(s.frame_positions([a, b])[2], Rx @ Ry @ [0, 0, 1], atol=1e-15)


def test_planar_crane_positions_match_its_coordinates() -> None:
    s = planar_crane()
    q = np.array([0.2, -0.7, 0.5, 0.0])
    P = s.frame_positions(q)
    np.testing.assert_allclose(P[s.get_frame("y-mass").index], [0.2, -0.7, 0])
    np.testing.assert_allclose(P[s.get_frame("x-robot").index], [0.5, 1.0, 0])


@st.composite
def _trees(draw: st.DrawFn) -> list[tuple[int | None, str, float]]:
    n = draw(st.integers(1, 8))
    out: list[tuple[int | None, str, float]] = []
    for i in range(n):
        parent = draw(st.one_of(st.none(), st.integers(0, i - 1))) if i else None
        out.append((parent, draw(st.sampled_from(tf.TRANSFORMS)),
                    draw(st.floats(-3.0, 3.0, allow_nan=False))))
    return out


@given(_trees())
def test_frame_positions_invariants(tree: list[tuple[int | None, str, float]]) -> None:
    """A translation frame sits |value| from its parent, a rotation frame on it (all
    configurations dynamic, so trep's order is the creation order q0, q1, ...)."""
    s = tf.System()
    frames: list[tf.Frame] = []
    for i, (parent, kind, _) in enumerate(tree):
        par = s.world_frame if parent is None else frames[parent]
        par.import_frames([tf.FrameDef(kind, f"q{i}")])
        frames.append(s.frames[-1])
    assert s.config_names == tuple(f"q{i}" for i in range(len(tree)))
    q = np.array([v for _, _, v in tree])
    P = s.frame_positions(q)
    for i, (parent, kind, v) in enumerate(tree):
        p0 = np.zeros(3) if parent is None else P[frames[parent].index]
        d = float(np.linalg.norm(P[frames[i].index] - p0))
        assert d == pytest.approx(abs(v) if kind[0] == "t" else 0.0, abs=1e-12)


# ----------------------------------------------------------------------------- pickling


def test_pickle_and_deepcopy_round_trip() -> None:
    s = cart_pendulum()
    for t in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert t.spec() == s.spec()
        assert t.state_names == s.state_names and t.input_names == s.input_names
        assert t.get_frame("bob").parent is t.get_frame("pivot")  # the graph, not copies of it
        assert t.get_config("th").system is t
        # the copy is independent
        tf.ConfigForce(t, "th", "u_th")
        assert s.nu == 1 and t.nu == 2
    d = tf.tx("x", name="n", mass=[1, 2, 3, 4])
    assert pickle.loads(pickle.dumps(d)) == d


# ----------------------------------------------------------------------------- mechanics in numpy


def test_lagrangian_rigid_bodies_analytic() -> None:
    # rx(a) then ry(b) carrying [m, Ixx, Iyy, Izz] at the origin: omega_b = Ry(b)^T (a', 0, 0) + (0, b', 0)
    s = tf.System()
    s.import_frames([tf.rx("a"), [tf.ry("b", mass=[0.5, 1.0, 2.0, 3.0])]])
    a, b, ad, bd = 0.3, 0.7, 1.1, -0.4
    w = np.array([math.cos(b) * ad, bd, math.sin(b) * ad])
    assert float(s.lagrangian([a, b], [ad, bd])) == pytest.approx(0.5 * w**2 @ [1.0, 2.0, 3.0], rel=1e-8)
    # a pendulum of length 0.5 on a cart: T = ½ (M+m) xc'² + m l cos(th) xc' th' + ½ m l² th'²
    p = cart_pendulum()
    xc, th, v, w1 = 0.2, 0.9, 0.7, -1.3
    m, M, ell, g = 0.25, 1.0, 0.5, 9.81
    T = 0.5 * (M + m) * v**2 + m * ell * math.cos(th) * v * w1 + 0.5 * m * ell**2 * w1**2
    V = -m * g * ell * math.cos(th)
    assert float(p.lagrangian([xc, th], [v, w1])) == pytest.approx(T - V, rel=1e-8)
    batch = p.lagrangian([[xc, th], [0.0, 0.0]], [[v, w1], [0.0, 0.0]])
    assert batch.shape == (2,) and batch[1] == pytest.approx(m * g * ell)


def test_trajectory_reference_matches_the_superellipse_consistent_rows() -> None:
    """The numeric momenta of the frames crane against the analytic discrete Legendre
    transform of craneopt.reference (another implementation of the same rows)."""
    from craneopt import Superellipse

    s = planar_crane()
    se = Superellipse(rx=0.4, ry=0.1, power=2.2, period=7.0)
    t = 1.3 + 0.05 * np.arange(13)
    X, U = tf.TrajectoryReference(s, se.configuration).window(t)
    X2, U2 = se.window(t)
    assert X.shape == (13, 8) and U.shape == (12, 2)
    np.testing.assert_allclose(X, X2, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(U, U2)
    Xz, _ = tf.TrajectoryReference(s, se.configuration, targets="zero").window(t)
    np.testing.assert_array_equal(Xz[:, 4:6], 0.0)
    np.testing.assert_allclose(Xz[:, 6:], X2[:, 6:], atol=1e-12)


def test_trajectory_reference_forces_and_validation() -> None:
    s = cart_pendulum()
    ref = tf.TrajectoryReference(s, lambda t: np.stack([np.sin(t), 0 * t], axis=1),
                                 forces=lambda t: 2.0 * t[:, None])
    t = np.arange(5) * 0.1
    X, U = ref.window(t)
    assert X.shape == (5, 4) and U.shape == (4, 1)
    np.testing.assert_allclose(U[:, 0], 2.0 * t[:-1])
    assert ref.configuration(0.5).shape == (2,)
    with pytest.raises(ValueError, match="uniformly spaced"):
        ref.window([0.0, 0.1, 0.3])
    with pytest.raises(ValueError, match=r"configuration\(t\) must return shape \(3, 2\)"):
        tf.TrajectoryReference(s, lambda t: np.zeros((len(t), 3))).window([0.0, 0.1])
    with pytest.raises(ValueError, match="targets must be"):
        tf.TrajectoryReference(s, lambda t: t, targets="paper")
    with pytest.raises(ValueError, match="dt must be > 0"):
        s.discrete_momenta([0.0, 0.0], [0.0, 0.1], 0.0)


# ----------------------------------------------------------------------------- drawing


def test_frame_tree_views_follow_the_geometry() -> None:
    from craneopt.plotting import frame_tree_views

    planar = planar_crane().frame_positions(np.array([[0.1, -0.5, 0.2, 1.5], [0.3, -0.4, 0.3, 1.4]]))
    assert frame_tree_views(planar) == [(0, 1)]
    s = tf.System()
    s.import_frames([tf.tx("x"), [tf.ty("y"), [tf.tz("z", mass=1.0)]]])
    P = s.frame_positions(np.array([[0.1, 0.2, -0.3], [0.0, 0.1, -0.5]]))
    assert frame_tree_views(P) == [(0, 1), (0, 2)]
    assert frame_tree_views(P, "yz") == [(1, 2)]
    with pytest.raises(ValueError, match="view must be"):
        frame_tree_views(P, "top")


def test_plot_frame_tree_and_animation_draw_the_frames(tmp_path: Any) -> None:
    pytest.importorskip("matplotlib")
    import types

    from craneopt.animation import animate_frames
    from craneopt.plotting import plot_frame_tree

    s = cart_pendulum()
    t = np.linspace(0.0, 1.0, 11)
    X = np.zeros((11, 4))
    X[:, 0], X[:, 1] = 0.2 * t, 0.4 * np.sin(3 * t)
    run = types.SimpleNamespace(t=t, X=X, X_ref=np.zeros_like(X), freq=10.0)
    fig = plot_frame_tree(s, run, snapshots=3, path=tmp_path / "tree.png")
    assert (tmp_path / "tree.png").stat().st_size > 0
    ax = fig.axes[0]
    P = s.frame_positions(X[:, :2])
    # the link pivot -> bob at the last instant is drawn where the frames are
    data = [(np.asarray(ln.get_xdata(), dtype=float), np.asarray(ln.get_ydata(), dtype=float))
            for ln in ax.get_lines()]
    ends = {(round(float(x[1]), 12), round(float(y[1]), 12)) for x, y in data if len(x) == 2}
    assert (round(float(P[-1, 2, 0]), 12), round(float(P[-1, 2, 1]), 12)) in ends
    single = plot_frame_tree(s, [0.0, 0.5])
    assert len(single.axes) == 1
    anim = animate_frames(s, run, tmp_path / "tree.gif", max_frames=5)
    saved = getattr(anim, "saved_path")  # noqa: B009 - set by animate_frames
    assert saved.suffix == ".gif" and saved.stat().st_size > 0

"""The continuous plant of a frames system (``ContinuousFramesPlant``,
``simulate_rhc(..., plant="continuous")``): the constrained Euler-Lagrange equations of the
system's Lagrangian, damping, force inputs and distances, checked against independent
sources: the cranes' hand-derived continuous plants, closed-form motion under a force, the
midpoint VI's second-order convergence on undamped systems (with damping or forces trep's
one-sided forcing makes the VI first order), and energy conservation.
"""

from __future__ import annotations

import json
import math
import runpy
from pathlib import Path

import craneopt
import numpy as np
import pytest
from conftest import frames_planar_crane
from craneopt import frames as tf
from craneopt.plant import (
    ContinuousCrane,
    ContinuousFramesPlant,
    ContinuousSpatialCrane,
    continuous_plant,
)

pytest.importorskip("scipy")

EXAMPLES = Path(__file__).parents[1] / "examples" / "frames"


def cart_double_pendulum(damping: float = 0.0) -> tf.System:
    """Rotations: a configuration-dependent mass matrix and Coriolis terms."""
    s = tf.System()
    s.import_frames([
        tf.tx("xc", name="cart", kinematic=True), [
            tf.rz("th1", name="joint1"), [tf.ty(-0.5, name="m1", mass=0.2), [
                tf.rz("th2", name="joint2"), [tf.ty(-0.5, name="m2", mass=0.2)]]]]])
    tf.Gravity(s, (0, -9.81, 0))
    if damping:
        tf.Damping(s, damping)
    return s


def knotted(t: np.ndarray, f, knots: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The piecewise-linear path through f at `knots`, at times t (the same path for every
    subdivision of the knots' periods)."""
    return np.interp(t, knots, f(knots))


def crane_inputs(t: np.ndarray) -> np.ndarray:
    knots = np.linspace(0.0, 3.0, 31)
    return np.stack([knotted(t, lambda s: 0.3 * np.sin(1.3 * s), knots),
                     knotted(t, lambda s: 1.0 - 0.15 * np.sin(0.7 * s), knots)], axis=1)


def test_the_planar_crane_is_the_hand_derived_plant() -> None:
    dt, n = 0.1, 30
    t = dt * (np.arange(n) + 1)
    U = crane_inputs(t)
    th = 0.3  # the mass on its string, 0.3 rad out, moving across it
    x0 = np.array([math.sin(th), 1.1 - math.cos(th), 0.0, 1.0,
                   0.1244 * 0.2 * math.cos(th), 0.1244 * 0.2 * math.sin(th), 0.0, 0.0])
    crane = craneopt.PlanarCrane(robot_height=1.1)
    Xc = ContinuousCrane(crane, dt).rollout(x0, U)
    plant = continuous_plant(frames_planar_crane(height=1.1), dt)
    assert isinstance(plant, ContinuousFramesPlant)
    Xf = plant.rollout(x0, U)
    np.testing.assert_allclose(Xf, Xc, rtol=0, atol=2e-11)  # measured 3e-13


def test_the_spatial_crane_is_the_hand_derived_plant() -> None:
    dt, n = 0.1, 20
    t = dt * (np.arange(n) + 1)
    U = np.stack([0.2 * np.sin(t), 0.1 * np.sin(1.7 * t), 1.0 + 0.1 * np.sin(0.9 * t)], axis=1)
    x0 = np.zeros(12)
    x0[[0, 2, 5]] = [0.3, 1.0 - math.sqrt(1.0 - 0.09), 1.0]
    x0[7] = 0.1244 * 0.1  # moving in y, across the string
    Xc = ContinuousSpatialCrane(craneopt.SpatialCrane(), dt).rollout(x0, U)
    spatial = runpy.run_path(str(EXAMPLES / "spatial_crane.py"))["system"]  # SpatialCrane()'s
    Xf = ContinuousFramesPlant(spatial, dt).rollout(x0, U)
    np.testing.assert_allclose(Xf, Xc, rtol=0, atol=1e-11)  # measured 1.4e-13


@pytest.mark.parametrize("damping", [0.0, 0.8])
def test_a_force_on_a_free_mass_moves_it_in_closed_form(damping: float) -> None:
    s = tf.System()
    s.import_frames([tf.tx("x", name="body", mass=2.0)])
    if damping:
        tf.Damping(s, damping)
    tf.ConfigForce(s, "x", "f")
    m, f, dt, n = 2.0, 0.7, 0.25, 8
    X = ContinuousFramesPlant(s, dt).rollout(np.zeros(2), np.full((n, 1), f))
    t = dt * np.arange(n + 1)
    if damping:
        k = damping / m
        v = f / damping * (1.0 - np.exp(-k * t))
        x = f / damping * (t - (1.0 - np.exp(-k * t)) / k)
    else:
        v, x = f / m * t, 0.5 * f / m * t**2
    np.testing.assert_allclose(X[:, 0], x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(X[:, 1], m * v, rtol=1e-9, atol=1e-12)  # the momentum


@pytest.mark.parametrize("make", [lambda: frames_planar_crane(damping=0.0, height=1.1),
                                  cart_double_pendulum],
                         ids=["crane", "double-pendulum"])
def test_the_vi_converges_to_the_plant_at_second_order(make) -> None:  # type: ignore[no-untyped-def]
    system = make()
    nq = system.__craneopt_system__().nq
    T, errors = 1.0, []
    for n in (20, 40, 80):
        dt = T / n
        t = dt * (np.arange(n) + 1)
        if nq == 4:  # the crane: the robot and the string move
            U, x0 = crane_inputs(t), np.array([0.0, 0.1, 0.0, 1.0, 0, 0, 0, 0])
        else:  # the cart moves, the pendulum starts 0.3 rad out
            U = knotted(t, lambda s: 0.2 * np.sin(3.0 * s), np.linspace(0, 1, 11))[:, None]
            x0 = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
        Xv = craneopt.MidpointVI(system, dt).rollout(x0, U)
        Xc = ContinuousFramesPlant(system, dt).rollout(x0, U)
        errors.append(np.abs(Xv[-1, :nq] - Xc[-1, :nq]).max())
    # Measured: crane 1.3e-3, 3.2e-4, 8.0e-5; double pendulum 6.5e-3, 1.5e-3, 3.5e-4.
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.5 < r < 4.8 for r in ratios), (errors, ratios)


def test_energy_is_conserved_without_damping_and_motion_of_the_inputs() -> None:
    system = cart_double_pendulum()
    plant = ContinuousFramesPlant(system, 0.1, np.array([1.0, -0.5, 0.0, 0.0, 0.0, 0.0]))
    e0 = plant.energy()
    energies = []
    for _ in range(30):  # 3 s with the cart at rest
        plant.advance(np.zeros(1))
        energies.append(plant.energy())
    assert max(abs(e - e0) for e in energies) < 1e-8 * abs(e0), (e0, energies[-1])
    crane = ContinuousFramesPlant(frames_planar_crane(damping=0.0, height=1.1), 0.1,
                                  np.array([0.5, 1.1 - math.sqrt(0.75), 0, 1, 0, 0, 0, 0]))
    e0 = crane.energy()
    for _ in range(30):
        crane.advance(np.array([0.0, 1.0]))
    assert abs(crane.energy() - e0) < 1e-9, (e0, crane.energy())
    # The string holds: the configuration is on the constraint at the period ends.
    assert abs(frames_planar_crane(height=1.1).__craneopt_system__().constraints(crane.q)[0]) < 1e-12


def test_baumgarte_stabilization_changes_nothing_on_the_constraint() -> None:
    dt, n = 0.1, 20
    U = crane_inputs(dt * (np.arange(n) + 1))
    x0 = np.array([0.0, 0.1, 0.0, 1.0, 0, 0, 0, 0])
    exact = ContinuousFramesPlant(frames_planar_crane(height=1.1), dt).rollout(x0, U)
    stabilized = ContinuousFramesPlant(frames_planar_crane(height=1.1), dt, alpha=20.0).rollout(x0, U)
    np.testing.assert_allclose(stabilized, exact, rtol=0, atol=1e-11)  # measured 2.5e-13


def test_closed_loop_on_the_continuous_plant_of_a_frames_system() -> None:
    s = frames_planar_crane()
    ref = tf.TrajectoryReference(s, craneopt.Superellipse().configuration)
    kw = dict(freq=10.0, horizon_steps=10, t_final=3.0)
    cont = craneopt.simulate_rhc(s, ref, plant="continuous", **kw)  # type: ignore[arg-type]
    crane = craneopt.simulate_rhc(craneopt.PlanarCrane(), craneopt.Superellipse(),
                                  plant="continuous", **kw)  # type: ignore[arg-type]
    assert cont.error is None and cont.plant == "continuous"
    # The same plant as the built-in crane's (above), the same controller: the same run to
    # the plants' agreement (measured 4.6e-13).
    np.testing.assert_allclose(cont.X, crane.X, rtol=0, atol=1e-10)
    assert cont.J_norm == pytest.approx(crane.J_norm, rel=1e-9)
    vi = craneopt.simulate_rhc(s, ref, plant="vi", **kw)  # type: ignore[arg-type]
    assert not np.array_equal(cont.X, vi.X)  # the continuous plant is not the model


def test_bad_arguments_are_named() -> None:
    core = frames_planar_crane(height=1.1).__craneopt_system__()
    with pytest.raises(TypeError, match="system"):
        ContinuousFramesPlant(craneopt.PlanarCrane(), 0.1)
    with pytest.raises(ValueError, match="alpha"):
        ContinuousFramesPlant(frames_planar_crane(height=1.1), 0.1, alpha=-1.0)
    with pytest.raises(ValueError, match="dt"):
        ContinuousFramesPlant(frames_planar_crane(height=1.1), 0.0)
    plant = ContinuousFramesPlant(frames_planar_crane(height=1.1), 0.1, np.array([0, 0.1, 0, 1, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="u"):
        plant.advance(np.zeros(3))
    q, v = np.array([0.0, 0.1, 0.0, 1.0]), np.zeros(4)
    with pytest.raises(ValueError, match="v"):
        core.continuous_accelerations(q, np.zeros(3), np.zeros(0))
    with pytest.raises(ValueError, match="q"):
        core.continuous_accelerations(q * np.nan, v, np.zeros(0))
    with pytest.raises(ValueError, match="u_force"):
        core.continuous_accelerations(q, v, np.zeros(1))
    with pytest.raises(ValueError, match="alpha"):
        core.continuous_accelerations(q, v, np.zeros(0), alpha=math.inf)
    with pytest.raises(ValueError, match="v_kinematic"):
        core.velocity_jump(q, v, np.zeros(1))
    with pytest.raises(ValueError, match="tol"):
        core.project_configuration(q, tol=0.0)
    # A string of length 0 leaves no constraint direction: a CraneoptError, not a crash.
    with pytest.raises(craneopt.CraneoptError, match="singular"):
        core.continuous_accelerations(np.array([0.0, 1.1, 0.0, 0.0]), v, np.zeros(0))


def test_the_demo_of_a_system_file_runs_on_its_continuous_plant(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    from craneopt.cli import main

    example = EXAMPLES / "cart_double_pendulum.py"
    out = tmp_path / "demo"
    assert main(["demo", "--system", str(example), "--plant", "continuous", "--quick",
                 "--no-animation", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "demo_summary.json").read_text())
    assert summary["plant"] == "continuous" and summary["error"] is None
    assert summary["fallbacks"] == 0


@pytest.mark.parametrize("plant", ["vi", "continuous"])
def test_actuator_offsets_of_a_frames_system(plant: str) -> None:
    """``input_offset`` on a frames system: the plant's kinematic configurations are the
    commanded ones plus the offset, and its dynamic ones start moved onto its constraints
    (least-norm in the kinetic metric: for the crane's point mass, along the line from the
    offset robot through the mass, to the offset string length)."""
    s = frames_planar_crane()
    off = np.array([0.01, 0.02])
    ref = tf.TrajectoryReference(s, craneopt.Superellipse().configuration)
    run = craneopt.simulate_rhc(s, ref, freq=10.0, horizon_steps=10, t_final=2.0,  # type: ignore[arg-type]
                                plant=plant, input_offset=off)
    assert run.error is None
    q_ref = ref.window(np.array([0.0, 0.1]))[0][0, :4]
    robot = np.array([q_ref[2] + off[0], 1.0])
    d = q_ref[:2] - robot
    np.testing.assert_allclose(run.X[0, :2], robot + d * (q_ref[3] + off[1]) / np.linalg.norm(d),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.X[0, 2:4], q_ref[2:4] + off, rtol=0, atol=1e-15)
    # Driven by the commanded inputs plus the offset (the VI plant: one step reproduces it).
    if plant == "vi":
        vi = craneopt.MidpointVI(s, dt=0.1)
        np.testing.assert_allclose(vi.step(run.X[1], run.U[1] + off), run.X[2], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="input_offset"):
        craneopt.simulate_rhc(s, ref, t_final=1.0, input_offset=[0.0, 0.0, 1.0])

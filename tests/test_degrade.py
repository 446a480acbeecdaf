"""The domain (r > 0) and the degraded closed loop: the optimizer never returns a string
length <= 0, the controller falls back instead of raising, and a plant failure returns the
partial run with the error (issue 8)."""

from __future__ import annotations

import craneopt
import craneopt._core as _core
import numpy as np
import pytest
from conftest import Q_SEED, R_SEED
from craneopt.reference import Superellipse, _window_from_mass
from craneopt.simulate import SimulationResult, number_of_periods, simulate_rhc

FALLBACKS = {
    "rollout_failed:optimized_from_hold",
    "prediction_failed:shifted_plan",
    "prediction_failed:hold",
    "solve_failed:shifted_plan",
    "solve_failed:hold",
    "solve_failed:hold_infeasible",
}


class Jump:
    """The mass at rest under the robot (r = 1), the target moving by ``size`` m at ``t_jump``."""

    def __init__(self, size: float, t_jump: float) -> None:
        self.size, self.t_jump = size, t_jump

    def window(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(times, dtype=np.float64)
        return _window_from_mass(np.where(t >= self.t_jump, self.size, 0.0), np.zeros_like(t), 1.0)


# The 3 m set-point step of the issue: from rest (xm = xr = 0, r = 1) to the rest point 3 m
# away from the hold; in these two cases the line search used to accept r < 0
# (U[:, 1].min() = -0.073 and -0.0068, both LINE_SEARCH_FAILED).
@pytest.mark.parametrize(("dt", "u_ref"), [(0.1, (0.0, 1.0)), (0.05, (3.0, 1.0))])
def test_set_point_step_returns_a_trajectory_inside_the_domain(
    dt: float, u_ref: tuple[float, float], crane: craneopt.PlanarCrane
) -> None:
    N = 40
    vi = craneopt.MidpointVI(crane, dt=dt)
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    X_ref = np.tile([3.0, 0.0, 3.0, 1.0, 0.0, 0.0, 0.0, 0.0], (N + 1, 1))
    U_ref = np.tile(u_ref, (N, 1))
    hold = np.tile([0.0, 1.0], (N, 1))
    # Every status: the line-search failure of the issue, the iteration cap, the time limit.
    for kw in ({}, {"max_iterations": 3}, {"budget_s": 3e-4}):
        sol = craneopt.optimize(vi, x0, X_ref, U_ref, Q_SEED, R_SEED, U_init=hold, **kw)
        assert sol.U[:, 1].min() > 0.0 and sol.X[:, 3].min() > 0.0, (kw, sol.status)
        # Feasible: the library's own rollout accepts it and reproduces it.
        assert np.max(np.abs(vi.rollout(sol.X[0], sol.U) - sol.X)) < 1e-9
        assert sol.cost <= sol.initial_cost
        if kw.get("max_iterations") == 3:
            assert sol.status == craneopt.Status.MAX_ITERATIONS


def _check_run(res: SimulationResult) -> None:
    """Consistent shapes, inputs inside the domain, events recorded."""
    L = res.L
    assert res.t.shape == (L + 1,) and res.X.shape == (L + 1, 8) and res.U.shape == (L, 2)
    assert res.X_est.shape == (L + 1, 8) and res.X_ref.shape == (L + 1, 8)
    assert len(res.statuses) == len(res.events) == res.solve_times_s.shape[0] == L
    assert np.all(res.U[:, 1] > 0.0) and np.all(res.X[:, 3] > 0.0)
    assert set(e for e in res.events if e is not None) <= FALLBACKS
    assert res.setup_event in (None, "setup_failed:optimized_from_hold", "setup_failed:hold")
    assert res.fallbacks == sum(e is not None for e in res.events) + (res.setup_event is not None)


def test_3m_jump_cold_start_completes_and_tracks(crane: craneopt.PlanarCrane) -> None:
    # The reference rollout jumps the robot 3 m in one step: Newton fails on it.
    res = simulate_rhc(crane, Jump(3.0, 0.5), freq=10.0, horizon_steps=10, t_final=10.0)
    _check_run(res)
    assert res.error is None and res.L == number_of_periods(10.0, 10.0)
    assert res.fallbacks >= 1 and "rollout_failed:optimized_from_hold" in res.events
    # the setup window (first_input="solve") cannot roll out the jump either
    assert res.setup_event == "setup_failed:optimized_from_hold"
    # After the jump the load settles at the target (the last second within 5 cm).
    assert np.max(res.mass_error_m[-10:]) < 0.05


def test_30m_jump_warm_start_completes(crane: craneopt.PlanarCrane) -> None:
    res = simulate_rhc(crane, Jump(30.0, 0.5), freq=10.0, horizon_steps=10, t_final=10.0, warm_start=True)
    _check_run(res)
    assert res.error is None and res.L == number_of_periods(10.0, 10.0)
    assert res.fallbacks >= 1
    # It heads for the target: the load ends far closer to it than the 30 m it started from.
    assert res.mass_error_m[-1] < 5.0


def test_half_hertz_run_returns_the_partial_result_with_the_plant_error(
    crane: craneopt.PlanarCrane,
) -> None:
    # dt = 2 s: the prediction of the reference's first input fails (the controller holds),
    # then the VI plant itself fails.
    res = simulate_rhc(crane, Superellipse(), freq=0.5, horizon_steps=10, t_final=10.0, first_input="reference")
    _check_run(res)
    assert res.error is not None and "ConvergenceError" in res.error
    assert res.L < 6  # stopped early
    assert res.events[0] == "prediction_failed:hold"
    assert np.isfinite(res.J_norm) and np.isfinite(res.rms_error_m)


def test_one_hertz_continuous_plant_completes(crane: craneopt.PlanarCrane) -> None:
    res = simulate_rhc(crane, Superellipse(), freq=1.0, horizon_steps=10, t_final=10.0, plant="continuous")
    _check_run(res)
    assert res.error is None and res.L == 11
    # dt = 1 s is too long for the VI model to roll out even the hold from the predicted
    # state: every period holds the robot, and says so.
    assert res.fallbacks >= 1 and any(e and e.startswith("solve_failed:hold") for e in res.events)
    assert "fallbacks" in res.summary()


def test_plant_failure_before_any_period_gives_an_empty_run(crane: craneopt.PlanarCrane) -> None:
    class BrokenPlant:
        def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            raise _core.ConvergenceError("broken from the start")

    ctrl = craneopt.RecedingHorizonController(craneopt.MidpointVI(crane, dt=0.1), Q_SEED, R_SEED)
    # first_input="reference": a plant double cannot run the setup optimization
    res = craneopt.run_closed_loop(crane, Superellipse(), BrokenPlant(), ctrl, freq=10.0, first_input="reference")
    _check_run(res)
    assert res.L == 0 and res.X.shape == (1, 8) and np.isnan(res.J_norm)
    assert "stopped after 0 periods" in res.summary()


def test_controller_reports_fallbacks(crane: craneopt.PlanarCrane) -> None:
    vi = craneopt.MidpointVI(crane, dt=0.1)
    ctrl = craneopt.RecedingHorizonController(vi, Q_SEED, R_SEED, horizon_steps=5, budget_s=None, warm_start=False)
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    X_ref, U_ref = Jump(0.0, 0.0).window(0.1 * np.arange(6))
    ctrl.step(x, X_ref, U_ref, np.array([0.0, 1.0]))
    assert ctrl.last_fallback is None and ctrl.last_solution is not None
    # A 30 m window: the reference rollout fails; the controller optimizes from the hold.
    X_ref, U_ref = Jump(30.0, 0.0).window(0.1 * np.arange(6))
    u = ctrl.step(x, X_ref, U_ref)
    assert ctrl.last_fallback == "rollout_failed:optimized_from_hold"
    assert ctrl.last_solution is not None and u[1] > 0.0
    # A robot jump of 50 m in u_now: the prediction fails; the plan's next input is returned.
    plan = ctrl.last_solution.U
    u2 = ctrl.step(x, X_ref, U_ref, np.array([50.0, 1.0]))
    assert ctrl.last_fallback == "prediction_failed:shifted_plan"
    assert ctrl.last_solution is None
    np.testing.assert_array_equal(u2, plan[1])
    # Bad arguments still raise.
    with pytest.raises(ValueError, match="u_now"):
        ctrl.step(x, X_ref, U_ref, np.array([0.0, -1.0]))


def test_plant_failure_in_run_closed_loop_keeps_the_completed_periods(crane: craneopt.PlanarCrane) -> None:
    class FailingPlant:
        """The VI, failing from the 5th step on (a plant that breaks mid-run)."""

        def __init__(self) -> None:
            self.vi, self.calls = craneopt.MidpointVI(crane, dt=0.1), 0

        def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            self.calls += 1
            if self.calls > 4:
                raise _core.ConvergenceError("broken plant")
            return self.vi.step(x, u)

        def linearize(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return self.vi.linearize(x, u)

    plant = FailingPlant()
    ctrl = craneopt.RecedingHorizonController(plant.vi, Q_SEED, R_SEED, horizon_steps=5, budget_s=None)
    res = craneopt.run_closed_loop(crane, Superellipse(), plant, ctrl, freq=10.0, horizon_steps=5,
                                  first_input="reference")
    _check_run(res)
    assert res.L == 4 and res.error is not None and "broken plant" in res.error
    np.testing.assert_array_equal(res.t, 0.1 * np.arange(5))

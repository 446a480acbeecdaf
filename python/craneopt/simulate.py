"""Closed-loop receding-horizon simulation (MODEL_SPEC §7, Algorithm 1/2 of the paper).

:func:`simulate_rhc` runs the authors' RHC protocol on a plant (the discrete VI or the
continuous crane), optionally with measurement noise and the EKF, and returns a
:class:`SimulationResult`. :func:`run_closed_loop` is the same loop with a caller-supplied
VI and controller (anything with the ``RecedingHorizonController.step`` interface).

Protocol, with ``dt = 1/freq``, ``N = horizon_steps``, ``L = len(arange(0, dt·(int(t_final/dt)
+1), dt))`` control periods and ``t_i = i·dt``:

* ``X_0`` is the reference state at t = 0 (configurations of the reference, p = v = 0).
* Callback 0 sends ``u_0 = q_k,ref(dt)`` (applied on [0, dt]) and keeps
  ``u_1 = q_k,ref(2 dt)`` as the next input.
* Callback k = 1..L (time t_k, state estimate x̂_k): ``u_k`` (computed one period earlier) is
  applied on [t_k, t_{k+1}]; the controller predicts ``x_{k+1} = step(x̂_k, u_k)``,
  optimizes the window at ``twin + (k+1)·dt`` (``twin = i·dt``, i = 0..N: N steps, N+1
  points) and returns ``U*[0]``, which becomes ``u_{k+1}``. The last callback's output is
  not applied (the run ends at t_L).
* Metrics on the plant states ``X_0..X_L`` against the reference at ``t_i``:
  ``J_norm = (1/L) Σ_{i<L} l(X_i, u_i) + m(X_L)`` with
  ``l = ½ (x − x_ref)ᵀQ(x − x_ref) + ½ (u − u_ref)ᵀR(u − u_ref)``, ``m = ½ eᵀ Q e``,
  ``u_ref,i = q_k,ref(t_{i+1})``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .estimation import ExtendedKalmanFilter, process_noise
from .plant import ContinuousCrane, crane_parameters
from .reference import Reference

__all__ = [
    "SimulationResult",
    "simulate_rhc",
    "run_closed_loop",
    "closed_loop_cost",
    "DEFAULT_Q",
    "DEFAULT_R",
    "number_of_periods",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Seed weights (MODEL_SPEC §4): Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1).
DEFAULT_Q: FloatArray = np.diag([20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0])
DEFAULT_Q.setflags(write=False)
#: Seed weights (MODEL_SPEC §4): R = diag(0.1, 0.1).
DEFAULT_R: FloatArray = np.diag([0.1, 0.1])
DEFAULT_R.setflags(write=False)


class Controller(Protocol):
    """What :func:`run_closed_loop` needs (the RecedingHorizonController interface)."""

    def step(
        self,
        x_est: FloatArray,
        X_ref_window: FloatArray,
        U_ref_window: FloatArray,
        u_now: FloatArray | None = None,
    ) -> Any: ...


def _frozen(a: ArrayLike, dtype: Any = np.float64) -> Any:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class SimulationResult:
    """Result of :func:`simulate_rhc` (arrays are read-only; SI units).

    Trajectories (``L`` = number of control periods):

    * ``t (L+1,)`` [s]: ``t_i = i·dt``.
    * ``X (L+1, 8)``: plant states at ``t_i`` (discrete-state view
      ``[xm, ym, xr, r, pxm, pym, vxr, vr]``; for the continuous plant the momentum is
      ``m·(dxm/dt, dym/dt)`` and the kinematic velocities are those of the period just ended).
    * ``U (L, 2)``: inputs ``u_i = (xr, r)(t_{i+1})`` applied on ``[t_i, t_{i+1}]``.
    * ``X_ref (L+1, 8)``, ``U_ref (L, 2)``: the reference at ``t_i`` (p = v = 0) and
      ``u_ref,i = q_k,ref(t_{i+1})``.
    * ``X_est (L+1, 8)``: the state estimates the controller used at ``t_i`` (row 0 is the
      initial estimate; callback 0 uses no state). Equal to ``X`` for ideal measurement.
    * ``Z (L+1, 4)``: the configuration measurements ``[xm, ym, xr, r]`` at ``t_i`` (equal to
      ``X[:, :4]`` without noise).
    * ``mass_error_m (L+1,)`` [m]: ``|(xm, ym)_i − (xm, ym)_ref,i|``.

    Scalars: ``J_norm`` (MODEL_SPEC §7), ``J_norm_alt = (Σ l + m)/L``, ``rms_error_m`` [m] =
    ``sqrt(mean_i mass_error_m[i]²)`` over the L+1 states.

    Per callback k = 1..L (index k−1; ``(L,)`` arrays):

    * ``solve_times_s``: the optimizer's own wall time (``Solution.solve_time_s``).
    * ``controller_times_s``: wall time of the whole ``controller.step`` call (prediction,
      initial rollout, optimize).
    * ``overhead_s``: Python-side wall time of the callback outside ``controller.step``
      (reference window, measurement, estimator, bookkeeping; the plant simulation is
      excluded).
    * ``iterations``: accepted optimizer steps (``Solution.iterations``).
    * ``directions``: descent-direction computations (``len(Solution.history)``, the
      reference's per-step "iterations", which includes the final convergence check);
      −1 if unavailable.
    * ``costs``: final window cost (``Solution.cost``).
    * ``statuses``: list of status names (``"CONVERGED"``, ``"MAX_ITERATIONS"``,
      ``"TIME_LIMIT"``, ``"LINE_SEARCH_FAILED"``; ``"NONE"`` when the controller returned a
      fallback input instead of a solution, see ``events``).

    * ``events``: what the controller reported when it degraded instead of optimizing
      (``RecedingHorizonController.last_fallback``: ``"<cause>:<plan>"`` with cause
      ``"prediction_failed"`` or ``"solve_failed"`` and plan ``"shifted_plan"``, ``"hold"``
      or ``"hold_infeasible"``), ``None`` for a normal period. ``fallbacks`` counts them.

    Measurements: ``received (L+1,)`` bool, whether a measurement reached the estimator at
    ``t_i`` (the one taken at ``t_{i − measurement_delay_steps}``, unless it was dropped).

    A failure of the plant itself (the VI step or the continuous integration) ends the run:
    ``error`` holds the message (``None`` for a complete run) and every array covers the
    periods completed before it (``L`` is then that number: ``t, X`` with ``L+1`` rows,
    ``U`` with ``L``).

    Settings echoed: ``freq`` [Hz], ``dt`` [s], ``horizon_steps``, ``plant`` (``"vi"`` or
    ``"continuous"``), ``budget_s`` (the budget actually used, seconds or None),
    ``tolerance``, ``warm_start``, ``noise_std`` [m], ``estimator`` (``None`` or ``"ekf"``),
    ``seed``, ``t_final`` [s], ``Q (8, 8)``, ``R (2, 2)``, ``dropout_rate``,
    ``measurement_delay_steps``.
    """

    t: FloatArray
    X: FloatArray
    U: FloatArray
    X_ref: FloatArray
    U_ref: FloatArray
    X_est: FloatArray
    Z: FloatArray
    mass_error_m: FloatArray
    J_norm: float
    J_norm_alt: float
    rms_error_m: float
    solve_times_s: FloatArray
    controller_times_s: FloatArray
    overhead_s: FloatArray
    iterations: IntArray
    directions: IntArray
    costs: FloatArray
    statuses: list[str]
    freq: float
    dt: float
    horizon_steps: int
    plant: str
    budget_s: float | None
    tolerance: float
    warm_start: bool
    noise_std: float
    estimator: str | None
    seed: int
    t_final: float
    Q: FloatArray = field(repr=False)
    R: FloatArray = field(repr=False)
    events: list[str | None] = field(default_factory=list)
    fallbacks: int = 0
    error: str | None = None
    received: BoolArray = field(default_factory=lambda: _frozen([], np.bool_), repr=False)
    dropout_rate: float = 0.0
    measurement_delay_steps: int = 0

    @property
    def L(self) -> int:
        """Number of control periods."""
        return int(self.U.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict of all fields (arrays as nested lists)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def summary(self) -> str:
        """One line: settings, J_norm, RMS error, mean solve time and iterations."""
        st = self.solve_times_s[np.isfinite(self.solve_times_s)]
        solve_ms = 1e3 * float(np.mean(st)) if st.size else float("nan")
        iters = float(np.mean(self.iterations)) if self.iterations.size else float("nan")
        return (
            f"{self.plant} plant, {self.freq:g} Hz, N={self.horizon_steps} "
            f"({self.horizon_steps * self.dt:.3g} s): J_norm={self.J_norm:.6g}, "
            f"rms={1e3 * self.rms_error_m:.3g} mm, solve mean "
            f"{solve_ms:.3g} ms, "
            f"iterations mean {iters:.3g}"
            + (f", {self.fallbacks} fallbacks" if self.fallbacks else "")
            + (f", stopped after {self.L} periods: {self.error}" if self.error else "")
        )


# ---------------------------------------------------------------------------- helpers


def number_of_periods(freq: float, t_final: float) -> int:
    """``L = len(arange(0, dt·(int(t_final/dt)+1), dt))`` with ``dt = 1/freq`` (MODEL_SPEC §7)."""
    dt = 1.0 / freq
    return int(len(np.arange(0.0, dt * (int(t_final / dt) + 1), dt)))


def closed_loop_cost(
    X: FloatArray, U: FloatArray, X_ref: FloatArray, U_ref: FloatArray, Q: FloatArray, R: FloatArray
) -> tuple[float, float]:
    """``(J_norm, J_norm_alt)`` of a closed-loop run (MODEL_SPEC §7), ``Qf = Q``.

    ``X, X_ref (M+1, 8)``, ``U, U_ref (M, 2)``.
    """
    M = U.shape[0]
    if M == 0:
        return float("nan"), float("nan")
    E = X - X_ref
    dU = U - U_ref
    sum_l = 0.5 * float(np.einsum("ij,jk,ik->", E[:M], Q, E[:M])) + 0.5 * float(
        np.einsum("ij,jk,ik->", dU, R, dU)
    )
    m_term = 0.5 * float(E[M] @ Q @ E[M])
    return sum_l / M + m_term, (sum_l + m_term) / M


def _weight(name: str, value: ArrayLike | None, default: FloatArray, n: int) -> FloatArray:
    if value is None:
        return np.array(default)
    a = np.array(value, dtype=np.float64)
    if a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}) (or ({n},) diagonal), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _status_name(status: Any) -> str:
    name = getattr(status, "name", None)
    if isinstance(name, str):
        return name
    s = str(status)
    return s.rsplit(".", 1)[-1]


def _core() -> Any:
    from . import _core as core

    return core


# ---------------------------------------------------------------------------- the loop


def run_closed_loop(
    crane: Any,
    ref: Reference,
    vi: Any,
    controller: Controller,
    *,
    freq: float = 10.0,
    horizon_steps: int = 10,
    plant: str = "vi",
    t_final: float = 10.0,
    Q: ArrayLike | None = None,
    R: ArrayLike | None = None,
    noise_std: float = 0.0,
    estimator: None | str | ExtendedKalmanFilter = None,
    seed: int = 0,
    progress: bool = False,
    budget_s: float | None = None,
    tolerance: float = float("nan"),
    warm_start: bool = False,
    dropout_rate: float = 0.0,
    measurement_delay_steps: int = 0,
) -> SimulationResult:
    """The closed loop of :func:`simulate_rhc` with a given ``vi`` and ``controller``.

    ``vi`` provides ``step(x, u)`` (and ``linearize`` for the EKF); with ``plant="vi"`` it is
    also the plant. ``controller.step(x_est, X_ref_window, U_ref_window, u_now)`` returns the
    next input ``(2,)``; if it has a ``last_solution`` (a Solution) its time, iterations,
    cost and status are recorded, and its ``last_fallback`` (if any) in ``events``.
    ``budget_s``, ``tolerance`` and ``warm_start`` are only echoed in the result. Other
    arguments as in :func:`simulate_rhc`.
    """
    freq_f = float(freq)
    if not (math.isfinite(freq_f) and freq_f > 0.0):
        raise ValueError(f"freq must be > 0 and finite (Hz), got {freq!r}")
    if isinstance(horizon_steps, bool) or not isinstance(horizon_steps, (int, np.integer)):
        raise TypeError(f"horizon_steps must be an int, got {type(horizon_steps).__name__}")
    N = int(horizon_steps)
    if N < 1:
        raise ValueError(f"horizon_steps must be >= 1, got {horizon_steps}")
    if plant not in ("vi", "continuous"):
        raise ValueError(f"plant must be 'vi' or 'continuous', got {plant!r}")
    tf = float(t_final)
    if not (math.isfinite(tf) and tf > 0.0):
        raise ValueError(f"t_final must be > 0 and finite (s), got {t_final!r}")
    sigma = float(noise_std)
    if not (math.isfinite(sigma) and sigma >= 0.0):
        raise ValueError(f"noise_std must be >= 0 and finite (m), got {noise_std!r}")
    if not (estimator is None or estimator == "ekf" or isinstance(estimator, ExtendedKalmanFilter)):
        raise ValueError(f"estimator must be None, 'ekf' or an ExtendedKalmanFilter, got {estimator!r}")
    Qm = _weight("Q", Q, DEFAULT_Q, 8)
    Rm = _weight("R", R, DEFAULT_R, 2)
    mass = crane_parameters(crane)[0]
    p_drop = float(dropout_rate)
    if not (math.isfinite(p_drop) and 0.0 <= p_drop < 1.0):
        raise ValueError(f"dropout_rate must be in [0, 1), got {dropout_rate!r}")
    if isinstance(measurement_delay_steps, bool) or not isinstance(
        measurement_delay_steps, (int, np.integer)
    ):
        raise TypeError(
            f"measurement_delay_steps must be an int, got {type(measurement_delay_steps).__name__}"
        )
    delay = int(measurement_delay_steps)
    if delay < 0:
        raise ValueError(f"measurement_delay_steps must be >= 0, got {measurement_delay_steps}")
    if isinstance(estimator, ExtendedKalmanFilter) and estimator.max_delay_steps < delay:
        raise ValueError(
            f"estimator: an ExtendedKalmanFilter with max_delay_steps >= {delay} is needed for "
            f"measurement_delay_steps={delay}, got max_delay_steps={estimator.max_delay_steps}"
        )

    dt = 1.0 / freq_f
    L = number_of_periods(freq_f, tf)
    t = np.arange(L + 1) * dt
    twin = np.arange(N + 1) * dt

    X = np.empty((L + 1, 8))
    U = np.empty((L, 2))
    X_est = np.empty((L + 1, 8))
    Z = np.empty((L + 1, 4))
    solve_t = np.full(L, np.nan)
    ctrl_t = np.full(L, np.nan)
    over_t = np.full(L, np.nan)
    iters = np.zeros(L, dtype=np.int64)
    dirs = np.full(L, -1, dtype=np.int64)
    costs = np.full(L, np.nan)
    statuses: list[str] = []
    events: list[str | None] = []
    rng = np.random.default_rng(seed)
    # A stream of its own, so that dropouts leave the noise draws of a seed unchanged.
    dropped = np.random.default_rng([int(seed), 1]).random(L + 1) < p_drop
    dropped[0] = False
    # received[k]: the measurement taken at t_{k - delay} reaches the estimator at t_k.
    received = np.zeros(L + 1, dtype=np.bool_)
    received[0] = True
    received[delay + 1 :] = ~dropped[1 : L + 1 - delay] if delay < L else False

    # callback 0 reference [0, dt, 2dt]: u_0 = q_k,ref(dt), the next input u_1 = q_k,ref(2 dt)
    X3, U3 = ref.window(np.arange(3) * dt)
    # initial state: the reference state at t = 0 (p = v = 0)
    X[0] = X3[0]
    cplant: ContinuousCrane | None = None
    if plant == "continuous":
        cplant = ContinuousCrane(crane, dt, X[0])

    ekf: ExtendedKalmanFilter | None = None
    if isinstance(estimator, ExtendedKalmanFilter):
        ekf = estimator
    elif estimator == "ekf":
        sig_m = max(sigma, 1e-6)
        P0 = np.diag([sig_m**2] * 4 + [(mass * sig_m / dt) ** 2] * 2 + [(sig_m / dt) ** 2] * 2)
        ekf = ExtendedKalmanFilter(
            vi,
            process_noise(dt, sigma_position=1e-5, sigma_momentum=1e-4, sigma_robot=1e-5),
            sig_m**2 * np.eye(4),
            X[0],
            P0,
            max_delay_steps=delay,
        )

    def measure(k: int) -> None:
        Z[k] = X[k, :4]
        if sigma > 0.0:
            Z[k] += sigma * rng.standard_normal(4)

    U[0] = U3[0]
    u_key = np.array(U3[1])
    measure(0)
    if ekf is not None:
        X_est[0] = ekf.update(Z[0]) if sigma > 0.0 else ekf.x
    else:
        X_est[0] = X[0]
        X_est[0, :4] = Z[0]

    plant_errors: tuple[type[BaseException], ...] = (RuntimeError, _core().CraneoptError)
    error: str | None = None

    def advance(k: int) -> bool:
        """X[k+1] from U[k]; False (and ``error`` set) when the plant fails."""
        nonlocal error
        try:
            if cplant is not None:
                X[k + 1] = cplant.advance(U[k])
            else:
                X[k + 1] = vi.step(X[k], U[k])
        except plant_errors as e:
            error = f"plant failed on [{k * dt:.6g}, {(k + 1) * dt:.6g}] s: {type(e).__name__}: {e}"
            return False
        return True

    done = 0 if not advance(0) else L  # periods completed
    report_every = max(1, L // 10)
    for k in range(1, done + 1):
        t0 = time.perf_counter()
        measure(k)
        i = k - delay  # the time index of the measurement arriving now
        if ekf is not None:
            ekf.predict(U[k - 1])
            if received[k]:
                X_est[k] = ekf.update_delayed(Z[i], delay)
            else:
                X_est[k] = ekf.x
        elif received[k]:
            # Without an estimator the controller takes the latest measurement as it is.
            X_est[k] = X[i]
            X_est[k, :4] = Z[i]
        else:
            X_est[k] = X_est[k - 1]
        u_now = u_key
        if k < L:
            U[k] = u_now
        Xw, Uw = ref.window(twin + (k + 1) * dt)
        t1 = time.perf_counter()
        u_key = np.asarray(controller.step(X_est[k], Xw, Uw, u_now), dtype=np.float64)
        t2 = time.perf_counter()
        sol = getattr(controller, "last_solution", None)
        j = k - 1
        if sol is not None:
            solve_t[j] = float(sol.solve_time_s)
            iters[j] = int(sol.iterations)
            hist = getattr(sol, "history", None)
            if hist is not None:
                dirs[j] = len(hist)
            costs[j] = float(sol.cost)
            statuses.append(_status_name(sol.status))
        else:
            statuses.append("NONE")
        events.append(getattr(controller, "last_fallback", None))
        t3 = time.perf_counter()
        ctrl_t[j] = t2 - t1
        over_t[j] = (t1 - t0) + (t3 - t2)
        if k < L and not advance(k):
            done = k
            break
        if progress and (k % report_every == 0 or k == L):
            print(
                f"simulate_rhc: {k}/{L} t={k * dt:.2f}s solve={1e3 * solve_t[j]:.2f}ms "
                f"status={statuses[-1]}",
                file=sys.stderr,
            )

    if done < L:
        # the plant failed: keep the periods completed before it
        L = done
        t, X, U, X_est, Z, received = t[: L + 1], X[: L + 1], U[:L], X_est[: L + 1], Z[: L + 1], received[: L + 1]
        solve_t, ctrl_t, over_t = solve_t[:L], ctrl_t[:L], over_t[:L]
        iters, dirs, costs = iters[:L], dirs[:L], costs[:L]
        statuses, events = statuses[:L], events[:L]
    # the metrics' reference is taken at the end, so a stream filled during the run works
    if L > 0:
        X_ref, U_ref = ref.window(t)
    else:  # a window needs two points
        X_ref, U_ref = ref.window(np.arange(2) * dt)[0][:1], np.empty((0, 2))
    J_norm, J_alt = closed_loop_cost(X, U, X_ref, U_ref, Qm, Rm)
    err = np.hypot(X[:, 0] - X_ref[:, 0], X[:, 1] - X_ref[:, 1])
    rms = float(np.sqrt(np.mean(err**2)))
    est_name: str | None = None if estimator is None else "ekf"
    return SimulationResult(
        t=_frozen(t),
        X=_frozen(X),
        U=_frozen(U),
        X_ref=_frozen(X_ref),
        U_ref=_frozen(U_ref),
        X_est=_frozen(X_est),
        Z=_frozen(Z),
        mass_error_m=_frozen(err),
        J_norm=float(J_norm),
        J_norm_alt=float(J_alt),
        rms_error_m=rms,
        solve_times_s=_frozen(solve_t),
        controller_times_s=_frozen(ctrl_t),
        overhead_s=_frozen(over_t),
        iterations=_frozen(iters, np.int64),
        directions=_frozen(dirs, np.int64),
        costs=_frozen(costs),
        statuses=statuses,
        freq=freq_f,
        dt=dt,
        horizon_steps=N,
        plant=plant,
        budget_s=budget_s,
        tolerance=float(tolerance),
        warm_start=bool(warm_start),
        noise_std=sigma,
        estimator=est_name,
        seed=int(seed),
        t_final=tf,
        Q=_frozen(Qm),
        R=_frozen(Rm),
        events=events,
        fallbacks=sum(e is not None for e in events),
        error=error,
        received=_frozen(received, np.bool_),
        dropout_rate=p_drop,
        measurement_delay_steps=delay,
    )


def simulate_rhc(
    crane: Any,
    ref: Reference,
    freq: float = 10.0,
    horizon_steps: int = 10,
    tolerance: float = 1e-6,
    plant: str = "vi",
    budget_s: None | float | str = None,
    t_final: float = 10.0,
    Q: ArrayLike | None = None,
    R: ArrayLike | None = None,
    warm_start: bool = False,
    *,
    noise_std: float = 0.0,
    estimator: None | str | ExtendedKalmanFilter = None,
    seed: int = 0,
    max_iterations: int = 100,
    progress: bool = False,
    dropout_rate: float = 0.0,
    measurement_delay_steps: int = 0,
) -> SimulationResult:
    """Simulate receding-horizon control of the crane along ``ref`` (MODEL_SPEC §7).

    Parameters
    ----------
    crane
        A :class:`craneopt.PlanarCrane` (mass, gravity, damping, robot_height).
    ref
        A reference with ``window(times)`` (:class:`Superellipse`, :class:`StreamingReference`).
    freq
        Control (and plant) frequency [Hz], dt = 1/freq.
    horizon_steps
        N, the number of VI steps in the window (N+1 points, horizon N·dt).
    tolerance
        Optimizer stop on |DJ · direction| < tolerance.
    plant
        ``"vi"``: the midpoint VI at dt (the reference's ideal plant); ``"continuous"``: the
        continuous crane (:class:`craneopt.plant.ContinuousCrane`).
    budget_s
        None (no time limit: solve to ``tolerance`` or ``max_iterations``), ``"realtime"``
        (one control period, dt: Algorithm 2's exit rule) or a float [s] > 0.
    t_final
        The protocol's final time [s]; L = len(arange(0, dt·(int(t_final/dt)+1), dt)) periods.
    Q, R
        Weights (8, 8), (2, 2) (diagonal vectors accepted); default MODEL_SPEC §4; Qf = Q.
    warm_start
        False: the paper's initial iterate (rollout of the reference inputs); True: the
        controller's shifted previous solution.
    noise_std
        Std [m] of Gaussian noise on the four measured configurations (0: ideal).
    estimator
        None: the controller sees the measured configurations and the plant's exact momenta
        and kinematic velocities; ``"ekf"``: an :class:`ExtendedKalmanFilter` with
        ``Rn = noise_std² I`` and :func:`craneopt.estimation.process_noise` defaults (the
        controller sees its estimate); or a ready ExtendedKalmanFilter instance. The EKF's
        momenta are the VI's discrete momenta (at rest ``p_y = −½ dt m g``), so on the
        continuous plant ``X_est[:, 5]`` differs from ``X[:, 5]`` (``m·dym/dt``) by that offset.
    seed
        Seed of the measurement noise (numpy ``default_rng``).
    max_iterations
        Optimizer iteration cap per window.
    progress
        Print progress lines to stderr.
    dropout_rate
        Probability in [0, 1) that a measurement is lost (an unreliable link; seeded from
        ``seed``). Without an estimator the controller then reuses its last state estimate;
        the EKF predicts through the gap.
    measurement_delay_steps
        Periods a measurement takes to arrive: the estimator at ``t_k`` gets the one taken at
        ``t_{k−d}`` (none before ``t_d``). Without an estimator the controller uses that
        state as if current; the EKF updates its past estimate and predicts forward again.

    The controller degrades instead of raising when a window cannot be solved (see
    ``SimulationResult.events``); a plant failure ends the run with the partial result and
    ``SimulationResult.error``.
    """
    if isinstance(budget_s, str):
        if budget_s != "realtime":
            raise ValueError(f"budget_s must be None, 'realtime' or a float > 0, got {budget_s!r}")
        budget: float | None = 1.0 / float(freq)
    elif budget_s is None:
        budget = None
    else:
        budget = float(budget_s)
        if not (math.isfinite(budget) and budget > 0.0):
            raise ValueError(f"budget_s must be None, 'realtime' or a float > 0, got {budget_s!r}")
    tol = float(tolerance)
    if not (math.isfinite(tol) and tol > 0.0):
        raise ValueError(f"tolerance must be > 0 and finite, got {tolerance!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
        raise TypeError(f"max_iterations must be an int, got {type(max_iterations).__name__}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    freq_f = float(freq)
    if not (math.isfinite(freq_f) and freq_f > 0.0):
        raise ValueError(f"freq must be > 0 and finite (Hz), got {freq!r}")
    if isinstance(horizon_steps, bool) or not isinstance(horizon_steps, (int, np.integer)):
        raise TypeError(f"horizon_steps must be an int, got {type(horizon_steps).__name__}")
    if horizon_steps < 1:
        raise ValueError(f"horizon_steps must be >= 1, got {horizon_steps}")
    if plant not in ("vi", "continuous"):
        raise ValueError(f"plant must be 'vi' or 'continuous', got {plant!r}")
    Qm = _weight("Q", Q, DEFAULT_Q, 8)
    Rm = _weight("R", R, DEFAULT_R, 2)

    core = _core()
    dt = 1.0 / freq_f
    vi = core.MidpointVI(crane, dt=dt)
    ctrl = core.RecedingHorizonController(
        vi,
        Qm,
        Rm,
        horizon_steps=int(horizon_steps),
        budget_s=budget,
        tolerance=tol,
        max_iterations=int(max_iterations),
        warm_start=bool(warm_start),
    )
    return run_closed_loop(
        crane,
        ref,
        vi,
        ctrl,
        freq=freq_f,
        horizon_steps=int(horizon_steps),
        plant=plant,
        t_final=t_final,
        Q=Qm,
        R=Rm,
        noise_std=noise_std,
        estimator=estimator,
        seed=seed,
        progress=progress,
        budget_s=budget,
        tolerance=tol,
        warm_start=warm_start,
        dropout_rate=dropout_rate,
        measurement_delay_steps=measurement_delay_steps,
    )

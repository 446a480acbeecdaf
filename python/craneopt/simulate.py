"""Closed-loop receding-horizon simulation (MODEL_SPEC §7, Algorithm 1/2 of the paper).

:func:`simulate_rhc` runs the authors' RHC protocol on a plant (the discrete VI or the
continuous crane), optionally with measurement noise and the EKF, and returns a
:class:`SimulationResult`. :func:`run_closed_loop` is the same loop with a caller-supplied
VI and controller (anything with the ``RecedingHorizonController.step`` interface).

Protocol, with ``dt = 1/freq``, ``N = horizon_steps``, ``L = len(arange(0, dt·(int(t_final/dt)
+1), dt))`` control periods and ``t_i = i·dt``:

* ``X_0`` is the reference state at t = 0 (configurations of the reference, p = v = 0: the
  mass at rest).
* Callback 0 sends ``u_0`` (applied on [0, dt]) and keeps ``u_1`` as the next input. With
  ``first_input="solve"`` (default) both come from the plan of a setup window optimized
  from ``X_0`` over ``[0, (N+1)·dt]`` (N+1 steps, before the run starts, no budget); with
  ``first_input="reference"`` (the paper's code) ``u_0 = q_k,ref(dt)``,
  ``u_1 = q_k,ref(2 dt)``.
* Callback k = 1..L (time t_k, state estimate x̂_k): ``u_k`` (computed one period earlier) is
  applied on [t_k, t_{k+1}]; the controller predicts ``x_{k+1} = step(x̂_k, u_k)``,
  optimizes the window at ``twin + (k+1)·dt`` (``twin = i·dt``, i = 0..N: N steps, N+1
  points) and returns ``U*[0]``, which becomes ``u_{k+1}``. The last callback's output is
  not applied (the run ends at t_L).
* Metrics on the plant states ``X_0..X_L`` against the reference at ``t_i``:
  ``J_norm = (1/L) Σ_{i<L} l(X_i, u_i) + m(X_L)`` with
  ``l = ½ (x − x_ref)ᵀQ(x − x_ref) + ½ (u − u_ref)ᵀR(u − u_ref)``, ``m = ½ eᵀ Q e``,
  ``u_ref,i = q_k,ref(t_{i+1})``.

The paper's protocol (which reproduces ``tests/data/rhc_runs.json``) is
``Superellipse(targets="paper")`` with ``simulate_rhc(..., warm_start=False,
first_input="reference")``; the defaults (consistent targets, a solved first period, warm
start) track better (``benches/README.md``). Model and protocol: ``docs/model_spec.md`` (in
the repository; MODEL_SPEC §n refers to its sections).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._explicit import MinimalStateController, controller_model
from .estimation import ExtendedKalmanFilter, process_noise
from .plant import (
    ContinuousCrane,
    ContinuousFramesPlant,
    ContinuousSpatialCrane,
    _frames_core,
    continuous_plant,
    crane_parameters,
)
from .reference import Reference
from .systems import Layout, default_weights, known_layout, layout, status_name

__all__ = [
    "RHC_DEFAULTS",
    "RhcDefaults",
    "MAX_FREQ",
    "MAX_PERIODS",
    "MAX_T_FINAL",
    "MIN_FREQ",
    "SimulationResult",
    "simulate_rhc",
    "run_closed_loop",
    "closed_loop_cost",
    "DEFAULT_Q",
    "DEFAULT_R",
    "mass_error",
    "number_of_periods",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: The planar crane's default weights (:func:`craneopt.systems.default_weights`, the seed's
#: MODEL_SPEC §4): Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1), R = diag(0.1, 0.1). A run
#: defaults to its own system's weights by the same rule.
DEFAULT_Q, DEFAULT_R = default_weights(known_layout("PlanarCrane"))
DEFAULT_Q.setflags(write=False)
DEFAULT_R.setflags(write=False)


@dataclass(frozen=True)
class RhcDefaults:
    """The controller settings shared by :func:`simulate_rhc` and
    :class:`craneopt.RecedingHorizonController` (one definition; a test checks the compiled
    controller's signature against it).

    Why these (``benches/bench_defaults.py``, the true continuous plant, 12 s, 10 Hz/N=10):

    * ``tolerance=1e-6``: converged solves track best. Stopping at 0.1 (the paper's value,
      and the controller's old default) tracks the superellipse at 23.8 mm instead of
      22.2 mm and a figure-eight at 11.8 mm instead of 9.9 mm (the issue reports 33.4 mm
      against 22.9 mm for another figure-eight); from 1e-4 down the RMS changes by less
      than 0.001 mm, and 1e-6 leaves a margin for harder references.
    * ``warm_start=True``: the previous plan shifted reaches the same optimum (the same RMS
      to 0.01 mm) in fewer iterations (2.1 against 2.8 per period), so a solve takes
      0.025 ms instead of 0.035 ms at 10 Hz/N=10 (0.07 against 0.10 ms at 30 Hz/N=30).
    * ``budget_s=None``: a converged warm-started solve takes well under a thousandth of the
      period, so the real-time budget never binds (one period gives the same run), and
      without one a run is deterministic. ``budget_s="realtime"`` (one period) or seconds
      restores Algorithm 2's exit rule.
    * ``max_iterations=100``: a cap that converged solves never reach (2-3 iterations).
    """

    budget_s: float | None = None
    tolerance: float = 1e-6
    max_iterations: int = 100
    warm_start: bool = True


#: The one set of controller defaults (:class:`RhcDefaults`).
RHC_DEFAULTS = RhcDefaults()

#: Bounds of a run (checked by :func:`simulate_rhc` and :func:`run_closed_loop`): the
#: control frequency [Hz], the final time [s] and the number of control periods.
MIN_FREQ: float = 0.01
MAX_FREQ: float = 1e5
MAX_T_FINAL: float = 3600.0
MAX_PERIODS: int = 1_000_000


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

    Trajectories (``L`` = number of control periods; ``nx, nu, nq`` the system's sizes,
    8, 2, 4 for the planar crane, 12, 3, 6 for the spatial one; ``state_names`` and
    ``input_names`` give the columns):

    * ``t (L+1,)`` [s]: ``t_i = i·dt``.
    * ``X (L+1, nx)``: plant states at ``t_i`` (discrete-state view, planar
      ``[xm, ym, xr, r, pxm, pym, vxr, vr]``; for the continuous plant the momentum is
      ``m·(dxm/dt, dym/dt)`` and the kinematic velocities are those of the period just ended).
    * ``U (L, nu)``: inputs ``u_i = q_k(t_{i+1})`` applied on ``[t_i, t_{i+1}]``.
    * ``X_ref (L+1, nx)``, ``U_ref (L, nu)``: the reference rows at ``t_i`` (their momenta and
      velocities per the reference's ``targets``) and
      ``u_ref,i = q_k,ref(t_{i+1})``.
    * ``X_est (L+1, nx)``: the state estimates the controller used at ``t_i`` (row 0 is the
      initial estimate; callback 0 uses no state). Equal to ``X`` for ideal measurement.
    * ``Z (L+1, nq)``: the configuration measurements at ``t_i`` (equal to ``X[:, :nq]``
      without noise).
    * ``mass_error_m (L+1,)`` [m]: ``|q_d,i − q_d,ref,i|``, the distance of the mass (the
      dynamic configurations) from its reference (:func:`mass_error`).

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
      or ``"hold_infeasible"``), ``None`` for a normal period. ``setup_event``: the same for
      the setup window of ``first_input="solve"`` (``"setup_failed:optimized_from_hold"`` or
      ``"setup_failed:hold"``, else None). ``fallbacks`` counts them all.

    Measurements: ``received (L+1,)`` bool, whether a measurement reached the estimator at
    ``t_i`` (the one taken at ``t_{i − measurement_delay_steps}``, unless it was dropped).

    A failure of the plant itself (the VI step or the continuous integration) ends the run:
    ``error`` holds the message (``None`` for a complete run) and every array covers the
    periods completed before it (``L`` is then that number: ``t, X`` with ``L+1`` rows,
    ``U`` with ``L``).

    Settings echoed: ``freq`` [Hz], ``dt`` [s], ``horizon_steps``, ``plant`` (``"vi"`` or
    ``"continuous"``), ``budget_s`` (the budget actually used, seconds or None),
    ``tolerance``, ``warm_start``, ``noise_std`` [m], ``estimator`` (``None`` or ``"ekf"``),
    ``seed``, ``t_final`` [s], ``Q (nx, nx)``, ``R (nu, nu)``, ``first_input`` (``"solve"`` or
    ``"reference"``) and ``targets`` (the reference's ``targets``, None if it has none),
    ``dropout_rate``, ``measurement_delay_steps``, ``limits`` (the :class:`craneopt.Limits`
    of the run, or None).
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
    first_input: str = "solve"
    targets: str | None = None
    events: list[str | None] = field(default_factory=list)
    setup_event: str | None = None
    fallbacks: int = 0
    error: str | None = None
    received: BoolArray = field(default_factory=lambda: _frozen([], np.bool_), repr=False)
    dropout_rate: float = 0.0
    measurement_delay_steps: int = 0
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    limits: Any = None

    @property
    def L(self) -> int:
        """Number of control periods."""
        return int(self.U.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict of all fields (arrays as nested lists, ``limits`` as a
        dict of its arrays)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "limits" and v is not None:  # the Limits' arrays (None: unbounded)
                v = {k: None if getattr(v, k) is None else getattr(v, k).tolist()
                     for k in ("u_lower", "u_upper", "rate_max", "x_lower", "x_upper")}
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


def _real(name: str, value: object, unit: str = "") -> float:
    """A real number (not a bool or a string), finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number{unit}, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite{unit}, got {v!r}")
    return v


def _timing(freq: object, t_final: object) -> tuple[float, float, int]:
    """Validate ``freq`` [Hz] and ``t_final`` [s]; returns ``(freq, t_final, L)``.

    Bounds (module constants): ``MIN_FREQ <= freq <= MAX_FREQ``, ``0 < t_final <=
    MAX_T_FINAL`` and ``L <= MAX_PERIODS``, so that a run takes bounded time (a period of
    1e12 s on the continuous plant would integrate for hours).
    """
    f = _real("freq", freq, " (Hz)")
    if not MIN_FREQ <= f <= MAX_FREQ:
        raise ValueError(f"freq must be in [{MIN_FREQ:g}, {MAX_FREQ:g}] Hz, got {f!r}")
    tf = _real("t_final", t_final, " (s)")
    if not 0.0 < tf <= MAX_T_FINAL:
        raise ValueError(f"t_final must be in (0, {MAX_T_FINAL:g}] s, got {tf!r}")
    if f * tf > MAX_PERIODS:
        raise ValueError(
            f"freq·t_final must give at most {MAX_PERIODS} control periods, got freq={f!r} Hz "
            f"and t_final={tf!r} s ({f * tf:.3g} periods)"
        )
    return f, tf, number_of_periods(f, tf)


def _check_reference(ref: object, crane: Any) -> Reference:
    """A reference that agrees with the crane, bound to its mass and gravity.

    Raises ``TypeError`` if ``ref`` has no ``window`` method and ``ValueError`` naming both
    sides if its ``robot_height`` (or an explicit ``mass``/``gravity``) differs from the
    crane's. A reference with consistent targets and ``mass``/``gravity`` None gets the
    crane's (see :mod:`craneopt.reference`).
    """
    if not callable(getattr(ref, "window", None)):
        raise TypeError(
            "ref must be a reference with a window(times) method (e.g. craneopt.Superellipse), "
            f"got {type(ref).__name__}"
        )
    if not hasattr(crane, "robot_height"):  # not a crane (a frames system): nothing to bind
        return ref  # type: ignore[return-value]
    mass, gravity, _, h0 = crane_parameters(crane)
    for name, mine in (("robot_height", h0), ("mass", mass), ("gravity", gravity)):
        theirs = getattr(ref, name, None)
        if isinstance(theirs, (int, float)) and not math.isclose(
            float(theirs), mine, rel_tol=1e-12, abs_tol=1e-15
        ):
            raise ValueError(
                f"the reference and the crane disagree: ref.{name} = {float(theirs)!r} but "
                f"crane.{name} = {mine!r} (build both with the same {name})"
            )
    if getattr(ref, "targets", None) == "consistent":
        return _CraneReference(ref, mass, gravity)
    return ref  # type: ignore[return-value]


class _CraneReference:
    """``ref`` whose consistent momenta use the crane's mass and gravity (attributes forward)."""

    def __init__(self, ref: Any, mass: float, gravity: float) -> None:
        self._ref = ref
        self._mass = mass
        self._gravity = gravity

    def window(self, times: ArrayLike) -> tuple[FloatArray, FloatArray]:
        out: tuple[FloatArray, FloatArray] = self._ref.window(
            times, mass=self._mass, gravity=self._gravity
        )
        return out

    def configuration(self, t: ArrayLike) -> FloatArray:
        out: FloatArray = self._ref.configuration(t)
        return out

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_ref":  # copy/pickle probe before __init__
            raise AttributeError(name)
        return getattr(self._ref, name)


def _check_parts(vi: Any, controller: Any, dt: float, horizon_steps: int) -> None:
    """``ValueError`` naming both sides if the integrator's dt or the controller's horizon
    disagree with the run's."""
    vdt = getattr(vi, "dt", None)
    if isinstance(vdt, (int, float)) and not math.isclose(float(vdt), dt, rel_tol=1e-9):
        raise ValueError(
            f"the integrator and the run disagree: vi.dt = {float(vdt)!r} s but freq = "
            f"{1.0 / dt:g} Hz gives dt = 1/freq = {dt!r} s (build MidpointVI(crane, dt=1/freq))"
        )
    n = getattr(controller, "horizon_steps", None)
    if isinstance(n, (int, np.integer)) and int(n) != horizon_steps:
        raise ValueError(
            f"the controller and the run disagree: controller.horizon_steps = {int(n)} but "
            f"horizon_steps = {horizon_steps}"
        )


def _saturate(u: FloatArray, q_prev: FloatArray, limits: Any, dt: float) -> FloatArray:
    """``u (nu,)`` clipped into the input box of ``limits`` and the rate window about the
    kinematic configuration ``q_prev (nu,)`` it starts from (``u`` itself without limits)."""
    if limits is None:
        return u
    lo = np.full(u.shape, -np.inf)
    hi = np.full(u.shape, np.inf)
    if limits.u_lower is not None:
        lo = np.maximum(lo, limits.u_lower)
    if limits.u_upper is not None:
        hi = np.minimum(hi, limits.u_upper)
    if limits.rate_max is not None:
        lo = np.maximum(lo, q_prev - limits.rate_max * dt)
        hi = np.minimum(hi, q_prev + limits.rate_max * dt)
    return np.asarray(np.clip(u, lo, np.maximum(lo, hi)), dtype=np.float64)


def _check_limits(limits: Any, lay: Any) -> None:
    """``limits`` is None or a :class:`craneopt.Limits` of the system's sizes (``lay.nx``,
    ``lay.nu``: a :class:`Layout` or an integrator)."""
    if limits is None:
        return
    if not isinstance(limits, _core().Limits):
        raise TypeError(f"limits must be a craneopt.Limits or None, got {type(limits).__name__}")
    for name, n in (("u_lower", lay.nu), ("u_upper", lay.nu), ("rate_max", lay.nu),
                    ("x_lower", lay.nx), ("x_upper", lay.nx)):
        v = getattr(limits, name)
        if v is not None and v.shape != (n,):
            raise ValueError(
                f"limits.{name}: Limits built for {v.shape[0]} entries, the system has "
                f"{'nx' if name[0] == 'x' else 'nu'} = {n}: expected shape ({n},)"
            )


def _first_inputs(
    first_input: str,
    ref: Reference,
    vi: Any,
    x0: FloatArray,
    dt: float,
    N: int,
    Qm: FloatArray,
    Rm: FloatArray,
    tolerance: float,
    max_iterations: int,
    lay: Layout,
    limits: Any = None,
) -> tuple[FloatArray, FloatArray, str | None]:
    """``(u_0, u_1, event)``: the reference's (``"reference"``, the paper's code) or the plan
    of a setup window of N+1 steps on ``[0, (N+1)·dt]`` optimized from ``x0`` (``"solve"``).

    Like the controller, the setup degrades instead of raising: when the reference inputs
    cannot be rolled out it optimizes from the held kinematic configuration
    (``event = "setup_failed:optimized_from_hold"``), and when even that fails it holds
    (``"setup_failed:hold"``). With ``limits`` the setup window is optimized with them, and
    the reference's and held inputs are saturated into them (:func:`_saturate`)."""
    hold = lay.hold_input(x0)
    if first_input == "reference":
        _, U3 = ref.window(np.arange(3) * dt)
        u0 = _saturate(np.array(U3[0]), hold, limits, dt)
        return u0, _saturate(np.array(U3[1]), u0, limits, dt), None
    Xw, Uw = ref.window(np.arange(N + 2) * dt)
    core = _core()
    try:
        sol = core.optimize(vi, x0, Xw, Uw, Qm, Rm, tolerance=tolerance, max_iterations=max_iterations,
                            limits=limits)
        return np.array(sol.U[0]), np.array(sol.U[1]), None
    except core.ConvergenceError:
        pass
    u_hold = _saturate(hold, hold, limits, dt)
    try:
        sol = core.optimize(vi, x0, Xw, Uw, Qm, Rm, U_init=np.tile(u_hold, (N + 1, 1)),
                            tolerance=tolerance, max_iterations=max_iterations, limits=limits)
        return np.array(sol.U[0]), np.array(sol.U[1]), "setup_failed:optimized_from_hold"
    except core.ConvergenceError:
        return u_hold, u_hold.copy(), "setup_failed:hold"


def _first_input_name(first_input: object) -> str:
    if first_input not in ("solve", "reference"):
        raise ValueError(f"first_input must be 'solve' or 'reference', got {first_input!r}")
    return str(first_input)


def _int_at_least(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


def closed_loop_cost(
    X: FloatArray, U: FloatArray, X_ref: FloatArray, U_ref: FloatArray, Q: FloatArray, R: FloatArray
) -> tuple[float, float]:
    """``(J_norm, J_norm_alt)`` of a closed-loop run (MODEL_SPEC §7), ``Qf = Q``.

    ``X, X_ref (M+1, nx)``, ``U, U_ref (M, nu)``.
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


def mass_error(X: FloatArray, X_ref: FloatArray, system: Any) -> FloatArray:
    """``|q_d − q_d,ref|`` [m] per row: the distance of the mass from its reference.

    ``X, X_ref (K, nx)``; ``system`` gives the layout (:func:`craneopt.systems.layout`)."""
    lay = _layout(system)
    d = X[:, lay.dynamic] - X_ref[:, lay.dynamic]
    err = np.abs(d[:, 0])
    for j in range(1, lay.nd):  # hypot pairwise: the planar crane's value to the bit
        err = np.hypot(err, d[:, j])
    return err


def _layout(crane: Any) -> Layout:
    # a duck-typed crane (mass, gravity, damping, robot_height only) is the planar one
    return layout(crane, default=known_layout("PlanarCrane"))


def _mass_scale(system: Any) -> float:
    """The crane's mass [kg], or a frames system's total mass (1 if it has none): the scale
    of the momenta in the EKF's initial covariance."""
    if hasattr(system, "robot_height"):
        return crane_parameters(system)[0]
    m = getattr(system, "total_mass", None)
    if isinstance(m, (int, float)) and math.isfinite(m) and m > 0.0:
        return float(m)
    return 1.0


def _check_plant(plant: str, crane: Any, lay: Layout) -> None:
    """The continuous plant exists for the planar and the spatial crane and for frames
    systems (``ValueError`` naming any other system)."""
    if (plant == "continuous" and lay.system_name not in ("PlanarCrane", "SpatialCrane")
            and _frames_core(crane) is None):
        raise ValueError(
            f"plant='continuous' is implemented for PlanarCrane, SpatialCrane and frames "
            f"systems, not for {lay.system_name}; use plant='vi'"
        )


def _check_plant_crane(plant_crane: Any, crane: Any, lay: Layout) -> Any:
    """The plant's crane: ``crane`` when None, else one of the same system with valid
    parameters (mass, gravity, damping and robot_height may all differ from the model's;
    the plant's initial state is placed on its own string, ``_plant_start``)."""
    if plant_crane is None or plant_crane is crane:
        return crane
    if not lay.hangs_on_string:  # a frames system: any system of the same layout
        other = _layout(plant_crane)
        if (other.state_names, other.input_names) != (lay.state_names, lay.input_names):
            raise ValueError(
                f"plant_crane must have the model's layout {lay.describe()}, got "
                f"{other.describe()}"
            )
        return plant_crane
    try:
        crane_parameters(plant_crane)
    except (TypeError, ValueError) as e:
        raise type(e)(f"plant_crane: {e}") from None
    if _layout(plant_crane).system_name != lay.system_name:
        raise ValueError(
            f"plant_crane must be the same system as the crane ({lay.system_name}), got "
            f"{type(plant_crane).__name__}"
        )
    return plant_crane


def _plant_start(x0: FloatArray, lay: Layout, h_model: float, h_plant: float,
                 offset: FloatArray) -> FloatArray:
    """The plant's initial state for the model's ``x0 (nx,)``: its kinematic configurations
    are the model's plus ``offset (nu,)``; for a crane the mass hangs on the plant's string
    (robot at height ``h_plant``, length r + offset[-1]) in the direction the model's string
    has (from its robot at ``h_model``), at rest like ``x0``."""
    x = np.array(x0)
    x[lay.kinematic] += offset
    if lay.system_name in ("PlanarCrane", "SpatialCrane"):
        qk_m, qk_p = x0[lay.kinematic], x[lay.kinematic]
        if not qk_p[-1] > 0.0:
            raise ValueError(
                f"input_offset: the plant's initial string length r + input_offset[-1] = "
                f"{qk_p[-1]!r} must be > 0 (r = {qk_m[-1]!r})"
            )
        robot_m = np.append(qk_m[:-1], h_model)
        robot_p = np.append(qk_p[:-1], h_plant)
        x[lay.dynamic] = robot_p + (x0[lay.dynamic] - robot_m) * (qk_p[-1] / qk_m[-1])
    return x


def _plant_configuration(system: Any, q: FloatArray) -> FloatArray:
    """``q (nq,)`` of a frames system moved onto its constraints along the dynamic
    configurations (``ValueError`` naming ``input_offset`` if it cannot be)."""
    core = _frames_core(system)
    if core is None or core.nc == 0:
        return q
    try:
        q_on, residual = core.project_configuration(q)
    except _core().CraneoptError as e:
        raise ValueError(f"input_offset: the plant's start cannot meet its constraints: {e}") from e
    if not residual <= 1e-10:
        raise ValueError(f"input_offset: the plant's start cannot meet its constraints "
                         f"(residual {residual:.3g})")
    return np.asarray(q_on)


def _reference_rows(ref: Reference, lay: Layout, dt: float) -> FloatArray:
    """The reference's rows at 0, dt, 2 dt; ``ValueError`` if they do not fit the system."""
    Xr, Ur = ref.window(np.arange(3) * dt)
    if Xr.ndim != 2 or Xr.shape[1] != lay.nx or Ur.shape[1:] != (lay.nu,):
        raise ValueError(
            f"the reference and the system disagree: ref.window gives rows of {Xr.shape[1:]} "
            f"states and {Ur.shape[1:]} inputs, but {lay.describe()} has {lay.nx} states and "
            f"{lay.nu} inputs (e.g. Superellipse for PlanarCrane, Lissajous3D for SpatialCrane)"
        )
    return np.asarray(Xr)


def _core() -> Any:
    from . import _core as core

    return core


# ---------------------------------------------------------------------------- the loop


@dataclass
class ControllerLog:
    """The one engine of a control period, shared by :func:`run_closed_loop` and the
    interactive :class:`craneopt.interactive.StreamingLoop`: the reference window, the
    controller's answer and its record, one entry per period.

    ``solve_times_s`` (``Solution.solve_time_s``, NaN without a solution),
    ``controller_times_s`` (wall time of ``controller.step``), ``iterations`` (0 without a
    solution), ``directions`` (``len(Solution.history)``, −1 if unavailable), ``costs``,
    ``statuses`` (:func:`craneopt.systems.status_name`, ``"NONE"`` without a solution) and
    ``events`` (the controller's ``last_fallback``).
    """

    solve_times_s: list[float] = field(default_factory=list)
    controller_times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    directions: list[int] = field(default_factory=list)
    costs: list[float] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    events: list[str | None] = field(default_factory=list)

    def period(
        self,
        controller: Controller,
        ref: Reference,
        times: ArrayLike,
        x_est: FloatArray,
        u_now: FloatArray | None,
    ) -> FloatArray:
        """One period: ``controller.step(x_est, window(times), u_now)``; returns the next
        input ``(nu,)`` and records what the controller reported."""
        Xw, Uw = ref.window(times)
        t1 = time.perf_counter()
        u_next = np.asarray(controller.step(x_est, Xw, Uw, u_now), dtype=np.float64)
        self.controller_times_s.append(time.perf_counter() - t1)
        sol = getattr(controller, "last_solution", None)
        if sol is not None:
            self.solve_times_s.append(float(sol.solve_time_s))
            self.iterations.append(int(sol.iterations))
            hist = getattr(sol, "history", None)
            self.directions.append(-1 if hist is None else len(hist))
            self.costs.append(float(sol.cost))
            self.statuses.append(status_name(sol.status))
        else:
            self.solve_times_s.append(math.nan)
            self.iterations.append(0)
            self.directions.append(-1)
            self.costs.append(math.nan)
            self.statuses.append("NONE")
        self.events.append(getattr(controller, "last_fallback", None))
        return u_next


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
    budget_s: float | None = RHC_DEFAULTS.budget_s,
    tolerance: float = RHC_DEFAULTS.tolerance,
    warm_start: bool = RHC_DEFAULTS.warm_start,
    first_input: str = "solve",
    max_iterations: int = RHC_DEFAULTS.max_iterations,
    dropout_rate: float = 0.0,
    measurement_delay_steps: int = 0,
    plant_crane: Any = None,
    limits: Any = None,
    input_offset: ArrayLike | None = None,
) -> SimulationResult:
    """The closed loop of :func:`simulate_rhc` with a given ``vi`` and ``controller``.

    ``vi`` provides ``step(x, u)`` (and ``linearize`` for the EKF); with ``plant="vi"`` it is
    also the plant; its ``dt`` must be ``1/freq``. ``controller.step(x_est, X_ref_window,
    U_ref_window, u_now)`` returns the next input ``(nu,)``; if it has a ``last_solution``
    (a Solution) its time, iterations, cost and status are recorded, and its
    ``last_fallback`` (if any) in ``events``. ``first_input="solve"``
    optimizes the setup window with ``vi``, ``Q``, ``R``, ``tolerance`` and
    ``max_iterations``; ``budget_s`` and ``warm_start`` are only echoed in the result. Other
    arguments as in :func:`simulate_rhc`; ``limits`` (a :class:`craneopt.Limits` or None)
    applies to the first inputs (the controller is given its own); parts that disagree
    (``vi.dt`` and ``freq``, the controller's horizon, the reference's and the crane's ``robot_height``) raise
    ``ValueError``. ``plant_crane`` (default: ``crane``) is the simulated plant when it
    differs from the controller's model, ``input_offset`` the plant's actuator offsets (see
    :func:`simulate_rhc`).
    """
    freq_f, tf, L = _timing(freq, t_final)
    N = _int_at_least("horizon_steps", horizon_steps, 1)
    if plant not in ("vi", "continuous"):
        raise ValueError(f"plant must be 'vi' or 'continuous', got {plant!r}")
    first = _first_input_name(first_input)
    tol = _real("tolerance", tolerance)
    if tol <= 0.0:
        raise ValueError(f"tolerance must be > 0, got {tol!r}")
    max_it = _int_at_least("max_iterations", max_iterations, 1)
    ref = _check_reference(ref, crane)
    _check_parts(vi, controller, 1.0 / freq_f, N)
    sigma = float(noise_std)
    if not (math.isfinite(sigma) and sigma >= 0.0):
        raise ValueError(f"noise_std must be >= 0 and finite (m), got {noise_std!r}")
    if not (estimator is None or estimator == "ekf" or isinstance(estimator, ExtendedKalmanFilter)):
        raise ValueError(f"estimator must be None, 'ekf' or an ExtendedKalmanFilter, got {estimator!r}")
    lay = _layout(crane)
    _check_plant(plant, crane, lay)
    pcrane = _check_plant_crane(plant_crane, crane, lay)
    _check_limits(limits, lay)
    u_off = np.zeros(lay.nu) if input_offset is None else lay.vector(
        "input_offset", input_offset, "input")
    Qd, Rd = default_weights(lay)
    Qm = _weight("Q", Q, Qd, lay.nx)
    Rm = _weight("R", R, Rd, lay.nu)
    mass = _mass_scale(crane)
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
    t = np.arange(L + 1) * dt
    twin = np.arange(N + 1) * dt

    nq, cfg = lay.nq, lay.configurations
    X = np.empty((L + 1, lay.nx))
    U = np.empty((L, lay.nu))
    X_est = np.empty((L + 1, lay.nx))
    Z = np.empty((L + 1, nq))
    log = ControllerLog()
    over_t = np.full(L, np.nan)
    rng = np.random.default_rng(seed)
    # A stream of its own, so that dropouts leave the noise draws of a seed unchanged.
    dropped = np.random.default_rng([int(seed), 1]).random(L + 1) < p_drop
    dropped[0] = False
    # received[k]: the measurement taken at t_{k - delay} reaches the estimator at t_k.
    received = np.zeros(L + 1, dtype=np.bool_)
    received[0] = True
    received[delay + 1 :] = ~dropped[1 : L + 1 - delay] if delay < L else False

    # initial state: the reference configuration at t = 0, the mass at rest (p = v = 0)
    X[0] = 0.0
    X[0, cfg] = _reference_rows(ref, lay, dt)[0, cfg]
    # a mismatched plant (robot height, actuator offsets) starts on its own string; the
    # controller measures its kinematic configurations less the offsets
    q_off = np.zeros(nq)
    q_off[lay.kinematic] = u_off[lay.nf:]  # a force input's offset is a force bias
    offset = bool(np.any(u_off != 0.0))
    if lay.hangs_on_string:  # a built-in crane (a frames system has none)
        h_m, h_p = crane_parameters(crane)[3], crane_parameters(pcrane)[3]
        if offset or h_p != h_m:
            X[0] = _plant_start(X[0], lay, h_m, h_p, u_off)
    elif offset:
        # A frames system: its offset kinematic configurations, the dynamic ones moved onto
        # the plant's constraints (the plant's start is consistent, for both plants).
        X[0, cfg] += q_off
        X[0, cfg] = _plant_configuration(pcrane, X[0, cfg])
    x0_seen = np.array(X[0])
    x0_seen[cfg] -= q_off
    cplant: ContinuousCrane | ContinuousSpatialCrane | ContinuousFramesPlant | None = None
    if plant == "continuous":
        cplant = continuous_plant(pcrane, dt, X[0])
    # the VI plant of a mismatched crane is its own integrator; the controller keeps ``vi``
    pvi = vi if pcrane is crane else _core().MidpointVI(pcrane, dt=dt)

    ekf: ExtendedKalmanFilter | None = None
    if isinstance(estimator, ExtendedKalmanFilter):
        ekf = estimator
    elif estimator == "ekf":
        sig_m = max(sigma, 1e-6)
        P0 = np.empty(lay.nx)
        P0[cfg] = sig_m**2
        P0[lay.momenta] = (mass * sig_m / dt) ** 2
        P0[lay.velocities] = (sig_m / dt) ** 2
        ekf = ExtendedKalmanFilter(
            vi,
            process_noise(dt, sigma_position=1e-5, sigma_momentum=1e-4, sigma_robot=1e-5,
                          system=lay),
            sig_m**2 * np.eye(nq),
            x0_seen,
            np.diag(P0),
            max_delay_steps=delay,
        )

    def measure(k: int) -> None:
        Z[k] = X[k, cfg]
        if offset:
            Z[k] -= q_off
        if sigma > 0.0:
            Z[k] += sigma * rng.standard_normal(nq)

    # callback 0: u_0 is applied on [0, dt], u_1 is kept as the next input
    # A controller on an explicit integrator (integrator="rk4"/"euler") optimizes its setup
    # window on that model, from the model's state of X[0] (its kinematic entries sit at the
    # crane's indices).
    smodel = getattr(controller, "output_model", None)
    svi, sx0 = (vi, x0_seen) if smodel is None else (smodel, smodel.state_from_output(x0_seen))
    U[0], u_key, setup_event = _first_inputs(first, ref, svi, sx0, dt, N, Qm, Rm, tol, max_it, lay,
                                             limits)
    measure(0)
    if ekf is not None:
        X_est[0] = ekf.update(Z[0]) if sigma > 0.0 else ekf.x
    else:
        X_est[0] = x0_seen
        X_est[0, cfg] = Z[0]

    plant_errors: tuple[type[BaseException], ...] = (RuntimeError, _core().CraneoptError)
    error: str | None = None

    def advance(k: int) -> bool:
        """X[k+1] from U[k]; False (and ``error`` set) when the plant fails."""
        nonlocal error
        try:
            u_plant = U[k] + u_off if offset else U[k]
            if cplant is not None:
                X[k + 1] = cplant.advance(u_plant)
            else:
                X[k + 1] = pvi.step(X[k], u_plant)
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
            X_est[k, cfg] = Z[i]
        else:
            X_est[k] = X_est[k - 1]
        u_now = u_key
        if k < L:
            U[k] = u_now
        u_key = log.period(controller, ref, twin + (k + 1) * dt, X_est[k], u_now)
        j = k - 1
        over_t[j] = (time.perf_counter() - t0) - log.controller_times_s[-1]
        if k < L and not advance(k):
            done = k
            break
        if progress and (k % report_every == 0 or k == L):
            print(
                f"simulate_rhc: {k}/{L} t={k * dt:.2f}s solve={1e3 * log.solve_times_s[j]:.2f}ms "
                f"status={log.statuses[-1]}",
                file=sys.stderr,
            )

    if done < L:
        # the plant failed: keep the periods completed before it
        L = done
        t, X, U, X_est, Z, received = t[: L + 1], X[: L + 1], U[:L], X_est[: L + 1], Z[: L + 1], received[: L + 1]
        over_t = over_t[:L]
    events = log.events
    # the metrics' reference is taken at the end, so a stream filled during the run works
    if L > 0:
        X_ref, U_ref = ref.window(t)
    else:  # a window needs two points
        X_ref, U_ref = ref.window(np.arange(2) * dt)[0][:1], np.empty((0, lay.nu))
    J_norm, J_alt = closed_loop_cost(X, U, X_ref, U_ref, Qm, Rm)
    err = mass_error(X, X_ref, lay)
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
        solve_times_s=_frozen(np.array(log.solve_times_s, dtype=np.float64)),
        controller_times_s=_frozen(np.array(log.controller_times_s, dtype=np.float64)),
        overhead_s=_frozen(over_t),
        iterations=_frozen(log.iterations, np.int64),
        directions=_frozen(log.directions, np.int64),
        costs=_frozen(np.array(log.costs, dtype=np.float64)),
        statuses=log.statuses,
        freq=freq_f,
        dt=dt,
        horizon_steps=N,
        plant=plant,
        budget_s=budget_s,
        tolerance=tol,
        warm_start=bool(warm_start),
        noise_std=sigma,
        estimator=est_name,
        seed=int(seed),
        t_final=tf,
        Q=_frozen(Qm),
        R=_frozen(Rm),
        first_input=first,
        targets=getattr(ref, "targets", None),
        events=events,
        fallbacks=sum(e is not None for e in events) + (setup_event is not None),
        setup_event=setup_event,
        error=error,
        received=_frozen(received, np.bool_),
        dropout_rate=p_drop,
        measurement_delay_steps=delay,
        state_names=lay.state_names,
        input_names=lay.input_names,
        limits=limits,
    )


def simulate_rhc(
    crane: Any,
    ref: Reference,
    freq: float = 10.0,
    horizon_steps: int = 10,
    tolerance: float = RHC_DEFAULTS.tolerance,
    plant: str = "vi",
    budget_s: None | float | str = RHC_DEFAULTS.budget_s,
    t_final: float = 10.0,
    Q: ArrayLike | None = None,
    R: ArrayLike | None = None,
    warm_start: bool = RHC_DEFAULTS.warm_start,
    *,
    noise_std: float = 0.0,
    estimator: None | str | ExtendedKalmanFilter = None,
    seed: int = 0,
    max_iterations: int = RHC_DEFAULTS.max_iterations,
    progress: bool = False,
    first_input: str = "solve",
    dropout_rate: float = 0.0,
    measurement_delay_steps: int = 0,
    plant_crane: Any = None,
    limits: Any = None,
    integrator: str = "vi",
    substeps: int = 1,
    input_offset: ArrayLike | None = None,
    resolve_stages: bool = False,
) -> SimulationResult:
    """Simulate receding-horizon control of the crane along ``ref`` (MODEL_SPEC §7).

    The defaults are the best practice (consistent reference targets, a solved first
    period, converged warm-started solves: :data:`RHC_DEFAULTS`, shared with
    :class:`craneopt.RecedingHorizonController`). The paper's protocol, which reproduces
    the reference runs exactly, is one argument away::

        simulate_rhc(crane, Superellipse(targets="paper"), ..., warm_start=False,
                     first_input="reference")

    Parameters
    ----------
    crane
        A :class:`craneopt.PlanarCrane` or ``SpatialCrane`` (mass, gravity, damping,
        robot_height; the sizes come from it, :func:`craneopt.systems.layout`), or a
        :class:`craneopt.frames.System` (with ``plant="vi"``; a reference of its layout such
        as :class:`craneopt.frames.TrajectoryReference`).
    ref
        A reference with ``window(times)`` (:class:`Superellipse`, :class:`StreamingReference`);
        its ``robot_height`` must be the crane's (``ValueError`` otherwise).
    freq
        Control (and plant) frequency [Hz], dt = 1/freq, in [MIN_FREQ, MAX_FREQ] =
        [0.01, 1e5] Hz.
    horizon_steps
        N, the number of VI steps in the window (N+1 points, horizon N·dt).
    tolerance
        Optimizer stop on |DJ · direction| < tolerance (a real number > 0).
    plant
        ``"vi"``: the midpoint VI at dt (the reference's ideal plant); ``"continuous"``: the
        continuous system (:func:`craneopt.plant.continuous_plant`: the planar or the spatial
        crane, or a frames system's constrained Euler-Lagrange equations).
    budget_s
        None (no time limit: solve to ``tolerance`` or ``max_iterations``), ``"realtime"``
        (one control period, dt: Algorithm 2's exit rule) or a float [s] > 0.
    t_final
        The protocol's final time [s], in (0, MAX_T_FINAL = 3600]; L = len(arange(0,
        dt·(int(t_final/dt)+1), dt)) periods, at most MAX_PERIODS = 10⁶.
    Q, R
        Weights (nx, nx), (nu, nu) (diagonal vectors accepted); default
        :func:`craneopt.systems.default_weights` of the crane (MODEL_SPEC §4 for the planar
        crane); Qf = Q.
    warm_start
        False: the paper's initial iterate (rollout of the reference inputs); True: the
        controller's shifted previous solution.
    noise_std
        Std [m] of Gaussian noise on the ``nq`` measured configurations (0: ideal).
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
    first_input
        ``"solve"``: u_0 and u_1 (the inputs of the two periods before the controller's first
        answer) come from a setup window optimized from the initial state; ``"reference"``:
        the paper's code, ``u_0 = q_k,ref(dt)``, ``u_1 = q_k,ref(2 dt)``.
    dropout_rate
        Probability in [0, 1) that a measurement is lost (an unreliable link; seeded from
        ``seed``). Without an estimator the controller then reuses its last state estimate;
        the EKF predicts through the gap.
    measurement_delay_steps
        Periods a measurement takes to arrive: the estimator at ``t_k`` gets the one taken at
        ``t_{k−d}`` (none before ``t_d``). Without an estimator the controller uses that
        state as if current; the EKF updates its past estimate and predicts forward again.
    plant_crane
        The simulated plant's crane when it differs from the controller's model ``crane``
        (model mismatch; default: ``crane``): the same system, whose mass, gravity, damping
        and ``robot_height`` may differ (the reference and the controller use the model's).
        A plant robot at another height starts with the mass hanging on its own string, in
        the direction of the model's initial string. With ``plant="vi"`` the plant is a
        ``MidpointVI`` of ``plant_crane``.
    input_offset
        ``(nu,)`` [m] actuator calibration errors (default: none): the plant's kinematic
        configurations are the commanded inputs plus ``input_offset`` (for a crane the robot
        position and the string length, e.g. ``[0, 0.02]``: a string 2 cm longer than the
        controller believes), and the controller measures them less the offset (encoders);
        a force input's entry is a force bias [N]. The plant starts on its own constraints
        (a crane's mass on its string; a frames system's dynamic configurations moved onto
        its constraints).
        ``X`` and the metrics are the plant's; ``U`` the commanded inputs (inside
        ``limits``).
    limits
        A :class:`craneopt.Limits` (input sizes ``nu``, state sizes ``nx``) or None. Applied
        from the first period on: the controller's every input is inside the input limits,
        the setup window of ``first_input="solve"`` is optimized with them and the
        ``"reference"`` first inputs are saturated into them. With an explicit ``integrator``
        the state limits are on its state (6,).
    integrator
        The controller's model: ``"vi"`` (the midpoint VI), ``"rk4"`` (:class:`craneopt.RK4`)
        or ``"euler"`` (:class:`craneopt.ExplicitEuler`), the explicit ones for the
        :class:`craneopt.PlanarCrane` only. The plant, the estimator, ``Q``, ``R``, the
        reference rows and the metrics are the same for all; an explicit model's controller
        gets the crane state estimate mapped by ``state_from_output`` and optimizes the
        tracking cost on its output (and so does the setup window).
    substeps
        Scheme steps per period of an explicit ``integrator`` (an int >= 1; ignored for
        ``"vi"``).
    resolve_stages
        Re-solve every stage before linearizing it, as the reference implementation does
        (``RecedingHorizonController(resolve_stages=...)``): with the paper's protocol the
        stored reference runs are then reproduced to round-off. Default False (the results
        differ only within the integrator's Newton tolerance).

    The controller degrades instead of raising when a window cannot be solved (see
    ``SimulationResult.events``); a plant failure ends the run with the partial result and
    ``SimulationResult.error``.
    """
    freq_f, tf, _ = _timing(freq, t_final)
    if isinstance(budget_s, str):
        if budget_s != "realtime":
            raise ValueError(f"budget_s must be None, 'realtime' or a float > 0, got {budget_s!r}")
        budget: float | None = 1.0 / freq_f
    elif budget_s is None:
        budget = None
    else:
        budget = _real("budget_s", budget_s, " (s)")
        if budget <= 0.0:
            raise ValueError(f"budget_s must be None, 'realtime' or a float > 0, got {budget_s!r}")
    tol = _real("tolerance", tolerance)
    if tol <= 0.0:
        raise ValueError(f"tolerance must be > 0, got {tol!r}")
    _int_at_least("max_iterations", max_iterations, 1)
    _int_at_least("horizon_steps", horizon_steps, 1)
    if plant not in ("vi", "continuous"):
        raise ValueError(f"plant must be 'vi' or 'continuous', got {plant!r}")
    _first_input_name(first_input)
    if not isinstance(warm_start, (bool, np.bool_)):
        raise TypeError(f"warm_start must be a bool, got {type(warm_start).__name__}")
    _check_reference(ref, crane)
    lay = _layout(crane)
    _check_plant(plant, crane, lay)
    n_sub = _int_at_least("substeps", substeps, 1)
    core = _core()
    dt = 1.0 / freq_f
    model = controller_model(crane, integrator, dt, n_sub)
    _check_limits(limits, lay if integrator == "vi" else model)
    Qd, Rd = default_weights(lay)
    Qm = _weight("Q", Q, Qd, lay.nx)
    Rm = _weight("R", R, Rd, lay.nu)

    vi = core.MidpointVI(crane, dt=dt)
    ctrl: Any = core.RecedingHorizonController(
        model,
        Qm,
        Rm,
        horizon_steps=int(horizon_steps),
        budget_s=budget,
        tolerance=tol,
        max_iterations=int(max_iterations),
        warm_start=bool(warm_start),
        limits=limits,
        resolve_stages=bool(resolve_stages),
    )
    if integrator != "vi":
        ctrl = MinimalStateController(ctrl, model)
    return run_closed_loop(
        crane,
        ref,
        vi,
        ctrl,
        freq=freq_f,
        horizon_steps=int(horizon_steps),
        plant=plant,
        t_final=tf,
        Q=Qm,
        R=Rm,
        noise_std=noise_std,
        estimator=estimator,
        seed=seed,
        progress=progress,
        budget_s=budget,
        tolerance=tol,
        warm_start=bool(warm_start),
        first_input=first_input,
        max_iterations=int(max_iterations),
        dropout_rate=dropout_rate,
        measurement_delay_steps=measurement_delay_steps,
        plant_crane=plant_crane,
        limits=limits,
        input_offset=input_offset,
    )

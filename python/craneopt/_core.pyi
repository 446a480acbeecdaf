"""Type stubs of the compiled core ``craneopt._core`` (Rust, via pyo3).

Conventions: float64 arrays, C order. Sizes follow the system (``nx``, ``nu``,
``state_names``, ``input_names`` on the system and on its ``MidpointVI``): for
``PlanarCrane`` states ``x = [xm, ym, xr, r, pxm, pym, vxr, vr]`` (nx = 8) and inputs
``u = [xr, r]`` at the next step (nu = 2); for ``SpatialCrane``
``x = [xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]`` (nx = 12) and
``u = [xr, yr, r]`` (nu = 3); for a ``FramesSystem`` its own sizes and names (it runs in a
padded compiled size class whose padding never shows in an array). Trajectories are ``(N+1, nx)`` for states and ``(N, nu)``
for inputs. Units are SI.

Validation: array arguments must have a real dtype (float, int or unsigned int; lists are
read through numpy); bool, complex, object and string arrays and numpy masked arrays raise
``TypeError`` naming the argument, as do scalars of the wrong type (``bool`` is not a
number here). Sizes have documented upper bounds, checked before anything is allocated:
horizons (``optimize``, ``RecedingHorizonController``, ``tv_lqr``) at most 1_000_000
stages, other arrays (``rollout``) at most 10_000_000 rows; ``max_iterations`` at most
1_000_000 (10_000 Newton updates for ``MidpointVI``), ``armijo_max_steps`` at most 1000,
``budget_s`` (when not None) from 1e-9 s to 1e9 s. Beyond a bound: ``ValueError``; storage that cannot be
allocated: ``MemoryError``. A result that overflows float64 raises ``ConvergenceError``
(``LqrError`` from ``tv_lqr``/``dare``). An internal error (a bug) raises ``CraneoptError``,
never ``PanicException``. Ctrl-C during ``rollout``, ``tv_lqr``, ``dare``, ``optimize`` and
``RecedingHorizonController.step`` raises ``KeyboardInterrupt`` within about 0.1 s (calls
made from the main thread; single steps are short and are not polled).

Thread safety: every class except ``RecedingHorizonController`` is immutable and can be
shared between threads; compiled calls release the GIL. A controller serves one thread at
a time: a call while another thread's call on it runs raises ``RuntimeError`` naming it.
Every class pickles and copies (``copy.deepcopy``); a controller keeps its warm-start
state, so a restored controller's next step equals the original's bit for bit.
"""

from typing import Any, ClassVar, final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import Self

__version__: str

class CraneoptError(Exception): ...
class ConvergenceError(CraneoptError): ...
class LqrError(CraneoptError): ...

# _CraneSystem, _Integrator and _ExplicitIntegrator are stub-only private bases (the
# extension has no such classes): they state once the members their classes share.

class _CraneSystem:
    """The members of PlanarCrane and SpatialCrane."""

    def __new__(
        cls,
        mass: float = 0.1244,
        gravity: float = 9.81,
        damping: float = 0.05,
        robot_height: float = 1.0,
    ) -> Self: ...
    @property
    def mass(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def damping(self) -> float: ...
    @property
    def robot_height(self) -> float: ...
    nx: ClassVar[int]
    nu: ClassVar[int]
    nq: ClassVar[int]
    state_names: ClassVar[tuple[str, ...]]
    input_names: ClassVar[tuple[str, ...]]
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class PlanarCrane(_CraneSystem):
    """A point mass on a string of length r hung from a robot at (xr, robot_height)."""

@final
class SpatialCrane(_CraneSystem):
    """A point mass on a string of length r hung from a robot at (xr, yr, robot_height) (3-D)."""

@final
class FramesSystem:
    """A user-defined mechanical system: a tree of frames with masses, gravity, damping,
    distance constraints and force inputs (trep's conventions; built by
    ``craneopt.frames.System``). ``MidpointVI(system, dt)`` integrates it like a built-in
    system.

    ``spec`` (plain data; only ``configs`` and ``frames`` are required):
    ``configs`` ``[{"name": str, "kinematic": bool}]`` in creation order; ``frames``
    ``[{"name": str, "parent": int | None, "kind": "tx" | "ty" | "tz" | "rx" | "ry" | "rz",
    "value": int (configuration index) | float (fixed m or rad), "mass": float (kg),
    "inertia": [Ixx, Iyy, Izz] (kg m^2)}]``; ``gravity`` ``[gx, gy, gz]`` (m/s^2);
    ``damping`` one coefficient per configuration; ``distances`` ``[{"frame_a": int,
    "frame_b": int, "length": float (m) | int (kinematic configuration index)}]``;
    ``forces`` ``[{"config": int, "name": str}]``. A bad spec raises ``ValueError`` naming
    the key, frame or configuration (``TypeError`` if it is not a dict). Sizes and order
    are trep's: x = [q (nq), p (nd), v (nk)], u = [forces (nf), kinematic configurations
    at k+1 (nk)]. Immutable; pickles (by its spec) and copies."""

    def __new__(cls, spec: dict[str, Any]) -> FramesSystem: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __craneopt_system__(self) -> FramesSystem: ...
    def spec(self) -> dict[str, Any]: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def nq(self) -> int: ...
    @property
    def nd(self) -> int: ...
    @property
    def nk(self) -> int: ...
    @property
    def nc(self) -> int: ...
    @property
    def nf(self) -> int: ...
    @property
    def state_names(self) -> tuple[str, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    @property
    def config_names(self) -> tuple[str, ...]: ...
    @property
    def frame_names(self) -> tuple[str, ...]: ...
    @property
    def size_class(self) -> str: ...
    def frame_positions(self, q: ArrayLike) -> NDArray[np.float64]: ...
    def energy(self, q: ArrayLike, v: ArrayLike) -> float: ...
    def constraints(self, q: ArrayLike) -> NDArray[np.float64]: ...
    def continuous_accelerations(
        self, q: ArrayLike, v: ArrayLike, u_force: ArrayLike, alpha: float = 0.0
    ) -> NDArray[np.float64]: ...
    def velocity_jump(self, q: ArrayLike, v: ArrayLike, v_kinematic: ArrayLike) -> NDArray[np.float64]: ...
    def velocity_of_momentum(
        self, q: ArrayLike, p: ArrayLike, v_kinematic: ArrayLike
    ) -> NDArray[np.float64]: ...
    def momentum(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]: ...
    def project_configuration(self, q: ArrayLike, tol: float = 1e-12) -> tuple[NDArray[np.float64], float]: ...

@final
class StepInfo:
    """What one DEL Newton solve found."""

    @property
    def multipliers(self) -> NDArray[np.float64]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def residual(self) -> float: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @classmethod
    def _from_state(cls, state: tuple[list[float], int, float]) -> StepInfo: ...

class _Integrator:
    """The members of MidpointVI, RK4 and ExplicitEuler: a discrete system x' = f(x, u)."""

    @property
    def dt(self) -> float: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def nq(self) -> int: ...
    @property
    def state_names(self) -> tuple[str, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    def step(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]: ...
    def linearize(
        self, x: ArrayLike, u: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def second_order(
        self, x: ArrayLike, u: ArrayLike, z: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def rollout(self, x0: ArrayLike, U: ArrayLike) -> NDArray[np.float64]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class MidpointVI(_Integrator):
    """The midpoint variational integrator of a system as a discrete system x' = f(x, u).

    ``system``: a ``PlanarCrane``, a ``SpatialCrane``, a ``FramesSystem`` or any object
    whose ``__craneopt_system__()`` returns a ``FramesSystem`` (``craneopt.frames.System``);
    ``system`` returns the object passed. Immutable: safe to share between threads."""

    def __new__(
        cls,
        system: PlanarCrane | SpatialCrane | FramesSystem | Any,
        dt: float,
        tolerance: float = 1e-10,
        max_iterations: int = 50,
    ) -> MidpointVI: ...
    @property
    def system(self) -> PlanarCrane | SpatialCrane | FramesSystem | Any: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def max_iterations(self) -> int: ...
    def step_info(self, x: ArrayLike, u: ArrayLike) -> tuple[NDArray[np.float64], StepInfo]: ...
    def del_residual(
        self, x: ArrayLike, u: ArrayLike, q_next: ArrayLike, multipliers: ArrayLike
    ) -> NDArray[np.float64]: ...

class _ExplicitIntegrator(_Integrator):
    """The members of RK4 and ExplicitEuler (a crane in minimal coordinates)."""

    def __new__(
        cls, system: PlanarCrane | SpatialCrane, dt: float, substeps: int = 1
    ) -> Self: ...
    @property
    def system(self) -> PlanarCrane | SpatialCrane: ...
    @property
    def substeps(self) -> int: ...
    @property
    def ny(self) -> int: ...
    @property
    def nd(self) -> int: ...
    @property
    def configuration_indices(self) -> tuple[int, ...]: ...
    @property
    def output_names(self) -> tuple[str, ...]: ...
    def output(self, x: ArrayLike) -> NDArray[np.float64]: ...
    def output_jacobian(self, x: ArrayLike) -> NDArray[np.float64]: ...
    def state_from_output(self, y: ArrayLike) -> NDArray[np.float64]: ...

@final
class RK4(_ExplicitIntegrator):
    """The classical RK4 integrator of a crane in minimal coordinates: PlanarCrane
    x = [theta, omega, xr, r, vxr, vr] (nx = 6), SpatialCrane
    x = [a, b, wa, wb, xr, yr, r, vxr, vyr, vr] (nx = 10); its cost is on output(x) (ny,),
    the MidpointVI's state layout. Immutable: safe to share between threads."""

@final
class ExplicitEuler(_ExplicitIntegrator):
    """The forward Euler integrator of a crane in minimal coordinates (as RK4).
    Immutable: safe to share between threads."""

def tv_lqr(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, Qf: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (N, nx, nx), B (N, nx, nu), Q, Qf (nx, nx), R (nu, nu) -> K (N, nu, nx),
    P (N+1, nx, nx); any 1 <= nx <= 30, 1 <= nu <= 8."""

def dare(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    tolerance: float = 1e-12,
    max_iterations: int = 100000,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (nx, nx), B (nx, nu), Q (nx, nx), R (nu, nu) -> K (nu, nx), P (nx, nx); any
    1 <= nx <= 30, 1 <= nu <= 8."""

@final
class Status:
    """How an optimization ended. Every status comes with a dynamically feasible trajectory."""

    CONVERGED: ClassVar[Status]
    MAX_ITERATIONS: ClassVar[Status]
    TIME_LIMIT: ClassVar[Status]
    LINE_SEARCH_FAILED: ClassVar[Status]
    @property
    def name(self) -> str: ...
    def __int__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class IterationRecord:
    """One descent-direction computation of an optimization."""

    @property
    def cost(self) -> float: ...
    @property
    def dcost(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def requested_method(self) -> str: ...
    @property
    def armijo_exponent(self) -> int | None: ...
    @property
    def cost_after(self) -> float: ...
    @property
    def trials(self) -> int: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @classmethod
    def _from_state(cls, state: tuple[Any, ...]) -> IterationRecord: ...

@final
class Solution:
    """An optimization result: a feasible trajectory, its gains, status and history."""

    @property
    def X(self) -> NDArray[np.float64]: ...
    @property
    def U(self) -> NDArray[np.float64]: ...
    @property
    def K(self) -> NDArray[np.float64]: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def has_gains(self) -> bool: ...
    @property
    def cost(self) -> float: ...
    @property
    def initial_cost(self) -> float: ...
    @property
    def dcost(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def solve_time_s(self) -> float: ...
    @property
    def status(self) -> Status: ...
    @property
    def history(self) -> list[IterationRecord]: ...
    @property
    def max_violation(self) -> float: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @classmethod
    def _from_state(cls, state: tuple[Any, ...], max_violation: float = 0.0) -> Solution: ...

@final
class Limits:
    """Box limits on inputs (nu,) and states (nx,) and a rate limit (nu,) on kinematic
    inputs; None or +-inf entries are unbounded. Immutable; pickles and copies."""

    def __new__(
        cls,
        u_lower: ArrayLike | None = None,
        u_upper: ArrayLike | None = None,
        rate_max: ArrayLike | None = None,
        x_lower: ArrayLike | None = None,
        x_upper: ArrayLike | None = None,
    ) -> Limits: ...
    @property
    def u_lower(self) -> NDArray[np.float64] | None: ...
    @property
    def u_upper(self) -> NDArray[np.float64] | None: ...
    @property
    def rate_max(self) -> NDArray[np.float64] | None: ...
    @property
    def x_lower(self) -> NDArray[np.float64] | None: ...
    @property
    def x_upper(self) -> NDArray[np.float64] | None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

def optimize(
    vi: MidpointVI | RK4 | ExplicitEuler,
    x0: ArrayLike,
    X_ref: ArrayLike,
    U_ref: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    Qf: ArrayLike | None = None,
    U_init: ArrayLike | None = None,
    budget_s: float | None = None,
    max_iterations: int = 50,
    tolerance: float = 1e-06,
    methods: tuple[str, str] = ("steepest", "newton"),
    projection_Q: ArrayLike | None = None,
    projection_R: ArrayLike | None = None,
    armijo_alpha: float = 1e-05,
    armijo_beta: float = 0.7,
    armijo_max_steps: int = 30,
    limits: Limits | None = None,
    threads: int = 1,
    resolve_stages: bool = False,
) -> Solution: ...

@final
class RecedingHorizonController:
    """The receding-horizon controller of the paper's Algorithm 1.

    Serves one thread at a time: a call while another thread's call on it runs raises
    RuntimeError. Pickles and copies with its warm-start state."""

    def __new__(
        cls,
        vi: MidpointVI | RK4 | ExplicitEuler,
        Q: ArrayLike,
        R: ArrayLike,
        horizon_steps: int = 10,
        budget_s: float | None = None,
        tolerance: float = 1e-06,
        max_iterations: int = 100,
        warm_start: bool = True,
        *,
        Qf: ArrayLike | None = None,
        methods: tuple[str, str] = ("steepest", "newton"),
        projection_Q: ArrayLike | None = None,
        projection_R: ArrayLike | None = None,
        armijo_alpha: float = 1e-05,
        armijo_beta: float = 0.7,
        armijo_max_steps: int = 30,
        limits: Limits | None = None,
        threads: int = 1,
        resolve_stages: bool = False,
    ) -> RecedingHorizonController: ...
    def step(
        self,
        x_est: ArrayLike,
        X_ref_window: ArrayLike,
        U_ref_window: ArrayLike,
        u_now: ArrayLike | None = None,
    ) -> NDArray[np.float64]: ...
    @property
    def last_solution(self) -> Solution | None: ...
    @property
    def limits(self) -> Limits | None: ...
    @property
    def last_fallback(self) -> str | None: ...
    @property
    def predicted_state(self) -> NDArray[np.float64]: ...
    @property
    def last_start_was_cold(self) -> bool: ...
    @property
    def threads(self) -> int: ...
    @property
    def resolve_stages(self) -> bool: ...
    @property
    def horizon_steps(self) -> int: ...
    @property
    def budget_s(self) -> float | None: ...
    @budget_s.setter
    def budget_s(self, budget_s: float | None) -> None: ...
    def reset(self) -> None: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @classmethod
    def _from_state(cls, state: dict[str, Any]) -> RecedingHorizonController: ...

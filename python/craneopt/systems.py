"""What the Python layer knows about a system: its state layout, read from the system itself.

Every system object (``PlanarCrane``, ``SpatialCrane``, a :class:`craneopt.frames.System`)
reports ``nx``, ``nu``, ``nq``, ``state_names`` and ``input_names`` (and ``nf``, the number
of force inputs, if it has any). The discrete state is ``x = [q, p, v]``: the ``nq``
configurations ``q = [q_d, q_k]`` (``nd`` dynamic ones first, then the ``nk`` kinematic
ones, which the inputs set), the ``nd`` momenta of the dynamic configurations and the ``nk``
kinematic velocities; the input is ``u = [f (nf force inputs), q_k at the next step (nk)]``
(``nu = nf + nk``, ``nq = nd + nk``, ``nx = 2 nq``; the cranes have ``nf = 0``). For the
cranes the dynamic configurations are the mass position, the last of them vertical
(gravity acts along it), and the kinematic ones are the robot's position and the string
length.

:func:`layout` turns a system (or an integrator, a :class:`Layout`) into those index ranges,
so that no other module needs a system's sizes. :func:`default_weights` is the one rule for
the default cost weights, :func:`status_name` the one mapping of solver statuses to names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Layout",
    "layout",
    "known_layout",
    "run_layout",
    "default_weights",
    "status_name",
    "crane_configuration",
    "MASS_POSITION_WEIGHT",
    "KINEMATIC_CONFIGURATION_WEIGHT",
    "MOMENTUM_WEIGHT",
    "KINEMATIC_VELOCITY_WEIGHT",
    "INPUT_WEIGHT",
]

FloatArray = NDArray[np.float64]

# The default weights (:func:`default_weights`), per part of the state: the seed's
# Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1), R = diag(0.1, 0.1) for the planar crane.
#: Default weight on each mass position coordinate [1/m²].
MASS_POSITION_WEIGHT = 20.0
#: Default weight on each kinematic configuration (robot position, string length) [1/m²].
KINEMATIC_CONFIGURATION_WEIGHT = 0.1
#: Default weight on each discrete momentum of the mass [1/(kg·m/s)²].
MOMENTUM_WEIGHT = 0.1
#: Default weight on each kinematic velocity [1/(m/s)²].
KINEMATIC_VELOCITY_WEIGHT = 1.0
#: Default weight on each input (the kinematic configuration at the next step) [1/m²].
INPUT_WEIGHT = 0.1

# The built-in systems' names, for when no system object is at hand (the planar defaults,
# a run without names); a test checks them against the compiled classes.
_KNOWN_NAMES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "PlanarCrane": (("xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"), ("xr", "r")),
    "SpatialCrane": (
        ("xm", "ym", "zm", "xr", "yr", "r", "pxm", "pym", "pzm", "vxr", "vyr", "vr"),
        ("xr", "yr", "r"),
    ),
}


@dataclass(frozen=True)
class Layout:
    """The state layout of a system: sizes, names and the index ranges of each part.

    ``order="qpv"`` (a :class:`craneopt.MidpointVI`): ``x = [q_d (nd), q_k (nk), p (nd),
    v (nk)]``; ``order="minimal"`` (the explicit integrators :class:`craneopt.RK4`,
    :class:`craneopt.ExplicitEuler`, in minimal coordinates): ``x = [q_d (nd), w (nd),
    q_k (nk), v (nk)]`` with the rates ``w`` of the dynamic coordinates (the string angles)
    in the place of the momenta. In both ``nq = nd + nk``, ``nx = 2 nq``; the input
    ``u = [f (nf), q_k (nk)]`` holds the ``n_forces`` force inputs (over a step), then the
    kinematic configuration at the end of the step (``nu = nf + nk``; the cranes: nf = 0).
    The measured part of the state is its configurations, :attr:`measured`.

    ``hangs_on_string``: the system is a crane, a mass on a string from its robot (so a
    plant with other parameters starts on its own string); default: whether
    ``system_name`` is a built-in crane.
    """

    system_name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    n_forces: int = 0
    order: str = "qpv"
    hangs_on_string: bool | None = None

    def __post_init__(self) -> None:
        if self.order not in ("qpv", "minimal"):
            raise ValueError(f"order must be 'qpv' or 'minimal', got {self.order!r}")
        if self.hangs_on_string is None:
            object.__setattr__(self, "hangs_on_string", self.system_name in _KNOWN_NAMES)
        nx, nu, nf = len(self.state_names), len(self.input_names), self.n_forces
        if nx == 0 or nx % 2 or not 0 < nu or not 0 <= nf <= nu or not nu - nf < nx // 2:
            raise ValueError(
                f"{self.system_name}: a state [q, p, v] with nq = nx/2 > nk = nu - nf >= 0, "
                f"nu > 0 is needed, got state_names {self.state_names}, input_names "
                f"{self.input_names} and n_forces {nf}"
            )

    @property
    def nx(self) -> int:
        """State size."""
        return len(self.state_names)

    @property
    def nu(self) -> int:
        """Input size (``nf + nk``; the number of kinematic configurations for a crane)."""
        return len(self.input_names)

    @property
    def nf(self) -> int:
        """Number of force inputs (the leading inputs; 0 for the cranes)."""
        return self.n_forces

    @property
    def nk(self) -> int:
        """Number of kinematic configurations (= kinematic velocities, = kinematic inputs)."""
        return self.nu - self.n_forces

    @property
    def nq(self) -> int:
        """Number of configurations (the measured part of the state)."""
        return self.nx // 2

    @property
    def nd(self) -> int:
        """Number of dynamic configurations (the mass position for a crane)."""
        return self.nq - self.nk

    @property
    def dynamic(self) -> slice:
        """The dynamic configurations ``q_d`` (the mass position)."""
        return slice(0, self.nd)

    @property
    def kinematic(self) -> slice:
        """The kinematic configurations ``q_k`` (what the inputs set)."""
        if self.order == "minimal":
            return slice(2 * self.nd, 2 * self.nd + self.nk)
        return slice(self.nd, self.nq)

    @property
    def force_inputs(self) -> slice:
        """The force inputs within ``u`` (empty for the cranes)."""
        return slice(0, self.n_forces)

    @property
    def kinematic_inputs(self) -> slice:
        """The kinematic inputs within ``u`` (the next kinematic configuration)."""
        return slice(self.n_forces, self.nu)

    def hold_input(self, x: ArrayLike) -> FloatArray:
        """The input ``(nu,)`` that holds still from state ``x``: zero forces, the kinematic
        configurations of ``x``."""
        u = np.zeros(self.nu)
        u[self.kinematic_inputs] = np.asarray(x, dtype=np.float64)[self.kinematic]
        return u

    @property
    def configurations(self) -> slice:
        """All configurations ``q`` (contiguous in the ``"qpv"`` order only; ``TypeError``
        for a minimal-coordinate state, whose configurations are :attr:`measured`)."""
        if self.order == "minimal":
            raise TypeError(
                f"{self.describe()}: the configurations of a minimal-coordinate state are "
                f"not contiguous, use Layout.measured {self.measured}"
            )
        return slice(0, self.nq)

    @property
    def measured(self) -> tuple[int, ...]:
        """The indices of the configurations ``[q_d, q_k]`` in the state: what a
        measurement sees (``H = I[measured]``)."""
        idx = list(range(self.nd)) + list(range(self.nx)[self.kinematic])
        return tuple(idx)

    @property
    def momenta(self) -> slice:
        """The momenta ``p`` of the dynamic configurations (in minimal coordinates their
        rates ``w``)."""
        if self.order == "minimal":
            return slice(self.nd, 2 * self.nd)
        return slice(self.nq, self.nq + self.nd)

    @property
    def velocities(self) -> slice:
        """The kinematic velocities ``v``."""
        if self.order == "minimal":
            return slice(2 * self.nd + self.nk, self.nx)
        return slice(self.nq + self.nd, self.nx)

    @property
    def vertical(self) -> int:
        """Index (within ``q_d`` and ``p``) of the vertical dynamic coordinate, the last one."""
        return self.nd - 1

    def describe(self) -> str:
        """``"SpatialCrane (state [xm, ..., vr], input [xr, yr, r])"``, for error messages."""
        return (
            f"{self.system_name} (state [{', '.join(self.state_names)}], "
            f"input [{', '.join(self.input_names)}])"
        )

    def vector(self, name: str, value: ArrayLike, part: str = "state") -> FloatArray:
        """``value`` as a finite float vector of the size of ``part`` (``"state"``, ``"input"``
        or ``"configuration"``); ``ValueError`` naming ``name`` and the system otherwise."""
        n = {"state": self.nx, "input": self.nu, "configuration": self.nq}[part]
        a = np.asarray(value, dtype=np.float64)
        if a.shape != (n,):
            raise ValueError(
                f"{name} must be a {part} vector of shape ({n},) for {self.describe()}, "
                f"got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a

    def rows(self, name: str, value: ArrayLike, part: str = "state") -> FloatArray:
        """``value`` as ``(K, n)`` rows of ``part`` (see :meth:`vector`)."""
        n = {"state": self.nx, "input": self.nu, "configuration": self.nq}[part]
        a = np.asarray(value, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != n:
            raise ValueError(
                f"{name} must have shape (K, {n}) ({part} rows) for {self.describe()}, "
                f"got shape {a.shape}"
            )
        return a


def layout(obj: Any, default: Layout | None = None) -> Layout:
    """The :class:`Layout` of a system, of an integrator or a Layout.

    A :class:`craneopt.MidpointVI` has its system's layout; an explicit integrator
    (:class:`craneopt.RK4`, :class:`craneopt.ExplicitEuler`: it reports
    ``configuration_indices``) the layout of its own minimal-coordinate state
    (``order="minimal"``, ``nx`` 6 planar, 10 spatial).

    An object that reports no names and is no built-in system (a duck-typed stand-in) gets
    ``default``; ``TypeError`` if there is none.

    The names come from the object's ``state_names`` and ``input_names``; sizes it reports
    (``nx``, ``nu``, ``nq``) must agree with them.
    """
    if isinstance(obj, Layout):
        return obj
    if hasattr(obj, "configuration_indices") and hasattr(obj, "system"):
        return _minimal_layout(obj)
    system = obj
    for attr in ("system", "crane"):  # an integrator (or a stand-in for one) holds its system
        if hasattr(system, attr):
            system = getattr(system, attr)
            break
    if isinstance(system, Layout):
        return system
    name = type(system).__name__
    states = getattr(system, "state_names", None)
    inputs = getattr(system, "input_names", None)
    if states is None or inputs is None:
        if name not in _KNOWN_NAMES:
            if default is not None:
                return default
            raise TypeError(
                f"a system must report state_names and input_names (a craneopt system such "
                f"as PlanarCrane or SpatialCrane), got {name}"
            )
        states, inputs = _KNOWN_NAMES[name]
    nf = getattr(system, "nf", 0)
    nf = int(nf) if isinstance(nf, (int, np.integer)) and not isinstance(nf, bool) else 0
    lay = Layout(name, tuple(str(s) for s in states), tuple(str(s) for s in inputs), nf)
    for attr in ("nx", "nu", "nq"):
        n = getattr(system, attr, None)
        if isinstance(n, (int, np.integer)) and int(n) != getattr(lay, attr):
            raise ValueError(f"{name}: {attr} = {n} disagrees with its names ({lay.describe()})")
    return lay


def _minimal_layout(model: Any) -> Layout:
    """The layout of an explicit integrator's own state (minimal coordinates): its names,
    checked against its ``configuration_indices``."""
    name = type(model.system).__name__
    states = tuple(str(s) for s in model.state_names)
    inputs = tuple(str(s) for s in model.input_names)
    lay = Layout(name, states, inputs, 0, order="minimal", hangs_on_string=True)
    got = tuple(int(i) for i in model.configuration_indices)
    if got != lay.measured or int(model.nx) != lay.nx or int(model.nq) != lay.nq:
        raise ValueError(
            f"{type(model).__name__}: configuration_indices {got} (nx = {model.nx}, "
            f"nq = {model.nq}) disagree with a minimal-coordinate state {lay.describe()}"
        )
    return lay


def run_layout(run: Any) -> Layout:
    """The layout of a run's states (a :class:`craneopt.SimulationResult` or anything with
    ``X``, optionally ``U``, ``state_names`` and ``input_names``): its names if it has them,
    else the built-in system with that many states (and inputs)."""
    get = run.get if isinstance(run, dict) else lambda k, d=None: getattr(run, k, d)
    states, inputs = get("state_names"), get("input_names")
    if states and inputs:
        states, inputs = tuple(states), tuple(inputs)
        nf = get("n_forces")
        if not isinstance(nf, (int, np.integer)):
            # the force inputs lead and are no configuration (craneopt.frames checks that)
            configs = set(states[: len(states) // 2])
            nf = next((i for i, n in enumerate(inputs) if n in configs), len(inputs))
        return Layout("run", states, inputs, int(nf))
    X = np.asarray(get("X"))
    U = get("U")
    nu = None if U is None or np.ndim(U) != 2 else np.shape(U)[1]
    for name, (sn, un) in _KNOWN_NAMES.items():
        if X.ndim == 2 and X.shape[1] == len(sn) and nu in (None, len(un)):
            return Layout(name, sn, un)
    raise ValueError(
        f"cannot tell the system of a run with states of shape {X.shape} (give the run "
        f"state_names and input_names, or use a built-in system: {sorted(_KNOWN_NAMES)})"
    )


def known_layout(system_name: str) -> Layout:
    """The layout of a built-in system by class name (``"PlanarCrane"``, ``"SpatialCrane"``),
    without building one."""
    if system_name not in _KNOWN_NAMES:
        raise ValueError(f"unknown system {system_name!r}, expected one of {sorted(_KNOWN_NAMES)}")
    return Layout(system_name, *_KNOWN_NAMES[system_name])


def default_weights(system: Any) -> tuple[FloatArray, FloatArray]:
    """The default cost weights ``(Q (nx, nx), R (nu, nu))`` of a system, diagonal.

    One rule for every system: :data:`MASS_POSITION_WEIGHT` (20) on the dynamic
    configurations, :data:`KINEMATIC_CONFIGURATION_WEIGHT` (0.1) on the kinematic ones,
    :data:`MOMENTUM_WEIGHT` (0.1) on the momenta, :data:`KINEMATIC_VELOCITY_WEIGHT` (1) on
    the kinematic velocities and :data:`INPUT_WEIGHT` (0.1) on the inputs. For the planar
    crane this is the seed's ``Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1)``,
    ``R = diag(0.1, 0.1)`` (MODEL_SPEC §4).
    """
    lay = layout(system)
    q = np.empty(lay.nx)
    q[lay.dynamic] = MASS_POSITION_WEIGHT
    q[lay.kinematic] = KINEMATIC_CONFIGURATION_WEIGHT
    q[lay.momenta] = MOMENTUM_WEIGHT
    q[lay.velocities] = KINEMATIC_VELOCITY_WEIGHT
    return np.diag(q), np.diag(np.full(lay.nu, INPUT_WEIGHT))


def crane_configuration(mass_positions: ArrayLike, robot_height: float) -> FloatArray:
    """Configurations of a crane at rest under mass positions: the robot above the mass.

    ``mass_positions (K, nd)`` [m] (the last coordinate vertical) -> ``q (K, 2 nd)`` =
    ``[mass position, robot's horizontal position (= the mass's), r = robot_height − vertical]``
    (the inverse kinematics of a hanging string, for the planar and the spatial crane).
    """
    m = np.asarray(mass_positions, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] < 1:
        raise ValueError(f"mass_positions must have shape (K, nd), got shape {m.shape}")
    nd = m.shape[1]
    q = np.empty((m.shape[0], 2 * nd))
    q[:, :nd] = m
    q[:, nd : 2 * nd - 1] = m[:, : nd - 1]
    np.subtract(robot_height, m[:, nd - 1], out=q[:, 2 * nd - 1])
    return q


def status_name(status: Any) -> str:
    """The name of a solver status (``Status.CONVERGED`` -> ``"CONVERGED"``)."""
    name = getattr(status, "name", None)
    if isinstance(name, str):
        return name
    return str(status).rsplit(".", 1)[-1]

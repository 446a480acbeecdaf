"""User-defined mechanical systems in the frame syntax of trep.

A system is a tree of coordinate frames. Each frame is placed relative to its parent (the
world frame for the top level) by one transformation along or about one of the *parent's*
axes: a translation ``tx``, ``ty``, ``tz`` or a rotation ``rx``, ``ry``, ``rz``. The
transformation is either fixed (a number: an offset [m] or an angle [rad]) or set by a
configuration variable (a string: its name). A frame may carry a point mass at its origin
(``mass=m`` [kg]) or a rigid body (``mass=[m, Ixx, Iyy, Izz]``, the principal moments of
inertia [kg·m²] about the frame's own axes). A trep model ports by changing its import::

    from craneopt import frames as tf

    s = tf.System()
    s.import_frames([
        tf.tx("xm", name="x-mass"), [
            tf.ty("ym", name="y-mass", mass=0.1244)],
        tf.ty(1.0, name="robot_plane"), [
            tf.tx("xr", name="x-robot", kinematic=True)]])
    tf.Gravity(s, (0, -9.81, 0))
    tf.Damping(s, 0.05)
    tf.Distance(s, "y-mass", "x-robot", "r")
    vi = craneopt.MidpointVI(s, dt=0.1)

Components: :class:`Gravity` (V = −Σ m g·p), :class:`Damping` (F_i = −c_i q̇_i on the
dynamic configurations), :class:`ConfigForce` (a force input u on one dynamic
configuration, F = u), :class:`Distance` (``|p_1 − p_2| = d``, d fixed or a kinematic
configuration, in trep's squared form ``h = |p_1 − p_2|² − d²``). ``trep.potentials``,
``trep.forces`` and ``trep.constraints`` are mirrored by :data:`potentials`,
:data:`forces` and :data:`constraints`.

Order (trep's): configurations dynamic first, then kinematic, each in creation order
(:attr:`System.configs`). The discrete state of the midpoint VI is
``x = [q (nq), p (nd, the momenta of the dynamic configurations), v (nk, the kinematic
velocities)]`` and the input ``u = [the force inputs (ConfigForce creation order), the
kinematic configurations at the next step]``; ``nx = nq + nd + nk``, ``nu = nf + nk``.
State names are the configuration names, then ``p_<name>`` for each dynamic and
``v_<name>`` for each kinematic configuration; input names the force input names, then the
kinematic configuration names.

The module needs only numpy. A :class:`System` is plain Python until it is used: the
compiled system (``craneopt._core.FramesSystem``) is built by
:meth:`System.__craneopt_system__` from :meth:`System.spec`, on first use and again after
any change; ``MidpointVI``, ``optimize``, the controller and the simulation layer accept
the :class:`System` itself.
"""

from __future__ import annotations

import types
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import real as _real

__all__ = [
    "TRANSFORMS",
    "WORLD",
    "FramesError",
    "FrameDef",
    "Frame",
    "Config",
    "System",
    "TrajectoryReference",
    "Gravity",
    "Damping",
    "ConfigForce",
    "Distance",
    "tx",
    "ty",
    "tz",
    "rx",
    "ry",
    "rz",
    "potentials",
    "forces",
    "constraints",
]

FloatArray = NDArray[np.float64]

#: The frame transformations, in the order of the compiled core's ``kind`` codes: translation
#: along, then rotation about, the parent's x, y and z axes.
TRANSFORMS: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")

#: The transformation (and the name) of ``System.world_frame``, the fixed root of the tree.
WORLD = "World"


class FramesError(ValueError, KeyError):
    """An invalid or unknown frame, configuration or input (a ``ValueError``; also a
    ``KeyError``, which trep raises for an unknown name)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


# --------------------------------------------------------------------------- checks


def _nonnegative(name: str, value: object) -> float:
    v = _real(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {v!r}")
    return v


def _label(name: str, value: object) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__} {value!r}")
    if not value.strip():
        raise ValueError(f"{name} must be a non-empty name, got {value!r}")
    return value


def _mass(name: str, mass: object) -> tuple[float, float, float, float]:
    """``(m, Ixx, Iyy, Izz)`` from a scalar or a sequence of 4 numbers, all finite, >= 0."""
    if isinstance(mass, (list, tuple, np.ndarray)):
        vals = list(np.asarray(mass, dtype=object).ravel()) if isinstance(mass, np.ndarray) else list(mass)
        if len(vals) != 4:
            raise ValueError(
                f"{name} must be a number or [m, Ixx, Iyy, Izz] (4 numbers), got {len(vals)} "
                f"values {mass!r}"
            )
        m, ixx, iyy, izz = (_nonnegative(f"{name}[{i}]", v) for i, v in enumerate(vals))
        return m, ixx, iyy, izz
    return _nonnegative(name, mass), 0.0, 0.0, 0.0


# --------------------------------------------------------------------------- definitions


class FrameDef:
    """A frame definition, made by :func:`tx` ... :func:`rz` and consumed by
    :meth:`System.import_frames` (which creates the :class:`Frame`).

    ``kind`` one of :data:`TRANSFORMS`; ``param`` a configuration name (str) or a fixed
    value (float: [m] for a translation, [rad] for a rotation); ``name`` the frame's name or
    None; ``kinematic`` whether a new configuration is kinematic; ``mass`` ``(m, Ixx, Iyy,
    Izz)`` [kg], [kg·m²].
    """

    __slots__ = ("kind", "param", "name", "kinematic", "mass")

    def __init__(
        self,
        kind: str,
        param: str | float,
        name: str | None = None,
        kinematic: bool = False,
        mass: float | Sequence[float] = 0.0,
    ) -> None:
        if kind not in TRANSFORMS:
            raise ValueError(f"kind must be one of {TRANSFORMS}, got {kind!r}")
        if isinstance(param, str):
            _label(f"{kind}: param (a configuration name)", param)
            value: str | float = param
        else:
            value = _real(f"{kind}: param (a configuration name or a fixed value)", param)
        if name is not None:
            _label(f"{kind}: name", name)
        if not isinstance(kinematic, (bool, np.bool_)):
            raise TypeError(f"{kind}: kinematic must be a bool, got {type(kinematic).__name__}")
        if kinematic and not isinstance(value, str):
            raise ValueError(
                f"{kind}({param!r}, name={name!r}): kinematic=True needs a configuration name, "
                f"not the fixed value {param!r}"
            )
        self.kind: str = kind
        self.param: str | float = value
        self.name: str | None = name
        self.kinematic: bool = bool(kinematic)
        self.mass: tuple[float, float, float, float] = _mass(f"{kind}: mass", mass)

    def __repr__(self) -> str:
        extra = "" if self.name is None else f", name={self.name!r}"
        if self.kinematic:
            extra += ", kinematic=True"
        m = self.mass
        if any(m):
            extra += f", mass={m[0]!r}" if not any(m[1:]) else f", mass={list(m)!r}"
        return f"{self.kind}({self.param!r}{extra})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FrameDef):
            return NotImplemented
        return all(getattr(self, k) == getattr(other, k) for k in self.__slots__)

    __hash__ = None  # type: ignore[assignment]

    def __getstate__(self) -> tuple[Any, ...]:
        return tuple(getattr(self, k) for k in self.__slots__)

    def __setstate__(self, state: tuple[Any, ...]) -> None:
        for k, v in zip(self.__slots__, state):
            setattr(self, k, v)


def tx(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A translation along the parent's x axis by ``param``: a configuration name, or a
    fixed offset [m]. ``mass``: [kg] or ``[m, Ixx, Iyy, Izz]``; see :class:`FrameDef`."""
    return FrameDef("tx", param, name, kinematic, mass)


def ty(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A translation along the parent's y axis (see :func:`tx`)."""
    return FrameDef("ty", param, name, kinematic, mass)


def tz(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A translation along the parent's z axis (see :func:`tx`)."""
    return FrameDef("tz", param, name, kinematic, mass)


def rx(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A rotation about the parent's x axis by ``param``: a configuration name, or a fixed
    angle [rad] (right-handed). ``mass`` as for :func:`tx`."""
    return FrameDef("rx", param, name, kinematic, mass)


def ry(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A rotation about the parent's y axis (see :func:`rx`)."""
    return FrameDef("ry", param, name, kinematic, mass)


def rz(param: str | float, name: str | None = None, kinematic: bool = False,
       mass: float | Sequence[float] = 0.0) -> FrameDef:
    """A rotation about the parent's z axis (see :func:`rx`)."""
    return FrameDef("rz", param, name, kinematic, mass)


# --------------------------------------------------------------------------- components


class Config:
    """A configuration variable: ``name``, ``kinematic`` (set by the inputs) or dynamic,
    the :class:`Frame` it drives (``frame``; None for one made by :class:`Distance`).
    ``index`` is its position in :attr:`System.configs` (trep's order)."""

    def __init__(self, system: System, name: str, kinematic: bool, frame: Frame | None) -> None:
        self.system = system
        self.name = name
        self.kinematic = kinematic
        self.frame = frame

    @property
    def index(self) -> int:
        """Position in :attr:`System.configs` (dynamic first, then kinematic)."""
        return self.system.configs.index(self)

    def __repr__(self) -> str:
        return f"<Config {self.name!r} {'kinematic' if self.kinematic else 'dynamic'}>"


class Frame:
    """A coordinate frame of a :class:`System` (made by :meth:`System.import_frames`).

    ``parent`` (None only for the world frame), ``transform`` (one of :data:`TRANSFORMS`, or
    :data:`WORLD`), ``config`` (the :class:`Config` that drives it, or None) or the fixed
    ``value`` ([m] or [rad]; None when a configuration drives it), ``name`` (or None),
    inertial properties ``mass`` [kg] and ``Ixx, Iyy, Izz`` [kg·m²], ``children``.
    """

    def __init__(self, system: System, parent: Frame | None, transform: str,
                 name: str | None) -> None:
        self.system = system
        self.parent = parent
        self.transform = transform
        self.name = name
        self.config: Config | None = None
        self.value: float | None = None
        self.mass = 0.0
        self.Ixx = 0.0
        self.Iyy = 0.0
        self.Izz = 0.0
        self._children: list[Frame] = []

    @property
    def children(self) -> tuple[Frame, ...]:
        """The child frames, in creation order."""
        return tuple(self._children)

    @property
    def index(self) -> int:
        """Position in :attr:`System.frames` (−1 for the world frame)."""
        return -1 if self.parent is None else self.system.frames.index(self)

    @property
    def transform_value(self) -> str | float:
        """The configuration's name, or the fixed value."""
        if self.config is not None:
            return self.config.name
        return 0.0 if self.value is None else self.value

    def set_mass(self, mass: float, Ixx: float = 0.0, Iyy: float = 0.0, Izz: float = 0.0) -> None:
        """Set the mass [kg] at the origin and the principal inertia [kg·m²] about the
        frame's axes (all finite, >= 0)."""
        if self.parent is None:
            raise ValueError("the world frame cannot carry a mass")
        m = _mass(f"frame {self._describe()}: mass", [mass, Ixx, Iyy, Izz])
        self.mass, self.Ixx, self.Iyy, self.Izz = m

    def import_frames(self, children: Sequence[Any]) -> None:
        """Add a tree of frame definitions under this frame (see
        :meth:`System.import_frames`)."""
        self.system._import(self, children)

    def flatten_tree(self) -> list[Frame]:
        """This frame and its whole subtree, parents before children."""
        out = [self]
        for c in self._children:
            out.extend(c.flatten_tree())
        return out

    def tree_view(self, indent: int = 0) -> str:
        """A text drawing of this frame and its descendants, one line each."""
        lines = [" " * indent + self._describe()]
        lines.extend(c.tree_view(indent + 4) for c in self._children)
        return "\n".join(lines)

    def _describe(self) -> str:
        if self.parent is None:
            return WORLD
        m = "" if not self.mass else f" mass={self.mass:g}"
        if self.Ixx or self.Iyy or self.Izz:
            m += f" I=({self.Ixx:g}, {self.Iyy:g}, {self.Izz:g})"
        nm = "" if self.name is None else f" {self.name!r}"
        return f"<Frame{nm} {self.transform}({self.transform_value!r}){m}>"

    def __repr__(self) -> str:
        return self._describe()


class _Component:
    """A force, potential or constraint of a :class:`System` (registered on creation)."""

    system: System
    name: str | None


class Gravity(_Component):
    """Uniform gravity ``gravity`` (3,) [m/s²]: the potential V = −Σ m g·p over every mass
    (trep's default points along −z, 9.8 m/s²). Several add up."""

    def __init__(self, system: System, gravity: ArrayLike = (0.0, 0.0, -9.8),
                 name: str | None = None) -> None:
        sysm = _system(system)
        g = np.asarray(gravity, dtype=np.float64) if not isinstance(gravity, str) else None
        if g is None or g.shape != (3,):
            raise ValueError(f"gravity must be a vector of 3 numbers [m/s²], got {gravity!r}")
        if not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be finite, got {gravity!r}")
        self.system = sysm
        self.gravity: tuple[float, float, float] = (float(g[0]), float(g[1]), float(g[2]))
        self.name = name
        sysm._potentials.append(self)

    def __repr__(self) -> str:
        return "<Gravity {:f} {:f} {:f}>".format(*self.gravity)


class Damping(_Component):
    """Viscous damping F_i = −c_i q̇_i [N or N·m] on every dynamic configuration.

    ``default`` [kg/s or kg·m²/s] applies to every dynamic configuration (also those
    created later), ``coefficients`` maps configurations (names, indices into
    :attr:`System.configs` or :class:`Config` objects) to their own coefficient; all
    finite and >= 0. A kinematic configuration is set by the inputs and takes no force:
    naming one raises ``ValueError``. Several Damping objects add up.
    """

    def __init__(self, system: System, default: float = 0.0,
                 coefficients: Mapping[Any, float] | None = None,
                 name: str | None = None) -> None:
        sysm = _system(system)
        self.system = sysm
        self.default = _nonnegative("Damping: default", default)
        self.name = name
        self._coefficients: dict[str, float] = {}
        if coefficients is not None:
            if not isinstance(coefficients, Mapping):
                raise TypeError(
                    f"Damping: coefficients must be a dict of configuration -> coefficient, "
                    f"got {type(coefficients).__name__}"
                )
            for key, c in coefficients.items():
                self.set_damping_coefficient(key, c)
        sysm._forces.append(self)
        sysm._changed()

    def get_damping_coefficient(self, config: Any) -> float:
        """The coefficient of ``config`` (its own, else ``default``)."""
        q = self.system.get_config(config)
        return self._coefficients.get(q.name, self.default)

    def set_damping_coefficient(self, config: Any, coeff: float | None) -> None:
        """Set the coefficient of a dynamic ``config`` (``None``: back to the default)."""
        q = self.system.get_config(config)
        if q.kinematic:
            raise ValueError(
                f"Damping: configuration {q.name!r} is kinematic (set by the inputs); damping "
                "acts on dynamic configurations only"
            )
        if coeff is None:
            self._coefficients.pop(q.name, None)
        else:
            self._coefficients[q.name] = _nonnegative(f"Damping: coefficient of {q.name!r}", coeff)
        self.system._changed()

    def __repr__(self) -> str:
        return f"<Damping default={self.default:g} {self._coefficients!r}>"


class ConfigForce(_Component):
    """A force input ``finput`` (a new input name) acting on the dynamic configuration
    ``config`` (a name, index or :class:`Config`): F_config = u [N or N·m]. Inputs are
    ordered by creation, before the kinematic configurations."""

    config: Config
    finput: str

    def __init__(self, system: System, config: Any, finput: str, name: str | None = None) -> None:
        sysm = _system(system)
        q = sysm.get_config(config)
        if q.kinematic:
            raise ValueError(
                f"ConfigForce: configuration {q.name!r} is kinematic (set by the inputs); a "
                "force input needs a dynamic configuration"
            )
        _label("ConfigForce: finput", finput)
        taken = {f.finput for f in sysm._config_forces()}
        if finput in taken:
            raise ValueError(f"ConfigForce: finput {finput!r} is already an input of this system")
        if finput in sysm._config_names():
            raise ValueError(
                f"ConfigForce: finput {finput!r} is the name of a configuration; give the input "
                "its own name (e.g. 'u_<config>')"
            )
        self.system = sysm
        self.config = q
        self.finput = finput
        self.name = name
        sysm._forces.append(self)
        sysm._changed()

    def __repr__(self) -> str:
        return f"<ConfigForce {self.finput!r} on {self.config.name!r}>"


class Distance(_Component):
    """Keep the origins of ``frame1`` and ``frame2`` (names or :class:`Frame` objects) at
    the distance ``distance``: a fixed length [m] (> 0) or the name of a configuration
    (an existing kinematic one, else a new kinematic configuration is created), in trep's
    form ``h(q) = |p_1 − p_2|² − d² = 0``."""

    def __init__(self, system: System, frame1: Any, frame2: Any, distance: float | str,
                 name: str | None = None) -> None:
        sysm = _system(system)
        f1 = sysm.get_frame(frame1)
        f2 = sysm.get_frame(frame2)
        if f1 is f2:
            raise ValueError(f"Distance: frame1 and frame2 are the same frame ({f1!r})")
        config: Config | None = None
        length: float | None = None
        if isinstance(distance, str):
            _label("Distance: distance (a configuration name)", distance)
            if distance in sysm._config_names():
                config = sysm.get_config(distance)
                if not config.kinematic:
                    raise ValueError(
                        f"Distance: configuration {distance!r} is dynamic; the length of a "
                        "Distance must be fixed or a kinematic configuration"
                    )
            else:
                if distance in {f.finput for f in sysm._config_forces()}:
                    raise ValueError(f"Distance: {distance!r} is the name of a force input")
                config = Config(sysm, distance, True, None)
                sysm._configs.append(config)
        else:
            length = _real("Distance: distance", distance)
            if length <= 0.0:
                raise ValueError(f"Distance: distance must be > 0 (m), got {length!r}")
        self.system = sysm
        self.frame1 = f1
        self.frame2 = f2
        self.config = config
        self._length = length
        self.name = name
        sysm._constraints.append(self)
        sysm._changed()

    @property
    def distance(self) -> float | str:
        """The fixed length [m], or the name of the configuration that sets it."""
        return self.config.name if self.config is not None else float(self._length or 0.0)

    def __repr__(self) -> str:
        return f"<Distance {self.frame1.name!r} {self.frame2.name!r} {self.distance!r}>"


def _system(system: object) -> System:
    if not isinstance(system, System):
        raise TypeError(f"system must be a craneopt.frames.System, got {type(system).__name__}")
    return system


#: trep's ``trep.potentials`` namespace: ``potentials.Gravity``.
potentials = types.SimpleNamespace(Gravity=Gravity)
#: trep's ``trep.forces`` namespace: ``forces.Damping``, ``forces.ConfigForce``.
forces = types.SimpleNamespace(Damping=Damping, ConfigForce=ConfigForce)
#: trep's ``trep.constraints`` namespace: ``constraints.Distance``.
constraints = types.SimpleNamespace(Distance=Distance)


# --------------------------------------------------------------------------- the system

_Identifier = int | str | Frame | Config


class System:
    """A mechanical system defined by a tree of frames (trep's ``System``).

    Build it with :meth:`import_frames` and the components (:class:`Gravity`,
    :class:`Damping`, :class:`ConfigForce`, :class:`Distance`); pass it wherever a craneopt
    system goes (``MidpointVI(system, dt)``, ``optimize``, ``simulate_rhc``, ...). It pickles
    and deep-copies (the compiled system is rebuilt on first use).
    """

    def __init__(self) -> None:
        self.world_frame = Frame(self, None, WORLD, WORLD)
        self._frames: list[Frame] = []
        self._configs: list[Config] = []  # creation order
        self._potentials: list[Gravity] = []
        self._forces: list[Damping | ConfigForce] = []
        self._constraints: list[Distance] = []
        self._compiled: Any = None
        self._compiled_spec: dict[str, Any] | None = None

    # ---------------------------------------------------------------- building

    def import_frames(self, children: Sequence[Any]) -> None:
        """Add frames under the world frame from a tree description: a list of frame
        definitions (:func:`tx` ... :func:`rz`), each optionally followed by a list of its own
        children (nested the same way). Checked as a whole before anything is added: an
        invalid tree leaves the system unchanged."""
        self._import(self.world_frame, children)

    def _import(self, parent: Frame, children: Sequence[Any]) -> None:
        if parent.system is not self:
            raise ValueError("the parent frame belongs to another system")
        plan: list[tuple[Frame | int, FrameDef]] = []  # parent: an existing frame or a plan index
        self._plan(parent, children, plan, "children")
        frame_names = {f.name for f in self._frames if f.name is not None} | {WORLD}
        config_names = self._config_names() | {f.finput for f in self._config_forces()}
        for _, d in plan:
            if d.name is not None:
                if d.name in frame_names:
                    raise ValueError(f"{d!r}: a frame named {d.name!r} already exists")
                frame_names.add(d.name)
            if isinstance(d.param, str):
                if d.param in config_names:
                    raise ValueError(
                        f"{d!r}: a configuration (or input) named {d.param!r} already exists; "
                        "each configuration drives one frame"
                    )
                config_names.add(d.param)
        made: list[Frame] = []
        for p, d in plan:
            par = made[p] if isinstance(p, int) else p
            f = Frame(self, par, d.kind, d.name)
            if isinstance(d.param, str):
                q = Config(self, d.param, d.kinematic, f)
                f.config = q
                self._configs.append(q)
            else:
                f.value = float(d.param)
            f.mass, f.Ixx, f.Iyy, f.Izz = d.mass
            par._children.append(f)
            self._frames.append(f)
            made.append(f)
        self._changed()

    def _plan(self, parent: Frame | int, children: Any, plan: list[tuple[Frame | int, FrameDef]],
              where: str) -> None:
        if isinstance(children, (str, bytes, FrameDef)) or not isinstance(children, (list, tuple)):
            raise TypeError(
                f"{where} must be a list of frame definitions (tx(...), ...) and nested lists, "
                f"got {type(children).__name__} {children!r}"
            )
        last: int | None = None
        for i, item in enumerate(children):
            if isinstance(item, FrameDef):
                plan.append((parent, item))
                last = len(plan) - 1
            elif isinstance(item, (list, tuple)):
                if last is None:
                    raise ValueError(
                        f"{where}[{i}]: a list of children must follow a frame definition, got "
                        f"a list first"
                    )
                self._plan(last, item, plan, f"{where}[{i}]")
                last = None  # one list of children per frame
            else:
                raise TypeError(
                    f"{where}[{i}] must be a frame definition (tx(...), ty(...), ...) or a list "
                    f"of children, got {type(item).__name__} {item!r}"
                )

    def _changed(self) -> None:
        self._compiled = None
        self._compiled_spec = None

    # ---------------------------------------------------------------- components

    @property
    def frames(self) -> tuple[Frame, ...]:
        """Every frame but the world frame, parents before children (creation order)."""
        return tuple(self._frames)

    @property
    def configs(self) -> tuple[Config, ...]:
        """All configurations in trep's order: :attr:`dyn_configs` + :attr:`kin_configs`."""
        return self.dyn_configs + self.kin_configs

    @property
    def dyn_configs(self) -> tuple[Config, ...]:
        """The dynamic configurations, in creation order."""
        return tuple(q for q in self._configs if not q.kinematic)

    @property
    def kin_configs(self) -> tuple[Config, ...]:
        """The kinematic configurations (set by the inputs), in creation order."""
        return tuple(q for q in self._configs if q.kinematic)

    @property
    def masses(self) -> tuple[Frame, ...]:
        """The frames with a mass or an inertia."""
        return tuple(f for f in self._frames if f.mass or f.Ixx or f.Iyy or f.Izz)

    @property
    def potentials(self) -> tuple[Gravity, ...]:
        """The potentials (:class:`Gravity`), in creation order."""
        return tuple(self._potentials)

    @property
    def forces(self) -> tuple[Damping | ConfigForce, ...]:
        """The forces (:class:`Damping`, :class:`ConfigForce`), in creation order."""
        return tuple(self._forces)

    @property
    def constraints(self) -> tuple[Distance, ...]:
        """The constraints (:class:`Distance`), in creation order."""
        return tuple(self._constraints)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The force input names (trep's inputs), in :class:`ConfigForce` creation order."""
        return tuple(f.finput for f in self._config_forces())

    def _config_forces(self) -> Iterator[ConfigForce]:
        return (f for f in self._forces if isinstance(f, ConfigForce))

    def _config_names(self) -> set[str]:
        return {q.name for q in self._configs}

    # ---------------------------------------------------------------- lookups

    def get_frame(self, identifier: _Identifier) -> Frame:
        """A frame by name, by index into :attr:`frames`, or the :class:`Frame` itself;
        ``System.world_frame`` by :data:`WORLD`. :class:`FramesError` (a ``ValueError`` and
        ``KeyError``) naming the unknown frame, ``TypeError`` for another type."""
        return self._get("frame", identifier, Frame, self.frames)

    def get_config(self, identifier: _Identifier) -> Config:
        """A configuration by name, by index into :attr:`configs`, or the :class:`Config`
        itself (see :meth:`get_frame`)."""
        return self._get("configuration", identifier, Config, self.configs)

    def _get(self, what: str, ident: Any, cls: type, items: tuple[Any, ...]) -> Any:
        if isinstance(ident, cls):
            if getattr(ident, "system", None) is not self:
                raise FramesError(f"{ident!r} belongs to another system")
            return ident
        if isinstance(ident, str):
            if cls is Frame and ident == WORLD:
                return self.world_frame
            for it in items:
                if it.name == ident:
                    return it
            known = [it.name for it in items if it.name is not None]
            raise FramesError(f"unknown {what} {ident!r}; this system has {known}")
        if isinstance(ident, (int, np.integer)) and not isinstance(ident, bool):
            if not -len(items) <= int(ident) < len(items):
                raise FramesError(f"{what} index {int(ident)} out of range: this system has "
                                  f"{len(items)} {what}s")
            return items[int(ident)]
        raise TypeError(
            f"a {what} is identified by its name (str), its index (int) or the {cls.__name__} "
            f"object, got {type(ident).__name__} {ident!r}"
        )

    # ---------------------------------------------------------------- sizes and names

    @property
    def nQ(self) -> int:
        """Number of configurations (trep's name; = :attr:`nq`)."""
        return len(self._configs)

    @property
    def nQd(self) -> int:
        """Number of dynamic configurations (trep's name; = :attr:`nd`)."""
        return len(self.dyn_configs)

    @property
    def nQk(self) -> int:
        """Number of kinematic configurations (trep's name; = :attr:`nk`)."""
        return len(self.kin_configs)

    @property
    def nq(self) -> int:
        """Number of configurations."""
        return self.nQ

    @property
    def nd(self) -> int:
        """Number of dynamic configurations (and momenta in the state)."""
        return self.nQd

    @property
    def nk(self) -> int:
        """Number of kinematic configurations (and kinematic velocities, and kinematic inputs)."""
        return self.nQk

    @property
    def nc(self) -> int:
        """Number of constraints."""
        return len(self._constraints)

    @property
    def nf(self) -> int:
        """Number of force inputs (:class:`ConfigForce`)."""
        return sum(1 for _ in self._config_forces())

    @property
    def nx(self) -> int:
        """State size of the discrete system, ``nq + nd + nk``."""
        return self.nq + self.nd + self.nk

    @property
    def nu(self) -> int:
        """Input size of the discrete system, ``nf + nk`` (trep's ``nu`` counts only the
        force inputs: :attr:`nf`)."""
        return self.nf + self.nk

    @property
    def config_names(self) -> tuple[str, ...]:
        """The configuration names in trep's order."""
        return tuple(q.name for q in self.configs)

    @property
    def frame_names(self) -> tuple[str | None, ...]:
        """The frame names (None for an unnamed frame), in :attr:`frames` order."""
        return tuple(f.name for f in self._frames)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``q`` names, then ``p_<name>`` (dynamic), then ``v_<name>`` (kinematic)."""
        return (self.config_names + tuple(f"p_{q.name}" for q in self.dyn_configs)
                + tuple(f"v_{q.name}" for q in self.kin_configs))

    @property
    def input_names(self) -> tuple[str, ...]:
        """The force input names, then the kinematic configuration names."""
        return self.inputs + tuple(q.name for q in self.kin_configs)

    @property
    def gravity(self) -> tuple[float, float, float]:
        """The total gravity vector [m/s²] (the sum of the :class:`Gravity` objects)."""
        g = np.zeros(3)
        for p in self._potentials:
            g += p.gravity
        return (float(g[0]), float(g[1]), float(g[2]))

    @property
    def total_mass(self) -> float:
        """The sum of the frames' masses [kg]."""
        return float(sum(f.mass for f in self._frames))

    def damping_coefficients(self) -> dict[str, float]:
        """The total damping coefficient of each dynamic configuration (name -> c)."""
        out = {q.name: 0.0 for q in self.dyn_configs}
        for f in self._forces:
            if isinstance(f, Damping):
                for name in out:
                    out[name] += f._coefficients.get(name, f.default)
        return out

    # ---------------------------------------------------------------- geometry

    def frame_positions(self, q: ArrayLike) -> FloatArray:
        """World positions [m] of the frames' origins, ``(n_frames, 3)`` (in :attr:`frames`
        order) for a configuration ``q (nq,)``, or ``(K, n_frames, 3)`` for ``q (K, nq)``.
        Evaluated in numpy (for drawing); the compiled system has the same."""
        Q, single = self._configurations("q", q)
        P = self._poses(Q)[1]
        return P[0] if single else P

    def _configurations(self, name: str, q: ArrayLike) -> tuple[FloatArray, bool]:
        a = np.asarray(q, dtype=np.float64)
        if a.ndim not in (1, 2) or a.shape[-1] != self.nq:
            raise ValueError(
                f"{name} must have shape ({self.nq},) or (K, {self.nq}) (configurations "
                f"{list(self.config_names)}), got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a.reshape(-1, self.nq), a.ndim == 1

    def _poses(self, Q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Orientations ``(K, n, 3, 3)`` and positions ``(K, n, 3)`` of every frame."""
        K = Q.shape[0]
        index = {id(c): i for i, c in enumerate(self.configs)}
        n = len(self._frames)
        Rs = np.empty((K, n, 3, 3))
        Ps = np.empty((K, n, 3))
        row = {id(f): j for j, f in enumerate(self._frames)}
        eye = np.broadcast_to(np.eye(3), (K, 3, 3))
        zero = np.zeros((K, 3))
        for j, f in enumerate(self._frames):
            if f.parent is None or f.parent.parent is None:
                R0, p0 = eye, zero
            else:
                k = row[id(f.parent)]
                R0, p0 = Rs[:, k], Ps[:, k]
            val = Q[:, index[id(f.config)]] if f.config is not None else np.full(K, f.value or 0.0)
            axis = "xyz".index(f.transform[1])
            if f.transform[0] == "t":
                Ps[:, j] = p0 + R0[:, :, axis] * val[:, None]
                Rs[:, j] = R0
            else:
                Rs[:, j] = R0 @ _rotation(axis, val)
                Ps[:, j] = p0
        return Rs, Ps

    def lagrangian(self, q: ArrayLike, qdot: ArrayLike) -> FloatArray:
        """L = T − V [J] at configurations ``q`` and velocities ``qdot`` (``(nq,)`` or
        ``(K, nq)``; returns a float array ``()`` or ``(K,)``), in numpy: ``T = Σ ½ m |ṗ|²`` +
        ½ ω_bᵀ diag(Ixx, Iyy, Izz) ω_b over the frames (ω_b the body angular velocity),
        V = −Σ m g·p. The velocities of the frames come from a central difference along
        ``qdot`` (relative accuracy ~1e-9; for references and checks, not for the VI, whose
        derivatives are exact)."""
        Q, single = self._configurations("q", q)
        V, _ = self._configurations("qdot", qdot)
        if V.shape != Q.shape:
            raise ValueError(f"q and qdot must have the same shape, got {Q.shape} and {V.shape}")
        out = self._lagrangian(Q, V)
        return out[0] if single else out

    def _lagrangian(self, Q: FloatArray, V: FloatArray) -> FloatArray:
        scale = np.maximum(1.0, np.max(np.abs(V), axis=1))[:, None]
        h = 1e-5 / scale
        Rp, Pp = self._poses(Q + h * V)
        Rm, Pm = self._poses(Q - h * V)
        R, P = self._poses(Q)
        inv = 1.0 / (2.0 * h[:, :, None])
        pdot = (Pp - Pm) * inv
        W = np.einsum("knji,knjl->knil", R, (Rp - Rm) * inv[:, :, :, None])  # R^T Rdot
        omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
        m = np.array([f.mass for f in self._frames])
        inertia = np.array([[f.Ixx, f.Iyy, f.Izz] for f in self._frames])
        T = 0.5 * np.einsum("n,knd->k", m, pdot**2) + 0.5 * np.einsum("nd,knd->k", inertia, omega**2)
        g = np.asarray(self.gravity)
        return np.asarray(T + np.einsum("n,knd,d->k", m, P, g), dtype=np.float64)

    def discrete_momenta(self, q_prev: ArrayLike, q_next: ArrayLike, dt: float) -> FloatArray:
        """The midpoint VI's momenta of the dynamic configurations after a step from
        ``q_prev`` to ``q_next`` (``(nq,)`` or ``(K, nq)`` -> ``(nd,)`` or ``(K, nd)``):
        p = D2 L_d(q_prev, q_next), L_d = dt·L((q_prev + q_next)/2, (q_next − q_prev)/dt)
        (no forcing: the VI applies it on the other side). Numerical (central differences
        of :meth:`lagrangian`, relative accuracy ~1e-7); ``dt`` [s] > 0."""
        Q0, single = self._configurations("q_prev", q_prev)
        Q1, _ = self._configurations("q_next", q_next)
        h = _real("dt", dt)
        if h <= 0.0:
            raise ValueError(f"dt must be > 0 (s), got {h!r}")
        if Q0.shape != Q1.shape:
            raise ValueError(f"q_prev and q_next must have the same shape, got {Q0.shape} and {Q1.shape}")
        out = np.empty((Q0.shape[0], self.nd))
        for j in range(self.nd):  # the dynamic configurations lead in trep's order
            step = 1e-5 * np.maximum(1.0, np.abs(Q1[:, j]))
            Ld = []
            for sgn in (1.0, -1.0):
                Qs = Q1.copy()
                Qs[:, j] += sgn * step
                Ld.append(h * self._lagrangian(0.5 * (Q0 + Qs), (Qs - Q0) / h))
            out[:, j] = (Ld[0] - Ld[1]) / (2.0 * step)
        return out[0] if single else out

    def tree_view(self) -> str:
        """A text drawing of the frame tree (:meth:`Frame.tree_view` of the world frame)."""
        return self.world_frame.tree_view()

    # ---------------------------------------------------------------- compiled system

    def spec(self) -> dict[str, Any]:
        """The plain-data description that ``craneopt._core.FramesSystem`` is built from.

        ``configs``: ``[{"name", "kinematic"}]`` in creation order; ``frames``: ``[{"name",
        "parent" (index into frames or None for the world), "kind" ("tx" ... "rz"),
        "value" (an int index into configs, or a float fixed value), "mass", "inertia"
        [Ixx, Iyy, Izz]}]``; ``gravity`` [3]; ``damping`` (per config, creation order;
        0.0 on kinematic ones); ``distances``: ``[{"frame_a", "frame_b", "length" (a float
        or an int config index)}]``; ``forces``: ``[{"config", "name"}]``. An unnamed
        frame has the name ``""``.
        """
        cidx = {id(q): i for i, q in enumerate(self._configs)}
        fidx = {id(f): i for i, f in enumerate(self._frames)}
        damp = self.damping_coefficients()
        frames_spec = []
        for f in self._frames:
            value: int | float = cidx[id(f.config)] if f.config is not None else float(f.value or 0.0)
            frames_spec.append({
                "name": "" if f.name is None else f.name,
                "parent": None if f.parent is None or f.parent.parent is None else fidx[id(f.parent)],
                "kind": f.transform,
                "value": value,
                "mass": float(f.mass),
                "inertia": [float(f.Ixx), float(f.Iyy), float(f.Izz)],
            })
        distances = []
        for c in self._constraints:
            length: int | float = cidx[id(c.config)] if c.config is not None else float(c._length or 0.0)
            distances.append({"frame_a": fidx[id(c.frame1)], "frame_b": fidx[id(c.frame2)],
                              "length": length})
        return {
            "configs": [{"name": q.name, "kinematic": bool(q.kinematic)} for q in self._configs],
            "frames": frames_spec,
            "gravity": list(self.gravity),
            "damping": [0.0 if q.kinematic else float(damp[q.name]) for q in self._configs],
            "distances": distances,
            "forces": [{"config": cidx[id(f.config)], "name": f.finput} for f in self._config_forces()],
        }

    def __craneopt_system__(self) -> Any:
        """The compiled ``craneopt._core.FramesSystem`` of the current definition (built on
        first use, cached, rebuilt when the definition has changed). ``ValueError`` naming
        the frame or configuration if the compiled core rejects the system (for example no
        dynamic configuration, or a system larger than its largest size class)."""
        spec = self.spec()
        if self._compiled is not None and spec == self._compiled_spec:
            return self._compiled
        if not any(not q.kinematic for q in self._configs):
            raise ValueError(
                "this frames system has no dynamic configuration (a frame driven by a "
                "configuration name without kinematic=True); the midpoint VI needs one"
            )
        from . import _core

        cls = getattr(_core, "FramesSystem", None)
        if cls is None:
            raise RuntimeError("this build of craneopt._core has no FramesSystem")
        self._compiled = cls(spec)
        self._compiled_spec = spec
        return self._compiled

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_compiled"] = None
        state["_compiled_spec"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def __repr__(self) -> str:
        return (f"<frames.System: {len(self._frames)} frames, configs "
                f"{list(self.config_names)}, inputs {list(self.input_names)}, "
                f"{self.nc} constraints>")


class TrajectoryReference:
    """A reference for any system, from a path of its configurations (for
    :func:`craneopt.simulate_rhc` and the controller's windows).

    ``configuration(t)`` maps times ``(K,)`` [s] to configurations ``(K, nq)`` in the
    system's order (:attr:`System.config_names`); they should satisfy the system's
    constraints. ``forces(t)`` (optional) maps times ``(K,)`` to the force inputs' targets
    ``(K, nf)`` (default 0). :meth:`window` gives the rows ``X_ref (N+1, nx)``,
    ``U_ref (N, nu)`` on uniformly spaced ``times``: ``q`` the path, ``v`` the backward
    difference of its kinematic part (the velocity arriving at t_i), ``p`` the momenta the
    midpoint VI has on the path (:meth:`System.discrete_momenta` of ``q(t_{i−1})``,
    ``q(t_i)``; ``targets="consistent"``) or zero (``targets="zero"``, trep's and the
    paper's plain targets), and ``U_ref[i] = [forces(t_i), q_k(t_{i+1})]``.
    """

    def __init__(self, system: System, configuration: Any, *, forces: Any = None,
                 targets: str = "consistent") -> None:
        self.system = _system(system)
        if not callable(configuration):
            raise TypeError(f"configuration must be a function of time, got {type(configuration).__name__}")
        if forces is not None and not callable(forces):
            raise TypeError(f"forces must be None or a function of time, got {type(forces).__name__}")
        if targets not in ("consistent", "zero"):
            raise ValueError(f"targets must be 'consistent' or 'zero', got {targets!r}")
        self._configuration = configuration
        self._forces = forces
        self.targets = targets

    def configuration(self, t: ArrayLike) -> FloatArray:
        """The path's configurations: ``t`` scalar -> ``(nq,)``, ``(K,)`` -> ``(K, nq)``."""
        tt = np.asarray(t, dtype=np.float64)
        q = np.asarray(self._configuration(np.atleast_1d(tt)), dtype=np.float64)
        n = np.atleast_1d(tt).shape[0]
        nq = self.system.nq
        if q.shape != (n, nq):
            raise ValueError(
                f"configuration(t) must return shape ({n}, {nq}) for {n} times (configurations "
                f"{list(self.system.config_names)}), got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError("configuration(t) returned non-finite values")
        return q[0] if tt.ndim == 0 else q

    def window(self, times: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``times (N+1,)`` [s], uniformly spaced, N >= 1 -> ``X_ref (N+1, nx)``,
        ``U_ref (N, nu)`` (see the class)."""
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or t.shape[0] < 2 or not np.all(np.isfinite(t)):
            raise ValueError(f"times must be finite with shape (N+1,), N >= 1, got shape {t.shape}")
        dt = float(t[1] - t[0])
        if dt <= 0.0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=1e-12):
            raise ValueError("times must be uniformly spaced and increasing")
        sysm = self.system
        nq, nd, nk, nf = sysm.nq, sysm.nd, sysm.nk, sysm.nf
        te = np.concatenate([[t[0] - dt], t])
        q = self.configuration(te)
        X = np.zeros((t.shape[0], sysm.nx))
        X[:, :nq] = q[1:]
        if self.targets == "consistent":
            X[:, nq : nq + nd] = sysm.discrete_momenta(q[:-1], q[1:], dt)
        X[:, nq + nd :] = (q[1:, nd:] - q[:-1, nd:]) / dt
        U = np.zeros((t.shape[0] - 1, nf + nk))
        U[:, nf:] = q[2:, nd:]
        if self._forces is not None and nf:
            f = np.asarray(self._forces(t[:-1]), dtype=np.float64)
            if f.shape != (t.shape[0] - 1, nf) or not np.all(np.isfinite(f)):
                raise ValueError(
                    f"forces(t) must return finite values of shape ({t.shape[0] - 1}, {nf}) "
                    f"(inputs {list(sysm.inputs)}), got shape {f.shape}"
                )
            U[:, :nf] = f
        return X, U

    def __repr__(self) -> str:
        return f"TrajectoryReference({self.system!r}, targets={self.targets!r})"


def _rotation(axis: int, angle: FloatArray) -> FloatArray:
    """``(K, 3, 3)`` rotations by ``angle (K,)`` [rad] about the x, y or z axis."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((angle.shape[0], 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[:, axis, axis] = 1.0
    R[:, i, i] = c
    R[:, j, j] = c
    R[:, i, j] = -s
    R[:, j, i] = s
    return R

"""The continuous planar crane, used as a plant for closed-loop simulation.

Model (MODEL_SPEC §1, continuous time): a point mass m hangs on a string of length r from
a massless robot at (xr, h0); xr and r are kinematic inputs. Lagrangian
``L = ½ m (ẋm² + ẏm²) − m g ym``, viscous damping ``F = −c (ẋm, ẏm)`` on the mass, and the
string as an exact constraint ``|mass − robot| = r``.

Generalized coordinate: the string angle θ from the downward vertical, so the constraint
holds exactly::

    xm = xr + r sin θ,        ym = h0 − r cos θ.

Equation of motion (Lagrange with the generalized damping force ``Q_θ = F · ∂(xm, ym)/∂θ``)::

    r θ̈ = −ẍr cos θ − 2 ṙ θ̇ − g sin θ − (c/m) (ẋr cos θ + r θ̇)

The kinematic configurations are linear in time within each control period, from the
current (xr, r) at t_k to the input u_k = (xr, r)(t_{k+1}) at t_{k+1}, so ẍr = r̈ = 0 inside
a period. At a period boundary the kinematic velocities jump; the string can only pull
along itself, so the mass velocity *across* the string (``w = ẋr cos θ + r θ̇``, which is
also ``p_θ / (m r)``) is continuous and θ̇ jumps accordingly:
``θ̇⁺ = (w − ẋr⁺ cos θ) / r``. The radial mass velocity follows the new inputs.

Discrete-state view (what the controller sees, ``docs/model_spec.md`` §3): at t_k the state is
``[xm, ym, xr, r, m ẋm, m ẏm, ẋr, ṙ]`` with the mass velocity and the kinematic velocities
of the period just ended (the left limit at t_k); at t_0 the velocities of the initial
state are used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import vector as _vector
from ._optional import require
from .systems import Layout, known_layout, layout

__all__ = [
    "ContinuousCrane",
    "ContinuousFramesPlant",
    "ContinuousSpatialCrane",
    "continuous_plant",
    "crane_parameters",
]

FloatArray = NDArray[np.float64]


#: The layouts the continuous plants model (their equations are the cranes').
PLANAR = known_layout("PlanarCrane")
SPATIAL = known_layout("SpatialCrane")


def crane_parameters(crane: Any) -> tuple[float, float, float, float]:
    """``(mass [kg], gravity [m/s²], damping [kg/s], robot_height [m])`` of a crane object.

    Reads the attributes ``mass``, ``gravity``, ``damping`` and ``robot_height`` (the
    :class:`craneopt.PlanarCrane` parameters) and validates them.
    """
    vals = []
    for name in ("mass", "gravity", "damping", "robot_height"):
        if not hasattr(crane, name):
            raise TypeError(f"crane must have a '{name}' attribute (a craneopt.PlanarCrane)")
        v = float(getattr(crane, name))
        if not math.isfinite(v):
            raise ValueError(f"crane.{name} must be finite, got {v!r}")
        vals.append(v)
    m, g, c, h0 = vals
    if m <= 0.0:
        raise ValueError(f"crane.mass must be > 0, got {m!r}")
    if c < 0.0:
        raise ValueError(f"crane.damping must be >= 0, got {c!r}")
    return m, g, c, h0


class _ContinuousPlant:
    """What the continuous plants share: the parameters, the integrator settings and the
    rollout over periods (each plant has its ``LAYOUT``, ``reset``, ``state``, ``advance``)."""

    LAYOUT: Layout = PLANAR
    mass: float
    gravity: float
    damping: float
    robot_height: float

    def _setup(self, crane: Any, dt: float, rtol: float, atol: float, method: str) -> None:
        self.mass, self.gravity, self.damping, self.robot_height = crane_parameters(crane)
        self._setup_solver(dt, rtol, atol, method)

    def _setup_solver(self, dt: float, rtol: float, atol: float, method: str) -> None:
        self._solve_ivp: Any = require("scipy.integrate", "sim", "the continuous plant").solve_ivp
        dtf = float(dt)
        if not (math.isfinite(dtf) and dtf > 0.0):
            raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
        self.dt: float = dtf
        for name, tol in (("rtol", rtol), ("atol", atol)):
            if not (math.isfinite(float(tol)) and float(tol) > 0.0):
                raise ValueError(f"{name} must be > 0 and finite, got {tol!r}")
        self.rtol: float = float(rtol)
        self.atol: float = float(atol)
        self.method: str = method

    def _period(self, dt: float | None) -> float:
        """The period [s] an :meth:`advance` integrates: the plant's, or ``dt`` (> 0)."""
        h = self.dt if dt is None else float(dt)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
        return h

    def _integrate(self, rhs: Any, t0: float, h: float, y0: ArrayLike) -> FloatArray:
        """``y(t0 + h)`` of ``y' = rhs(t, y)`` from ``y(t0) = y0`` with the plant's
        ``solve_ivp`` settings (``RuntimeError`` if the integration fails)."""
        sol = self._solve_ivp(rhs, (t0, t0 + h), y0, method=self.method, rtol=self.rtol,
                              atol=self.atol)
        if not sol.success:  # pragma: no cover - a smooth ODE away from singularities
            raise RuntimeError(f"continuous plant integration failed: {sol.message}")
        return np.asarray(sol.y[:, -1])

    def reset(self, x0: ArrayLike, t0: float = 0.0) -> None:
        raise NotImplementedError

    def state(self) -> FloatArray:
        raise NotImplementedError

    def advance(self, u: ArrayLike, dt: float | None = None) -> FloatArray:
        raise NotImplementedError

    def rollout(self, x0: ArrayLike, U: ArrayLike) -> FloatArray:
        """Reset to ``x0 (nx,)`` and apply ``U (N, nu)``: states ``(N+1, nx)`` at the period
        ends (8 and 2 for the planar crane, 12 and 3 for the spatial one)."""
        lay = self.LAYOUT
        UU = np.asarray(U, dtype=np.float64)
        if UU.ndim != 2 or UU.shape[1] != lay.nu:
            raise ValueError(f"U must have shape (N, {lay.nu}), got shape {UU.shape}")
        self.reset(x0)
        X = np.empty((UU.shape[0] + 1, lay.nx))
        X[0] = self.state()
        for k in range(UU.shape[0]):
            X[k + 1] = self.advance(UU[k])
        return X


class ContinuousCrane(_ContinuousPlant):
    """The continuous crane integrated with ``scipy.integrate.solve_ivp`` (scipy: the
    ``craneopt[sim]`` extra; ImportError naming it when scipy is missing).

    Parameters
    ----------
    crane
        Provides ``mass``, ``gravity``, ``damping``, ``robot_height`` (a PlanarCrane).
    dt
        Control period [s] (> 0): each :meth:`advance` integrates one period.
    x0
        Initial discrete-view state ``(8,)`` (default: the mass at rest below the robot at
        xr = 0, r = 1). See :meth:`reset`.
    rtol, atol
        Integrator tolerances (defaults 1e-11 and 1e-12; rtol must be <= 1e-10 for the
        documented accuracy but any positive value is accepted).
    method
        ``solve_ivp`` method (default ``"DOP853"``).

    The internal state is ``(θ [rad], θ̇ [rad/s], xr [m], r [m], ẋr [m/s], ṙ [m/s], t [s])``.
    """

    def __init__(
        self,
        crane: Any,
        dt: float,
        x0: ArrayLike | None = None,
        *,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        method: str = "DOP853",
    ) -> None:
        lay = layout(crane, default=PLANAR)
        if lay.state_names != PLANAR.state_names:
            raise ValueError(
                f"crane: ContinuousCrane models PlanarCrane only, got {lay.describe()} "
                f"(continuous_plant picks the plant of a system)"
            )
        self._setup(crane, dt, rtol, atol, method)
        self.t: float = 0.0
        self.theta: float = 0.0
        self.omega: float = 0.0
        self.xr: float = 0.0
        self.r: float = 1.0
        self.vxr: float = 0.0
        self.vr: float = 0.0
        if x0 is None:
            x0 = [0.0, self.robot_height - 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        self.reset(x0)

    # ------------------------------------------------------------------ conversions

    def reset(self, x0: ArrayLike, t0: float = 0.0) -> None:
        """Set the plant from a discrete-view state ``x0 (8,)`` at time ``t0`` [s].

        θ = atan2(xm − xr, h0 − ym) (a state off the constraint is projected onto it along
        the string direction, keeping xr and r); the mass velocity ``p/m`` is projected on
        the direction across the string to give θ̇, with the kinematic velocities
        ``x0[6:8]`` as the velocities of the period just ended.
        """
        x = _vector("x0", x0, PLANAR.nx)
        if x[3] <= 0.0:
            raise ValueError(f"x0[3] (string length r) must be > 0, got {x[3]!r}")
        self.xr = float(x[2])
        self.r = float(x[3])
        self.vxr = float(x[6])
        self.vr = float(x[7])
        self.theta = math.atan2(float(x[0]) - self.xr, self.robot_height - float(x[1]))
        c, s = math.cos(self.theta), math.sin(self.theta)
        w = (float(x[4]) * c + float(x[5]) * s) / self.mass
        self.omega = (w - self.vxr * c) / self.r
        self.t = float(t0)

    def state(self) -> FloatArray:
        """The discrete-view state ``(8,)`` at the current time (see module doc)."""
        th, om, xr, r, vxr, vr = self.theta, self.omega, self.xr, self.r, self.vxr, self.vr
        s, c = math.sin(th), math.cos(th)
        m = self.mass
        return np.array(
            [
                xr + r * s,
                self.robot_height - r * c,
                xr,
                r,
                m * (vxr + vr * s + r * c * om),
                m * (-vr * c + r * s * om),
                vxr,
                vr,
            ]
        )

    def energy(self) -> float:
        """Mechanical energy ``½ m |v_mass|² + m g ym`` [J] at the current time."""
        x = self.state()
        return float(0.5 * (x[4] ** 2 + x[5] ** 2) / self.mass + self.mass * self.gravity * x[1])

    # ------------------------------------------------------------------ dynamics

    def _rhs_factory(self, xr0: float, r0: float, vxr: float, vr: float, t0: float) -> Any:
        g = self.gravity
        cm = self.damping / self.mass

        def rhs(t: float, y: FloatArray) -> list[float]:
            th = y[0]
            om = y[1]
            r = r0 + vr * (t - t0)
            c = math.cos(th)
            acc = -(2.0 * vr * om + g * math.sin(th) + cm * (vxr * c + r * om)) / r
            return [om, acc]

        return rhs

    def advance(self, u: ArrayLike, dt: float | None = None) -> FloatArray:
        """Integrate one period with (xr, r) moving linearly to ``u = (xr, r)`` at its end.

        ``u (2,)`` [m] with ``u[1] > 0``; ``dt`` [s] defaults to the plant's period. Returns
        the discrete-view state ``(8,)`` at the end of the period.
        """
        uu = _vector("u", u, PLANAR.nu)
        if uu[1] <= 0.0:
            raise ValueError(f"u[1] (string length) must be > 0, got {uu[1]!r}")
        h = self._period(dt)
        vxr_new = (float(uu[0]) - self.xr) / h
        vr_new = (float(uu[1]) - self.r) / h
        c = math.cos(self.theta)
        w = self.vxr * c + self.r * self.omega  # velocity across the string: continuous
        omega0 = (w - vxr_new * c) / self.r
        t0 = self.t
        rhs = self._rhs_factory(self.xr, self.r, vxr_new, vr_new, t0)
        theta, omega = self._integrate(rhs, t0, h, [self.theta, omega0])
        self.theta, self.omega = float(theta), float(omega)
        self.xr = float(uu[0])
        self.r = float(uu[1])
        self.vxr = vxr_new
        self.vr = vr_new
        self.t = t0 + h
        return self.state()


class ContinuousSpatialCrane(_ContinuousPlant):
    """The continuous 3-D crane (``SpatialCrane``'s model) integrated with ``solve_ivp``.

    A point mass m hangs on a string of length r from a massless robot at
    ``p = (xr, yr, robot_height)``; ``(xr, yr, r)`` are kinematic inputs, linear in time within
    a period (as for :class:`ContinuousCrane`). With ``d = mass − p``, ``n = d / |d|``, the
    mass velocity v and damping ``−c v``::

        m v̇ = −m g e_z − c v + λ n,     λ/m = (ṙ² − |ḋ|² + d · (g e_z + (c/m) v)) / |d|

    (the tension that keeps ``|d|² = r²``: ``d · d̈ + |ḋ|² = ṙ²`` with ``p̈ = r̈ = 0``). The
    integration is in Cartesian ``(d, v)``; each period starts on the constraint (``d``
    scaled to length r). At a period boundary the velocity across the string is continuous
    and the radial one follows the new inputs, ``n · v⁺ = n · ṗ⁺ + ṙ⁺``. Restricted to the
    plane y = 0 it is :class:`ContinuousCrane` with (xm, zm) <-> (xm, ym).

    Discrete-state view ``(12,)``: ``[xm, ym, zm, xr, yr, r, m v, vxr, vyr, vr]`` with the
    velocities of the period just ended. Parameters as for :class:`ContinuousCrane`.
    """

    LAYOUT = SPATIAL

    def __init__(
        self,
        crane: Any,
        dt: float,
        x0: ArrayLike | None = None,
        *,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        method: str = "DOP853",
    ) -> None:
        self._setup(crane, dt, rtol, atol, method)
        self.t = 0.0
        if x0 is None:
            x0 = np.zeros(SPATIAL.nx)
            x0[SPATIAL.nd - 1] = self.robot_height - 1.0
            x0[SPATIAL.nq - 1] = 1.0
        self.reset(x0)

    def _robot(self) -> FloatArray:
        return np.array([self.q_k[0], self.q_k[1], self.robot_height])

    def reset(self, x0: ArrayLike, t0: float = 0.0) -> None:
        """Set the plant from a discrete-view state ``x0 (12,)`` at time ``t0`` [s]: the mass
        is projected on the string's sphere along the string, its velocity's radial part set
        by the kinematic velocities ``x0[9:12]``."""
        x = _vector("x0", x0, SPATIAL.nx)
        lay = SPATIAL
        self.q_k = np.array(x[lay.kinematic])
        self.v_k = np.array(x[lay.velocities])
        if self.q_k[-1] <= 0.0:
            raise ValueError(f"x0[{lay.nq - 1}] (string length r) must be > 0, got {self.q_k[-1]!r}")
        d = x[lay.dynamic] - self._robot()
        nrm = float(np.linalg.norm(d))
        if nrm == 0.0:
            raise ValueError("x0: the mass is at the robot (no string direction)")
        self.d = d * (self.q_k[-1] / nrm)
        self.v = self._radial(x[lay.momenta] / self.mass, self.v_k)
        self.t = float(t0)

    def _radial(self, v: FloatArray, v_k: FloatArray) -> FloatArray:
        """``v`` with its radial part set to the kinematic one, ``n · ṗ + ṙ``."""
        n = self.d / float(np.linalg.norm(self.d))
        vp = np.array([v_k[0], v_k[1], 0.0])
        return np.asarray(v - (n @ v) * n + (n @ vp + v_k[-1]) * n, dtype=np.float64)

    def state(self) -> FloatArray:
        """The discrete-view state ``(12,)`` at the current time."""
        return np.concatenate([self._robot() + self.d, self.q_k, self.mass * self.v, self.v_k])

    def energy(self) -> float:
        """Mechanical energy ``½ m |v|² + m g zm`` [J] at the current time."""
        zm = self.robot_height + float(self.d[-1])
        return float(0.5 * self.mass * self.v @ self.v + self.mass * self.gravity * zm)

    def advance(self, u: ArrayLike, dt: float | None = None) -> FloatArray:
        """Integrate one period with ``(xr, yr, r)`` moving linearly to ``u`` at its end.

        ``u (3,)`` [m] with ``u[2] > 0``; returns the discrete-view state ``(12,)``.
        """
        uu = _vector("u", u, SPATIAL.nu)
        if uu[-1] <= 0.0:
            raise ValueError(f"u[{SPATIAL.nu - 1}] (string length) must be > 0, got {uu[-1]!r}")
        h = self._period(dt)
        v_k = (uu - self.q_k) / h
        vp = np.array([v_k[0], v_k[1], 0.0])
        vr = float(v_k[-1])
        g, cm = self.gravity, self.damping / self.mass
        ez = np.array([0.0, 0.0, 1.0])

        def rhs(_t: float, y: FloatArray) -> FloatArray:
            d, v = y[:3], y[3:]
            dd = v - vp
            lam = (vr * vr - dd @ dd + d @ (g * ez + cm * v)) / float(d @ d)
            return np.concatenate([dd, -g * ez - cm * v + lam * d])

        v0 = self._radial(self.v, v_k)
        y = self._integrate(rhs, self.t, h, np.concatenate([self.d, v0]))
        self.q_k, self.v_k = np.array(uu, dtype=np.float64), v_k
        d = y[:3]
        self.d = d * (self.q_k[-1] / float(np.linalg.norm(d)))  # back on the constraint
        self.v = np.array(y[3:])
        self.t += h
        return self.state()


def _frames_core(system: Any) -> Any:
    """The compiled ``FramesSystem`` of a frames system, or None for anything else."""
    from ._core import FramesSystem

    if isinstance(system, FramesSystem):
        return system
    get = getattr(system, "__craneopt_system__", None)
    core = get() if callable(get) else None
    return core if isinstance(core, FramesSystem) else None


class ContinuousFramesPlant(_ContinuousPlant):
    """The continuous dynamics of a frames system (:mod:`craneopt.frames`) integrated with
    ``solve_ivp``: the same Lagrangian, damping, force inputs and distance constraints that
    its :class:`craneopt.MidpointVI` discretizes.

    Over a period the kinematic configurations move linearly from their values to the
    input's (constant velocity ``v_k``), the force inputs are held, and the dynamic ones
    follow the constrained Euler-Lagrange equations (``FramesSystem.continuous_accelerations``:
    ``M_dd q̈_d = ∂L/∂q_d − (∂²L/∂q̇_d∂q) q̇ + F + F_u + J_dᵀ λ`` with ``J q̈ + q̇ᵀ∂²h q̇ = 0``).
    At a period end ``v_k`` jumps and the prescribed motion's impulse changes the dynamic
    momenta by a constraint impulse only (``FramesSystem.velocity_jump``, the rule of the
    crane plants: the velocity across a string is continuous). Each period ends with the
    configuration and the velocity put back on the constraints (``project_configuration``,
    a correction of the integration's drift, ~1e-12).

    Parameters
    ----------
    system
        A ``craneopt.frames.System`` or a ``craneopt._core.FramesSystem``.
    dt
        Control period [s] (> 0).
    x0
        Initial discrete-view state ``(nx,)`` = ``[q (nq), p (nd), v_k (nk)]`` (the VI's
        layout: momenta ``∂L/∂q̇_d``, kinematic velocities of the period just ended;
        default: all zero). See :meth:`reset`.
    rtol, atol, method
        ``solve_ivp`` settings (defaults 1e-11, 1e-12, ``"DOP853"``).
    alpha
        Baumgarte rate [1/s] (>= 0, default 0: the exact equations, drift corrected at
        period ends).
    """

    def __init__(
        self,
        system: Any,
        dt: float,
        x0: ArrayLike | None = None,
        *,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        method: str = "DOP853",
        alpha: float = 0.0,
    ) -> None:
        core = _frames_core(system)
        if core is None:
            raise TypeError(
                f"system: ContinuousFramesPlant needs a frames system, got {type(system).__name__}"
            )
        self.system = core
        self.LAYOUT = layout(system)
        self._setup_solver(dt, rtol, atol, method)
        a = float(alpha)
        if not (math.isfinite(a) and a >= 0.0):
            raise ValueError(f"alpha must be >= 0 and finite, got {alpha!r}")
        self.alpha: float = a
        lay = self.LAYOUT
        self.t: float = 0.0
        self.q: FloatArray = np.zeros(lay.nq)
        self.v: FloatArray = np.zeros(lay.nq)
        self.reset(np.zeros(lay.nx) if x0 is None else x0)

    def reset(self, x0: ArrayLike, t0: float = 0.0) -> None:
        """Set the plant from a discrete-view state ``x0 (nx,)`` at time ``t0`` [s]: the
        configuration is moved onto the constraints along the dynamic configurations, the
        dynamic velocities are those of the momenta ``x0[p]``, projected onto the velocity
        constraints."""
        lay = self.LAYOUT
        x = _vector("x0", x0, lay.nx)
        q, _ = self.system.project_configuration(x[: lay.nq])
        vk = np.array(x[lay.velocities])
        v = np.concatenate([self.system.velocity_of_momentum(q, x[lay.momenta], vk), vk])
        v[: lay.nd] = self.system.velocity_jump(q, v, vk)
        self.q, self.v, self.t = np.asarray(q), v, float(t0)

    def state(self) -> FloatArray:
        """The discrete-view state ``(nx,)`` at the current time."""
        lay = self.LAYOUT
        return np.concatenate([self.q, self.system.momentum(self.q, self.v), self.v[lay.nd:]])

    def energy(self) -> float:
        """Mechanical energy ``T + V`` [J] at the current time."""
        return float(self.system.energy(self.q, self.v))

    def advance(self, u: ArrayLike, dt: float | None = None) -> FloatArray:
        """Integrate one period: force inputs ``u[:nf]`` held, kinematic configurations
        moving linearly to ``u[nf:]``. Returns the discrete-view state ``(nx,)``."""
        lay = self.LAYOUT
        uu = _vector("u", u, lay.nu)
        h = self._period(dt)
        nd, nf = lay.nd, lay.nf
        uf, qk_end = uu[:nf], uu[nf:]
        qk0 = self.q[nd:].copy()
        vk = (qk_end - qk0) / h
        sysm, alpha, t0 = self.system, self.alpha, self.t
        vd0 = sysm.velocity_jump(self.q, self.v, vk)

        def rhs(t: float, y: FloatArray) -> FloatArray:
            q = np.concatenate([y[:nd], qk0 + vk * (t - t0)])
            v = np.concatenate([y[nd:], vk])
            return np.concatenate([y[nd:], sysm.continuous_accelerations(q, v, uf, alpha)])

        y = self._integrate(rhs, t0, h, np.concatenate([self.q[:nd], vd0]))
        q, _ = sysm.project_configuration(np.concatenate([y[:nd], qk_end]))
        v = np.concatenate([y[nd:], vk])
        v[:nd] = sysm.velocity_jump(q, v, vk)  # back on the velocity constraints
        self.q, self.v, self.t = np.asarray(q), v, t0 + h
        return self.state()


def continuous_plant(
    crane: Any, dt: float, x0: ArrayLike | None = None, **kwargs: Any
) -> ContinuousCrane | ContinuousSpatialCrane | ContinuousFramesPlant:
    """The continuous plant of a system: :class:`ContinuousCrane` for the planar crane,
    :class:`ContinuousSpatialCrane` for the spatial one, :class:`ContinuousFramesPlant` for
    a frames system; ``ValueError`` naming any other."""
    if _frames_core(crane) is not None:
        return ContinuousFramesPlant(crane, dt, x0, **kwargs)
    lay = layout(crane, default=PLANAR)
    if lay.state_names == SPATIAL.state_names:
        return ContinuousSpatialCrane(crane, dt, x0, **kwargs)
    return ContinuousCrane(crane, dt, x0, **kwargs)

"""Reference trajectories for the cranes.

Three references are provided, all with the same interface (``window``, ``configuration``,
``mass_position``):

* :class:`Superellipse` -- the parametric reference of the paper (MODEL_SPEC §5), optionally
  with the original code's exponential lead-in.
* :class:`Lissajous3D` -- a closed 3-D figure-eight for the spatial crane.
* :class:`StreamingReference` -- timestamped target points for the mass that arrive while the
  controller runs (mouse, file, code), interpolated linearly in time and served with a delay.

"MODEL_SPEC §n" is a section of the model specification, ``docs/model_spec.md`` in the
source repository (not shipped in the wheel).

State layout of a reference window row: the system's state, ``[xm, ym, xr, r, pxm, pym,
vxr, vr]`` for the planar crane (Superellipse, StreamingReference) and ``[xm, ym, zm, xr, yr,
r, pxm, pym, pzm, vxr, vyr, vr]`` for the spatial one (Lissajous3D). Input rows are the
kinematic configurations (``[xr, r]``, ``[xr, yr, r]``); ``U_ref[i]`` is the kinematic
configuration at ``times[i + 1]``. Units: seconds, metres, kg·m/s.

Momentum and velocity targets (``targets=``):

* ``"consistent"`` (default): the momenta and kinematic velocities that the reference path
  itself has in the midpoint VI's conventions (MODEL_SPEC §3, derivation in §9). With
  ``t_{-1} = t_0 − (t_1 − t_0)`` and ``Δ_i = t_i − t_{i−1}``, row i carries the discrete
  momentum *arriving* at ``t_i``, the right discrete Legendre transform of the two
  configurations ``q_{i−1}, q_i`` of the path (the VI applies all forcing on the ``p_k``
  side of a step, ``f⁺ = 0``, so it has no force term)::

      p_i = D2 L_d(q_{i−1}, q_i) = m (q_d(i) − q_d(i−1)) / Δ_i − ½ Δ_i m g e_z
      v_i = (q_k(i) − q_k(i−1)) / Δ_i          (the kinematic velocity arriving at t_i)

  (``e_z`` the vertical: ``ym`` for the planar crane, ``zm`` for the spatial one.)

  For a path that is a VI trajectory these are exactly the VI's own ``p`` and ``v`` rows.
  At rest the momentum is ``(0, −½ Δ m g)``, the VI's rest momentum. ``m`` and ``g`` are the
  reference's ``mass`` and ``gravity``; ``None`` (default) takes them from the crane in
  :func:`craneopt.simulate_rhc` and from ``PlanarCrane()``'s defaults (0.1244 kg,
  9.81 m/s²) when :meth:`window` is called directly.
* ``"paper"``: ``p_ref = v_ref = 0`` (MODEL_SPEC §5, the seed's rows) -- a moving path with
  zero momentum targets, which pulls the controller towards stopping the mass.
"""

from __future__ import annotations

import csv
import json
import math
import os
import threading
import time
from collections.abc import Callable
from typing import Protocol, Union, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import real as _finite_float
from .systems import crane_configuration

__all__ = [
    "Reference",
    "Superellipse",
    "Lissajous3D",
    "StreamingReference",
    "ReferenceUnavailableError",
    "consistent_window",
]

FloatArray = NDArray[np.float64]
PathLike = Union[str, "os.PathLike[str]"]


@runtime_checkable
class Reference(Protocol):
    """What :func:`craneopt.simulate_rhc` needs from a reference."""

    def window(self, times: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``times (N+1,)`` [s] -> ``X_ref (N+1, 8)``, ``U_ref (N, 2)``."""
        ...

    def configuration(self, t: ArrayLike) -> FloatArray:
        """``t`` [s] (scalar or ``(K,)``) -> ``[xm, ym, xr, r]`` ``(4,)`` or ``(K, 4)`` [m]."""
        ...


class ReferenceUnavailableError(LookupError):
    """A streaming reference was asked for a time it has no data for (and may not hold)."""


# ---------------------------------------------------------------------------- helpers


def _positive_float(name: str, value: object) -> float:
    v = _finite_float(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {v!r}")
    return v


def _times_array(times: ArrayLike) -> FloatArray:
    """Validate a window time vector: 1-D, at least 2 entries, finite, strictly increasing."""
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"times must have shape (N+1,) with N >= 1, got shape {t.shape}")
    # finite end points and positive (non-NaN) differences <=> finite and strictly increasing
    if math.isfinite(t[0]) and math.isfinite(t[-1]) and float((t[1:] - t[:-1]).min()) > 0.0:
        return t
    if not np.all(np.isfinite(t)):
        raise ValueError("times must be finite, got a NaN or infinite entry")
    raise ValueError("times must be strictly increasing")


def _scalar_or_vector(t: ArrayLike, name: str = "t") -> tuple[FloatArray, bool]:
    arr = np.asarray(t, dtype=np.float64)
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or have shape (K,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return np.atleast_1d(arr), arr.ndim == 0


#: ``PlanarCrane()``'s mass [kg] and gravity [m/s²]: the consistent targets' defaults when a
#: reference is used on its own (:func:`craneopt.simulate_rhc` uses the crane's values).
DEFAULT_MASS: float = 0.1244
DEFAULT_GRAVITY: float = 9.81

TARGETS = ("consistent", "paper")


def _targets(value: object) -> str:
    if value not in TARGETS:
        raise ValueError(f"targets must be 'consistent' or 'paper', got {value!r}")
    return str(value)


def _optional_mass(mass: object, gravity: object) -> tuple[float | None, float | None]:
    m = None if mass is None else _positive_float("mass", mass)
    g = None if gravity is None else _finite_float("gravity", gravity)
    return m, g


def _paper_rows(masses: FloatArray, robot_height: float) -> tuple[FloatArray, FloatArray]:
    """Mass targets ``(N+1, nd)`` -> ``X_ref (N+1, 2 nq)`` with p = v = 0 and ``U_ref (N, nu)``,
    the crane's configuration under the mass (:func:`craneopt.systems.crane_configuration`)."""
    q = crane_configuration(masses, robot_height)
    nd, nq = masses.shape[1], q.shape[1]
    X = np.zeros((q.shape[0], 2 * nq))
    X[:, :nq] = q
    return X, X[1:, nd:nq].copy()


def _window_from_mass(
    xm: FloatArray, ym: FloatArray, robot_height: float
) -> tuple[FloatArray, FloatArray]:
    """Planar mass targets ``(N+1,)`` -> ``X_ref (N+1, 8)`` (p = v = 0), ``U_ref (N, 2)`` by the
    inverse kinematics ``xr = xm``, ``r = robot_height − ym``."""
    return _paper_rows(np.stack([xm, ym], axis=1), robot_height)


def _dynamics(ref: object, mass: float | None, gravity: float | None) -> tuple[float, float]:
    """The (mass, gravity) of a consistent window: the override, else the reference's own, else
    ``PlanarCrane()``'s defaults."""
    m = mass if mass is not None else getattr(ref, "mass", None)
    g = gravity if gravity is not None else getattr(ref, "gravity", None)
    return (DEFAULT_MASS if m is None else float(m), DEFAULT_GRAVITY if g is None else float(g))


def _extended_times(t: FloatArray) -> FloatArray:
    """``[t_{-1}, t_0, ..., t_N]`` with ``t_{-1} = t_0 − (t_1 − t_0)``."""
    te = np.empty(t.shape[0] + 1)
    te[0] = t[0] - (t[1] - t[0])
    te[1:] = t
    return te


def consistent_window(
    times: ArrayLike,
    configurations: ArrayLike,
    mass: float,
    gravity: float,
    *,
    n_dynamic: int | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Reference rows whose momenta and kinematic velocities are those of a path.

    ``times (N+2,)`` [s] strictly increasing, ``t_{-1}, t_0, ..., t_N``, and
    ``configurations (N+2, nq)`` ``[q_d, q_k]`` [m] on them (``[xm, ym, xr, r]`` for the
    planar crane, ``[xm, ym, zm, xr, yr, r]`` for the spatial one) -> ``X_ref (N+1, 2 nq)`` on
    ``t_0..t_N`` and ``U_ref (N, nu)`` (``U_ref[i] = q_k(t_{i+1})``). ``n_dynamic`` is the
    number of dynamic configurations ``nd`` (the mass position, the last coordinate vertical);
    default ``nq / 2``, a crane's. With ``Δ_i = t_i − t_{i−1}`` (the VI's conventions,
    ``docs/model_spec.md`` §9) and ``e_z`` the vertical unit vector::

        p_i = D2 L_d(q_{i−1}, q_i) = m (q_d(i) − q_d(i−1)) / Δ_i − ½ Δ_i m g e_z
        v_i = (q_k(i) − q_k(i−1)) / Δ_i

    so the rows of a VI trajectory are its own states. ``mass`` [kg] > 0, ``gravity`` [m/s²].
    """
    te = np.asarray(times, dtype=np.float64)
    q = np.asarray(configurations, dtype=np.float64)
    if te.ndim != 1 or te.shape[0] < 3:
        raise ValueError(f"times must have shape (N+2,) with N >= 1, got shape {te.shape}")
    if q.ndim != 2 or q.shape[0] != te.shape[0] or q.shape[1] < 2:
        raise ValueError(
            f"configurations must have shape ({te.shape[0]}, nq), got shape {q.shape}"
        )
    nq = q.shape[1]
    nd = nq // 2 if n_dynamic is None else int(n_dynamic)
    if not 0 < nd < nq:
        raise ValueError(f"n_dynamic must be in [1, {nq - 1}] for nq = {nq}, got {n_dynamic!r}")
    m = _positive_float("mass", mass)
    g = _finite_float("gravity", gravity)
    h = np.diff(te)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(te)) and float(h.min()) > 0.0):
        raise ValueError("times must be finite and strictly increasing, configurations finite")
    X = np.empty((te.shape[0] - 1, 2 * nq))
    X[:, :nq] = q[1:]
    dq = (q[1:] - q[:-1]) / h[:, None]
    X[:, nq : nq + nd] = m * dq[:, :nd]
    X[:, nq + nd - 1] -= 0.5 * m * g * h
    X[:, nq + nd :] = dq[:, nd:]
    U = X[1:, nd:nq].copy()
    return X, U


def _consistent_from_mass(
    te: FloatArray, masses: FloatArray, robot_height: float, mass: float, gravity: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`consistent_window` of mass targets ``(N+2, nd)`` on ``te``, the robot above."""
    q = crane_configuration(masses, robot_height)
    return consistent_window(te, q, mass, gravity, n_dynamic=masses.shape[1])


class _MassPath:
    """A reference defined by the mass's path: ``_masses(t, increasing) -> (K, nd)`` and
    ``robot_height``; the configurations, the window rows and their targets follow (the
    robot above the mass, :func:`craneopt.systems.crane_configuration`)."""

    robot_height: float
    targets: str
    mass: float | None
    gravity: float | None

    def _set_targets(self, targets: object, mass: object, gravity: object) -> None:
        """Validates and sets ``targets``, ``mass`` and ``gravity`` (see the subclasses)."""
        self.targets = _targets(targets)
        self.mass, self.gravity = _optional_mass(mass, gravity)

    def _masses(self, t: FloatArray, increasing: bool = False) -> FloatArray:
        raise NotImplementedError

    def mass_position(self, t: ArrayLike) -> FloatArray:
        """Mass target [m] at time(s) ``t`` [s]: ``(nd,)`` or ``(K, nd)`` (``(xm, ym)`` planar,
        ``(xm, ym, zm)`` 3-D)."""
        tt, scalar = _scalar_or_vector(t)
        out = self._masses(tt)
        return out[0] if scalar else out

    def configuration(self, t: ArrayLike) -> FloatArray:
        """Configuration [m] at time(s) ``t``: ``(nq,)`` or ``(K, nq)`` (``[xm, ym, xr, r]``
        planar, ``[xm, ym, zm, xr, yr, r]`` 3-D)."""
        tt, scalar = _scalar_or_vector(t)
        out = crane_configuration(self._masses(tt), self.robot_height)
        return out[0] if scalar else out

    def window(
        self, times: ArrayLike, *, mass: float | None = None, gravity: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Reference window on ``times (N+1,)`` [s], strictly increasing.

        Returns ``X_ref (N+1, nx)`` and ``U_ref (N, nu)`` with ``U_ref[i] = q_k(times[i+1])``
        (``(N+1, 8)``, ``(N, 2)`` planar with ``U_ref[i] = (xr, r)(times[i+1])``;
        ``(N+1, 12)``, ``(N, 3)`` 3-D). ``X_ref[i] = [q_ref(t_i), p_i, v_i]`` with the
        consistent momenta and velocities (module doc), or ``[q_ref(t_i), 0, ..., 0]`` for
        ``targets="paper"``. ``mass`` and ``gravity`` override the reference's own (used by
        :func:`craneopt.simulate_rhc`).
        """
        t = _times_array(times)
        if self.targets == "paper":
            return _paper_rows(self._masses(t, True), self.robot_height)
        te = _extended_times(t)
        m, g = _dynamics(self, mass, gravity)
        return _consistent_from_mass(te, self._masses(te, True), self.robot_height, m, g)


# ---------------------------------------------------------------------------- superellipse


class _ClosedCurve(_MassPath):
    """A mass path over one ``period`` from a start point at string length ``r0`` below
    the robot height."""

    period: float
    r0: float

    def _set_period_and_start(self, period: object, r0: object, robot_height: object) -> None:
        """Validates and sets ``period`` > 0, ``r0`` > 0 and a finite ``robot_height``."""
        self.period = _positive_float("period", period)
        self.r0 = _positive_float("r0", r0)
        self.robot_height = _finite_float("robot_height", robot_height)


class Superellipse(_ClosedCurve):
    """The paper's superellipse reference for the mass (MODEL_SPEC §5).

    With ``θ(t) = 2π t / period + π/2`` for ``0 <= t <= period`` (``θ = π/2`` for ``t < 0``,
    and ``θ = 2π + π/2`` for ``t > period``: the reference holds at its start point after one
    period)::

        xm(t) = s(t) · rx · |cos θ|^(2/power) · sign(cos θ)
        ym(t) = (h0 − r0) + s(t) · (ry · |sin θ|^(2/power) · sign(sin θ) − ry)
        xr(t) = xm(t),   r(t) = h0 − ym(t)        (inverse kinematics: robot above the mass)

    where ``h0 = robot_height``. The curve starts at the top point ``(0, h0 − r0)``, runs
    counter-clockwise (top → left → bottom → right → top) and its bottom point is at
    ``ym = h0 − r0 − 2 ry``. ``s(t) = 1`` without a lead-in.

    Lead-in (the original code's optional exponential ramp, ``lead_in = τ`` [s]): the
    amplitude of the excursion from the start point ramps as ``s(t) = 1 − exp(−t/τ)`` for
    ``t >= 0`` (``s = 0`` before), so the reference starts with zero velocity instead of a
    jump in velocity. ``lead_in=None`` or ``0`` means no lead-in (the paper's runs).

    Parameters (metres, seconds): ``rx`` > 0 and ``ry`` > 0 the half-axes, ``power`` > 0 the
    superellipse exponent n, ``period`` > 0, ``r0`` > 0 the string length at the start point,
    ``robot_height`` finite (h0, must equal the crane's), ``lead_in`` None or >= 0.
    ``targets``: ``"consistent"`` (default) or ``"paper"`` (MODEL_SPEC §5, p = v = 0), see
    the module doc; ``mass`` [kg] > 0 and ``gravity`` [m/s²] of the consistent momenta, None
    to follow the crane.
    """

    def __init__(
        self,
        rx: float = 0.5,
        ry: float = 0.125,
        power: float = 2.5,
        period: float = 10.0,
        r0: float = 1.0,
        robot_height: float = 1.0,
        lead_in: float | None = None,
        *,
        targets: str = "consistent",
        mass: float | None = None,
        gravity: float | None = None,
    ) -> None:
        self._set_targets(targets, mass, gravity)
        self.rx: float = _positive_float("rx", rx)
        self.ry: float = _positive_float("ry", ry)
        self.power: float = _positive_float("power", power)
        self._set_period_and_start(period, r0, robot_height)
        if lead_in is None:
            self.lead_in: float | None = None
        else:
            tau = _finite_float("lead_in", lead_in)
            if tau < 0.0:
                raise ValueError(f"lead_in must be None or >= 0 (seconds), got {tau!r}")
            self.lead_in = tau if tau > 0.0 else None

    def __repr__(self) -> str:
        return (
            f"Superellipse(rx={self.rx!r}, ry={self.ry!r}, power={self.power!r}, "
            f"period={self.period!r}, r0={self.r0!r}, robot_height={self.robot_height!r}, "
            f"lead_in={self.lead_in!r}, targets={self.targets!r}, mass={self.mass!r}, "
            f"gravity={self.gravity!r})"
        )

    def _theta(self, t: FloatArray, increasing: bool = False) -> FloatArray:
        theta = 2.0 * np.pi * t / self.period + np.pi / 2.0
        t_max = float(t[-1]) if increasing else float(t.max())
        t_min = float(t[0]) if increasing else float(t.min())
        if t_max > self.period:
            theta = np.where(t > self.period, 2.0 * np.pi + np.pi / 2.0, theta)
        if t_min < 0.0:
            theta = np.where(t < 0.0, np.pi / 2.0, theta)
        return theta

    def _mass(self, t: FloatArray, increasing: bool = False) -> tuple[FloatArray, FloatArray]:
        theta = self._theta(t, increasing)
        n1 = theta.shape[0]
        cs = np.empty((2, n1))
        np.cos(theta, out=cs[0])
        np.sin(theta, out=cs[1])
        # sign(·)·|·|^e (copysign gives the same value; at 0 both are 0)
        pw = np.abs(cs)
        np.power(pw, 2.0 / self.power, out=pw)
        np.copysign(pw, cs, out=pw)
        xm = self.rx * pw[0]
        dy = self.ry * pw[1] - self.ry
        if self.lead_in is not None:
            ramp = np.where(t > 0.0, -np.expm1(-np.maximum(t, 0.0) / self.lead_in), 0.0)
            xm = ramp * xm
            dy = ramp * dy
        ym = dy + (self.robot_height - self.r0)
        return xm, ym

    def _masses(self, t: FloatArray, increasing: bool = False) -> FloatArray:
        return np.stack(self._mass(t, increasing), axis=1)


# ---------------------------------------------------------------------------- 3-D


class Lissajous3D(_ClosedCurve):
    """A smooth closed 3-D curve for the mass of the spatial crane: a figure-eight.

    With ``θ(t) = 2π t / period`` for ``0 <= t <= period`` (``θ = 0`` before, ``2π`` after:
    the reference holds at its start point)::

        xm(t) = ax · sin θ
        ym(t) = ay · sin 2θ
        zm(t) = (h0 − r0) − az · (1 − cos θ)
        xr = xm,  yr = ym,  r = h0 − zm     (inverse kinematics: robot above the mass)

    ``h0 = robot_height``. The curve starts (and ends) at ``(0, 0, h0 − r0)``, crosses itself
    there, and dips by ``2 az`` at half period, a figure-eight on a tilted saddle; with
    ``ay = 0`` and ``az = 0`` it is a line in the plane y = 0.

    Parameters (metres, seconds): ``ax`` > 0, ``ay`` >= 0, ``az`` >= 0 the amplitudes,
    ``period`` > 0, ``r0`` > 0 the string length at the start point, ``robot_height`` finite
    (must equal the crane's). ``targets``, ``mass`` and ``gravity`` as for
    :class:`Superellipse` (the consistent momenta with gravity along z).

    Rows: ``window(times)`` -> ``X_ref (N+1, 12)`` ``[xm, ym, zm, xr, yr, r, pxm, pym, pzm,
    vxr, vyr, vr]`` and ``U_ref (N, 3)`` ``[xr, yr, r]`` at ``times[1:]``.
    """

    def __init__(
        self,
        ax: float = 0.4,
        ay: float = 0.2,
        az: float = 0.05,
        period: float = 10.0,
        r0: float = 1.0,
        robot_height: float = 1.0,
        *,
        targets: str = "consistent",
        mass: float | None = None,
        gravity: float | None = None,
    ) -> None:
        self._set_targets(targets, mass, gravity)
        self.ax: float = _positive_float("ax", ax)
        self.ay: float = _finite_float("ay", ay)
        self.az: float = _finite_float("az", az)
        if self.ay < 0.0 or self.az < 0.0:
            raise ValueError(f"ay and az must be >= 0 (m), got ay={self.ay!r}, az={self.az!r}")
        self._set_period_and_start(period, r0, robot_height)

    def __repr__(self) -> str:
        return (
            f"Lissajous3D(ax={self.ax!r}, ay={self.ay!r}, az={self.az!r}, period={self.period!r}, "
            f"r0={self.r0!r}, robot_height={self.robot_height!r}, targets={self.targets!r}, "
            f"mass={self.mass!r}, gravity={self.gravity!r})"
        )

    def _masses(self, t: FloatArray, increasing: bool = False) -> FloatArray:
        theta = 2.0 * np.pi * np.clip(t, 0.0, self.period) / self.period
        out = np.empty((t.shape[0], 3))
        out[:, 0] = self.ax * np.sin(theta)
        out[:, 1] = self.ay * np.sin(2.0 * theta)
        out[:, 2] = (self.robot_height - self.r0) - self.az * (1.0 - np.cos(theta))
        return out


# ---------------------------------------------------------------------------- streaming


class StreamingReference(_MassPath):
    """A reference built from timestamped mass targets ``(t, xm, ym)`` that arrive live.

    Points are appended from any thread (a mouse handler, a file replay, code) with
    :meth:`add_point` / :meth:`add_points`; the controller thread reads windows with
    :meth:`window`. All access is serialised by a lock.

    Serving. A window time τ [s] is served from the drawn path at ``τ − delay``: the paper's
    delay ``w = N·dt`` (see :meth:`for_horizon`) makes the controller track the drawn path
    ``w`` seconds late, so (almost) the whole window has been drawn when it is requested: at
    callback k (time t_k) the window ends at ``t_{k+1+N} − w = t_{k+1}``, one period after the
    last point drawn by t_k -- that end is served by the hold (``hold=True``), or use
    ``delay = (N+1)·dt`` for a window that is entirely drawn (then ``hold=False`` never
    raises for a causal feed). The
    path is interpolated linearly in time between points; the inverse kinematics put the
    robot above the mass, ``xr = xm`` and ``r = max(robot_height − ym, min_string_length)``;
    the mass target in ``X_ref`` is consistent with the clipped string,
    ``ym = robot_height − r``.

    Documented behaviours:

    * **Order.** Timestamps must be non-decreasing. A point older than the last accepted one
      raises ``ValueError`` and is not stored (a live stream must not rewrite the past that
      windows may already have been served from; sort recorded data before loading -- :meth:`load`
      and :meth:`from_points` sort for you).
    * **Duplicate timestamps.** A point whose timestamp equals the last one *replaces* it
      (the newest position wins), so the stored timestamps stay strictly increasing.
    * **Non-finite points** (NaN or inf in t, xm or ym) raise ``ValueError``.
    * **Before the first point**, the first point is held (the path starts there).
    * **Past the last point** (by more than ``TIME_SLACK`` = 1e-9 s, float rounding of
      time grids): with ``hold=True`` the last point is held -- an explicit,
      intentional "stay where the pen stopped"; with ``hold=False``
      :class:`ReferenceUnavailableError` is raised. :meth:`available_until` tells the latest
      controller time that is covered by drawn data.
    * **No data at all**: :class:`ReferenceUnavailableError`.

    Live input: :meth:`start_clock` fixes the time origin (call it when the controller's
    t = 0 starts) and :meth:`add_point_now` timestamps a point with ``clock() − origin``
    (``clock`` defaults to ``time.monotonic``); :meth:`replay` feeds recorded points in a
    background thread at their (scaled) timestamps.

    Parameters: ``delay`` >= 0 [s]; ``robot_height`` finite [m] (must equal the crane's);
    ``min_string_length`` > 0 [m]; ``hold`` bool; ``clock`` a callable returning seconds;
    ``targets``, ``mass``, ``gravity`` as for :class:`Superellipse` (the consistent momenta and
    velocities are those of the served path, delay, interpolation and clipping included).
    """

    _INITIAL_CAPACITY = 256
    #: Requests up to this far [s] past the last point count as covered (float rounding of
    #: time grids such as ``i·dt + (k+1)·dt − delay``); they are served the last point.
    TIME_SLACK: float = 1e-9

    def __init__(
        self,
        delay: float = 0.0,
        *,
        robot_height: float = 1.0,
        min_string_length: float = 0.05,
        hold: bool = True,
        clock: Callable[[], float] = time.monotonic,
        targets: str = "consistent",
        mass: float | None = None,
        gravity: float | None = None,
    ) -> None:
        self._set_targets(targets, mass, gravity)
        d = _finite_float("delay", delay)
        if d < 0.0:
            raise ValueError(f"delay must be >= 0 (seconds), got {d!r}")
        self.delay: float = d
        self.robot_height: float = _finite_float("robot_height", robot_height)
        self.min_string_length: float = _positive_float("min_string_length", min_string_length)
        if not isinstance(hold, (bool, np.bool_)):
            raise TypeError(f"hold must be a bool, got {type(hold).__name__}")
        self.hold: bool = bool(hold)
        self._lock = threading.Lock()
        self._buf = np.empty((self._INITIAL_CAPACITY, 3))
        self._n = 0
        self._clock = clock
        self._origin: float | None = None

    @classmethod
    def for_horizon(
        cls,
        horizon_steps: int,
        dt: float,
        *,
        robot_height: float = 1.0,
        min_string_length: float = 0.05,
        hold: bool = True,
        targets: str = "consistent",
    ) -> StreamingReference:
        """A streaming reference with the paper's delay ``w = horizon_steps · dt`` [s]."""
        if isinstance(horizon_steps, bool) or not isinstance(horizon_steps, (int, np.integer)):
            raise TypeError(f"horizon_steps must be an int, got {type(horizon_steps).__name__}")
        if horizon_steps < 1:
            raise ValueError(f"horizon_steps must be >= 1, got {horizon_steps}")
        step = _positive_float("dt", dt)
        return cls(
            int(horizon_steps) * step,
            robot_height=robot_height,
            min_string_length=min_string_length,
            hold=hold,
            targets=targets,
        )

    # -------------------------------------------------------------- writing

    def add_point(self, t: float, xm: float, ym: float) -> None:
        """Append a target ``(t [s], xm [m], ym [m])``. See the class doc for the rules."""
        tv = float(t)
        xv = float(xm)
        yv = float(ym)
        for name, v in (("t", tv), ("xm", xv), ("ym", yv)):
            if not math.isfinite(v):
                raise ValueError(f"point {name} must be finite, got {v!r}")
        with self._lock:
            n = self._n
            if n > 0:
                t_last = float(self._buf[n - 1, 0])
                if tv < t_last:
                    raise ValueError(
                        f"point t={tv!r} is older than the last point t={t_last!r}; "
                        "timestamps must be non-decreasing"
                    )
                if tv == t_last:
                    self._buf[n - 1, 1] = xv
                    self._buf[n - 1, 2] = yv
                    return
            if n == self._buf.shape[0]:
                grown = np.empty((2 * n, 3))
                grown[:n] = self._buf[:n]
                self._buf = grown
            self._buf[n, 0] = tv
            self._buf[n, 1] = xv
            self._buf[n, 2] = yv
            self._n = n + 1

    def start_clock(self, origin: float | None = None) -> None:
        """Set the time origin of :meth:`add_point_now` (default: now, ``clock()``)."""
        self._origin = float(self._clock()) if origin is None else float(origin)

    def now(self) -> float:
        """Seconds since :meth:`start_clock` (starts the clock on first use)."""
        if self._origin is None:
            self.start_clock()
        assert self._origin is not None
        return float(self._clock()) - self._origin

    def add_point_now(self, xm: float, ym: float) -> float:
        """Append ``(now(), xm, ym)`` (e.g. from a mouse handler); returns the timestamp [s]."""
        t = self.now()
        self.add_point(t, xm, ym)
        return t

    def replay(
        self, points: ArrayLike, speed: float = 1.0, *, t_offset: float = 0.0
    ) -> threading.Thread:
        """Feed recorded ``points (K, 3)`` in a daemon thread, each at its timestamp.

        Point ``(t, xm, ym)`` is added with timestamp ``t_offset + t/speed`` when
        :meth:`now` reaches it (the clock is started if needed). Returns the started thread
        (``join()`` it to wait for the end of the recording).
        """
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"points must have shape (K, 3), got shape {P.shape}")
        sp = _positive_float("speed", speed)
        off = _finite_float("t_offset", t_offset)
        sched = P.copy()
        sched[:, 0] = off + sched[:, 0] / sp
        if np.any(np.diff(sched[:, 0]) < 0.0) or not np.all(np.isfinite(sched)):
            raise ValueError("points must be finite with non-decreasing timestamps")
        if self._origin is None:
            self.start_clock()

        def run() -> None:
            for t, xm, ym in sched:
                wait = float(t) - self.now()
                if wait > 0.0:
                    time.sleep(wait)
                self.add_point(float(t), float(xm), float(ym))

        th = threading.Thread(target=run, name="StreamingReference.replay", daemon=True)
        th.start()
        return th

    def add_points(self, points: ArrayLike) -> None:
        """Append ``points (K, 3)`` rows ``(t, xm, ym)`` in order (same rules as add_point).

        The batch is validated first (finite, non-decreasing, not older than the stored
        data); on error nothing is stored.
        """
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"points must have shape (K, 3), got shape {P.shape}")
        if P.shape[0] == 0:
            return
        if not np.all(np.isfinite(P)):
            raise ValueError("points must be finite, got a NaN or infinite entry")
        if np.any(np.diff(P[:, 0]) < 0.0):
            raise ValueError("points timestamps must be non-decreasing")
        with self._lock:
            if self._n > 0 and P[0, 0] < self._buf[self._n - 1, 0]:
                raise ValueError(
                    f"points start at t={P[0, 0]!r}, older than the last point "
                    f"t={self._buf[self._n - 1, 0]!r}"
                )
        for row in P:
            self.add_point(float(row[0]), float(row[1]), float(row[2]))

    def clear(self) -> None:
        """Remove all points."""
        with self._lock:
            self._n = 0

    # -------------------------------------------------------------- reading

    def __len__(self) -> int:
        with self._lock:
            return self._n

    def points(self) -> FloatArray:
        """A copy of the stored points ``(K, 3)``: ``(t, xm, ym)``, strictly increasing t."""
        with self._lock:
            return self._buf[: self._n].copy()

    def available_until(self) -> float:
        """Latest controller time [s] covered by drawn data: ``t_last + delay``.

        Raises :class:`ReferenceUnavailableError` when there is no point yet.
        """
        with self._lock:
            if self._n == 0:
                raise ReferenceUnavailableError("the streaming reference has no points yet")
            return float(self._buf[self._n - 1, 0]) + self.delay

    def _mass(self, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Mass targets at controller times ``tau`` (delay applied, string clipped)."""
        with self._lock:
            n = self._n
            if n == 0:
                raise ReferenceUnavailableError("the streaming reference has no points yet")
            ts = self._buf[:n, 0]
            s = tau - self.delay
            t_last = float(ts[n - 1])
            if not self.hold and float(np.max(s)) > t_last + self.TIME_SLACK:
                raise ReferenceUnavailableError(
                    f"reference requested at t={float(np.max(tau))!r} (path time "
                    f"{float(np.max(s))!r}) but points end at t={t_last!r} "
                    f"(available until {t_last + self.delay!r}); hold=False"
                )
            xm = np.interp(s, ts, self._buf[:n, 1])
            ym = np.interp(s, ts, self._buf[:n, 2])
        r = np.maximum(self.robot_height - ym, self.min_string_length)
        return xm, self.robot_height - r

    def _masses(self, t: FloatArray, increasing: bool = False) -> FloatArray:
        """Served mass targets at controller times (Raises :class:`ReferenceUnavailableError`
        past the drawn data with ``hold`` False)."""
        return np.stack(self._mass(t), axis=1)

    # -------------------------------------------------------------- persistence

    def save(self, path: PathLike) -> None:
        """Save the points to ``path``: CSV if it ends in ``.csv`` (header ``t,xm,ym``), else JSON.

        The JSON form is ``{"format": "craneopt-stream-v1", "delay": ..., "robot_height": ...,
        "min_string_length": ..., "hold": ..., "points": [[t, xm, ym], ...]}``. Floats are
        written with ``repr`` so a round trip is exact.
        """
        pts = self.points()
        p = os.fspath(path)
        if p.lower().endswith(".csv"):
            with open(p, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["t", "xm", "ym"])
                for row in pts:
                    w.writerow([repr(float(v)) for v in row])
        else:
            doc = {
                "format": "craneopt-stream-v1",
                "delay": self.delay,
                "robot_height": self.robot_height,
                "min_string_length": self.min_string_length,
                "hold": self.hold,
                "points": pts.tolist(),
            }
            with open(p, "w") as fh:
                json.dump(doc, fh)

    @staticmethod
    def read_points(path: PathLike) -> FloatArray:
        """Read recorded points ``(K, 3)`` from a file written by :meth:`save` (CSV or JSON)."""
        p = os.fspath(path)
        if p.lower().endswith(".csv"):
            with open(p, newline="") as fh:
                rows = list(csv.reader(fh))
            if not rows or [c.strip() for c in rows[0]] != ["t", "xm", "ym"]:
                raise ValueError(f"path {p!r}: expected a CSV header 't,xm,ym'")
            data = [[float(c) for c in row] for row in rows[1:] if row]
        else:
            with open(p) as fh:
                doc = json.load(fh)
            if not isinstance(doc, dict) or "points" not in doc:
                raise ValueError(f"path {p!r}: expected a JSON object with 'points'")
            data = doc["points"]
        arr = np.asarray(data, dtype=np.float64).reshape(-1, 3) if data else np.empty((0, 3))
        return arr

    @classmethod
    def from_points(
        cls,
        points: ArrayLike,
        delay: float = 0.0,
        *,
        robot_height: float = 1.0,
        min_string_length: float = 0.05,
        hold: bool = True,
        targets: str = "consistent",
    ) -> StreamingReference:
        """A reference pre-filled with ``points (K, 3)``; rows are sorted by time (stable)."""
        P = np.asarray(points, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"points must have shape (K, 3), got shape {P.shape}")
        ref = cls(
            delay,
            robot_height=robot_height,
            min_string_length=min_string_length,
            hold=hold,
            targets=targets,
        )
        order = np.argsort(P[:, 0], kind="stable")
        ref.add_points(P[order])
        return ref

    @classmethod
    def load(
        cls,
        path: PathLike,
        delay: float | None = None,
        *,
        robot_height: float | None = None,
        min_string_length: float | None = None,
        hold: bool | None = None,
        targets: str = "consistent",
    ) -> StreamingReference:
        """Load recorded points (for ``--replay``). Arguments left None come from the JSON
        header if present, else the constructor defaults; ``targets`` as in the constructor."""
        p = os.fspath(path)
        header: dict[str, object] = {}
        if not p.lower().endswith(".csv"):
            with open(p) as fh:
                doc = json.load(fh)
            if isinstance(doc, dict):
                header = doc

        def pick(name: str, given: object, default: object) -> object:
            if given is not None:
                return given
            return header.get(name, default)

        return cls.from_points(
            cls.read_points(p),
            float(pick("delay", delay, 0.0)),  # type: ignore[arg-type]
            robot_height=float(pick("robot_height", robot_height, 1.0)),  # type: ignore[arg-type]
            min_string_length=float(pick("min_string_length", min_string_length, 0.05)),  # type: ignore[arg-type]
            hold=bool(pick("hold", hold, True)),
            targets=targets,
        )

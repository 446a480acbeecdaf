"""Extended Kalman filter on a discrete system (the midpoint VI as the process model).

Any system: the sizes come from the integrator's system (:func:`craneopt.systems.layout`).
State ``x = [q, p, v]`` (nx; ``[xm, ym, xr, r, pxm, pym, vxr, vr]`` for the planar crane),
input ``u`` (nu) -- the discrete-system view of ``docs/model_spec.md`` §3. The process model
is ``x_{k+1} = vi.step(x_k, u_k) + w_k`` with ``w_k ~ N(0, Qn)``; its Jacobian is
``A = vi.linearize(x_k, u_k)[0]`` (the exact derivative of the step). The measurement is the
``nq`` configurations with noise, ``z_k = H x_k + v_k``, ``H = [I 0]``, ``v_k ~ N(0, Rn)``.

The model may also be an explicit integrator (:class:`craneopt.RK4`,
:class:`craneopt.ExplicitEuler`) on its own minimal state, ``[theta, omega, xr, r, vxr, vr]``
(6) planar or ``[a, b, wa, wb, xr, yr, r, vxr, vyr, vr]`` (10) spatial: the layout comes
from the integrator itself, the measured configurations are the string angles and the
kinematic configurations (``H`` picks ``Layout.measured``), and :func:`process_noise` puts
``sigma_momentum`` on the angular rates [rad/s].

Kinematic-velocity part: the VI sets ``v_{k+1} = (u_k − q_k(k)) / dt``, so the velocities are
a deterministic function of the previous and the new robot configuration. Their covariance
comes out of ``A`` (rows ``v`` have ``−I/dt`` on ``q_k(k)``) and is corrected by the robot
measurements through the cross-covariance; :func:`process_noise` builds a ``Qn`` in which a
disturbance of the robot configuration enters the velocities with the same ``1/dt``, so that
the filter never believes a velocity that contradicts its own configurations.

The update uses the Joseph form and keeps ``P`` symmetric. The estimate is not projected on
the string constraint: a state slightly off the manifold is valid input for ``vi.step``
(the step restores the constraint).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import vector as _vector
from .systems import Layout, known_layout, layout

__all__ = [
    "ExtendedKalmanFilter",
    "process_noise",
    "measurement_matrix",
    "MEASUREMENT_MATRIX",
    "symmetric_matrix",
]

FloatArray = NDArray[np.float64]


def measurement_matrix(system: Any) -> FloatArray:
    """``H`` (nq, nx): the rows of the identity at the measured configurations of
    ``system`` (:attr:`craneopt.systems.Layout.measured`): ``[I 0]`` for a MidpointVI's
    ``[q, p, v]``, the angles and kinematic configurations of an RK4's minimal state."""
    lay = layout(system)
    return np.eye(lay.nx)[list(lay.measured)]


#: The planar crane's ``H = [I4 0]`` (4, 8) (:func:`measurement_matrix`).
MEASUREMENT_MATRIX: FloatArray = measurement_matrix(known_layout("PlanarCrane"))
MEASUREMENT_MATRIX.setflags(write=False)


def symmetric_matrix(name: str, value: ArrayLike, n: int, *, positive_definite: bool) -> FloatArray:
    """``value`` as a symmetric ``(n, n)`` matrix (``(n,)``: its diagonal), checked to be
    positive definite or semidefinite; ``ValueError`` naming ``name`` otherwise."""
    a = np.array(value, dtype=np.float64)
    if a.ndim == 1 and a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}) (or ({n},) diagonal), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.max(np.abs(a))), 1e-300)
    if float(np.max(np.abs(a - a.T))) > 1e-12 * scale:
        raise ValueError(f"{name} must be symmetric")
    a = 0.5 * (a + a.T)
    ev = np.linalg.eigvalsh(a)
    if positive_definite and float(ev[0]) <= 0.0:
        raise ValueError(f"{name} must be positive definite, smallest eigenvalue {ev[0]!r}")
    if not positive_definite and float(ev[0]) < -1e-12 * scale:
        raise ValueError(f"{name} must be positive semidefinite, smallest eigenvalue {ev[0]!r}")
    return a


def process_noise(
    dt: float,
    sigma_position: float = 1e-4,
    sigma_momentum: float = 1e-4,
    sigma_robot: float = 1e-5,
    *,
    system: Any = None,
) -> FloatArray:
    """A process-noise covariance ``Qn (nx, nx)`` for one step of length ``dt`` [s].

    Independent disturbances of std ``sigma_position`` [m] on the dynamic configurations
    (the mass position) and ``sigma_momentum`` [kg·m/s] on their momenta; a disturbance of
    std ``sigma_robot`` [m] on each kinematic configuration (robot, string) enters its
    kinematic velocity as ``w/dt`` (fully correlated), consistently with
    ``v_{k+1} = (q_k(k+1) − q_k(k))/dt``. ``system``: a system, integrator or layout (default
    the planar crane's, ``(8, 8)``).
    """
    h = float(dt)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
    for name, s in (
        ("sigma_position", sigma_position),
        ("sigma_momentum", sigma_momentum),
        ("sigma_robot", sigma_robot),
    ):
        if not (math.isfinite(float(s)) and float(s) >= 0.0):
            raise ValueError(f"{name} must be >= 0 and finite, got {s!r}")
    lay = known_layout("PlanarCrane") if system is None else layout(system)
    Qn = np.zeros((lay.nx, lay.nx))
    dyn, mom = range(lay.nx)[lay.dynamic], range(lay.nx)[lay.momenta]
    Qn[dyn, dyn] = float(sigma_position) ** 2
    Qn[mom, mom] = float(sigma_momentum) ** 2
    sk2 = float(sigma_robot) ** 2
    for i, j in zip(range(lay.nx)[lay.kinematic], range(lay.nx)[lay.velocities]):
        Qn[i, i] = sk2
        Qn[j, j] = sk2 / h**2
        Qn[i, j] = Qn[j, i] = sk2 / h
    return Qn


class ExtendedKalmanFilter:
    """EKF with the VI step as prediction and the VI linearization as Jacobian.

    Parameters
    ----------
    vi
        A :class:`craneopt.MidpointVI` of any system (anything with ``step(x, u) -> (nx,)``,
        ``linearize(x, u) -> (A (nx, nx), B (nx, nu))`` and a ``system`` reporting its
        layout, :func:`craneopt.systems.layout`). Shapes below: ``nx, nu, nq`` of that system
        (8, 2, 4 for the planar crane).
    Qn
        Process-noise covariance ``(nx, nx)`` (or ``(nx,)`` diagonal), positive semidefinite.
    Rn
        Measurement-noise covariance ``(nq, nq)`` (or ``(nq,)`` diagonal) of the configuration
        measurement [m²], positive definite.
    x0
        Initial estimate ``(nx,)``.
    P0
        Initial covariance ``(nx, nx)`` (or ``(nx,)``); default ``Qn + diag(Rn, 0)`` made
        positive definite with a 1e-12 floor.
    max_delay_steps
        How many periods back a delayed measurement may have been taken
        (:meth:`update_delayed`); the filter keeps that many past estimates and inputs.

    Use: ``predict(u)`` over a period, then ``update(z)`` with the configuration measurement
    at the period's end; ``filter(z, u_prev)`` does both (``z = None``: the measurement was
    lost, only predict). A measurement taken ``d`` periods ago goes to
    ``update_delayed(z, d)``. ``x`` (nx,) and ``P`` (nx, nx) are the current estimate and
    covariance (read-only views are returned by the properties).
    """

    def __init__(
        self,
        vi: Any,
        Qn: ArrayLike,
        Rn: ArrayLike,
        x0: ArrayLike,
        P0: ArrayLike | None = None,
        *,
        max_delay_steps: int = 0,
    ) -> None:
        if not (hasattr(vi, "step") and hasattr(vi, "linearize")):
            raise TypeError("vi must provide step(x, u) and linearize(x, u) (a MidpointVI)")
        self.vi: Any = vi
        # A model that reports no system (a test double) is taken to be the planar crane.
        self.layout: Layout = layout(vi, default=known_layout("PlanarCrane"))
        nx, nq, self._nu = self.layout.nx, self.layout.nq, self.layout.nu
        self._nx, self._nq = nx, nq
        self.Qn: FloatArray = symmetric_matrix("Qn", Qn, nx, positive_definite=False)
        self.Rn: FloatArray = symmetric_matrix("Rn", Rn, nq, positive_definite=True)
        self._x: FloatArray = _vector("x0", x0, nx, self.layout).copy()
        # The measured entries of the state (its configurations).
        self._m: NDArray[np.intp] = np.asarray(self.layout.measured, dtype=np.intp)
        if P0 is None:
            P = self.Qn.copy()
            P[np.ix_(self._m, self._m)] += self.Rn
            P += 1e-12 * np.eye(nx)
            self._P: FloatArray = P
        else:
            self._P = symmetric_matrix("P0", P0, nx, positive_definite=False)
        self._H = np.eye(nx)[self._m]
        self._I = np.eye(nx)
        self.last_innovation: FloatArray = np.zeros(nq)
        self.last_innovation_cov: FloatArray = self.Rn.copy()
        if isinstance(max_delay_steps, bool) or not isinstance(max_delay_steps, (int, np.integer)):
            raise TypeError(f"max_delay_steps must be an int, got {type(max_delay_steps).__name__}")
        if max_delay_steps < 0:
            raise ValueError(f"max_delay_steps must be >= 0, got {max_delay_steps}")
        self.max_delay_steps: int = int(max_delay_steps)
        # (estimate, covariance, input) before each of the last predictions, oldest first.
        self._past: deque[tuple[FloatArray, FloatArray, FloatArray]] = deque(
            maxlen=self.max_delay_steps
        )

    @property
    def x(self) -> FloatArray:
        """Current estimate ``(nx,)`` (a copy)."""
        return self._x.copy()

    @property
    def P(self) -> FloatArray:
        """Current covariance ``(nx, nx)`` (a copy)."""
        return self._P.copy()

    def reset(self, x0: ArrayLike, P0: ArrayLike) -> None:
        """Restart from estimate ``x0 (nx,)`` with covariance ``P0 (nx, nx)``."""
        self._x = _vector("x0", x0, self._nx, self.layout).copy()
        self._P = symmetric_matrix("P0", P0, self._nx, positive_definite=False)
        self._past.clear()

    def predict(self, u: ArrayLike) -> FloatArray:
        """Time update over one period with input ``u (nu,)``: returns the prior ``(nx,)``.

        ``x⁻ = vi.step(x, u)``, ``P⁻ = A P Aᵀ + Qn`` with ``A = vi.linearize(x, u)[0]``.
        """
        uu = _vector("u", u, self._nu, self.layout).copy()
        if self.max_delay_steps:
            self._past.append((self._x, self._P, uu))
        A, _ = self.vi.linearize(self._x, uu)
        self._x = np.asarray(self.vi.step(self._x, uu), dtype=np.float64)
        P = A @ self._P @ A.T + self.Qn
        self._P = 0.5 * (P + P.T)
        return self._x.copy()

    def update(self, z: ArrayLike) -> FloatArray:
        """Measurement update with ``z (nq,)`` = measured configurations [m] (``[xm, ym, xr, r]`` for the planar crane).

        Returns the posterior ``(nx,)``. Joseph form: ``P = (I − K H) P (I − K H)ᵀ + K Rn Kᵀ``.
        """
        zz = _vector("z", z, self._nq, self.layout)
        P = self._P
        m = self._m
        S = P[np.ix_(m, m)] + self.Rn  # H P Hᵀ + Rn
        PHt = P[:, m]  # P Hᵀ
        K = np.linalg.solve(S, PHt.T).T  # (nx, nq)
        innov = zz - self._x[m]
        self._x = self._x + K @ innov
        IKH = self._I - K @ self._H
        P = IKH @ P @ IKH.T + K @ self.Rn @ K.T
        self._P = 0.5 * (P + P.T)
        self.last_innovation = innov
        self.last_innovation_cov = S
        return self._x.copy()

    def update_delayed(self, z: ArrayLike, delay_steps: int) -> FloatArray:
        """Measurement update with ``z (nq,)`` taken ``delay_steps`` predictions ago.

        The filter goes back to its estimate at the measurement's time, updates it, and
        predicts forward again with the stored inputs, so the result is what timely
        filtering would have given (without the measurements still in flight). Returns the
        new current estimate ``(nx,)``. ``delay_steps = 0`` is :meth:`update`.
        """
        if isinstance(delay_steps, bool) or not isinstance(delay_steps, (int, np.integer)):
            raise TypeError(f"delay_steps must be an int, got {type(delay_steps).__name__}")
        d = int(delay_steps)
        if d == 0:
            return self.update(z)
        if not 0 < d <= len(self._past):
            raise ValueError(
                f"delay_steps must be in [0, {len(self._past)}] (the predictions kept, "
                f"max_delay_steps={self.max_delay_steps}), got {delay_steps}"
            )
        replay = [self._past.pop() for _ in range(d)][::-1]
        self._x, self._P, _ = replay[0]
        self.update(z)
        for _, _, u in replay:
            self.predict(u)
        return self._x.copy()

    def filter(self, z: ArrayLike | None, u_prev: ArrayLike) -> FloatArray:
        """``predict(u_prev)`` then ``update(z)`` (only predict when ``z`` is None, a lost
        measurement); returns the estimate ``(nx,)``."""
        self.predict(u_prev)
        if z is None:
            return self._x.copy()
        return self.update(z)

    def nees(self, x_true: ArrayLike, indices: ArrayLike | None = None) -> float:
        """Normalized estimation error squared ``eᵀ P⁻¹ e`` (optionally on a sub-vector)."""
        e = _vector("x_true", x_true, self._nx, self.layout) - self._x
        if indices is None:
            return float(e @ np.linalg.solve(self._P, e))
        idx = np.asarray(indices, dtype=np.intp)
        Ps = self._P[np.ix_(idx, idx)]
        es = e[idx]
        return float(es @ np.linalg.solve(Ps, es))

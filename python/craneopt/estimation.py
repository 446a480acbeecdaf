"""Extended Kalman filter on the discrete crane (the midpoint VI as the process model).

State ``x = [xm, ym, xr, r, pxm, pym, vxr, vr]`` (8), input ``u = [xr, r]`` (2) -- the
discrete-system view of ``docs/model_spec.md`` §3. The process model is ``x_{k+1} = vi.step(x_k, u_k) + w_k``
with ``w_k ~ N(0, Qn)``; its Jacobian is ``A = vi.linearize(x_k, u_k)[0]`` (the exact
derivative of the step). The measurement is the four configurations with noise,
``z_k = H x_k + v_k``, ``H = [I4 0]``, ``v_k ~ N(0, Rn)``.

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

__all__ = ["ExtendedKalmanFilter", "process_noise", "MEASUREMENT_MATRIX"]

FloatArray = NDArray[np.float64]

#: ``H = [I4 0]`` (4, 8): the measured configurations.
MEASUREMENT_MATRIX: FloatArray = np.hstack([np.eye(4), np.zeros((4, 4))])
MEASUREMENT_MATRIX.setflags(write=False)


def _matrix(name: str, value: ArrayLike, n: int, *, positive_definite: bool) -> FloatArray:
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


def _vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def process_noise(
    dt: float,
    sigma_position: float = 1e-4,
    sigma_momentum: float = 1e-4,
    sigma_robot: float = 1e-5,
) -> FloatArray:
    """A process-noise covariance ``Qn (8, 8)`` for one step of length ``dt`` [s].

    Independent disturbances of std ``sigma_position`` [m] on (xm, ym) and
    ``sigma_momentum`` [kg·m/s] on (pxm, pym); a disturbance of std ``sigma_robot`` [m] on the
    robot configuration (xr, r) enters the kinematic velocities as ``w/dt`` (fully
    correlated), consistently with ``v_{k+1} = (q_k(k+1) − q_k(k))/dt``.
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
    Qn = np.zeros((8, 8))
    Qn[0, 0] = Qn[1, 1] = float(sigma_position) ** 2
    Qn[4, 4] = Qn[5, 5] = float(sigma_momentum) ** 2
    sk2 = float(sigma_robot) ** 2
    for i in (2, 3):
        Qn[i, i] = sk2
        Qn[i + 4, i + 4] = sk2 / h**2
        Qn[i, i + 4] = Qn[i + 4, i] = sk2 / h
    return Qn


class ExtendedKalmanFilter:
    """EKF with the VI step as prediction and the VI linearization as Jacobian.

    Parameters
    ----------
    vi
        A :class:`craneopt.MidpointVI` (anything with ``step(x, u) -> (8,)`` and
        ``linearize(x, u) -> (A (8, 8), B (8, 2))``).
    Qn
        Process-noise covariance ``(8, 8)`` (or ``(8,)`` diagonal), positive semidefinite.
    Rn
        Measurement-noise covariance ``(4, 4)`` (or ``(4,)`` diagonal) of the configuration
        measurement [m²], positive definite.
    x0
        Initial estimate ``(8,)``.
    P0
        Initial covariance ``(8, 8)`` (or ``(8,)``); default ``Qn + diag(Rn, 0)`` made
        positive definite with a 1e-12 floor.
    max_delay_steps
        How many periods back a delayed measurement may have been taken
        (:meth:`update_delayed`); the filter keeps that many past estimates and inputs.

    Use: ``predict(u)`` over a period, then ``update(z)`` with the configuration measurement
    at the period's end; ``filter(z, u_prev)`` does both (``z = None``: the measurement was
    lost, only predict). A measurement taken ``d`` periods ago goes to
    ``update_delayed(z, d)``. ``x`` (8,) and ``P`` (8, 8) are the current estimate and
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
        self.Qn: FloatArray = _matrix("Qn", Qn, 8, positive_definite=False)
        self.Rn: FloatArray = _matrix("Rn", Rn, 4, positive_definite=True)
        self._x: FloatArray = _vector("x0", x0, 8).copy()
        if P0 is None:
            P = self.Qn.copy()
            P[:4, :4] += self.Rn
            P += 1e-12 * np.eye(8)
            self._P: FloatArray = P
        else:
            self._P = _matrix("P0", P0, 8, positive_definite=False)
        self._H = MEASUREMENT_MATRIX
        self._I8 = np.eye(8)
        self.last_innovation: FloatArray = np.zeros(4)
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
        """Current estimate ``(8,)`` (a copy)."""
        return self._x.copy()

    @property
    def P(self) -> FloatArray:
        """Current covariance ``(8, 8)`` (a copy)."""
        return self._P.copy()

    def reset(self, x0: ArrayLike, P0: ArrayLike) -> None:
        """Restart from estimate ``x0 (8,)`` with covariance ``P0 (8, 8)``."""
        self._x = _vector("x0", x0, 8).copy()
        self._P = _matrix("P0", P0, 8, positive_definite=False)
        self._past.clear()

    def predict(self, u: ArrayLike) -> FloatArray:
        """Time update over one period with input ``u (2,)``: returns the prior ``(8,)``.

        ``x⁻ = vi.step(x, u)``, ``P⁻ = A P Aᵀ + Qn`` with ``A = vi.linearize(x, u)[0]``.
        """
        uu = np.array(u, dtype=np.float64)
        if self.max_delay_steps:
            self._past.append((self._x, self._P, uu))
        A, _ = self.vi.linearize(self._x, uu)
        self._x = np.asarray(self.vi.step(self._x, uu), dtype=np.float64)
        P = A @ self._P @ A.T + self.Qn
        self._P = 0.5 * (P + P.T)
        return self._x.copy()

    def update(self, z: ArrayLike) -> FloatArray:
        """Measurement update with ``z (4,)`` = measured ``[xm, ym, xr, r]`` [m].

        Returns the posterior ``(8,)``. Joseph form: ``P = (I − K H) P (I − K H)ᵀ + K Rn Kᵀ``.
        """
        zz = _vector("z", z, 4)
        P = self._P
        S = P[:4, :4] + self.Rn  # H P Hᵀ + Rn
        PHt = P[:, :4]  # P Hᵀ
        K = np.linalg.solve(S, PHt.T).T  # (8, 4)
        innov = zz - self._x[:4]
        self._x = self._x + K @ innov
        IKH = self._I8 - K @ self._H
        P = IKH @ P @ IKH.T + K @ self.Rn @ K.T
        self._P = 0.5 * (P + P.T)
        self.last_innovation = innov
        self.last_innovation_cov = S
        return self._x.copy()

    def update_delayed(self, z: ArrayLike, delay_steps: int) -> FloatArray:
        """Measurement update with ``z (4,)`` taken ``delay_steps`` predictions ago.

        The filter goes back to its estimate at the measurement's time, updates it, and
        predicts forward again with the stored inputs, so the result is what timely
        filtering would have given (without the measurements still in flight). Returns the
        new current estimate ``(8,)``. ``delay_steps = 0`` is :meth:`update`.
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
        measurement); returns the estimate ``(8,)``."""
        self.predict(u_prev)
        if z is None:
            return self._x.copy()
        return self.update(z)

    def nees(self, x_true: ArrayLike, indices: ArrayLike | None = None) -> float:
        """Normalized estimation error squared ``eᵀ P⁻¹ e`` (optionally on a sub-vector)."""
        e = _vector("x_true", x_true, 8) - self._x
        if indices is None:
            return float(e @ np.linalg.solve(self._P, e))
        idx = np.asarray(indices, dtype=np.intp)
        Ps = self._P[np.ix_(idx, idx)]
        es = e[idx]
        return float(es @ np.linalg.solve(Ps, es))

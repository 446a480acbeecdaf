"""The explicit integrators (:class:`craneopt.RK4`, :class:`craneopt.ExplicitEuler`) as the
controller's model inside the closed loop of :func:`craneopt.simulate_rhc`.

The plant, the estimator and the metrics keep the crane's state layout
(``[xm, ym, xr, r, pxm, pym, vxr, vr]`` planar, ``[xm, ym, zm, xr, yr, r, pxm, pym, pzm,
vxr, vyr, vr]`` spatial); a controller on an explicit integrator sees its own minimal state
(``[theta, omega, xr, r, vxr, vr]`` planar, ``[a, b, wa, wb, xr, yr, r, vxr, vyr, vr]``
spatial), obtained from the crane state by the model's ``state_from_output`` (the inverse of
its tracking output on the constraint manifold: the direction of the string, the mass
velocity normal to it and the kinematic components). Its cost, weights and reference rows
are those of the crane state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: The controller models of ``simulate_rhc(..., integrator=...)``.
INTEGRATORS: tuple[str, ...] = ("vi", "rk4", "euler")


def controller_model(crane: Any, integrator: str, dt: float, substeps: int = 1) -> Any:
    """The controller's discrete model of ``crane`` at period ``dt`` [s]: a
    :class:`craneopt.MidpointVI` (``"vi"``), :class:`craneopt.RK4` (``"rk4"``) or
    :class:`craneopt.ExplicitEuler` (``"euler"``) with ``substeps`` scheme steps per period
    (explicit integrators of the built-in cranes, :class:`craneopt.PlanarCrane` and
    :class:`craneopt.SpatialCrane`, only: a frames system has no minimal-coordinate
    model)."""
    from . import _core as core

    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    if integrator == "vi":
        return core.MidpointVI(crane, dt=dt)
    if not isinstance(crane, (core.PlanarCrane, core.SpatialCrane)):
        raise ValueError(
            f"integrator={integrator!r}: the explicit integrators model the built-in cranes "
            f"(PlanarCrane, SpatialCrane) only, got a {type(crane).__name__} (use "
            f"integrator='vi')"
        )
    cls = core.RK4 if integrator == "rk4" else core.ExplicitEuler
    return cls(crane, dt, substeps)


class MinimalStateController:
    """A :class:`craneopt.RecedingHorizonController` on an explicit integrator ``model``,
    called with crane states: ``step(x_est (ny,), X_ref_window (N+1, ny), U_ref_window
    (N, nu), u_now)`` passes ``model.state_from_output(x_est)`` (nx,) on (planar: ny = 8,
    nx = 6; spatial: ny = 12, nx = 10). Every other attribute is the
    controller's (``last_solution``, ``last_fallback``, ``horizon_steps``, ...)."""

    def __init__(self, controller: Any, model: Any) -> None:
        self.controller = controller
        #: The controller's model (its ``state_from_output`` maps crane states).
        self.output_model = model

    def step(
        self,
        x_est: ArrayLike,
        X_ref_window: ArrayLike,
        U_ref_window: ArrayLike,
        u_now: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """The controller's next input (nu,) from the crane state estimate ``x_est`` (ny,)."""
        x = self.output_model.state_from_output(np.asarray(x_est, dtype=np.float64))
        out: NDArray[np.float64] = self.controller.step(x, X_ref_window, U_ref_window, u_now)
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.controller, name)

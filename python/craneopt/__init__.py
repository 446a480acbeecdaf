"""craneopt: real-time trajectory generation and receding-horizon control with discrete mechanics.

The compiled core (``craneopt._core``, Rust) provides the models, the midpoint variational
integrator with exact linearizations, and discrete LQR; the Python modules build the
references, simulations and figures on top of it.
"""

from ._core import (
    ConvergenceError,
    CraneoptError,
    LqrError,
    MidpointVI,
    PlanarCrane,
    StepInfo,
    __version__,
    dare,
    tv_lqr,
)

__all__ = [
    "ConvergenceError",
    "CraneoptError",
    "LqrError",
    "MidpointVI",
    "PlanarCrane",
    "StepInfo",
    "__version__",
    "dare",
    "tv_lqr",
]

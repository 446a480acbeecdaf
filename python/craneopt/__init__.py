"""craneopt: real-time trajectory generation and receding-horizon control with discrete mechanics.

The compiled core (``craneopt._core``, Rust) provides the models, the midpoint variational
integrator with exact linearizations, and discrete LQR; the Python modules build the
references, simulations and figures on top of it.
"""

from ._core import (
    ConvergenceError,
    CraneoptError,
    LqrError,
    IterationRecord,
    MidpointVI,
    PlanarCrane,
    RecedingHorizonController,
    Solution,
    Status,
    StepInfo,
    __version__,
    dare,
    optimize,
    tv_lqr,
)

__all__ = [
    "ConvergenceError",
    "CraneoptError",
    "LqrError",
    "IterationRecord",
    "MidpointVI",
    "PlanarCrane",
    "RecedingHorizonController",
    "Solution",
    "Status",
    "StepInfo",
    "__version__",
    "dare",
    "optimize",
    "tv_lqr",
]

# pure-Python simulation layer (references, continuous plant, EKF, closed loop)
from .estimation import ExtendedKalmanFilter, process_noise  # noqa: E402
from .plant import ContinuousCrane  # noqa: E402
from .reference import ReferenceUnavailableError, StreamingReference, Superellipse  # noqa: E402
from .simulate import SimulationResult, run_closed_loop, simulate_rhc  # noqa: E402

__all__ += [
    "ContinuousCrane",
    "ExtendedKalmanFilter",
    "ReferenceUnavailableError",
    "SimulationResult",
    "StreamingReference",
    "Superellipse",
    "process_noise",
    "run_closed_loop",
    "simulate_rhc",
]

"""craneopt: real-time trajectory generation and receding-horizon control with discrete mechanics."""

from ._core import __version__

__all__ = ["__version__"]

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

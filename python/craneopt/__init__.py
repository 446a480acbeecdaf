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

# figures, animation, sweep driver, interactive loop (matplotlib is imported lazily)
from .animation import animate_crane  # noqa: E402
from .interactive import StreamingLoop, run_points  # noqa: E402
from .plotting import (  # noqa: E402
    plot_convergence,
    plot_cost_and_time_vs_horizon,
    plot_path,
    plot_tracking,
)
from .sweep import SweepRow, run_sweep  # noqa: E402

__all__ += [
    "SweepRow",
    "StreamingLoop",
    "animate_crane",
    "plot_convergence",
    "plot_cost_and_time_vs_horizon",
    "plot_path",
    "plot_tracking",
    "run_points",
    "run_sweep",
]

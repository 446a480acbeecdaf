"""craneopt: real-time trajectory generation and receding-horizon control with discrete mechanics.

The compiled core (``craneopt._core``, Rust) provides the models, the midpoint variational
integrator with exact linearizations, discrete LQR, the projection-based optimizer and the
receding-horizon controller. The Python modules build references, simulations, state
estimation, figures and the command line on top of it, for any system: sizes and the
meaning of the state come from the system (:mod:`craneopt.systems`).

Only numpy is required. The optional dependencies load when first used: scipy for the
continuous plant (``pip install 'craneopt[sim]'``), matplotlib for figures, the animation
and the interactive window (``craneopt[plot]``), tqdm for progress bars; a missing one
raises ``ImportError`` naming the extra.
"""

from . import frames as frames  # user-defined systems (numpy only)
from ._core import (
    RK4,
    ConvergenceError,
    CraneoptError,
    ExplicitEuler,
    IterationRecord,
    Limits,
    LqrError,
    MidpointVI,
    PlanarCrane,
    RecedingHorizonController,
    Solution,
    SpatialCrane,
    Status,
    StepInfo,
    __version__,
    dare,
    optimize,
    tv_lqr,
)
from .animation import animate_crane
from .estimation import ExtendedKalmanFilter, process_noise
from .interactive import StreamingLoop, run_points
from .plant import ContinuousCrane
from .plotting import plot_convergence, plot_cost_and_time_vs_horizon, plot_path, plot_tracking
from .reference import Lissajous3D, ReferenceUnavailableError, StreamingReference, Superellipse
from .simulate import SimulationResult, run_closed_loop, simulate_rhc
from .studies import MonteCarloRow, run_monte_carlo
from .sweep import SweepRow, run_sweep

__all__ = [
    "ContinuousCrane",
    "ConvergenceError",
    "CraneoptError",
    "ExplicitEuler",
    "ExtendedKalmanFilter",
    "IterationRecord",
    "Limits",
    "Lissajous3D",
    "LqrError",
    "MidpointVI",
    "MonteCarloRow",
    "PlanarCrane",
    "RK4",
    "RecedingHorizonController",
    "ReferenceUnavailableError",
    "SimulationResult",
    "Solution",
    "SpatialCrane",
    "Status",
    "StepInfo",
    "StreamingLoop",
    "StreamingReference",
    "Superellipse",
    "SweepRow",
    "__version__",
    "animate_crane",
    "dare",
    "optimize",
    "plot_convergence",
    "plot_cost_and_time_vs_horizon",
    "plot_path",
    "plot_tracking",
    "process_noise",
    "run_closed_loop",
    "run_monte_carlo",
    "run_points",
    "run_sweep",
    "simulate_rhc",
    "tv_lqr",
]

"""Studies that outgrow one core: sweeps and Monte-Carlo robustness on parallel executors.

:func:`map_cases` runs independent cases serially, on a ``concurrent.futures`` executor or
a ``dask.distributed.Client`` (results in case order); :func:`run_monte_carlo` runs closed
loops whose plant differs from the controller's model and tabulates them.
"""

from __future__ import annotations

from .executors import (
    WORKER_ENV,
    SchedulerUnreachableError,
    is_dask_client,
    map_cases,
    open_executor,
    process_pool,
)
from .montecarlo import (
    BIND_TOL,
    TIMING_FIELDS,
    Distribution,
    DistributionError,
    Fixed,
    MonteCarloRow,
    Normal,
    Uniform,
    draw_cases,
    limit_record,
    plot_robustness,
    run_monte_carlo,
    write_table_csv,
    write_table_parquet,
)

__all__ = [
    "SchedulerUnreachableError",
    "is_dask_client",
    "map_cases",
    "open_executor",
    "process_pool",
    "WORKER_ENV",
    "BIND_TOL",
    "TIMING_FIELDS",
    "Distribution",
    "DistributionError",
    "Fixed",
    "MonteCarloRow",
    "Normal",
    "Uniform",
    "draw_cases",
    "limit_record",
    "plot_robustness",
    "run_monte_carlo",
    "write_table_csv",
    "write_table_parquet",
]

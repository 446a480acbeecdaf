"""Run independent cases serially, on a ``concurrent.futures`` executor or a dask cluster.

:func:`map_cases` is the one dispatch point of the studies: it submits ``fn(case)`` for every
case, reports progress as cases finish (in completion order) and returns the results in case
order, so a study's output does not depend on where or in which order its cases ran.
:func:`open_executor` builds the executor the CLI asks for (a local process pool,
:func:`craneopt.studies.process_pool`, a dask scheduler at an address, or a dask ``LocalCluster``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .._optional import require

__all__ = [
    "SchedulerUnreachableError",
    "WORKER_ENV",
    "is_dask_client",
    "map_cases",
    "open_executor",
    "process_pool",
]

class SchedulerUnreachableError(ConnectionError):
    """The dask ``scheduler`` address could not be reached within the timeout."""


def is_dask_client(executor: object) -> bool:
    """True for a ``dask.distributed.Client`` (checked without importing dask)."""
    t = type(executor)
    return t.__name__ == "Client" and t.__module__.split(".")[0] == "distributed"


class _Progress:
    """A progress line per finished case (tqdm when installed)."""

    def __init__(self, total: int, desc: str, enabled: bool) -> None:
        self.total, self.desc, self.done = total, desc, 0
        self.bar: Any = None
        if enabled:
            try:
                tqdm = importlib.import_module("tqdm").tqdm
                self.bar = tqdm(total=total, desc=desc, leave=True, dynamic_ncols=True)
            except ImportError:
                self.bar = False
        self.enabled = enabled

    def tick(self, index: int) -> None:
        self.done += 1
        if not self.enabled:
            return
        if self.bar:
            self.bar.update(1)
        else:
            print(f"{self.desc} [{self.done}/{self.total}] case {index}", file=sys.stderr,
                  flush=True)

    def close(self) -> None:
        if self.bar:
            self.bar.close()


def map_cases(
    fn: Callable[[Any], Any],
    cases: Sequence[Any],
    executor: Any = None,
    *,
    progress: bool = False,
    desc: str = "cases",
    cost: Callable[[Any], float] | None = None,
) -> list[Any]:
    """``[fn(c) for c in cases]``, run on ``executor``, in case order.

    Parameters
    ----------
    fn
        A picklable callable (a module-level function or a ``functools.partial`` of one)
        when ``executor`` runs in other processes.
    cases
        The cases; each is pickled to the worker.
    executor
        None (serial, in this process), a ``concurrent.futures.Executor`` or a
        ``dask.distributed.Client``. Anything else raises ``TypeError`` naming ``executor``.
    progress
        Report each case as it finishes (tqdm when installed, else a line on stderr).
    cost
        An estimate of each case's run time (any unit): on an executor the cases are
        submitted longest first (ties in case order), so that the last case to start is a
        short one and the workers finish together (the longest-processing-time rule). Only
        the order of work changes, never the results. Default: case order.

    An exception in a case propagates (the other submitted cases are cancelled).
    """
    if not (executor is None or isinstance(executor, cf.Executor) or is_dask_client(executor)):
        raise TypeError(
            "executor must be None, a concurrent.futures.Executor or a "
            f"dask.distributed.Client, got {type(executor).__name__}"
        )
    items = list(cases)
    order = list(range(len(items)))
    if cost is not None:
        weights = [float(cost(c)) for c in items]
        order.sort(key=lambda i: -weights[i])  # stable: equal costs keep case order
    bar = _Progress(len(items), desc, progress)
    results: list[Any] = [None] * len(items)
    try:
        if executor is None:
            for i, case in enumerate(items):
                results[i] = fn(case)
                bar.tick(i)
        elif isinstance(executor, cf.Executor):
            futures = {executor.submit(fn, items[i]): i for i in order}
            try:
                for fut in cf.as_completed(futures):
                    i = futures[fut]
                    results[i] = fut.result()
                    bar.tick(i)
            finally:
                for fut in futures:
                    fut.cancel()
        else:
            distributed = require("distributed", "distributed", "a dask executor")
            # dask runs higher priorities first
            dfutures = [executor.submit(fn, items[i], pure=False, priority=len(order) - rank)
                        for rank, i in enumerate(order)]
            index = {f.key: i for f, i in zip(dfutures, order)}
            try:
                for fut in distributed.as_completed(dfutures):
                    i = index[fut.key]
                    results[i] = fut.result()
                    bar.tick(i)
            finally:
                executor.cancel([f for f in dfutures if not f.done()])
    finally:
        bar.close()
    return results


#: Environment of the pool's worker processes: one thread per BLAS/OpenMP library, so two
#: workers on two cores do not oversubscribe them (the cases are single-threaded).
WORKER_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
}


def _own_session() -> int:
    """Make this process the leader of a new session (see :func:`craneopt.studies.process_pool`);
    returns its session id."""
    if hasattr(os, "setsid"):
        with contextlib.suppress(OSError):  # already a session (or group) leader
            os.setsid()
        return os.getsid(0)
    return -1


def _init_worker(own_session: bool) -> None:
    """A new pool worker: its own session (so that Linux's autogroup scheduler gives it a
    share of the CPUs of its own), one BLAS thread, the package imported before its first
    case."""
    if own_session:
        _own_session()
    os.environ.update(WORKER_ENV)
    importlib.import_module("craneopt.simulate")


@contextlib.contextmanager
def process_pool(workers: int, *, own_session: bool = True) -> Iterator[cf.ProcessPoolExecutor]:
    """A ``ProcessPoolExecutor`` of ``workers`` processes set up for the studies (closed on
    exit).

    ``own_session``: each worker starts a session of its own (``os.setsid``). On a Linux
    kernel with autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``, the
    default of most distributions) the CPUs are shared fairly between sessions, not
    processes, so workers left in the caller's session share one session's part of a busy
    machine and run no faster than one process; in sessions of their own each gets its
    part. Such workers do not see the terminal's Ctrl-C, so on ``KeyboardInterrupt`` in the
    ``with`` block (or any exception) the pool's workers are terminated instead of waited
    for. The workers also get :data:`craneopt.studies.WORKER_ENV` and import the package first.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                  initargs=(bool(own_session),))
    try:
        yield pool
    except BaseException:
        # the running cases would otherwise finish first (workers in their own session
        # get no SIGINT from the terminal)
        for proc in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


@contextlib.contextmanager
def open_executor(
    workers: int | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    *,
    timeout_s: float = 10.0,
) -> Iterator[Any]:
    """The executor of a CLI run, closed on exit; at most one option may be given.

    ``workers``: a ``ProcessPoolExecutor`` of that many processes (:func:`craneopt.studies.process_pool`; 1
    or None: serial, yields None); ``scheduler``: a ``dask.distributed.Client`` connected to that address (raises
    :class:`SchedulerUnreachableError` naming it after ``timeout_s`` seconds);
    ``local_cluster``: a dask ``LocalCluster`` of that many single-threaded worker processes,
    each moved to a session of its own like the pool's (a remote ``scheduler``'s workers are
    left as they are).
    """
    given = [n for n, v in (("workers", workers), ("scheduler", scheduler),
                            ("local_cluster", local_cluster)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"give at most one of workers, scheduler, local_cluster; got {given}")
    for name, v in (("workers", workers), ("local_cluster", local_cluster)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ValueError(f"{name} must be an int >= 1, got {v!r}")
    if not (timeout_s > 0):
        raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
    if scheduler is not None:
        distributed = require("distributed", "distributed", "--scheduler")
        try:
            client = distributed.Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as e:
            raise SchedulerUnreachableError(
                f"scheduler {scheduler!r} could not be reached within {timeout_s:g} s "
                f"({type(e).__name__}: {e})"
            ) from e
        with client:
            yield client
    elif local_cluster is not None:
        distributed = require("distributed", "distributed", "a dask LocalCluster")
        with distributed.LocalCluster(
            n_workers=local_cluster, threads_per_worker=1, processes=True,
            dashboard_address=None,
        ) as cluster, distributed.Client(cluster) as client:
            # the local workers in sessions of their own, as the pool's (process_pool)
            client.run(_own_session)
            yield client
    elif workers is not None and workers > 1:
        with process_pool(workers) as pool:
            yield pool
    else:
        yield None

"""Run independent cases serially, on a ``concurrent.futures`` executor or a dask cluster.

:func:`map_cases` is the one dispatch point of the studies: it submits ``fn(case)`` for every
case, reports progress as cases finish (in completion order) and returns the results in case
order, so a study's output does not depend on where or in which order its cases ran.
:func:`open_executor` builds the executor the CLI asks for (a local process pool, a dask
scheduler at an address, or a dask ``LocalCluster``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .._optional import require

__all__ = ["SchedulerUnreachableError", "is_dask_client", "map_cases", "open_executor"]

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

    An exception in a case propagates (the other submitted cases are cancelled).
    """
    if not (executor is None or isinstance(executor, cf.Executor) or is_dask_client(executor)):
        raise TypeError(
            "executor must be None, a concurrent.futures.Executor or a "
            f"dask.distributed.Client, got {type(executor).__name__}"
        )
    items = list(cases)
    bar = _Progress(len(items), desc, progress)
    results: list[Any] = [None] * len(items)
    try:
        if executor is None:
            for i, case in enumerate(items):
                results[i] = fn(case)
                bar.tick(i)
        elif isinstance(executor, cf.Executor):
            futures = {executor.submit(fn, case): i for i, case in enumerate(items)}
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
            dfutures = [executor.submit(fn, case, pure=False) for case in items]
            index = {f.key: i for i, f in enumerate(dfutures)}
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


def _warm_worker() -> None:
    """Import the package in a new worker process before its first case."""
    importlib.import_module("craneopt.simulate")


@contextlib.contextmanager
def open_executor(
    workers: int | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    *,
    timeout_s: float = 10.0,
) -> Iterator[Any]:
    """The executor of a CLI run, closed on exit; at most one option may be given.

    ``workers``: a ``ProcessPoolExecutor`` of that many processes (1 or None: serial, yields
    None); ``scheduler``: a ``dask.distributed.Client`` connected to that address (raises
    :class:`SchedulerUnreachableError` naming it after ``timeout_s`` seconds);
    ``local_cluster``: a dask ``LocalCluster`` of that many single-threaded worker processes.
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
            yield client
    elif workers is not None and workers > 1:
        with cf.ProcessPoolExecutor(max_workers=workers, initializer=_warm_worker) as pool:
            yield pool
    else:
        yield None

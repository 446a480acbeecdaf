"""Horizon sweep driver for the paper's Fig. 2: closed-loop cost and compute time vs horizon.

:func:`run_sweep` runs ``craneopt.simulate_rhc`` once per (frequency, horizon) pair and
summarizes each run as a :class:`SweepRow`; :func:`write_sweep_csv` and
:func:`write_sweep_json` store the rows, :func:`read_sweep_json` reads them back and
:func:`rows_from_reference_runs` turns the trep reference (``rhc_runs.json``) into rows of the
same shape for comparison.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import importlib
import json
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "SweepRow",
    "DEFAULT_HORIZONS_S",
    "horizon_steps_for",
    "summarize_run",
    "run_sweep",
    "write_sweep_csv",
    "write_sweep_json",
    "read_sweep_json",
    "rows_from_reference_runs",
    "resolve_budget",
    "progress_iter",
]

#: Horizon lengths of the default sweep, in seconds (the paper's Fig. 2 spans 0.2 s .. 2 s).
DEFAULT_HORIZONS_S: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0)


@dataclass(frozen=True)
class SweepRow:
    """The summary of one closed-loop run of a horizon sweep.

    ``time_*`` are wall-clock seconds of the optimizer's solve per RHC step
    (``solve_times_s``); ``ctrl_time_*`` of the whole controller call (prediction, initial
    rollout and solve; ``controller_times_s``, NaN when the run does not record it).
    ``feasible`` is True when the mean solve time is below the control period 1/f, and
    ``feasible_max`` when the maximum is. The settings of the run are recorded with it:
    ``plant``, ``tolerance``, ``budget_s`` (None: no budget), ``noise_std`` [m],
    ``estimator`` (None or ``"ekf"``), ``t_final`` [s], ``warm_start``, ``first_input`` and
    the reference's ``targets``.
    """

    freq: float
    horizon_steps: int
    horizon_s: float
    J_norm: float
    rms_error_m: float
    time_mean_s: float
    time_std_s: float
    time_median_s: float
    time_max_s: float
    iterations_mean: float
    iterations_max: int
    n_steps: int
    n_converged: int
    period_s: float
    feasible: bool
    feasible_max: bool
    ctrl_time_mean_s: float = float("nan")
    ctrl_time_max_s: float = float("nan")
    plant: str = "vi"
    tolerance: float = float("nan")
    budget_s: float | None = None
    noise_std: float = 0.0
    t_final: float = float("nan")
    estimator: str | None = None
    warm_start: bool | None = None
    first_input: str | None = None
    targets: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The row as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)


def horizon_steps_for(horizon_s: float, freq: float) -> int:
    """The number of VI steps N of a horizon of ``horizon_s`` seconds at ``freq`` Hz (>= 1)."""
    if not (horizon_s > 0 and math.isfinite(horizon_s)):
        raise ValueError(f"horizon_s must be > 0 and finite, got {horizon_s!r}")
    if not (freq > 0 and math.isfinite(freq)):
        raise ValueError(f"freq must be > 0 and finite, got {freq!r}")
    return max(1, int(round(horizon_s * freq)))


def resolve_budget(budget: str | float | None, freq: float) -> float | None:
    """``None``/``"none"`` -> None, ``"realtime"`` -> the control period 1/f, else seconds."""
    if budget is None:
        return None
    if isinstance(budget, str):
        key = budget.strip().lower()
        if key in ("none", "off", ""):
            return None
        if key in ("realtime", "real-time", "rt", "period"):
            return 1.0 / float(freq)
        try:
            value = float(key)
        except ValueError:
            raise ValueError(
                f"budget must be 'realtime', 'none' or a number of seconds > 0, got {budget!r}"
            ) from None
    else:
        value = float(budget)
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"budget must be > 0 seconds, got {budget!r}")
    return value


def _is_converged(status: Any) -> bool:
    s = str(getattr(status, "name", status)).upper()
    return s.endswith("CONVERGED") and "NOT" not in s


def summarize_run(run: Any, **extra: Any) -> SweepRow:
    """Summarize a ``simulate_rhc`` result as a :class:`SweepRow`.

    ``extra`` fills the bookkeeping fields (``plant``, ``tolerance``, ``budget_s``,
    ``noise_std``, ``t_final``) and may override ``freq``/``horizon_steps``.
    """
    freq = float(extra.pop("freq", run.freq))
    n = int(extra.pop("horizon_steps", run.horizon_steps))
    dt = float(getattr(run, "dt", 1.0 / freq))
    times = np.asarray(run.solve_times_s, dtype=float)
    iters = np.asarray(getattr(run, "iterations", np.zeros(len(times))), dtype=float)
    statuses = list(getattr(run, "statuses", []))
    period = 1.0 / freq
    if times.size:
        mean, std = float(times.mean()), float(times.std())
        med, mx = float(np.median(times)), float(times.max())
    else:
        mean = std = med = mx = float("nan")
    ctrl = getattr(run, "controller_times_s", None)
    if ctrl is not None and len(ctrl):
        extra.setdefault("ctrl_time_mean_s", float(np.mean(ctrl)))
        extra.setdefault("ctrl_time_max_s", float(np.max(ctrl)))
    for key in ("plant", "budget_s", "noise_std", "estimator", "warm_start", "first_input",
                "targets"):
        if key not in extra and hasattr(run, key):
            extra[key] = getattr(run, key)
    return SweepRow(
        freq=freq,
        horizon_steps=n,
        horizon_s=n * dt,
        J_norm=float(run.J_norm),
        rms_error_m=float(run.rms_error_m),
        time_mean_s=mean,
        time_std_s=std,
        time_median_s=med,
        time_max_s=mx,
        iterations_mean=float(iters.mean()) if iters.size else float("nan"),
        iterations_max=int(iters.max()) if iters.size else 0,
        n_steps=int(len(times)),
        n_converged=sum(_is_converged(s) for s in statuses),
        period_s=period,
        feasible=bool(mean < period),
        feasible_max=bool(mx < period),
        **extra,
    )


def progress_iter(
    items: Sequence[Any], *, desc: str = "", enabled: bool = True
) -> Iterator[Any]:
    """Iterate with a progress bar: tqdm when installed, else a plain line per item on stderr."""
    if not enabled:
        yield from items
        return
    try:
        tqdm = importlib.import_module("tqdm").tqdm
    except ImportError:
        import sys

        total = len(items)
        for i, item in enumerate(items, 1):
            print(f"{desc} [{i}/{total}] {item}", file=sys.stderr, flush=True)
            yield item
        return
    yield from tqdm(items, desc=desc, leave=True, dynamic_ncols=True)


def run_sweep(
    crane: Any,
    ref: Any,
    freqs: Iterable[float] = (10.0, 30.0),
    horizons_s: Iterable[float] = DEFAULT_HORIZONS_S,
    tolerance: float = 1e-6,
    plant: str = "vi",
    budget_s: str | float | None = None,
    noise_std: float = 0.0,
    t_final: float = 10.0,
    progress: bool = False,
    *,
    simulate: Callable[..., Any] | None = None,
    on_run: Callable[[SweepRow, Any], None] | None = None,
    executor: Any = None,
    **sim_kwargs: Any,
) -> list[SweepRow]:
    """Run the closed loop for every (frequency, horizon) pair and summarize each run.

    Parameters
    ----------
    crane, ref:
        The model and the reference (``craneopt.PlanarCrane``, ``craneopt.Superellipse``).
    freqs:
        Control frequencies in Hz.
    horizons_s:
        Horizon lengths in seconds; N = round(horizon_s · f), at least 1. Duplicate N at a
        frequency are run once.
    tolerance, plant, noise_std, t_final:
        Passed to ``simulate_rhc``.
    budget_s:
        ``None`` (no limit), ``"realtime"`` (the period 1/f of each frequency) or seconds.
    progress:
        Show a progress bar over the runs (tqdm if installed).
    simulate:
        The simulation function (default ``craneopt.simulate_rhc``); tests inject fakes.
    on_run:
        Called with ``(row, result)`` after each run (for example to keep the results); with
        an ``executor``, in this process, in case order, once all runs are done.
    executor:
        None (serial), a ``concurrent.futures.Executor`` (e.g. a ``ProcessPoolExecutor``) or
        a ``dask.distributed.Client`` (:func:`craneopt.studies.map_cases`): the runs go to its
        workers (``simulate``, ``crane`` and ``ref`` must pickle); the rows are those of the
        serial run, in the same order (up to the measured times).
    sim_kwargs:
        Further keyword arguments of ``simulate_rhc`` (``Q``, ``R``, ``warm_start``, ...).

    Returns
    -------
    The rows, ordered by frequency and horizon.
    """
    if simulate is None:
        from . import simulate as _sim_mod

        simulate = _sim_mod.simulate_rhc
    freq_list = [float(f) for f in freqs]
    hor_list = [float(h) for h in horizons_s]
    if not freq_list:
        raise ValueError("freqs must contain at least one frequency, got none")
    if not hor_list:
        raise ValueError("horizons_s must contain at least one horizon, got none")
    tasks: list[tuple[float, int]] = []
    for f in freq_list:
        seen: set[int] = set()
        for h in sorted(hor_list):
            n = horizon_steps_for(h, f)
            if n not in seen:
                seen.add(n)
                tasks.append((f, n))
    from .studies.executors import map_cases

    fn = functools.partial(
        _sweep_case, simulate, crane, ref, on_run is not None,
        dict(tolerance=tolerance, plant=plant, budget_s=budget_s, noise_std=noise_std,
             t_final=t_final),
        sim_kwargs,
    )
    rows: list[SweepRow] = []
    if executor is None:  # serial: on_run sees each run as soon as it is done
        for task in progress_iter(tasks, desc="sweep", enabled=progress):
            row, run = fn(task)
            rows.append(row)
            if on_run is not None:
                on_run(row, run)
        return rows
    if plant == "continuous":
        # import the plant's integrator here, so that workers forked from now on have it
        with contextlib.suppress(ImportError):  # reported by the first case
            importlib.import_module("scipy.integrate")
    cost = functools.partial(_case_cost, _periods_for(t_final), plant)
    for row, run in map_cases(fn, tasks, executor, progress=progress, desc="sweep", cost=cost):
        rows.append(row)
        if on_run is not None:
            on_run(row, run)
    return rows


def _periods_for(t_final: float) -> Callable[[float], int]:
    """``freq -> L``, the number of control periods of a run of ``t_final`` seconds (a
    guess of 1 s when ``t_final`` is not a valid time: the run reports it)."""
    try:
        tf = float(t_final)
    except (TypeError, ValueError):
        tf = 1.0
    if not (math.isfinite(tf) and tf > 0):
        tf = 1.0
    return lambda f: int(tf * f) + 1


def _case_cost(periods: Callable[[float], int], plant: str, task: tuple[float, int]) -> float:
    """A run-time estimate of one sweep case, for the order of submission only: per period,
    the plant (a continuous period costs about as much as an optimizer iteration over 30
    stages, a VI period's bookkeeping about 10) plus the solve, linear in N."""
    f, n = task
    return periods(f) * ((30.0 if plant == "continuous" else 10.0) + n)


def _sweep_case(
    simulate: Callable[..., Any],
    crane: Any,
    ref: Any,
    keep_run: bool,
    settings: dict[str, Any],
    sim_kwargs: dict[str, Any],
    task: tuple[float, int],
) -> tuple[SweepRow, Any]:
    """One (frequency, horizon) run of :func:`run_sweep` (module level: it pickles)."""
    f, n = task
    b = resolve_budget(settings["budget_s"], f)
    tolerance, plant = settings["tolerance"], settings["plant"]
    noise_std, t_final = settings["noise_std"], settings["t_final"]
    run = simulate(
        crane, ref, freq=f, horizon_steps=n, tolerance=tolerance, plant=plant,
        budget_s=b, t_final=t_final, noise_std=noise_std, **sim_kwargs,
    )
    row = summarize_run(
        run, freq=f, horizon_steps=n, plant=plant, tolerance=float(tolerance),
        budget_s=b, noise_std=float(noise_std), t_final=float(t_final),
    )
    return row, (run if keep_run else None)


_CSV_FIELDS = [f.name for f in dataclasses.fields(SweepRow)]


def write_sweep_csv(rows: Iterable[SweepRow], path: str | Path) -> Path:
    """Write the rows as CSV (one header line, one line per row); returns the path.

    A setting that is None is written ``none`` (no budget, no estimator), so every row states
    its budget, noise level and estimator.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=_CSV_FIELDS)
        w.writeheader()
        for row in rows:
            w.writerow({k: ("none" if v is None else v) for k, v in row.as_dict().items()})
    return p


def _json_safe(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_sweep_json(
    rows: Iterable[SweepRow], path: str | Path, meta: Mapping[str, Any] | None = None
) -> Path:
    """Write ``{"meta": ..., "rows": [...]}`` as JSON (NaN/inf become null); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "meta": dict(meta or {}),
        "rows": [{k: _json_safe(v) for k, v in r.as_dict().items()} for r in rows],
    }
    p.write_text(json.dumps(doc, indent=1) + "\n")
    return p


def _row_from_mapping(d: Mapping[str, Any]) -> SweepRow:
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(SweepRow):
        if f.name in d:
            v = d[f.name]
            if v is None and f.type in ("float", float):  # a non-finite float in the JSON
                v = float("nan")
            kw[f.name] = v
    return SweepRow(**kw)


def read_sweep_json(path: str | Path) -> list[SweepRow]:
    """Read rows written by :func:`write_sweep_json`."""
    doc = json.loads(Path(path).read_text())
    return [_row_from_mapping(d) for d in doc["rows"]]


def rows_from_reference_runs(
    runs: str | Path | Mapping[str, Any],
    *,
    tolerance: float | None = 1e-6,
    realtime_cutoff: bool = False,
    timing: str = "opt",
) -> list[SweepRow]:
    """Rows of the trep reference ``rhc_runs.json`` (or its parsed dict).

    Parameters
    ----------
    tolerance:
        Keep only runs with this descent tolerance (None: all).
    realtime_cutoff:
        Keep runs with this value of ``realtime_cutoff``.
    timing:
        Which timing of ``timing_ms`` to use: ``"opt"`` (wall time of the optimizer loop),
        ``"total"``, ``"cpu_opt"`` or ``"cpu_total"``.
    """
    doc: Mapping[str, Any]
    if isinstance(runs, (str, Path)):
        doc = json.loads(Path(runs).read_text())
    else:
        doc = runs
    rows: list[SweepRow] = []
    for r in doc["runs"]:
        if tolerance is not None and not math.isclose(float(r["descent_tolerance"]), tolerance):
            continue
        if bool(r.get("realtime_cutoff", False)) != realtime_cutoff:
            continue
        tm = r["timing_ms"]
        freq = float(r["freq"])
        mean = float(tm[f"{timing}_mean"]) * 1e-3
        mx = float(tm[f"{timing}_max"]) * 1e-3
        med = tm.get(f"{timing}_median")
        its = r.get("iterations_stats", {})
        X = np.asarray(r["X"], dtype=float)
        rows.append(
            SweepRow(
                freq=freq,
                horizon_steps=int(r["nsteps"]),
                horizon_s=float(r["horizon_s"]),
                J_norm=float(r["J_norm"]),
                rms_error_m=float("nan"),
                time_mean_s=mean,
                time_std_s=float(tm[f"{timing}_std"]) * 1e-3,
                time_median_s=float(med) * 1e-3 if med is not None else float("nan"),
                time_max_s=mx,
                iterations_mean=float(its.get("mean", float("nan"))),
                iterations_max=int(its.get("max", 0)),
                n_steps=int(r.get("M", len(X) - 1)),
                n_converged=int(r.get("M", 0)) - int(r.get("n_not_done", 0)),
                period_s=1.0 / freq,
                feasible=bool(mean < 1.0 / freq),
                feasible_max=bool(mx < 1.0 / freq),
                plant="trep-vi",
                tolerance=float(r["descent_tolerance"]),
                budget_s=None,
                noise_std=0.0,
                t_final=10.0,
            )
        )
    rows.sort(key=lambda row: (row.freq, row.horizon_s))
    return rows

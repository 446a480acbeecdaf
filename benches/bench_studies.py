#!/usr/bin/env python3
"""Parallel studies: the Fig. 2 sweep on the continuous plant, serial vs worker processes,
and a Monte-Carlo of many closed loops on worker processes.

Sweep: ``run_sweep`` at 10 Hz and 30 Hz over the default horizons (0.2 .. 2 s, 14 closed
loops of 10 s) on ``plant="continuous"``, serially and on a ``ProcessPoolExecutor`` (or a
dask ``LocalCluster`` with ``--dask``) of ``--workers`` processes; the rows are checked to
be the serial ones (up to the measured times) before the ratio is reported. The worker
processes are started and warmed (imports, one short loop) before the clock, as the serial
process is (a long study pays that once). Monte-Carlo: ``run_monte_carlo`` of
``--runs`` loops (mass and damping ±50 %, noise ≤ 5 mm, dropouts ≤ 20 %, 10 Hz, N = 10,
10 s on the VI plant) on the same workers.

Usage::

    python benches/bench_studies.py                 # 2 workers, 200 Monte-Carlo runs
    python benches/bench_studies.py --quick         # 2 s loops, 40 runs
    python benches/bench_studies.py --dask --json out/bench_studies.json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time
from collections.abc import Iterator
from typing import Any

from craneopt import PlanarCrane, Superellipse, run_sweep
from craneopt.studies import (
    TIMING_FIELDS,
    Uniform,
    open_executor,
    process_pool,
    run_monte_carlo,
)

SWEEP_TIMES = {"time_mean_s", "time_std_s", "time_median_s", "time_max_s",
               "ctrl_time_mean_s", "ctrl_time_max_s", "feasible", "feasible_max"}


@contextlib.contextmanager
def executor(workers: int, dask: bool, same_session: bool) -> Iterator[Any]:
    if dask:  # the CLI's --local-cluster (workers in sessions of their own)
        with open_executor(local_cluster=workers) as client:
            yield client
    else:  # the CLI's pool (craneopt.studies.process_pool)
        with process_pool(workers, own_session=not same_session) as pool:
            yield pool


def warm(_: int) -> float:
    """Import the package and run one short loop in a worker (outside the timings)."""
    t0 = time.perf_counter()
    run_sweep(PlanarCrane(), Superellipse(), freqs=(10.0,), horizons_s=(0.2,),
              plant="continuous", t_final=0.5)
    time.sleep(0.2)  # keep this worker busy so the next warm-up goes to another one
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--dask", action="store_true", help="a dask LocalCluster, not a pool")
    ap.add_argument("--repeat", type=int, default=3,
                    help="serial/parallel sweep pairs (default: 3; the ratio is per pair)")
    ap.add_argument("--same-session", action="store_true",
                    help="pool workers in the caller's session (the old pool; see "
                         "craneopt.studies.process_pool)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    t_final = 2.0 if a.quick else 10.0
    runs = a.runs or (40 if a.quick else 200)
    crane, ref = PlanarCrane(), Superellipse()
    kw: dict[str, Any] = dict(freqs=(10.0, 30.0), plant="continuous", t_final=t_final)
    out: dict[str, Any] = {"workers": a.workers, "dask": a.dask, "t_final": t_final,
                           "cpus": os.cpu_count(), "load_before": os.getloadavg()}

    # warm the caches (imports, the first solve) outside the timings
    run_sweep(crane, ref, freqs=(10.0,), horizons_s=(0.2,), plant="continuous", t_final=0.5)

    def key(r: Any) -> dict[str, Any]:
        return {k: v for k, v in r.as_dict().items() if k not in SWEEP_TIMES}

    serial_s: list[float] = []
    par_s: list[float] = []
    with executor(a.workers, a.dask, a.same_session) as ex:
        # start and warm every worker process before the clock (a long study pays it once)
        if a.dask:
            ex.gather(ex.map(warm, range(2 * a.workers), pure=False))
        else:
            list(ex.map(warm, range(2 * a.workers)))
        for _ in range(a.repeat):  # serial and parallel back to back: in-run ratios
            t0 = time.perf_counter()
            serial = run_sweep(crane, ref, **kw)
            serial_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            par = run_sweep(crane, ref, executor=ex, **kw)
            par_s.append(time.perf_counter() - t0)
            assert [key(r) for r in par] == [key(r) for r in serial], "rows differ from serial"
        mc: dict[str, Any] = dict(
            mass_scale=Uniform(0.5, 1.5), damping_scale=Uniform(0.5, 1.5),
            noise_std=Uniform(0.0, 0.005), dropout_rate=Uniform(0.0, 0.2), seed=0,
            t_final=t_final)
        t0 = time.perf_counter()
        rows = run_monte_carlo(crane, ref, runs, executor=ex, **mc)
        t_mc = time.perf_counter() - t0
    ratios = [p / q for p, q in zip(par_s, serial_s)]
    t_serial, t_par = statistics.median(serial_s), statistics.median(par_s)
    out.update({
        "sweep_runs": len(serial), "sweep_serial_s": serial_s, "sweep_parallel_s": par_s,
        "sweep_ratios": ratios, "sweep_ratio_median": statistics.median(ratios),
        "same_session": a.same_session, "mc_runs": runs, "mc_s": t_mc,
        "mc_per_run_s": t_mc / runs, "mc_successes": sum(r.success for r in rows),
        "mc_timing_fields": list(TIMING_FIELDS), "load_after": os.getloadavg(),
    })
    print(f"sweep ({len(serial)} loops, continuous plant, {t_final:g} s), medians of "
          f"{a.repeat}: serial {t_serial:.2f} s, {a.workers} {'dask' if a.dask else 'pool'} "
          f"workers {t_par:.2f} s; in-run ratios "
          + " ".join(f"{r:.2f}" for r in ratios)
          + f", median {statistics.median(ratios):.3f}")
    print(f"monte-carlo ({runs} loops): {t_mc:.2f} s on {a.workers} workers "
          f"({1e3 * t_mc / runs:.0f} ms per loop), {out['mc_successes']} successes")
    print(f"load average before {out['load_before']}, after {out['load_after']}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The cost of limits: a warm receding-horizon step with and without them (issue 10).

The superellipse closed loop (``simulate_rhc``, VI plant, the library's defaults: warm
start, converged solves at tolerance 1e-6) at ``--freq`` Hz with N = ``--horizon-steps``,
``--t-final`` seconds, once without limits and once per set of limits that bind:

* ``rail``: xr in [-0.45, 0.45] m (the robot has to go past ±0.5 m unconstrained);
* ``rail+string``: and r in [0.5, 1.2] m (the loop reaches 1.23 m);
* ``+speed``: and |dxr/dt| <= 0.6 m/s, |dr/dt| <= 0.5 m/s (rate limits);
* ``state``: |pxm| <= 0.06 kg m/s on the mass's momentum (a state limit the loop presses on).

The cases run interleaved ``--repeats`` times (the shared machine's speed drifts); per case
the median over the repeats of the per-run median solve time per RHC step
(``Solution.solve_time_s``), the iterations per step, the periods at a limit
(:func:`craneopt.studies.limit_record`) and the RMS error.

Usage::

    python benches/bench_limits.py                  # 30 Hz, N = 30, 10 s, 5 repeats
    python benches/bench_limits.py --freq 10 --horizon-steps 10
    python benches/bench_limits.py --json out/bench_limits.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

import numpy as np
from craneopt import Limits, PlanarCrane, Superellipse, simulate_rhc
from craneopt.studies import limit_record

INF = np.inf


def limit_sets() -> dict[str, Limits | None]:
    xl = np.full(8, -INF)
    xu = np.full(8, INF)
    xl[4], xu[4] = -0.06, 0.06
    return {
        "none": None,
        "rail": Limits(u_lower=[-0.45, -INF], u_upper=[0.45, INF]),
        "rail+string": Limits(u_lower=[-0.45, 0.5], u_upper=[0.45, 1.2]),
        "rail+string+speed": Limits(u_lower=[-0.45, 0.5], u_upper=[0.45, 1.2],
                                    rate_max=[0.6, 0.5]),
        "state pxm": Limits(x_lower=xl, x_upper=xu),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--freq", type=float, default=30.0)
    ap.add_argument("--horizon-steps", type=int, default=30)
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    crane, ref = PlanarCrane(), Superellipse()
    sets = limit_sets()
    kw: dict[str, Any] = dict(freq=a.freq, horizon_steps=a.horizon_steps, t_final=a.t_final)
    simulate_rhc(crane, ref, **{**kw, "t_final": 0.5})  # warm up
    med: dict[str, list[float]] = {k: [] for k in sets}
    info: dict[str, dict[str, Any]] = {}
    load0 = os.getloadavg()
    for _ in range(a.repeats):
        for name, lim in sets.items():
            run = simulate_rhc(crane, ref, limits=lim, **kw)
            med[name].append(float(np.median(run.solve_times_s)))
            u_v, r_v, x_v, n_bound = limit_record(run, lim)
            info[name] = {"iterations_mean": float(np.mean(run.iterations)),
                          "directions_mean": float(np.mean(run.directions)),
                          "rms_error_m": float(run.rms_error_m), "bound_periods": n_bound,
                          "periods": run.L, "input_violation_max": u_v,
                          "state_violation_max": x_v,
                          "converged": sum(s == "CONVERGED" for s in run.statuses)}
    base = statistics.median(med["none"])
    print(f"{a.freq:g} Hz, N = {a.horizon_steps}, {a.t_final:g} s, VI plant, medians of "
          f"{a.repeats} interleaved runs (load average {load0[0]:.1f})")
    print("| limits | RHC step (median) | vs none | iterations / step | periods at a limit | "
          "converged | RMS error | worst state violation |")
    print("|---|---|---|---|---|---|---|---|")
    for name in sets:
        m, d = statistics.median(med[name]), info[name]
        print(f"| {name} | {1e3 * m:.3f} ms | {m / base:.1f}x | {d['iterations_mean']:.2f} | "
              f"{d['bound_periods']}/{d['periods']} | {d['converged']}/{d['periods']} | "
              f"{1e3 * d['rms_error_m']:.2f} mm | {d['state_violation_max']:.3g} |")
    print(time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
          f"load average after {os.getloadavg()[0]:.1f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"settings": vars(a), "load_before": load0, "median_s": med,
                       "info": info}, fh, indent=1)


if __name__ == "__main__":
    main()

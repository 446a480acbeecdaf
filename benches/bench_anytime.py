#!/usr/bin/env python3
"""Anytime under load: how far ``craneopt.optimize`` overruns its wall-clock budget.

The optimizer stops when the next unit of work (a direction or an Armijo trial) is predicted
to exceed the budget; a started unit is always finished, so a solve can end a little after
the budget. This measures ``overrun = solve_time_s - budget_s`` over many solves while a
separate process burns a CPU core (as another program on the machine would).

Windows: the superellipse reference (10 s) at 30 Hz, one window per start time
``t0 = k/30 s`` for k = 0..300, each solved ``--repeats`` times, cold (the reference inputs
as the initial guess, from the reference state at t0), tolerance 1e-6. Configurations:
N = 30 and N = 300 at budgets of 33 ms (the 30 Hz period) and 1 ms.

Usage::

    python benches/bench_anytime.py                 # one burner process (default)
    python benches/bench_anytime.py --burners 0     # idle machine
    python benches/bench_anytime.py --quick         # every 10th window, 2 repeats
    python benches/bench_anytime.py --json out/bench_anytime.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import numpy as np

FREQ = 30.0
BUDGETS_S = (1.0 / 30.0, 1e-3)
HORIZONS = (30, 300)


def start_burners(n: int) -> list[subprocess.Popen[bytes]]:
    """``n`` processes that each keep a core busy until terminated."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def stop_burners(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait(timeout=10)


def windows(N: int, step: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(X_ref (N+1, 8), U_ref (N, 2)) windows of the superellipse at 30 Hz."""
    import craneopt

    ref = craneopt.Superellipse()
    out = []
    for k in range(0, 301, step):
        X_ref, U_ref = ref.window((k + np.arange(N + 1)) / FREQ)
        out.append((X_ref, U_ref))
    return out


def run_config(N: int, budget_s: float, repeats: int, step: int) -> dict[str, Any]:
    import craneopt

    vi = craneopt.MidpointVI(craneopt.PlanarCrane(), dt=1.0 / FREQ)
    from craneopt.simulate import DEFAULT_Q, DEFAULT_R  # the seed's weights

    Q, R = DEFAULT_Q, DEFAULT_R
    wins = windows(N, step)
    for X_ref, U_ref in wins[:5]:  # warm-up (caches, page faults)
        craneopt.optimize(vi, X_ref[0], X_ref, U_ref, Q, R, budget_s=budget_s, tolerance=1e-6)
    times, off_cpu, statuses, iters = [], [], [], []
    for _ in range(repeats):
        for X_ref, U_ref in wins:
            w0, c0 = time.perf_counter(), time.thread_time()
            sol = craneopt.optimize(vi, X_ref[0], X_ref, U_ref, Q, R, budget_s=budget_s,
                                    tolerance=1e-6, max_iterations=100)
            # wall time the thread spent descheduled during the call (the solve runs on it)
            off_cpu.append((time.perf_counter() - w0) - (time.thread_time() - c0))
            times.append(sol.solve_time_s)
            statuses.append(sol.status.name)
            iters.append(sol.iterations)
    t = np.asarray(times)
    over = t - budget_s
    n_over = int(np.sum(over > 0))
    # an overrun no longer than the time the OS took the core away is the scheduler's, not
    # the optimizer's prediction of its next unit
    own = over > np.asarray(off_cpu) + 1e-5
    return {
        "N": N, "budget_s": budget_s, "solves": len(t),
        "overrun_p50_s": float(np.percentile(over, 50)),
        "overrun_p99_s": float(np.percentile(over, 99)),
        "overrun_p999_s": float(np.percentile(over, 99.9)),
        "overrun_max_s": float(np.max(over)),
        "n_overrun": n_over,
        "n_overrun_on_cpu": int(np.sum((over > 0) & own)),
        "overrun_on_cpu_max_s": float(np.max(over[own], initial=0.0)),
        "overruns_pct_of_budget": sorted((100 * over[over > 0] / budget_s).round(1).tolist(),
                                         reverse=True)[:10],
        "solve_time_median_s": float(np.median(t)),
        "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
        "iterations_median": float(np.median(iters)),
    }


def _ms(s: float) -> str:
    return f"{1e3 * s:+8.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--burners", type=int, default=1, metavar="K",
                    help="CPU-burning processes to run meanwhile (default 1; 0 for none)")
    ap.add_argument("--repeats", type=int, default=7, help="solves per window (default 7: 2107 per configuration)")
    ap.add_argument("--quick", action="store_true", help="every 10th window, 2 repeats")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)
    step, repeats = (10, 2) if args.quick else (1, args.repeats)

    import craneopt

    meta: dict[str, Any] = {
        "python": sys.version.split()[0], "platform": platform.platform(),
        "craneopt": craneopt.__version__, "cpus": os.cpu_count(), "burners": args.burners,
        "freq": FREQ, "tolerance": 1e-6, "date": time.strftime("%Y-%m-%d %H:%M"),
    }
    burners = start_burners(args.burners)
    try:
        time.sleep(0.2)
        meta["loadavg_before"] = os.getloadavg()
        rows = [run_config(N, b, repeats, step) for b in BUDGETS_S for N in HORIZONS]
        meta["loadavg_after"] = os.getloadavg()
    finally:
        stop_burners(burners)

    print(f"optimize overrun of its budget (solve_time_s - budget_s), {args.burners} burner "
          f"process(es), {os.cpu_count()} CPUs, load {meta['loadavg_after'][0]:.1f}; 'on CPU': "
          "overruns longer than the time the thread was descheduled")
    print(f"{'budget':>8} {'N':>4} {'solves':>6} {'p50 ms':>8} {'p99 ms':>8} {'p99.9 ms':>8} "
          f"{'max ms':>8} {'overran':>8} {'on CPU':>7}  worst (% of budget)       median solve  statuses")
    for r in rows:
        worst = ", ".join(f"+{p:g}%" for p in r["overruns_pct_of_budget"][:3]) or "-"
        print(f"{1e3 * r['budget_s']:6.1f}ms {r['N']:4d} {r['solves']:6d} {_ms(r['overrun_p50_s'])} "
              f"{_ms(r['overrun_p99_s'])} {_ms(r['overrun_p999_s'])} {_ms(r['overrun_max_s'])} "
              f"{r['n_overrun']:8d} {r['n_overrun_on_cpu']:7d}  {worst:<25} "
              f"{1e3 * r['solve_time_median_s']:8.3f} ms  {r['statuses']}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

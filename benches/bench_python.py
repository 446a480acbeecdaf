#!/usr/bin/env python3
"""Python-side benchmarks of craneopt: call overhead and per-step costs.

Measures (medians over repeated batches, wall clock, ``time.perf_counter_ns``):

1. ``vi.step(x, u)``: ns per call from Python, next to a near no-op pyo3 call (a property
   getter of ``PlanarCrane``, or ``craneopt._core._noop`` if the core has one) and a plain
   Python function call, so the binding overhead can be read off.
2. ``vi.rollout(x0, U)`` of a window, per step, to compare with N separate ``vi.step`` calls.
3. ``craneopt.optimize`` on one window (10 Hz, N = 20, from rest at t = 0).
4. One RHC period: ``RecedingHorizonController.step`` (or ``simulate_rhc`` per step).

Usage::

    python benches/bench_python.py            # full run (about 20 s)
    python benches/bench_python.py --quick    # fewer repetitions (a few seconds)
    python benches/bench_python.py --json out/bench_python.json
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def per_call_ns(fn: Callable[[], Any], calls: int, repeats: int) -> float:
    """Median over ``repeats`` batches of the mean ns per call in a batch of ``calls``."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter_ns() - t0) / calls)
    return statistics.median(samples)


def timed_s(fn: Callable[[], Any], repeats: int) -> list[float]:
    """Wall times in seconds of ``repeats`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _fmt_ns(ns: float) -> str:
    return f"{ns:10.0f} ns" if ns < 1e5 else f"{ns / 1e6:10.3f} ms"


def bench_spatial(core: Any, calls: int, repeats: int, quick: bool) -> dict[str, Any]:
    """The 3-D crane next to the planar one: step, linearize, one window, one warm RHC period
    (10 Hz, N = 10) on :class:`craneopt.reference.Lissajous3D`."""
    import craneopt
    from craneopt.reference import Lissajous3D
    from craneopt.systems import default_weights

    crane = core.SpatialCrane()
    vi = core.MidpointVI(crane, dt=0.1)
    ref = Lissajous3D()
    X_ref, U_ref = ref.window(np.arange(21) * 0.1)
    x = X_ref[0].copy()
    u = U_ref[0]
    Q, R = default_weights(crane)
    print("## spatial crane (SpatialCrane, 12 states, 3 inputs)")
    out: dict[str, Any] = {}
    out["vi_step_ns"] = per_call_ns(lambda: vi.step(x, u), calls // 4, repeats)
    out["vi_linearize_ns"] = per_call_ns(lambda: vi.linearize(x, u), calls // 10, repeats)
    print(f"vi.step                   {_fmt_ns(out['vi_step_ns'])}")
    print(f"vi.linearize              {_fmt_ns(out['vi_linearize_ns'])}")
    ts = timed_s(lambda: craneopt.optimize(vi, x, X_ref, U_ref, Q, R, tolerance=1e-6),
                 5 if quick else 20)
    out["optimize_N20_ms"] = 1e3 * statistics.median(ts)
    print(f"optimize N=20 wall       {out['optimize_N20_ms']:8.3f} ms median")
    run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10,
                                t_final=3.0 if quick else 10.0)
    warm = run.solve_times_s[5:]  # past the start-up periods: warm, converged solves
    out["rhc_step_warm_ms"] = 1e3 * float(np.median(warm))
    out["rhc_iterations_mean"] = float(np.mean(run.iterations[5:]))
    print(f"warm RHC solve (10 Hz, N=10) {out['rhc_step_warm_ms']:8.3f} ms median, "
          f"{out['rhc_iterations_mean']:.2f} iterations, rms {1e3 * run.rms_error_m:.2f} mm")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args(argv)

    import craneopt
    from craneopt import _core

    calls, repeats = (2000, 7) if args.quick else (20000, 15)
    results: dict[str, Any] = {
        "python": sys.version.split()[0], "platform": platform.platform(),
        "craneopt": getattr(craneopt, "__version__", "?"), "quick": args.quick,
    }
    crane = craneopt.PlanarCrane()
    vi = craneopt.MidpointVI(crane, dt=0.1)
    ref = craneopt.Superellipse()
    x = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    u = np.array([0.05, 1.0])

    def py_noop() -> None:
        return None

    noop: Callable[[], Any]
    if hasattr(_core, "_noop"):
        noop, noop_name = _core._noop, "_core._noop()"
    else:
        noop, noop_name = (lambda: crane.mass), "PlanarCrane.mass getter"
    print(f"# craneopt {results['craneopt']} Python {results['python']}")
    print("## call overhead (median ns per call)")
    r_py = per_call_ns(py_noop, calls, repeats)
    r_noop = per_call_ns(noop, calls, repeats)
    r_step = per_call_ns(lambda: vi.step(x, u), calls // 4, repeats)
    x_list, u_list = x.tolist(), u.tolist()
    r_step_list = per_call_ns(lambda: vi.step(x_list, u_list), calls // 4, repeats)
    print(f"python function call      {_fmt_ns(r_py)}")
    print(f"{noop_name:<25} {_fmt_ns(r_noop)}")
    print(f"vi.step(ndarray, ndarray) {_fmt_ns(r_step)}")
    print(f"vi.step(list, list)       {_fmt_ns(r_step_list)}")
    results["call_ns"] = {"python_noop": r_py, "pyo3_noop": r_noop, "pyo3_noop_name": noop_name,
                          "vi_step_ndarray": r_step, "vi_step_list": r_step_list}

    N = 20
    times = np.arange(N + 1) * 0.1
    X_ref, U_ref = ref.window(times)
    if hasattr(vi, "rollout"):
        r_roll = per_call_ns(lambda: vi.rollout(x, U_ref), max(50, calls // 100), repeats)
        print(f"vi.rollout N={N}           {_fmt_ns(r_roll)}  ({r_roll / N:.0f} ns per step)")
        results["call_ns"]["vi_rollout_N20"] = r_roll
    if hasattr(vi, "linearize"):
        r_lin = per_call_ns(lambda: vi.linearize(x, u), calls // 10, repeats)
        print(f"vi.linearize              {_fmt_ns(r_lin)}")
        results["call_ns"]["vi_linearize"] = r_lin

    from craneopt.simulate import DEFAULT_Q, DEFAULT_R  # the seed's weights

    Q, R = DEFAULT_Q, DEFAULT_R
    if hasattr(craneopt, "optimize"):
        print("## optimize one window (10 Hz, N = 20, from rest, tolerance 1e-6)")
        sol_holder: dict[str, Any] = {}

        def opt() -> None:
            sol_holder["s"] = craneopt.optimize(vi, x, X_ref, U_ref, Q, R, tolerance=1e-6)

        ts = timed_s(opt, 5 if args.quick else 20)
        s = sol_holder["s"]
        med = statistics.median(ts)
        print(f"optimize wall            {1e3 * med:8.3f} ms median  "
              f"(solver's own solve_time_s {1e3 * s.solve_time_s:.3f} ms, "
              f"{s.iterations} iterations, {len(s.history)} directions, status {s.status})")
        results["optimize_ms"] = {"median": 1e3 * med, "min": 1e3 * min(ts),
                                  "solve_time_ms": 1e3 * s.solve_time_s,
                                  "iterations": int(s.iterations)}
    else:
        print("## optimize: not in this build, skipped")

    if hasattr(craneopt, "RecedingHorizonController"):
        print("## one RHC period (RecedingHorizonController.step), 10 Hz, N = 10")
        n = 10
        ctrl = craneopt.RecedingHorizonController(vi, Q, R, horizon_steps=n, budget_s=None,
                                                  tolerance=1e-6, max_iterations=100,
                                                  warm_start=True)
        xk = x.copy()
        u_now = ref.window(np.array([0.0, 0.1]))[1][0]
        per = []
        steps = 30 if args.quick else 100
        for k in range(steps):
            Xw, Uw = ref.window((np.arange(n + 1) + k + 1) * 0.1)
            t0 = time.perf_counter()
            u_next = ctrl.step(xk, Xw, Uw, u_now=u_now if k == 0 else None)
            per.append(time.perf_counter() - t0)
            xk = vi.step(xk, u_now)
            u_now = u_next
        print(f"controller.step          {1e3 * statistics.median(per):8.3f} ms median, "
              f"{1e3 * max(per):.3f} ms max over {steps} periods")
        results["rhc_step_ms"] = {"median": 1e3 * statistics.median(per), "max": 1e3 * max(per)}
    if hasattr(craneopt, "simulate_rhc") and hasattr(craneopt, "optimize"):
        print("## simulate_rhc, 10 Hz, N = 10, t_final = 10 s (per period, incl. Python loop)")
        t0 = time.perf_counter()
        run = craneopt.simulate_rhc(crane, ref, freq=10.0, horizon_steps=10, t_final=10.0)
        wall = time.perf_counter() - t0
        L = len(run.U)
        print(f"simulate_rhc             {1e3 * wall / L:8.3f} ms per period "
              f"(solver {1e3 * float(np.mean(run.solve_times_s)):.3f} ms mean, "
              f"J_norm {run.J_norm:.4f})")
        results["simulate_rhc_ms_per_period"] = 1e3 * wall / L
    if hasattr(_core, "SpatialCrane"):
        results["spatial"] = bench_spatial(_core, calls, repeats, args.quick)
    else:
        print("## spatial crane: not in this build, skipped")
    if args.json:
        from pathlib import Path

        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

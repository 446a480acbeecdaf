#!/usr/bin/env python3
"""Closed-loop benchmark of craneopt's defaults against the paper's protocol (issue 9).

The issue's harness: the true continuous plant (``plant="continuous"``), 12 s runs, the
seed's weights, converged solves. Printed (and recorded in ``benches/README.md``):

1. RMS mass error at 10 Hz/N=10 and 30 Hz/N=30 with the defaults and with the paper's
   protocol (``Superellipse(targets="paper")`` + ``warm_start=False,
   first_input="reference"``), and each of the three changes on its own.
2. The controller settings behind the shared defaults (``craneopt.simulate.RHC_DEFAULTS``):
   tolerance 0.1 (the paper's, and the controller's old default) against 1e-6, warm against
   cold starts, and the real-time budget against none, on the superellipse and on a
   figure-eight drawn through ``StreamingReference``.

These are numbers, not timed tests: RMS errors are deterministic, solve times depend on the
machine. Usage::

    python benches/bench_defaults.py [--json out/bench_defaults.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from typing import Any

import craneopt
import numpy as np
from craneopt import PlanarCrane, StreamingReference, Superellipse, simulate_rhc

CASES = ((10.0, 10), (30.0, 30))
T_FINAL = 12.0


def figure_eight(targets: str) -> StreamingReference:
    """A figure-eight of the mass (0.3 m wide, 0.2 m tall, once in 10 s, then holding),
    sampled at 100 Hz like a drawn path."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    s = 2.0 * np.pi * t / 10.0
    pts = np.column_stack([t, 0.3 * np.sin(s), -0.1 * np.sin(2.0 * s)])
    return StreamingReference.from_points(pts, targets=targets)


def run(ref: Any, freq: float, n: int, **kw: Any) -> dict[str, Any]:
    r = simulate_rhc(PlanarCrane(), ref, freq=freq, horizon_steps=n, plant="continuous",
                     t_final=T_FINAL, **kw)
    return {
        "rms_mm": 1e3 * r.rms_error_m,
        "J_norm": r.J_norm,
        "iterations_mean": float(np.mean(r.iterations)),
        "solve_ms_median": 1e3 * float(np.median(r.solve_times_s)),
        "solve_ms_max": 1e3 * float(np.max(r.solve_times_s)),
        "converged": sum(s == "CONVERGED" for s in r.statuses),
        "periods": r.L,
    }


def line(name: str, res: dict[str, Any]) -> str:
    return (f"{name:44s} {res['rms_mm']:7.2f} mm  J_norm {res['J_norm']:.5f}  "
            f"it {res['iterations_mean']:5.2f}  solve {res['solve_ms_median']:.3f} ms median "
            f"({res['solve_ms_max']:.3f} max)  converged {res['converged']}/{res['periods']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="also write the results as JSON")
    args = ap.parse_args(argv)
    paper = {"warm_start": False, "first_input": "reference"}
    protocols: dict[str, tuple[Any, dict[str, Any]]] = {
        "defaults": (Superellipse(), {}),
        "paper's protocol": (Superellipse(targets="paper"), paper),
        "paper + consistent targets only": (Superellipse(), paper),
        "paper + first_input='solve' only": (Superellipse(targets="paper"),
                                             {"warm_start": False}),
        "paper + warm start only": (Superellipse(targets="paper"),
                                    {"first_input": "reference"}),
    }
    results: dict[str, Any] = {"python": sys.version.split()[0], "machine": platform.machine(),
                               "craneopt": craneopt.__version__, "t_final": T_FINAL}
    for freq, n in CASES:
        key = f"{freq:g}Hz_N{n}"
        print(f"## superellipse, continuous plant, {T_FINAL:g} s, {freq:g} Hz, N = {n}")
        results[key] = {}
        for name, (ref, kw) in protocols.items():
            res = run(ref, freq, n, **kw)
            results[key][name] = res
            print(line(name, res))
        for name, kw in (
            ("defaults, tolerance 0.1", {"tolerance": 0.1}),
            ("defaults, cold start", {"warm_start": False}),
            ("defaults, budget one period", {"budget_s": "realtime"}),
            ("old controller defaults (0.1, warm, 0.1 s)", {"tolerance": 0.1, "budget_s": 0.1}),
        ):
            res = run(Superellipse(), freq, n, **kw)
            results[key][name] = res
            print(line(name, res))
        print(f"## figure-eight (StreamingReference), continuous plant, {freq:g} Hz, N = {n}")
        for name, targets, kw in (
            ("defaults", "consistent", {}),
            ("defaults, tolerance 0.1", "consistent", {"tolerance": 0.1}),
            ("defaults, cold start", "consistent", {"warm_start": False}),
            ("paper's protocol", "paper", paper),
        ):
            res = run(figure_eight(targets), freq, n, **kw)
            results[key][f"figure-eight: {name}"] = res
            print(line(f"figure-eight: {name}", res))
    if args.json:
        from pathlib import Path

        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

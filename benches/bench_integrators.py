"""One optimizer iteration per horizon step for each integrator (issue 16).

For the planar crane (superellipse) and the spatial crane (figure-eight), at 10 Hz, a window
of N steps optimized from the rollout of the reference inputs by ``craneopt.optimize`` with
each model: ``MidpointVI``, ``RK4`` (1 and 4 substeps) and ``ExplicitEuler``, all on the same
cost (the tracking output, the seed's weights). The cost of an iteration is the difference
of the solver's own ``solve_time_s`` between a solve stopped after ``ITER_HI`` iterations and
one stopped after ``ITER_LO`` (so the initial rollout and the set-up cancel), divided by the
iterations between them; the two solves alternate, the median over rounds is reported, per
horizon step. Run on an idle machine and compare ratios within one run::

    python benches/bench_integrators.py            # N = 10, 30, 100
    python benches/bench_integrators.py --quick    # N = 30 only, fewer rounds
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Callable
from typing import Any

import craneopt
import numpy as np
from craneopt.systems import default_weights

FREQ = 10.0
ITER_LO, ITER_HI = 1, 4


def _models(system: Any, dt: float) -> list[tuple[str, Any]]:
    return [
        ("MidpointVI", craneopt.MidpointVI(system, dt)),
        ("RK4", craneopt.RK4(system, dt)),
        ("RK4, 4 substeps", craneopt.RK4(system, dt, substeps=4)),
        ("ExplicitEuler", craneopt.ExplicitEuler(system, dt)),
    ]


def _solver(model: Any, system: Any, ref: Any, n: int) -> Callable[[int], tuple[float, int]]:
    """A function ``max_iterations -> (solve_time_s, iterations)`` for one window."""
    dt = 1.0 / FREQ
    X_ref, U_ref = ref.window(np.arange(n + 1) * dt)
    x0 = X_ref[0] if isinstance(model, craneopt.MidpointVI) else model.state_from_output(X_ref[0])
    Q, R = default_weights(system)

    def solve(max_iterations: int) -> tuple[float, int]:
        # tolerance 1e-300: the solve runs the iterations asked for, it does not converge first
        s = craneopt.optimize(model, x0, X_ref, U_ref, Q, R, max_iterations=max_iterations,
                              tolerance=1e-300)
        return s.solve_time_s, s.iterations

    return solve


def per_stage_us(solve: Callable[[int], tuple[float, int]], n: int, rounds: int) -> float:
    """Median over rounds of (t(ITER_HI) - t(ITER_LO)) / (iterations between) / n, in µs."""
    samples = []
    for _ in range(rounds):
        t_lo, i_lo = solve(ITER_LO)
        t_hi, i_hi = solve(ITER_HI)
        if i_hi > i_lo:
            samples.append((t_hi - t_lo) / (i_hi - i_lo) / n * 1e6)
    return statistics.median(samples) if samples else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="N = 30 only, fewer rounds")
    args = parser.parse_args()
    horizons = [30] if args.quick else [10, 30, 100]
    rounds = 11 if args.quick else 41
    dt = 1.0 / FREQ
    planar = craneopt.PlanarCrane()
    spatial = craneopt.SpatialCrane()
    cases = [
        ("planar", planar, craneopt.Superellipse()),
        ("spatial", spatial, craneopt.Lissajous3D()),
    ]
    print(f"one optimizer iteration per horizon step (µs), {FREQ:g} Hz, "
          f"median of {rounds} rounds; ratio to the MidpointVI in the same row")
    for label, system, ref in cases:
        models = _models(system, dt)
        print(f"\n{label}: " + " | ".join(name for name, _ in models))
        for n in horizons:
            row = [per_stage_us(_solver(m, system, ref, n), n, rounds) for _, m in models]
            cells = [f"{v:7.2f} ({v / row[0]:4.2f}x)" for v in row]
            print(f"  N = {n:4d}: " + " | ".join(cells))


if __name__ == "__main__":
    main()

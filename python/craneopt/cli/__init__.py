"""The ``craneopt`` command line: ``demo``, ``sweep``, ``montecarlo``, ``study`` and ``interactive``.

Run ``craneopt --help`` or ``craneopt SUBCOMMAND --help``. The same entry point is
``python -m craneopt``. :func:`main` takes an argument list and returns the exit status, so
it can be called from Python and tests. Examples::

    craneopt demo                       # the paper's experiment -> out/ (about 15 s)
    craneopt demo --quick --out /tmp/d  # a few seconds
    craneopt demo --plant continuous --noise 0.002 --estimator ekf
    craneopt demo --system spatial      # the 3-D crane tracks a closed 3-D curve
    craneopt sweep --freqs 10 30 --horizons 0.2 0.5 1 2 --budget realtime --out out/sweep
    craneopt sweep --compare-reference tests/data/rhc_runs.json   # overlay the trep runs
    craneopt sweep --plant continuous --workers 2                 # on 2 local processes
    craneopt sweep --system examples/frames/cart_double_pendulum.py --freqs 20 --workers 2
    craneopt montecarlo --runs 200 --workers 2 --out out/mc       # robustness to mismatch
    craneopt montecarlo --quick --local-cluster 2                 # on a dask LocalCluster
    craneopt study integrators --workers 2 --out out/integrators  # VI vs RK4 vs Euler
    craneopt interactive --freq 10 --horizon-steps 10 --record mouse.json
    craneopt interactive --replay mouse.json --out out/replay     # headless, deterministic

Exit status: 0 success, 2 usage or input error, 3 ``interactive`` without a display (and
without ``--replay``), 4 numerical failure of the integrator.

Files written: ``demo`` -> ``tracking_<f>hz.png``, ``path.png``, ``fig2_sweep.png`` (the
defaults) and ``tracking_paper_<f>hz.png``, ``path_paper.png``, ``fig2_sweep_paper.png`` (the
paper's protocol, its Fig. 5 and Fig. 2), ``sweep.csv``, ``sweep.json`` (both protocols),
``convergence.png``, ``crane.gif``, ``demo_summary.json`` (with the true-plant RMS of both);
``sweep`` -> ``sweep.csv``, ``sweep.json``, ``fig2_sweep.png``; ``montecarlo`` ->
``montecarlo.csv``, ``montecarlo.parquet``, ``montecarlo_summary.json``, ``robustness.png``;
``study integrators`` -> ``integrators.csv``, ``integrators_open_loop.csv``,
``integrators_meta.json``, ``integrators_closed_loop.png``, ``integrators_open_loop.png``;
``interactive`` ->
``<tag>_tracking.png``, ``<tag>_path.png``, ``<tag>.gif``, ``<tag>_run.json`` (deterministic:
states, inputs, reference, metrics) and ``<tag>_timing.json`` (solve times), with ``<tag>``
``interactive`` or ``replay``; ``--record FILE`` the mouse points.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ._common import CliError
from .parser import build_parser

__all__ = ["main", "build_parser", "CliError"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``craneopt`` command with ``argv`` (default: ``sys.argv[1:]``); returns the
    exit status (0 success, 2 usage or input error, 3 no display for ``interactive``,
    4 numerical failure of the integrator)."""
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    from .. import plotting

    old_dpi = plotting.DEFAULT_DPI
    plotting.DEFAULT_DPI = int(args.dpi)
    try:
        return _dispatch(args)
    finally:
        plotting.DEFAULT_DPI = old_dpi


def _dispatch(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except (CliError, ValueError, FileNotFoundError) as exc:
        print(f"craneopt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        if type(exc).__name__ in ("ConvergenceError", "CraneoptError", "LqrError"):
            print(f"craneopt {args.command}: numerical failure: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            return 4
        raise

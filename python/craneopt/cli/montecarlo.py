"""``craneopt montecarlo``: closed loops with a mismatched plant, noise and dropouts."""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._core import PlanarCrane
from .._optional import require
from ._common import CliError, _estimator, _limits, _progress_enabled, _say
from .demo import _protocol


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator[Any]:
    """The executor of ``--workers`` / ``--scheduler`` / ``--local-cluster`` (CliError on a
    bad combination, a missing extra or an unreachable scheduler)."""
    from ..studies import SchedulerUnreachableError, open_executor

    stack = contextlib.ExitStack()
    try:
        ex = stack.enter_context(open_executor(
            workers=args.workers, scheduler=args.scheduler, local_cluster=args.local_cluster,
            timeout_s=args.scheduler_timeout))
    except (ValueError, ImportError, SchedulerUnreachableError) as e:
        raise CliError(f"--workers/--scheduler/--local-cluster: {e}") from e
    with stack:
        yield ex


@contextlib.contextmanager
def _named_options() -> Iterator[None]:
    """A distribution the options built that is invalid (``DistributionError``) becomes a
    CliError naming the option."""
    from ..studies import DistributionError

    options = {"mass_scale": "--mass-mismatch", "damping_scale": "--damping-mismatch",
               "robot_height_offset": "--height-offset", "string_offset": "--string-offset",
               "noise_std": "--max-noise", "dropout_rate": "--max-dropout"}
    try:
        yield
    except DistributionError as e:
        name = next((o for k, o in options.items() if str(e).startswith(k)), "option")
        raise CliError(f"{name}: {e}") from e


def add_executor_args(sp: argparse.ArgumentParser) -> None:
    """The ``--workers`` / ``--scheduler`` / ``--local-cluster`` options of a study."""
    from ._common import _positive_float, _positive_int

    g = sp.add_mutually_exclusive_group()
    g.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                   help="run the cases on N local worker processes (default: serial)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the cases on the dask scheduler at ADDRESS (tcp://host:port; "
                        "needs craneopt[distributed])")
    g.add_argument("--local-cluster", type=_positive_int, default=None, metavar="N",
                   help="start a dask LocalCluster of N worker processes for the cases")
    sp.add_argument("--scheduler-timeout", type=_positive_float, default=10.0, metavar="S",
                    help="seconds to wait for --scheduler before giving up (default: 10)")


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from ..studies import (
        Uniform,
        plot_robustness,
        run_monte_carlo,
        write_table_csv,
        write_table_parquet,
    )

    require("matplotlib", "plot", "craneopt montecarlo")  # fail before the runs, not after
    require("pyarrow", "distributed", "craneopt montecarlo (the Parquet table)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    runs = 8 if args.quick and args.runs is None else (args.runs or 200)
    t_final = args.t_final if args.t_final is not None else (2.0 if args.quick else 10.0)
    crane = PlanarCrane()
    ref, kw = _protocol(args.protocol)
    mm, dm = args.mass_mismatch, args.damping_mismatch
    if not (0 <= mm < 1 and 0 <= dm <= 1):
        raise CliError(f"--mass-mismatch must be in [0, 1) and --damping-mismatch in [0, 1], "
                       f"got {mm!r}, {dm!r}")
    if not 0 <= args.max_dropout < 1:
        raise CliError(f"--max-dropout must be in [0, 1), got {args.max_dropout!r}")
    ho, so = args.height_offset, args.string_offset
    limits = _limits(args)
    _say(args, f"craneopt montecarlo: {runs} runs, seed {args.seed}, mass ±{100 * mm:g} %, "
               f"damping ±{100 * dm:g} %, robot height ±{ho:g} m, string ±{so:g} m, "
               f"noise ≤ {args.max_noise:g} m, dropout ≤ "
               f"{args.max_dropout:g}, {args.freq:g} Hz, N={args.horizon_steps}, "
               f"plant={args.plant}, t_final {t_final:g} s")
    with _executor(args) as ex, _named_options():
        rows = run_monte_carlo(
            crane, ref, runs, mass_scale=Uniform(1 - mm, 1 + mm),
            damping_scale=Uniform(1 - dm, 1 + dm), robot_height_offset=Uniform(-ho, ho),
            string_offset=Uniform(-so, so), noise_std=Uniform(0.0, args.max_noise),
            dropout_rate=Uniform(0.0, args.max_dropout), seed=args.seed, executor=ex,
            progress=_progress_enabled(args), success_tol_m=args.success_tol,
            freq=args.freq, horizon_steps=args.horizon_steps, plant=args.plant,
            t_final=t_final, tolerance=args.tolerance, estimator=_estimator(args),
            limits=limits, **kw)
    files = [write_table_csv(rows, out / "montecarlo.csv"),
             write_table_parquet(rows, out / "montecarlo.parquet")]
    fig = out / f"robustness.{args.format}"
    plot_robustness(rows, fig)
    files.append(fig)
    ok = sum(r.success for r in rows)
    summary = {"command": "montecarlo", "runs": runs, "seed": args.seed, "successes": ok,
               "mass_mismatch": mm, "damping_mismatch": dm, "height_offset": ho,
               "string_offset": so, "rail": args.rail, "string": args.string,
               "max_speed": args.max_speed, "max_noise": args.max_noise,
               "max_dropout": args.max_dropout, "freq": args.freq,
               "horizon_steps": args.horizon_steps, "plant": args.plant, "t_final": t_final,
               "elapsed_s": time.perf_counter() - t_start}
    p = out / "montecarlo_summary.json"
    p.write_text(json.dumps(summary, indent=1) + "\n")
    files.append(p)
    _say(args, f"{ok}/{runs} runs succeeded (settled error ≤ {args.success_tol:g} m)")
    _say(args, "wrote " + ", ".join(str(f) for f in files))
    _say(args, f"done in {time.perf_counter() - t_start:.1f} s")
    return 0

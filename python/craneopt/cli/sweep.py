"""``craneopt sweep``: the Fig. 2 sweep of cost and compute time against the horizon."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .._core import PlanarCrane
from .._optional import require
from ..simulate import simulate_rhc
from ._common import CliError, _estimator, _limits, _progress_enabled, _results_table, _say
from .demo import _protocol
from .montecarlo import _executor

# -------------------------------------------------------------------------------------------
# sweep


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .. import plotting
    from ..sweep import rows_from_reference_runs, run_sweep, write_sweep_csv, write_sweep_json

    require("matplotlib", "plot", "craneopt sweep")  # fail before the runs, not after
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    crane = PlanarCrane()
    ref, kw = _protocol(args.protocol)
    _say(args, f"craneopt sweep: freqs {args.freqs} Hz, horizons {args.horizons} s, "
               f"plant={args.plant}, tolerance {args.tolerance:g}, budget {args.budget}, "
               f"noise {args.noise:g}, t_final {args.t_final:g} s, {args.protocol} protocol")
    if args.compare_reference and args.protocol != "paper":
        _say(args, "note: the reference runs were made with the paper's protocol "
                   "(--protocol paper reproduces them)")
    with _executor(args) as ex:
        rows = run_sweep(crane, ref, freqs=args.freqs, horizons_s=args.horizons,
                         tolerance=args.tolerance, plant=args.plant, budget_s=args.budget,
                         noise_std=args.noise, t_final=args.t_final,
                         progress=_progress_enabled(args), simulate=simulate_rhc,
                         estimator=_estimator(args), limits=_limits(args), executor=ex,
                         **kw)
    _say(args, _results_table(rows))
    meta = {"command": "sweep", "freqs": args.freqs, "horizons_s": args.horizons,
            "plant": args.plant, "tolerance": args.tolerance, "budget": args.budget,
            "noise_std": args.noise, "estimator": args.estimator, "t_final": args.t_final,
            "protocol": args.protocol, "rail": args.rail, "string": args.string,
            "max_speed": args.max_speed, "elapsed_s": time.perf_counter() - t_start}
    files = [write_sweep_csv(rows, out / "sweep.csv"),
             write_sweep_json(rows, out / "sweep.json", meta=meta)]
    ref_rows = None
    if args.compare_reference:
        p = Path(args.compare_reference)
        if not p.is_file():
            raise CliError(f"--compare-reference: file not found: {str(p)!r}")
        ref_rows = rows_from_reference_runs(p, tolerance=args.tolerance)
    fig_path = out / f"fig2_sweep.{args.format}"
    plotting.plot_cost_and_time_vs_horizon(
        rows, path=fig_path, reference_rows=ref_rows,
        title=f"Horizon sweep, {args.protocol} protocol (tolerance {args.tolerance:g})")
    files.append(fig_path)
    _say(args, "wrote " + ", ".join(str(p) for p in files))
    _say(args, f"done in {time.perf_counter() - t_start:.1f} s")
    return 0

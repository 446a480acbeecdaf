"""``craneopt sweep``: the Fig. 2 sweep of cost and compute time against the horizon."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from .._core import PlanarCrane
from .._optional import require
from ..simulate import simulate_rhc
from ._common import CliError, _estimator, _limits, _progress_enabled, _results_table, _say
from .demo import _protocol, load_system_file, spatial_crane
from .montecarlo import _executor

# -------------------------------------------------------------------------------------------
# sweep


def _sweep_problem(args: argparse.Namespace) -> tuple[Any, Any, dict[str, Any], Any]:
    """The system, reference, extra ``simulate_rhc`` keywords and limits of ``--system``:
    the planar crane on the superellipse (either protocol), the spatial crane on
    :class:`craneopt.reference.Lissajous3D`, or a system file's system, reference, weights
    and limits (the default protocol)."""
    if args.system == "planar":
        ref, kw = _protocol(args.protocol)
        return PlanarCrane(), ref, kw, _limits(args)
    if args.protocol != "default":
        raise CliError(f"--protocol {args.protocol}: the paper's protocol is the planar "
                       f"crane's; --system {args.system} runs the default one")
    if args.system == "spatial":
        from ..reference import Lissajous3D

        crane = spatial_crane()
        return crane, Lissajous3D(robot_height=float(crane.robot_height)), {}, _limits(
            args, "spatial")
    if _limits(args) is not None:
        raise CliError("--rail/--string/--max-speed are the cranes' limits; a system file "
                       "defines its own 'limits'")
    spec = load_system_file(args.system)
    return (spec["system"], FileReference(spec["path"], spec["reference"]),
            {"Q": spec["Q"], "R": spec["R"]}, spec["limits"])


class FileReference:
    """A system file's reference that pickles as the file's path: a worker process
    (``--workers``, ``--scheduler``) runs the file again to rebuild it, since the functions a
    file defines (its path, its forces) cannot be pickled. The file must be readable at the
    same path on the workers. Everything else is the file's reference's."""

    def __init__(self, path: Path, reference: Any) -> None:
        self._path = Path(path).resolve()
        self._reference = reference

    def window(self, times: Any) -> Any:
        return self._reference.window(times)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._reference, name)

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return (_reference_of_file, (str(self._path),))


def _reference_of_file(path: str) -> FileReference:
    return FileReference(Path(path), load_system_file(path)["reference"])


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .. import plotting
    from ..sweep import rows_from_reference_runs, run_sweep, write_sweep_csv, write_sweep_json

    require("matplotlib", "plot", "craneopt sweep")  # fail before the runs, not after
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    crane, ref, kw, limits = _sweep_problem(args)
    _say(args, f"craneopt sweep --system {args.system}: freqs {args.freqs} Hz, horizons "
               f"{args.horizons} s, plant={args.plant}, tolerance {args.tolerance:g}, budget "
               f"{args.budget}, noise {args.noise:g}, t_final {args.t_final:g} s, "
               f"{args.protocol} protocol")
    if args.compare_reference and args.protocol != "paper":
        _say(args, "note: the reference runs were made with the paper's protocol "
                   "(--protocol paper reproduces them)")
    with _executor(args) as ex:
        rows = run_sweep(crane, ref, freqs=args.freqs, horizons_s=args.horizons,
                         tolerance=args.tolerance, plant=args.plant, budget_s=args.budget,
                         noise_std=args.noise, t_final=args.t_final,
                         progress=_progress_enabled(args), simulate=simulate_rhc,
                         estimator=_estimator(args), limits=limits, executor=ex, **kw)
    _say(args, _results_table(rows))
    meta = {"command": "sweep", "system": args.system, "freqs": args.freqs, "horizons_s": args.horizons,
            "plant": args.plant, "tolerance": args.tolerance, "budget": args.budget,
            "noise_std": args.noise, "estimator": args.estimator, "t_final": args.t_final,
            "protocol": args.protocol, "rail": args.rail, "rail_y": args.rail_y,
            "string": args.string,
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
        title=f"Horizon sweep, {args.system}, {args.protocol} protocol "
              f"(tolerance {args.tolerance:g})")
    files.append(fig_path)
    _say(args, "wrote " + ", ".join(str(p) for p in files))
    _say(args, f"done in {time.perf_counter() - t_start:.1f} s")
    return 0

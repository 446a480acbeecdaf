"""The ``craneopt`` command line: ``demo``, ``sweep`` and ``interactive``.

Run ``craneopt --help`` or ``craneopt SUBCOMMAND --help``. The same entry point is
``python -m craneopt``. :func:`main` takes an argument list and returns the exit status, so
it can be called from Python and tests. Examples::

    craneopt demo                       # the paper's experiment -> out/ (about 15 s)
    craneopt demo --quick --out /tmp/d  # a few seconds
    craneopt demo --plant continuous --noise 0.002 --estimator ekf
    craneopt sweep --freqs 10 30 --horizons 0.2 0.5 1 2 --budget realtime --out out/sweep
    craneopt sweep --compare-reference tests/data/rhc_runs.json   # overlay the trep runs
    craneopt interactive --freq 10 --horizon-steps 10 --record mouse.json
    craneopt interactive --replay mouse.json --out out/replay     # headless, deterministic

Exit status: 0 success, 2 usage or input error, 3 ``interactive`` without a display (and
without ``--replay``), 4 numerical failure of the integrator.

Files written: ``demo`` -> ``tracking_<f>hz.png``, ``path.png``, ``fig2_sweep.png`` (the
defaults) and ``tracking_paper_<f>hz.png``, ``path_paper.png``, ``fig2_sweep_paper.png`` (the
paper's protocol, its Fig. 5 and Fig. 2), ``sweep.csv``, ``sweep.json`` (both protocols),
``convergence.png``, ``crane.gif``, ``demo_summary.json`` (with the true-plant RMS of both);
``sweep`` -> ``sweep.csv``, ``sweep.json``, ``fig2_sweep.png``; ``interactive`` ->
``<tag>_tracking.png``, ``<tag>_path.png``, ``<tag>.gif``, ``<tag>_run.json`` (deterministic:
states, inputs, reference, metrics) and ``<tag>_timing.json`` (solve times), with ``<tag>``
``interactive`` or ``replay``; ``--record FILE`` the mouse points.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._core import MidpointVI, PlanarCrane, optimize
from ._optional import require
from .reference import Superellipse
from .simulate import simulate_rhc

__all__ = ["main", "build_parser", "CliError"]


class CliError(Exception):
    """A user-facing error: printed as ``craneopt: error: ...`` with exit status 2."""


def _status_name(status: Any) -> str:
    from .interactive import _status_name as name

    return name(status)


def _default_weights() -> tuple[np.ndarray, np.ndarray]:
    from .interactive import default_weights

    return default_weights()


# -------------------------------------------------------------------------------------------
# helpers


def _say(args: argparse.Namespace, *msg: Any) -> None:
    if not getattr(args, "quiet", False):
        print(*msg, flush=True)


def _progress_enabled(args: argparse.Namespace) -> bool:
    if getattr(args, "quiet", False) or getattr(args, "no_progress", False):
        return False
    return True


def _budget_arg(text: str) -> str | float | None:
    from .sweep import resolve_budget

    try:
        resolve_budget(text, 10.0)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def _nonneg_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def _estimator(args: argparse.Namespace) -> str | None:
    est = getattr(args, "estimator", "none")
    return None if est in (None, "none") else str(est)


def _ms(seconds: float) -> str:
    return f"{1e3 * seconds:8.2f}"


def _results_table(rows: Sequence[Any]) -> str:
    """A plain-text table of closed-loop runs (SweepRow-like).

    "real time" is "yes" when the maximum solve time per step is below the period, "mean
    only" when only the mean is; "converged" counts the windows whose solve ended CONVERGED
    (the others hit the budget or the iteration cap).
    """
    head = (f"{'freq':>6} {'N':>4} {'horizon':>8} {'J_norm':>9} {'RMS err':>9} "
            f"{'mean ms':>8} {'max ms':>8} {'period':>8} {'real time':>10} {'converged':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r.feasible_max:
            rt = "yes"
        elif r.feasible:
            rt = "mean only"
        else:
            rt = "no"
        lines.append(
            f"{r.freq:5g}Hz {r.horizon_steps:4d} {r.horizon_s:7.2f}s {r.J_norm:9.4f} "
            f"{1e3 * r.rms_error_m:7.2f}mm {_ms(r.time_mean_s)} {_ms(r.time_max_s)} "
            f"{_ms(r.period_s)} {rt:>10} {f'{r.n_converged}/{r.n_steps}':>10}"
        )
    return "\n".join(lines)


def _write_json(path: Path, doc: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, default=_json_default) + "\n")
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def _run_to_dict(run: Any) -> dict[str, Any]:
    d: dict[str, Any] = {}
    for name in ("freq", "dt", "horizon_steps", "plant", "budget_s", "J_norm", "rms_error_m",
                 "t", "X", "U", "X_ref", "U_ref", "iterations", "statuses", "solve_times_s"):
        if hasattr(run, name):
            d[name] = getattr(run, name)
    return d


# -------------------------------------------------------------------------------------------
# demo

#: The protocols the demo shows: the library's defaults, and the paper's (MODEL_SPEC §5/§7:
#: p = v = 0 targets, reference inputs in the first two periods, cold starts), which
#: reproduces the reference runs exactly.
_PROTOCOLS: dict[str, tuple[str, dict[str, Any]]] = {
    "default": ("consistent", {}),
    "paper": ("paper", {"warm_start": False, "first_input": "reference"}),
}
_PROTOCOL_TITLES = {
    "default": "Default protocol (consistent targets, solved first period, warm start)",
    "paper": "Paper's protocol (p = v = 0 targets, reference first inputs, cold start; "
             "reproduces rhc_runs.json)",
}


def _protocol(name: str) -> tuple[Any, dict[str, Any]]:
    """The reference and the extra ``simulate_rhc`` keywords of a protocol."""
    targets, kw = _PROTOCOLS[name]
    return Superellipse(targets=targets), dict(kw)


def _true_plant(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Any]:
    """The issue-9 benchmark: RMS mass error on the continuous plant, 12 s, converged solves,
    at 10 Hz/N=10 and 30 Hz/N=30, per protocol (mm)."""
    crane = PlanarCrane()
    out: dict[str, Any] = {}
    for name in names:
        ref, kw = _protocol(name)
        out[name] = {}
        for f, n in ((10.0, 10), (30.0, 30)):
            run = simulate_rhc(crane, ref, freq=f, horizon_steps=n, tolerance=args.tolerance,
                               plant="continuous", t_final=12.0, **kw)
            out[name][f"{f:g}Hz_N{n}"] = 1e3 * float(run.rms_error_m)
    return out


def _cmd_demo(args: argparse.Namespace) -> int:
    from . import plotting
    from .animation import animate_crane
    from .sweep import (
        horizon_steps_for,
        progress_iter,
        resolve_budget,
        run_sweep,
        summarize_run,
        write_sweep_csv,
        write_sweep_json,
    )

    require("matplotlib", "plot", "craneopt demo")  # fail before the runs, not after
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = bool(args.quick)
    t_final = args.t_final if args.t_final is not None else (3.0 if quick else 10.0)
    horizon_s = args.horizon if args.horizon is not None else (0.5 if quick else 1.0)
    sweep_h = args.sweep_horizons or ([0.2, 0.6] if quick else [0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0])
    sweep_t = args.sweep_t_final if args.sweep_t_final is not None else (2.0 if quick else 10.0)
    fmt = args.format
    t_start = time.perf_counter()

    crane = PlanarCrane()
    names = list(_PROTOCOLS) if args.protocol == "both" else [args.protocol]
    written: list[Path] = []
    runs_by: dict[str, dict[float, Any]] = {}
    rows_by: dict[str, list[Any]] = {}
    freqs = [float(f) for f in args.freqs]
    _say(args, f"craneopt demo: superellipse, plant={args.plant}, horizon {horizon_s:g} s, "
               f"t_final {t_final:g} s, tolerance {args.tolerance:g}, budget {args.budget}")
    for name in names:
        ref, kw = _protocol(name)
        runs_by[name], rows_by[name] = {}, []
        for f in progress_iter(freqs, desc=f"closed loop ({name})",
                               enabled=_progress_enabled(args)):
            n = horizon_steps_for(horizon_s, f)
            b = resolve_budget(args.budget, f)
            run = simulate_rhc(crane, ref, freq=f, horizon_steps=n, tolerance=args.tolerance,
                                  plant=args.plant, budget_s=b, t_final=t_final,
                                  noise_std=args.noise, estimator=_estimator(args), **kw)
            runs_by[name][f] = run
            rows_by[name].append(summarize_run(
                run, freq=f, horizon_steps=n, plant=args.plant, tolerance=args.tolerance,
                budget_s=b, noise_std=args.noise, t_final=t_final))
        _say(args, f"\n{_PROTOCOL_TITLES[name]}, closed loop (compute time = controller "
                   "solve per RHC step):")
        _say(args, _results_table(rows_by[name]))

    for name in names:
        tag = "" if name == "default" else f"{name}_"
        what = "" if name == "default" else ", the paper's protocol (its Fig. 5)"
        for f, run in runs_by[name].items():
            written.append(out / f"tracking_{tag}{f:g}hz.{fmt}")
            plotting.plot_tracking(
                run, path=written[-1],
                title=f"Superellipse tracking at {f:g} Hz (N = {run.horizon_steps}){what}")
        written.append(out / f"path{'' if not tag else '_' + name}.{fmt}")
        plotting.plot_path(list(runs_by[name].values()), path=written[-1])

    # a small Fig. 2 sweep per protocol (the paper's reproduces the reference runs)
    ref_rows = None
    if args.compare_reference:
        from .sweep import rows_from_reference_runs

        rp = Path(args.compare_reference)
        if not rp.is_file():
            raise CliError(f"--compare-reference: file not found: {str(rp)!r}")
        ref_rows = rows_from_reference_runs(rp, tolerance=args.tolerance)
    srows: list[Any] = []
    for name in names:
        ref, kw = _protocol(name)
        _say(args, f"\nFig. 2 sweep, {name} protocol: horizons {sweep_h} s at {freqs} Hz, "
                   f"t_final {sweep_t:g} s")
        t_sweep = time.perf_counter()
        prow = run_sweep(crane, ref, freqs=freqs, horizons_s=sweep_h, tolerance=args.tolerance,
                         plant=args.plant, budget_s=args.budget, noise_std=args.noise,
                         t_final=sweep_t, progress=_progress_enabled(args),
                         simulate=simulate_rhc, estimator=_estimator(args), **kw)
        _say(args, _results_table(prow))
        _say(args, f"(sweep: {time.perf_counter() - t_sweep:.1f} s)")
        srows.extend(prow)
        written.append(out / f"fig2_sweep{'' if name == 'default' else '_' + name}.{fmt}")
        plotting.plot_cost_and_time_vs_horizon(
            prow, path=written[-1], reference_rows=ref_rows if name == "paper" else None,
            title=f"Horizon sweep, {name} protocol (t_final {sweep_t:g} s)")
    written.append(write_sweep_csv(srows, out / "sweep.csv"))
    written.append(write_sweep_json(srows, out / "sweep.json",
                                    meta={"command": "demo", "plant": args.plant,
                                          "protocols": names}))

    # the true-plant benchmark of the defaults (benches/README.md, "Correct by default")
    true_plant = _true_plant(args, names)
    _say(args, "\nTrue continuous plant, 12 s, converged solves: RMS mass error "
               "(acados in the same harness: 22.6 mm at 10 Hz/N=10, 22.2 mm at 30 Hz/N=30)")
    for name, vals in true_plant.items():
        _say(args, f"  {name:8s} " + "   ".join(f"{k.replace('_', ' ')}: {v:6.2f} mm"
                                                 for k, v in vals.items()))
    main_name = names[0]
    runs = runs_by[main_name]
    rows = rows_by[main_name]
    ref, _ = _protocol(main_name)

    # convergence of one window: 10 Hz (or the first frequency), from the closed-loop state
    f0 = freqs[0]
    run0 = runs[f0]
    vi = MidpointVI(crane, dt=1.0 / f0)
    k0 = min(len(run0.t) - 1, int(round(min(3.0, t_final / 2) * f0)))
    n_win = horizon_steps_for(2.0 if not quick else 1.0, f0)
    times = run0.t[k0] + np.arange(n_win + 1) / f0
    X_ref, U_ref = ref.window(times)
    Q, R = _default_weights()
    sol = optimize(vi, np.asarray(run0.X[k0]), X_ref, U_ref, Q, R, tolerance=1e-6,
                   max_iterations=50)
    written.append(out / f"convergence.{fmt}")
    plotting.plot_convergence(
        sol, tolerance=1e-6, path=written[-1],
        title=f"One window: {f0:g} Hz, N = {n_win}, from t = {run0.t[k0]:.1f} s "
              f"({sol.iterations} iterations, {1e3 * sol.solve_time_s:.1f} ms)")

    if not args.no_animation:
        anim = animate_crane(run0, out / "crane.gif", max_frames=40 if quick else 120)
        written.append(anim.saved_path)  # type: ignore[attr-defined]  # set by animate_crane

    summary = {
        "command": "demo", "quick": quick, "plant": args.plant, "t_final": t_final,
        "horizon_s": horizon_s, "tolerance": args.tolerance, "budget": args.budget,
        "noise_std": args.noise, "estimator": args.estimator,
        "protocol": main_name,
        "runs": [r.as_dict() for r in rows],
        "protocol_runs": {k: [r.as_dict() for r in v] for k, v in rows_by.items()},
        "true_plant_rms_mm": true_plant,
        "window": {"freq": f0, "horizon_steps": n_win, "t0": float(run0.t[k0]),
                   "iterations": int(sol.iterations), "cost": float(sol.cost),
                   "status": _status_name(sol.status),
                   "solve_time_s": float(sol.solve_time_s)},
        "files": [str(p) for p in written],
        "elapsed_s": time.perf_counter() - t_start,
    }
    written.append(_write_json(out / "demo_summary.json", summary))
    _say(args, f"\nwrote {len(written)} files to {out}/:")
    for p in written:
        _say(args, f"  {p}")
    _say(args, f"done in {time.perf_counter() - t_start:.1f} s")
    return 0


# -------------------------------------------------------------------------------------------
# sweep


def _cmd_sweep(args: argparse.Namespace) -> int:
    from . import plotting
    from .sweep import rows_from_reference_runs, run_sweep, write_sweep_csv, write_sweep_json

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
    rows = run_sweep(crane, ref, freqs=args.freqs, horizons_s=args.horizons,
                     tolerance=args.tolerance, plant=args.plant, budget_s=args.budget,
                     noise_std=args.noise, t_final=args.t_final,
                     progress=_progress_enabled(args), simulate=simulate_rhc,
                     estimator=_estimator(args), **kw)
    _say(args, _results_table(rows))
    meta = {"command": "sweep", "freqs": args.freqs, "horizons_s": args.horizons,
            "plant": args.plant, "tolerance": args.tolerance, "budget": args.budget,
            "noise_std": args.noise, "estimator": args.estimator, "t_final": args.t_final,
            "protocol": args.protocol, "elapsed_s": time.perf_counter() - t_start}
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


# -------------------------------------------------------------------------------------------
# interactive


def _write_stream_outputs(args: argparse.Namespace, run: Any, out: Path, tag: str,
                          animate: bool = True) -> list[Path]:
    from . import plotting
    from .animation import animate_crane

    files = []
    files.append(out / f"{tag}_tracking.{args.format}")
    plotting.plot_tracking(run, path=files[-1], title=f"Drawn path tracking ({run.freq:g} Hz, "
                           f"N = {run.horizon_steps}, delay {run.delay_s:g} s)")
    files.append(out / f"{tag}_path.{args.format}")
    plotting.plot_path(run, path=files[-1], title="Drawn path (reference) and mass path")
    if animate:
        anim = animate_crane(run, out / f"{tag}.gif", max_frames=80)
        files.append(anim.saved_path)  # type: ignore[attr-defined]  # set by animate_crane
    files.append(_write_json(out / f"{tag}_run.json", run.to_json_dict()))
    timing = {"solve_times_s": run.solve_times_s.tolist(),
              "mean_s": float(np.mean(run.solve_times_s)) if len(run.solve_times_s) else None,
              "max_s": float(np.max(run.solve_times_s)) if len(run.solve_times_s) else None,
              "period_s": run.dt}
    files.append(_write_json(out / f"{tag}_timing.json", timing))
    return files


def _cmd_interactive(args: argparse.Namespace) -> int:
    from .interactive import (
        InteractiveApp,
        StreamingLoop,
        display_available,
        load_record,
        run_points,
        save_record,
    )
    from .sweep import resolve_budget

    require("matplotlib", "plot", "craneopt interactive")  # the window and the replay's figures
    out = Path(args.out)
    if args.replay:
        rec = load_record(args.replay)
        freq = args.freq if args.freq is not None else float(rec.get("freq", 10.0))
        n = args.horizon_steps if args.horizon_steps is not None else int(
            rec.get("horizon_steps", 10))
        budget = resolve_budget(args.budget if args.budget is not None else "none", freq)
        h0 = float(rec.get("robot_height", 1.0))
        crane = PlanarCrane(robot_height=h0)
        start = rec.get("start")
        duration = args.duration if args.duration is not None else rec.get("duration")
        _say(args, f"craneopt interactive --replay {args.replay}: {len(rec['points'])} points, "
                   f"{freq:g} Hz, N = {n}, budget {budget}")
        run = run_points(rec["points"], crane=crane, freq=freq, horizon_steps=n,
                         t_final=float(duration) if duration is not None else None,
                         budget_s=budget, tolerance=args.tolerance,
                         start=tuple(start) if start is not None else None,
                         progress=_progress_enabled(args))
        out.mkdir(parents=True, exist_ok=True)
        files = _write_stream_outputs(args, run, out, "replay", animate=not args.no_animation)
        _say(args, f"J_norm {run.J_norm:.4f}, RMS error {1e3 * run.rms_error_m:.1f} mm, "
                   f"mean solve {1e3 * float(np.mean(run.solve_times_s)):.2f} ms "
                   f"(period {1e3 * run.dt:.1f} ms)")
        _say(args, "wrote " + ", ".join(str(p) for p in files))
        if args.record:
            save_record(args.record, run.points, **_record_settings(run, h0, start, duration))
        return 0

    ok, why = display_available()
    if not ok:
        print(f"craneopt interactive: cannot open a window: {why}.\n"
              "Run it on a machine with a display and an interactive matplotlib backend, "
              "or give --replay FILE to run recorded points headless.", file=sys.stderr)
        return 3

    import matplotlib.pyplot as plt  # pragma: no cover

    freq = args.freq if args.freq is not None else 10.0  # pragma: no cover
    n = args.horizon_steps if args.horizon_steps is not None else 10  # pragma: no cover
    budget = resolve_budget(args.budget if args.budget is not None else "realtime", freq)
    crane = PlanarCrane()  # pragma: no cover
    loop = StreamingLoop(crane, freq=freq, horizon_steps=n, budget_s=budget,
                         tolerance=args.tolerance)  # pragma: no cover
    app = InteractiveApp(loop, duration_s=args.duration)  # pragma: no cover
    app.start()  # pragma: no cover
    print("move the mouse in the window to draw the mass path; close the window to stop")
    plt.show()  # pragma: no cover
    run = loop.result()  # pragma: no cover
    if args.record:  # pragma: no cover
        save_record(args.record, app.recorded,
                    **_record_settings(run, loop.robot_height, loop.start, loop.time))
        print(f"recorded {len(app.recorded)} points to {args.record}")
    if len(run.U):  # pragma: no cover
        out.mkdir(parents=True, exist_ok=True)
        files = _write_stream_outputs(args, run, out, "interactive",
                                      animate=not args.no_animation)
        print("wrote " + ", ".join(str(p) for p in files))
    return 0  # pragma: no cover


def _record_settings(run: Any, h0: float, start: Any, duration: Any) -> dict[str, Any]:
    return {"delay": run.delay_s, "robot_height": h0, "min_string_length": 0.2,
            "freq": run.freq, "horizon_steps": run.horizon_steps,
            "start": list(start) if start is not None else None,
            "duration": float(duration) if duration is not None else None}


# -------------------------------------------------------------------------------------------
# parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``craneopt`` command."""
    p = argparse.ArgumentParser(
        prog="craneopt",
        description="Real-time trajectory optimization and receding-horizon control of a "
                    "planar crane with discrete mechanics.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def common(sp: argparse.ArgumentParser, out_default: str) -> None:
        sp.add_argument("--out", default=out_default, metavar="DIR",
                        help=f"output folder (default: {out_default})")
        sp.add_argument("--format", default="png", choices=("png", "pdf", "svg"),
                        help="figure file format (default: png)")
        sp.add_argument("--dpi", type=_positive_int, default=120,
                        help="resolution of PNG figures (default: 120; the GIF uses 72)")
        sp.add_argument("--tolerance", type=_positive_float, default=1e-6,
                        help="descent tolerance of each window solve (default: 1e-6)")
        sp.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
        sp.add_argument("--no-progress", action="store_true", help="no progress bars")

    d = sub.add_parser("demo", help="the paper's experiment in simulation: figures, animation",
                       description="Simulate the paper's superellipse experiment at 10 Hz and "
                       "30 Hz, print a results table and write the tracking figures, a small "
                       "Fig. 2 sweep, the convergence of one window and an animation.")
    common(d, "out")
    d.add_argument("--quick", action="store_true",
                   help="short runs and a tiny sweep (a few seconds)")
    d.add_argument("--plant", default="vi", choices=("vi", "continuous"),
                   help="simulated plant: the VI itself or the continuous crane (default: vi)")
    d.add_argument("--freqs", type=_positive_float, nargs="+", default=[10.0, 30.0],
                   metavar="HZ", help="control frequencies (default: 10 30)")
    d.add_argument("--horizon", type=_positive_float, default=None, metavar="S",
                   help="horizon length in seconds of the tracking runs (default: 1.0; "
                        "quick: 0.5)")
    d.add_argument("--t-final", type=_positive_float, default=None, metavar="S",
                   help="simulated time of the tracking runs (default: 10; quick: 3)")
    d.add_argument("--sweep-horizons", type=_positive_float, nargs="+", default=None,
                   metavar="S", help="horizons of the sweep (default: 0.2 0.4 0.6 0.8 1.0 1.5 2.0;"
                                     " quick: 0.2 0.6)")
    d.add_argument("--sweep-t-final", type=_positive_float, default=None, metavar="S",
                   help="simulated time of each sweep run (default: 10; quick: 2)")
    d.add_argument("--compare-reference", default=None, metavar="RHC_RUNS_JSON",
                   help="overlay the trep reference runs (rhc_runs.json) on the sweep figure "
                        "of the paper's protocol (the protocol they were made with)")
    d.add_argument("--budget", type=_budget_arg, default="none",
                   help="time budget per solve: realtime (1/f), none, or seconds (default: "
                        "none, so the results do not depend on machine load; the table "
                        "still compares each solve time with the period)")
    d.add_argument("--noise", type=_nonneg_float, default=0.0, metavar="STD",
                   help="measurement noise standard deviation (default: 0)")
    d.add_argument("--estimator", default="none", choices=("none", "ekf"),
                   help="state estimate from noisy measurements: none (use them as they are) "
                        "or the EKF (default: none)")
    d.add_argument("--no-animation", action="store_true", help="skip the GIF")
    d.add_argument("--protocol", default="both", choices=("both", "default", "paper"),
                   help="the library's defaults, the paper's protocol (which reproduces the "
                        "reference runs; its figures are tagged _paper), or both (default)")
    d.set_defaults(func=_cmd_demo)

    s = sub.add_parser("sweep", help="the Fig. 2 sweep: cost and compute time vs horizon",
                       description="Closed-loop runs over horizons and frequencies; writes "
                       "sweep.csv, sweep.json and the Fig. 2 figure.")
    common(s, "out/sweep")
    s.add_argument("--freqs", type=_positive_float, nargs="+", default=[10.0, 30.0],
                   metavar="HZ", help="control frequencies (default: 10 30)")
    s.add_argument("--horizons", type=_positive_float, nargs="+",
                   default=[0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0], metavar="S",
                   help="horizon lengths in seconds (default: 0.2 0.4 0.6 0.8 1.0 1.5 2.0)")
    s.add_argument("--plant", default="vi", choices=("vi", "continuous"),
                   help="simulated plant (default: vi)")
    s.add_argument("--noise", type=_nonneg_float, default=0.0, metavar="STD",
                   help="measurement noise standard deviation (default: 0)")
    s.add_argument("--budget", type=_budget_arg, default="none",
                   help="time budget per solve: realtime (1/f), none, or seconds "
                        "(default: none)")
    s.add_argument("--t-final", type=_positive_float, default=10.0, metavar="S",
                   help="simulated time of each run (default: 10)")
    s.add_argument("--estimator", default="none", choices=("none", "ekf"),
                   help="state estimator with --noise (default: none)")
    s.add_argument("--compare-reference", default=None, metavar="RHC_RUNS_JSON",
                   help="overlay the trep reference runs (rhc_runs.json) on the figure")
    s.add_argument("--protocol", default="default", choices=("default", "paper"),
                   help="the library's defaults, or the paper's protocol (p = v = 0 targets, "
                        "reference first inputs, cold starts), which reproduces the reference "
                        "runs (default: default)")
    s.set_defaults(func=_cmd_sweep)

    i = sub.add_parser("interactive", help="draw the mass path with the mouse; the crane follows",
                       description="Open a window in which the mouse draws the mass's path; the "
                       "simulated crane follows in real time through the receding-horizon "
                       "controller, with the reference delayed by w = N*dt. Without a display, "
                       "--replay FILE runs recorded points headless.")
    common(i, "out/interactive")
    i.add_argument("--freq", type=_positive_float, default=None, metavar="HZ",
                   help="control frequency (default: 10, or the record's)")
    i.add_argument("--horizon-steps", type=_positive_int, default=None, metavar="N",
                   help="horizon steps N (default: 10, or the record's)")
    i.add_argument("--record", default=None, metavar="FILE",
                   help="save the mouse points (JSON) to FILE")
    i.add_argument("--replay", default=None, metavar="FILE",
                   help="run recorded points headless and write the figures, the animation "
                        "and a JSON of the run")
    i.add_argument("--budget", type=_budget_arg, default=None,
                   help="time budget per solve (default: realtime live, none on replay, "
                        "which makes a replay deterministic)")
    i.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                   help="stop after S seconds (default: until the window is closed; on "
                        "replay: the record's duration, else last point + delay + 1 s)")
    i.add_argument("--no-animation", action="store_true", help="skip the GIF")
    i.set_defaults(func=_cmd_interactive)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``craneopt`` command with ``argv`` (default: ``sys.argv[1:]``); returns the
    exit status (0 success, 2 usage or input error, 3 no display for ``interactive``,
    4 numerical failure of the integrator)."""
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    from . import plotting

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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

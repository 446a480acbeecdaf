"""``craneopt demo``: the paper's experiment (planar crane) or a 3-D tracking run."""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._core import MidpointVI, PlanarCrane, optimize
from .._optional import require
from ..reference import Superellipse
from ..simulate import simulate_rhc
from ..systems import default_weights, status_name
from ._common import (
    CliError,
    _estimator,
    _limits,
    _progress_enabled,
    _results_table,
    _say,
    _write_json,
)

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


def _write_summary(args: argparse.Namespace, out: Path, summary: dict[str, Any],
                   written: list[Path], t_start: float) -> int:
    """Writes ``demo_summary.json`` (``summary`` lists ``written``), says which files the demo
    wrote and how long it took; the demo's exit status (0)."""
    written.append(_write_json(out / "demo_summary.json", summary))
    _say(args, f"\nwrote {len(written)} files to {out}/:")
    for p in written:
        _say(args, f"  {p}")
    _say(args, f"done in {time.perf_counter() - t_start:.1f} s")
    return 0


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
    from .. import plotting
    from ..sweep import (
        horizon_steps_for,
        progress_iter,
        resolve_budget,
        run_sweep,
        summarize_run,
        write_sweep_csv,
        write_sweep_json,
    )

    system = getattr(args, "system", "planar")
    if system not in ("planar", "spatial"):
        return _cmd_demo_file(args)
    limits = _limits(args, system)
    if system == "spatial":
        return _cmd_demo_spatial(args, limits)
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
                                  noise_std=args.noise, estimator=_estimator(args),
                                  limits=limits, **kw)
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
        from ..sweep import rows_from_reference_runs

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
                         simulate=simulate_rhc, estimator=_estimator(args), limits=limits,
                         **kw)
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

    f0 = freqs[0]
    run0 = runs[f0]
    sol, n_win, k0 = _window_and_animation(args, crane, ref, run0, t_final, written, "")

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
                   "status": status_name(sol.status),
                   "solve_time_s": float(sol.solve_time_s)},
        "files": [str(p) for p in written],
        "elapsed_s": time.perf_counter() - t_start,
    }
    return _write_summary(args, out, summary, written, t_start)


def _window_and_animation(args: argparse.Namespace, crane: Any, ref: Any, run0: Any,
                          t_final: float, written: list[Path], tag: str) -> tuple[Any, int, int]:
    """The convergence figure of one window (from ``run0``'s state at 3 s or mid-run) and the
    animation of ``run0``; appends the files to ``written``; returns ``(solution, N, k0)``."""
    from .. import plotting
    from ..animation import animate_crane
    from ..sweep import horizon_steps_for

    out, fmt, quick, f0 = Path(args.out), args.format, bool(args.quick), float(run0.freq)
    vi = MidpointVI(crane, dt=1.0 / f0)
    k0 = min(len(run0.t) - 1, int(round(min(3.0, t_final / 2) * f0)))
    n_win = horizon_steps_for(2.0 if not quick else 1.0, f0)
    X_ref, U_ref = ref.window(run0.t[k0] + np.arange(n_win + 1) / f0,
                              mass=float(crane.mass), gravity=float(crane.gravity))
    Q, R = default_weights(crane)
    sol = optimize(vi, np.asarray(run0.X[k0]), X_ref, U_ref, Q, R, tolerance=1e-6,
                   max_iterations=50)
    written.append(out / f"convergence{tag}.{fmt}")
    plotting.plot_convergence(
        sol, tolerance=1e-6, path=written[-1],
        title=f"One window: {f0:g} Hz, N = {n_win}, from t = {run0.t[k0]:.1f} s "
              f"({sol.iterations} iterations, {1e3 * sol.solve_time_s:.1f} ms)")
    if not args.no_animation:
        anim = animate_crane(run0, out / f"crane{tag}.gif", max_frames=40 if quick else 120)
        written.append(anim.saved_path)  # type: ignore[attr-defined]  # set by animate_crane
    return sol, n_win, k0


def spatial_crane() -> Any:
    """A ``SpatialCrane()`` (``CliError`` if the compiled core has none)."""
    from .. import _core

    cls = getattr(_core, "SpatialCrane", None)
    if cls is None:
        raise CliError("--system spatial: this build of craneopt._core has no SpatialCrane")
    return cls()


def _cmd_demo_spatial(args: argparse.Namespace, limits: Any = None) -> int:
    """``craneopt demo --system spatial``: the spatial crane tracks a closed 3-D curve
    (:class:`craneopt.reference.Lissajous3D`) with the default protocol; the table, the
    tracking figures (x, y, z), the top and side views of the path, the convergence of one
    window and the animation in two views. ``limits`` (``--rail`` on xr, ``--rail-y`` on yr,
    ``--string`` on r, ``--max-speed``: the robot's speed on each horizontal axis and the
    winch's) apply to the closed loops; the summary records, per run, the worst limit
    violation and the periods at which a limit binds (:func:`craneopt.studies.limit_record`)."""
    from .. import plotting
    from ..reference import Lissajous3D
    from ..studies.montecarlo import limit_record
    from ..sweep import horizon_steps_for, progress_iter, resolve_budget, summarize_run

    require("matplotlib", "plot", "craneopt demo")  # fail before the runs, not after
    crane = spatial_crane()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = bool(args.quick)
    t_final = args.t_final if args.t_final is not None else (3.0 if quick else 10.0)
    horizon_s = args.horizon if args.horizon is not None else (0.5 if quick else 1.0)
    fmt = args.format
    t_start = time.perf_counter()
    ref = Lissajous3D(robot_height=float(crane.robot_height))
    freqs = [float(f) for f in args.freqs]
    _say(args, f"craneopt demo --system spatial: {ref!r}, plant={args.plant}, horizon "
               f"{horizon_s:g} s, t_final {t_final:g} s, tolerance {args.tolerance:g}, "
               f"budget {args.budget}")
    runs: dict[float, Any] = {}
    rows: list[Any] = []
    for f in progress_iter(freqs, desc="closed loop (spatial)", enabled=_progress_enabled(args)):
        n = horizon_steps_for(horizon_s, f)
        b = resolve_budget(args.budget, f)
        run = simulate_rhc(crane, ref, freq=f, horizon_steps=n, tolerance=args.tolerance,
                           plant=args.plant, budget_s=b, t_final=t_final,
                           noise_std=args.noise, estimator=_estimator(args), limits=limits)
        runs[f] = run
        rows.append(summarize_run(run, freq=f, horizon_steps=n, plant=args.plant,
                                  tolerance=args.tolerance, budget_s=b, noise_std=args.noise,
                                  t_final=t_final))
    _say(args, "\nSpatial crane, closed loop (compute time = controller solve per RHC step):")
    _say(args, _results_table(rows))
    limit_rows: dict[str, Any] = {}
    if limits is not None:
        for f, run in runs.items():
            u_v, r_v, x_v, n_bound = limit_record(run, limits)
            limit_rows[f"{f:g}Hz"] = {"input_violation_max": u_v, "rate_violation_max": r_v,
                                      "limit_bound_periods": n_bound, "periods": run.L}
            _say(args, f"limits at {f:g} Hz: a limit binds in {n_bound} of {run.L} periods; "
                       f"worst input violation {u_v:g} m, speed {r_v:g} m/s")
    written: list[Path] = []
    for f, run in runs.items():
        written.append(out / f"tracking_spatial_{f:g}hz.{fmt}")
        plotting.plot_tracking(run, path=written[-1],
                               title=f"3-D tracking at {f:g} Hz (N = {run.horizon_steps})")
    written.append(out / f"path_spatial.{fmt}")
    plotting.plot_path(list(runs.values()), path=written[-1])

    f0 = freqs[0]
    run0 = runs[f0]
    sol, n_win, k0 = _window_and_animation(args, crane, ref, run0, t_final, written, "_spatial")
    summary = {
        "command": "demo", "system": "spatial", "quick": quick, "plant": args.plant,
        "t_final": t_final, "horizon_s": horizon_s, "tolerance": args.tolerance,
        "budget": args.budget, "noise_std": args.noise, "estimator": args.estimator,
        "reference": repr(ref), "runs": [r.as_dict() for r in rows],
        "limits": {"rail": args.rail, "rail_y": getattr(args, "rail_y", None),
                   "string": args.string, "max_speed": args.max_speed,
                   "per_run": limit_rows} if limits is not None else None,
        "window": {"freq": f0, "horizon_steps": n_win, "t0": float(run0.t[k0]),
                   "iterations": int(sol.iterations), "cost": float(sol.cost),
                   "status": status_name(sol.status), "solve_time_s": float(sol.solve_time_s)},
        "files": [str(p) for p in written],
        "elapsed_s": time.perf_counter() - t_start,
    }
    return _write_summary(args, out, summary, written, t_start)


# -------------------------------------------------------------------------------------------
# demo --system FILE.py: a user-defined system


#: What a system file may define for ``craneopt demo --system FILE.py`` (besides the required
#: ``system`` and ``reference``), with the defaults used when it does not.
SYSTEM_FILE_DEFAULTS: dict[str, Any] = {
    "freq": 10.0, "horizon_steps": 10, "t_final": 10.0, "Q": None, "R": None,
    "limits": None, "view": "auto",
}


def _system_arg(value: str) -> str:
    """``--system``: ``planar``, ``spatial`` or the path of a ``.py`` system file."""
    if value in ("planar", "spatial") or value.endswith(".py"):
        return value
    raise argparse.ArgumentTypeError(
        f"expected planar, spatial or a system file FILE.py, got {value!r}")


def load_system_file(path: str | Path) -> dict[str, Any]:
    """Run a system file and return what the demo needs from it.

    The file (plain Python, run with :func:`runpy.run_path`) defines ``system`` (a
    :class:`craneopt.frames.System`, or any craneopt system) and ``reference`` (an object
    with ``window(times) -> (X_ref (N+1, nx), U_ref (N, nu))``, e.g. a
    :class:`craneopt.frames.TrajectoryReference`); optionally ``freq`` [Hz],
    ``horizon_steps``, ``t_final`` [s], ``Q (nx, nx)``, ``R (nu, nu)``, ``limits`` (a
    :class:`craneopt.Limits`) and ``view`` (the projection of the frame-tree drawing,
    :func:`craneopt.plotting.frame_tree_views`); the defaults are
    :data:`SYSTEM_FILE_DEFAULTS`. ``CliError`` naming the file and what is missing.
    """
    import runpy

    p = Path(path)
    if not p.is_file():
        raise CliError(f"--system: file not found: {str(p)!r}")
    try:
        ns = runpy.run_path(str(p), run_name="craneopt_system_file")
    except Exception as e:  # the user's code: report it as a CLI error
        raise CliError(f"--system {p}: running the file failed: {type(e).__name__}: {e}") from e
    for key in ("system", "reference"):
        if key not in ns:
            raise CliError(f"--system {p}: the file must define {key!r} (see examples/frames/)")
    system = ns["system"]
    if not hasattr(system, "state_names") or not hasattr(system, "input_names"):
        raise CliError(f"--system {p}: 'system' must be a craneopt system (craneopt.frames."
                       f"System), got {type(system).__name__}")
    if not callable(getattr(ns["reference"], "window", None)):
        raise CliError(f"--system {p}: 'reference' must have a window(times) method, got "
                       f"{type(ns['reference']).__name__}")
    out = {k: ns.get(k, v) for k, v in SYSTEM_FILE_DEFAULTS.items()}
    out["system"], out["reference"], out["path"] = system, ns["reference"], p
    return out


def _cmd_demo_file(args: argparse.Namespace) -> int:
    """``craneopt demo --system FILE.py``: the closed loop of a user-defined system.

    The plant is the controller's own model, the ``MidpointVI`` of the file's system at
    ``dt = 1/freq`` (``--plant vi``), or its continuous dynamics (``--plant continuous``,
    :class:`craneopt.plant.ContinuousFramesPlant`); ``--noise``/``--estimator`` add
    measurement noise and the EKF. Writes
    the tracking figure, the frame tree at a few instants, its animation and
    ``demo_summary.json``."""
    from .. import plotting
    from ..sweep import resolve_budget

    require("matplotlib", "plot", "craneopt demo")
    if _limits(args) is not None:
        raise CliError("--rail/--string/--max-speed are the planar crane's limits; a system "
                       "file defines its own 'limits'")
    spec = load_system_file(args.system)
    system, ref = spec["system"], spec["reference"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = bool(args.quick)
    freq = float(spec["freq"])
    t_final = float(args.t_final if args.t_final is not None else spec["t_final"])
    if quick and args.t_final is None:
        t_final = min(t_final, 3.0)
    n = int(spec["horizon_steps"]) if args.horizon is None else max(1, round(args.horizon * freq))
    budget = resolve_budget(args.budget, freq)
    t_start = time.perf_counter()
    plant = ("its continuous dynamics" if args.plant == "continuous"
             else f"its MidpointVI at dt = {1 / freq:.4g} s")
    _say(args, f"craneopt demo --system {spec['path']}: {system!r}\n  {freq:g} Hz, N = {n} "
               f"({n / freq:.3g} s), t_final {t_final:g} s, plant: {plant}, tolerance "
               f"{args.tolerance:g}")
    try:
        run = simulate_rhc(system, ref, freq=freq, horizon_steps=n, tolerance=args.tolerance,
                           plant=args.plant, budget_s=budget, t_final=t_final, Q=spec["Q"],
                           R=spec["R"], noise_std=args.noise, estimator=_estimator(args),
                           limits=spec["limits"])
    except (TypeError, ValueError) as e:
        raise CliError(f"--system {spec['path']}: {e}") from e
    _say(args, run.summary())
    fmt = args.format
    stem = spec["path"].stem
    written: list[Path] = [out / f"tracking_{stem}.{fmt}"]
    plotting.plot_tracking(run, path=written[-1],
                           title=f"{stem}: dynamic configurations at {freq:g} Hz (N = {n})")
    written.append(out / f"frames_{stem}.{fmt}")
    plotting.plot_frame_tree(system, run, view=spec["view"], path=written[-1],
                             title=f"{stem}: the frame tree along the run")
    if not args.no_animation:
        from ..animation import animate_frames

        anim = animate_frames(system, run, out / f"frames_{stem}.gif", view=spec["view"],
                              max_frames=40 if quick else 120)
        written.append(anim.saved_path)  # type: ignore[attr-defined]
    summary = {
        "command": "demo", "system": str(spec["path"]), "quick": quick, "plant": args.plant,
        "freq": freq, "horizon_steps": n, "t_final": t_final, "tolerance": args.tolerance,
        "budget": args.budget, "noise_std": args.noise, "estimator": args.estimator,
        "state_names": list(run.state_names), "input_names": list(run.input_names),
        "J_norm": run.J_norm, "rms_error": run.rms_error_m, "fallbacks": run.fallbacks,
        "error": run.error, "solve_time_mean_s": float(np.nanmean(run.solve_times_s)),
        "iterations_mean": float(np.mean(run.iterations)),
        "files": [str(p) for p in written],
        "elapsed_s": time.perf_counter() - t_start,
    }
    return _write_summary(args, out, summary, written, t_start)

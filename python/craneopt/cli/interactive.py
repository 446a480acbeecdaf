"""``craneopt interactive``: draw the mass path with the mouse, or replay a record."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .._core import PlanarCrane
from .._optional import require
from ._common import _progress_enabled, _say, _write_json

# -------------------------------------------------------------------------------------------
# interactive


def _write_stream_outputs(args: argparse.Namespace, run: Any, out: Path, tag: str,
                          animate: bool = True) -> list[Path]:
    from .. import plotting
    from ..animation import animate_crane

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
    from ..interactive import (
        InteractiveApp,
        StreamingLoop,
        display_available,
        load_record,
        run_points,
        save_record,
    )
    from ..sweep import resolve_budget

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

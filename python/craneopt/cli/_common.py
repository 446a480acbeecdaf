"""Helpers shared by the commands: errors, argument types, tables, JSON."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


class CliError(Exception):
    """A user-facing error: printed as ``craneopt: error: ...`` with exit status 2."""


# -------------------------------------------------------------------------------------------
# helpers


def add_limit_options(sp: argparse.ArgumentParser, spatial: bool = False) -> None:
    """``--rail``, ``--string``, ``--max-speed`` (and ``--rail-y`` with ``spatial``): the
    crane's actuator limits (:func:`_limits`)."""
    sp.add_argument("--rail", type=float, nargs=2, default=None, metavar=("X_MIN", "X_MAX"),
                    help="robot rail limits [m] on xr (default: none)")
    if spatial:
        sp.add_argument("--rail-y", type=float, nargs=2, default=None,
                        metavar=("Y_MIN", "Y_MAX"),
                        help="--system spatial: robot limits [m] on yr, the second "
                             "horizontal axis (default: none)")
    sp.add_argument("--string", type=float, nargs=2, default=None, metavar=("R_MIN", "R_MAX"),
                    help="string length limits [m] on r (default: none)")
    sp.add_argument("--max-speed", type=float, nargs=2, default=None,
                    metavar=("V_ROBOT", "V_WINCH"),
                    help="speed limits [m/s] of the robot (each horizontal axis: xr, and yr "
                         "on the spatial crane) and of the winch (r) (default: none)")


def _limits(args: argparse.Namespace, system: str = "planar") -> Any:
    """The :class:`craneopt.Limits` of ``--rail``/``--rail-y``/``--string``/``--max-speed``
    for the ``system``'s inputs (planar ``[xr, r]``, spatial ``[xr, yr, r]``), or None."""
    rail = getattr(args, "rail", None)
    rail_y = getattr(args, "rail_y", None)
    string = getattr(args, "string", None)
    speed = getattr(args, "max_speed", None)
    if rail_y is not None and system != "spatial":
        raise CliError("--rail-y: the spatial crane's second horizontal axis (yr); only with "
                       "--system spatial")
    if rail is None and rail_y is None and string is None and speed is None:
        return None
    from .._core import Limits

    inf = math.inf
    axes = [rail] + ([rail_y] if system == "spatial" else [])  # the robot's axes, then r
    lo = [b[0] if b else -inf for b in axes] + [string[0] if string else -inf]
    hi = [b[1] if b else inf for b in axes] + [string[1] if string else inf]
    rate = None if speed is None else [speed[0]] * len(axes) + [speed[1]]
    try:
        return Limits(u_lower=lo, u_upper=hi, rate_max=rate)
    except ValueError as e:
        names = "--rail/--rail-y" if system == "spatial" else "--rail"
        raise CliError(f"{names}/--string/--max-speed: {e}") from e


def _say(args: argparse.Namespace, *msg: Any) -> None:
    if not getattr(args, "quiet", False):
        print(*msg, flush=True)


def _progress_enabled(args: argparse.Namespace) -> bool:
    if getattr(args, "quiet", False) or getattr(args, "no_progress", False):
        return False
    return True


def _budget_arg(text: str) -> str | float | None:
    from ..sweep import resolve_budget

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

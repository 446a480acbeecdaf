"""Figures for craneopt runs: the paper's Fig. 2 and Fig. 5, optimizer convergence, mass paths.

Every function returns the matplotlib :class:`~matplotlib.figure.Figure` it drew and, when
``path`` is given, also saves it there (the format follows the suffix: ``.png``, ``.pdf``,
``.svg``...). matplotlib (the ``craneopt[plot]`` extra) is imported inside the functions, so
``import craneopt`` needs only numpy.

The functions are duck-typed on their inputs: a closed-loop run is anything with the
attributes of :class:`RunResult` (``craneopt.simulate_rhc`` returns one), a sweep row is a
:class:`craneopt.sweep.SweepRow` or a mapping with the same keys, and an optimizer solution is
anything with a ``history`` of per-iteration records (``craneopt.optimize`` returns one).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ._optional import require
from .systems import Layout, run_layout

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "RunResult",
    "SolutionLike",
    "HistoryRecord",
    "plot_cost_and_time_vs_horizon",
    "plot_tracking",
    "plot_convergence",
    "plot_path",
    "plot_frame_tree",
    "frame_tree_views",
    "history_records",
    "infer_robot_height",
    "save_figure",
    "settings_label",
    "DEFAULT_DPI",
]

#: The planar crane's state column indices, x = [xm, ym, xr, r, pxm, pym, vxr, vr] (other
#: systems: :func:`craneopt.systems.run_layout`).
XM, YM, XR, R = 0, 1, 2, 3

#: One colour per control frequency, stable across figures (10 Hz blue, 30 Hz orange, ...).
_FREQ_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


@runtime_checkable
class RunResult(Protocol):
    """What the plotting and animation functions read from a closed-loop run.

    ``craneopt.simulate_rhc`` returns an object of this shape (``SimulationResult``).
    ``X_est`` may be absent or ``None``; ``freq``, ``horizon_steps`` and ``J_norm`` are only
    used for labels. The system is the run's ``state_names``/``input_names`` if it has them,
    else the built-in crane with that many states (:func:`craneopt.systems.run_layout`).
    """

    t: NDArray[np.float64]  # (L+1,)
    X: NDArray[np.float64]  # (L+1, nx) plant states at t_k
    U: NDArray[np.float64]  # (L, nu)
    X_ref: NDArray[np.float64]  # (L+1, nx)
    J_norm: float
    rms_error_m: float
    solve_times_s: NDArray[np.float64]  # (L,)
    freq: float
    dt: float
    horizon_steps: int


class HistoryRecord(Protocol):
    """One optimizer iteration: the cost and directional derivative at the iterate."""

    cost: float
    dcost: float


class SolutionLike(Protocol):
    """An optimizer solution with a per-iteration ``history``."""

    @property
    def history(self) -> Sequence[Any]: ...


# --------------------------------------------------------------------------------------------
# small helpers


#: Resolution of saved raster figures when a function's ``dpi`` is None.
DEFAULT_DPI = 120


def save_figure(fig: Figure, path: str | Path | None, *, dpi: int | None = None) -> Path | None:
    """Save ``fig`` to ``path`` (creating parent folders) and return the path; None: no-op.

    ``dpi`` None means :data:`DEFAULT_DPI`.
    """
    if path is None:
        return None
    if dpi is None:
        dpi = DEFAULT_DPI
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)  # constrained layout sets the margins
    return p


def _new_figure(nrows: int, ncols: int, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """A fresh figure not registered with pyplot (no global state, no window, no leak)."""
    require("matplotlib", "plot", "craneopt's figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _get(obj: Any, name: str, default: Any = None) -> Any:
    """Read ``name`` from a mapping or an attribute of an object."""
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _as_list(results: Any) -> list[Any]:
    """A single run or a sequence of runs, as a list of runs."""
    if isinstance(results, (list, tuple)):
        return list(results)
    return [results]


def _freq_label(freq: float) -> str:
    return f"{freq:g} Hz"


def _run_label(run: Any) -> str:
    parts = []
    freq = _get(run, "freq")
    if freq is not None:
        parts.append(_freq_label(float(freq)))
    n = _get(run, "horizon_steps")
    if n is not None:
        parts.append(f"N={int(n)}")
    return " ".join(parts) if parts else "closed loop"


def settings_label(obj: Any) -> str:
    """The settings a figure must record, from a run or a sweep row: plant, budget, noise,
    estimator, and (when known) warm start, first input and reference targets.

    For example ``"continuous plant, no budget, no noise, no estimator, warm start, first
    input solve, consistent targets"``. Fields the object lacks are left out.
    """
    parts: list[str] = []
    plant = _get(obj, "plant")
    if plant is not None:
        parts.append(f"{plant} plant")
    if _get(obj, "budget_s", "absent") != "absent":
        b = _get(obj, "budget_s")
        parts.append("no budget" if b is None or (isinstance(b, float) and math.isnan(b))
                     else f"budget {1e3 * float(b):.3g} ms")
    noise = _get(obj, "noise_std")
    if noise is not None:
        parts.append("no noise" if float(noise) == 0.0 else f"noise {1e3 * float(noise):.3g} mm")
    if _get(obj, "estimator", "absent") != "absent":
        est = _get(obj, "estimator")
        parts.append("no estimator" if not est else f"estimator {str(est).upper()}")
    warm = _get(obj, "warm_start")
    if warm is not None:
        parts.append("warm start" if warm else "cold start")
    first = _get(obj, "first_input")
    if first:
        parts.append(f"first input {first}")
    targets = _get(obj, "targets")
    if targets:
        parts.append(f"{targets} targets")
    return ", ".join(parts)


def _with_settings(title: str, runs: Sequence[Any]) -> str:
    """``title`` with the settings line of the runs (one line when they share settings)."""
    labels = [lbl for lbl in dict.fromkeys(settings_label(r) for r in runs) if lbl]
    if not labels:
        return title
    return title + "\n" + "; ".join(labels)


def infer_robot_height(X: NDArray[np.float64], layout: Layout | None = None) -> float:
    """Robot height from crane states on the constraint manifold (mass below the robot).

    With the mass's horizontal coordinates ``m_h``, its height ``z``, the robot's horizontal
    position ``r_h`` and the string length ``r``: ``|m_h − r_h|² + (z − h0)² = r²`` with
    ``z < h0`` gives ``h0 = z + sqrt(r² − |m_h − r_h|²)``; the median over the rows is
    returned. ``layout`` default: the planar crane's (``X (K, 8)``), or the built-in system
    with that many states.
    """
    X = np.asarray(X, dtype=float)
    lay = layout if layout is not None else run_layout({"X": X})
    nd = lay.nd
    dh = X[:, : nd - 1] - X[:, nd : lay.nq - 1]
    r = X[:, lay.nq - 1]
    h = X[:, nd - 1] + np.sqrt(np.maximum(r**2 - np.sum(dh**2, axis=1), 0.0))
    return float(np.median(h))


def _is_crane(lay: Layout) -> bool:
    """Whether a layout is a built-in crane's (mass coordinates, a robot, a string)."""
    from .systems import known_layout

    return any(lay.state_names == known_layout(n).state_names
               for n in ("PlanarCrane", "SpatialCrane"))


def _axis_name(state_name: str) -> str:
    """``"xm"`` -> ``"x"``: the axis a mass coordinate is measured along."""
    return state_name[:-1] if len(state_name) > 1 and state_name.endswith("m") else state_name


# --------------------------------------------------------------------------------------------
# Fig. 2: cost and compute time vs horizon


def _row_value(row: Any, *names: str) -> float:
    for name in names:
        v = _get(row, name)
        if v is not None:
            return float(v)
    raise KeyError(f"sweep row has none of the fields {names!r}: {row!r}")


def _series(rows: list[Any], scale: float, timing: str) -> dict[str, Any]:
    """Sorted arrays of one frequency's rows: horizon, cost, mean time and band edges."""
    rows = sorted(rows, key=lambda r: _row_value(r, "horizon_s"))
    h = np.array([_row_value(r, "horizon_s") for r in rows])
    cost = np.array([_row_value(r, "J_norm") for r in rows])
    if timing == "ctrl_time":
        mean = np.array([_row_value(r, "ctrl_time_mean_s") for r in rows]) * scale
        hi = np.array([_row_value(r, "ctrl_time_max_s") for r in rows]) * scale
        lo, band = mean.copy(), "mean .. max"
    else:
        mean = np.array([_row_value(r, "time_mean_s") for r in rows]) * scale
        std = np.array([_row_value(r, "time_std_s") for r in rows]) * scale
        lo, hi, band = np.maximum(mean - std, 0.0), mean + std, "± std"
    return {"h": h, "cost": cost, "mean": mean, "lo": lo, "hi": hi, "band": band}


def plot_cost_and_time_vs_horizon(
    sweep_rows: Iterable[Any],
    *,
    path: str | Path | None = None,
    dpi: int | None = None,
    time_unit: str = "ms",
    title: str | None = None,
    log_cost: bool = True,
    reference_rows: Iterable[Any] | None = None,
    timing: str = "time",
    log_time: bool | None = None,
    figsize: tuple[float, float] = (11.5, 4.2),
) -> Figure:
    """The paper's Fig. 2: normalized cost and compute time per RHC step vs horizon length.

    Parameters
    ----------
    sweep_rows:
        Rows of a horizon sweep (:func:`craneopt.sweep.run_sweep`), objects or mappings with
        ``freq``, ``horizon_s``, ``J_norm``, ``time_mean_s`` and ``time_std_s``.
    path:
        Where to save the figure (optional); ``dpi`` its resolution (default
        :data:`DEFAULT_DPI`).
    time_unit:
        ``"ms"`` or ``"s"`` for the time axis.
    log_cost:
        Log scale for the cost axis (the paper's choice).
    reference_rows:
        Optional second set of rows (for example the trep reference,
        :func:`craneopt.sweep.rows_from_reference_runs`) drawn dotted with crosses, in the
        colour of their frequency, for comparison.
    timing:
        ``"time"`` (the optimizer's solve time, ``time_mean_s``/``time_std_s``) or
        ``"ctrl_time"`` (the whole controller call; the band is then mean .. max).
    log_time:
        Log scale for the time axis. ``None`` (default): log when every mean time is below a
        tenth of the shortest period (a fast solver would otherwise sit on the x axis) or
        the plotted mean times span more than a factor 30. On a log axis a band that would
        reach 0 is cut at a third of the mean.

    Returns
    -------
    The figure, with two axes: ``[cost, time]``. The time axis has, per frequency, a line
    with markers (mean time), a shaded band (mean ± std), a dashed horizontal line at the
    control period 1/f and a lightly shaded feasible region (time < period).
    """
    if timing not in ("time", "ctrl_time"):
        raise ValueError(f"timing must be 'time' or 'ctrl_time', got {timing!r}")
    if time_unit not in ("ms", "s"):
        raise ValueError(f"time_unit must be 'ms' or 's', got {time_unit!r}")
    scale = 1e3 if time_unit == "ms" else 1.0
    rows = list(sweep_rows)
    if not rows:
        raise ValueError("sweep_rows must contain at least one row, got an empty sequence")

    by_freq: dict[float, list[Any]] = {}
    for row in rows:
        by_freq.setdefault(_row_value(row, "freq"), []).append(row)
    series = {f: _series(fr, scale, timing) for f, fr in sorted(by_freq.items())}
    ref_series: dict[float, dict[str, Any]] = {}
    if reference_rows is not None:
        ref_by_freq: dict[float, list[Any]] = {}
        for row in reference_rows:
            ref_by_freq.setdefault(_row_value(row, "freq"), []).append(row)
        ref_series = {f: _series(fr, scale, "time") for f, fr in sorted(ref_by_freq.items())}

    def positive_means(ss: dict[float, dict[str, Any]]) -> list[float]:
        return [float(v) for d in ss.values() for v in d["mean"] if math.isfinite(v) and v > 0]

    own = positive_means(series)
    every = own + positive_means(ref_series)
    min_period = scale / max(series)
    if log_time is None:
        log_time = bool(own) and (max(own) < 0.1 * min_period or max(every) > 30 * min(every))

    fig, axs = _new_figure(1, 2, figsize)
    ax_cost: Axes = axs[0, 0]
    ax_time: Axes = axs[0, 1]
    h_max = max(_row_value(r, "horizon_s") for r in rows)
    colors = {f: _FREQ_COLORS[i % len(_FREQ_COLORS)] for i, f in enumerate(series)}
    for freq, d in series.items():
        color = colors[freq]
        period = scale / freq
        label = _freq_label(freq)
        lo = np.maximum(d["lo"], d["mean"] / 3.0) if log_time else d["lo"]
        ax_cost.plot(d["h"], d["cost"], "o-", color=color, label=label)
        ax_time.plot(d["h"], d["mean"], "o-", color=color, label=f"{label} mean")
        ax_time.fill_between(d["h"], lo, d["hi"], color=color, alpha=0.25, linewidth=0,
                             label=f"{label} {d['band']}")
        ax_time.axhline(period, color=color, linestyle="--", linewidth=1.2,
                        label=f"{label} period 1/f = {period:.3g} {time_unit}")
        ax_time.axhspan(0.0 if not log_time else min(every) / 10.0, period, color=color,
                        alpha=0.07, linewidth=0, label=f"{label} feasible (time < 1/f)")
    for freq, d in ref_series.items():
        rc = colors.get(freq, "0.5")
        lbl = f"reference {_freq_label(freq)}"
        ax_cost.plot(d["h"], d["cost"], "x:", color=rc, alpha=0.6, linewidth=0.9, label=lbl)
        ax_time.plot(d["h"], d["mean"], "x:", color=rc, alpha=0.6, linewidth=0.9, label=lbl)

    if log_cost:
        ax_cost.set_yscale("log")
    ax_cost.set_xlabel("horizon length [s]")
    ax_cost.set_ylabel("normalized cost J_norm")
    ax_cost.set_title("Tracking cost vs horizon")
    ax_cost.grid(True, which="both", alpha=0.4)
    ax_cost.legend(fontsize="small")

    ax_time.set_xlabel("horizon length [s]")
    ax_time.set_ylabel(f"compute time per RHC step [{time_unit}]")
    ax_time.set_title("Compute time vs horizon")
    if log_time and every:
        ax_time.set_yscale("log")
        ax_time.set_ylim(min(every) / 4.0, 3.0 * max(max(every), scale / min(series)))
    else:
        ax_time.set_ylim(bottom=0.0)
    ax_time.set_xlim(0.0, h_max * 1.05)
    ax_time.grid(True, which="both" if log_time else "major", alpha=0.4)
    ax_time.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.02, 1.0),
                   borderaxespad=0.0)
    fig.suptitle(_with_settings(title or "Closed-loop cost and compute time vs horizon", rows),
                 fontsize="medium")
    save_figure(fig, path, dpi=dpi)
    return fig


# --------------------------------------------------------------------------------------------
# Fig. 5: tracking vs time


def _rail_limits(run: Any) -> tuple[float, float] | None:
    """The robot's rail limits ``(lower, upper)`` [m] (input 0, ``xr``) of a run's
    ``limits`` (``±inf`` where unbounded), or None when the run has no rail limit."""
    limits = _get(run, "limits")
    if limits is None:
        return None
    lo, hi = _get(limits, "u_lower"), _get(limits, "u_upper")
    lo_v = -math.inf if lo is None else float(np.asarray(lo, dtype=float)[0])
    hi_v = math.inf if hi is None else float(np.asarray(hi, dtype=float)[0])
    if not (math.isfinite(lo_v) or math.isfinite(hi_v)):
        return None
    return lo_v, hi_v


def _binding_intervals(run: Any, bounds: tuple[float, float]) -> list[tuple[float, float]]:
    """The periods ``[t_k, t_{k+1}]`` [s] (merged) in which the robot input ``U[k, 0]``
    rides a rail limit: within 0.1 % of the rail's width (1 mm for a one-sided rail)."""
    t = np.asarray(run.t, dtype=float)
    u = np.asarray(run.U, dtype=float)[:, 0]
    lo, hi = bounds
    width = hi - lo
    tol = 1e-3 * width if math.isfinite(width) else 1e-3
    on = (np.abs(u - lo) <= tol) | (np.abs(u - hi) <= tol)
    out: list[tuple[float, float]] = []
    for k in np.flatnonzero(on):
        t0, t1 = float(t[k]), float(t[k + 1])
        if out and out[-1][1] == t0:
            out[-1] = (out[-1][0], t1)
        else:
            out.append((t0, t1))
    return out


def _draw_rail(ax: Axes, runs: list[Any], *, vertical: bool) -> None:
    """Rail limit lines (horizontal in time plots, vertical when x is the position) and the
    shaded periods where the first run with a rail limit rides it."""
    for run in runs:
        bounds = _rail_limits(run)
        if bounds is None:
            continue
        line = ax.axvline if vertical else ax.axhline
        span = ax.axhspan if vertical else ax.axvspan
        label: str | None = "rail limit"
        for b in bounds:
            if math.isfinite(b):
                line(b, color="0.3", linestyle="-.", linewidth=1.0, label=label)
                label = None
        label = "at the rail limit"
        for t0, t1 in _binding_intervals(run, bounds):
            span(t0, t1, color="tab:red", alpha=0.12, linewidth=0, label=label)
            label = None
        return


def plot_tracking(
    results: Any,
    *,
    path: str | Path | None = None,
    dpi: int | None = None,
    show_estimate: bool = True,
    show_robot: bool = False,
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 5.5),
) -> Figure:
    """The paper's Fig. 5: mass x and y vs time, reference (dashed) and closed loop (solid).

    Parameters
    ----------
    results:
        One run (:class:`RunResult`) or a sequence of runs (for example 10 Hz and 30 Hz);
        the reference of each run is drawn dashed in the run's colour.
    show_estimate:
        Also draw the state estimate ``X_est`` (dotted) where the run has one that differs
        from the plant state.
    show_robot:
        Also draw the robot position ``xr`` on the x panel (thin).

    Runs with rail limits (``run.limits``) get the limits as
    horizontal lines on the x panel and the periods where the robot rides them shaded
    (within 0.1 % of the rail width).

    Returns
    -------
    The figure, with one axes per mass coordinate sharing the time axis: ``[x_mass,
    y_mass]`` for the planar crane, ``[x_mass, y_mass, z_mass]`` for the spatial one (taller
    by the same ratio).
    """
    runs = _as_list(results)
    if not runs:
        raise ValueError("results must contain at least one run, got an empty sequence")
    lay = run_layout(runs[0])
    nd = lay.nd
    cols = list(range(nd))
    fig, axs = _new_figure(nd, 1, (figsize[0], figsize[1] * nd / 2.0), sharex=True)
    panels: list[Axes] = [axs[j, 0] for j in cols]
    ax_x = panels[0]
    for i, run in enumerate(runs):
        color = _FREQ_COLORS[i % len(_FREQ_COLORS)]
        t = np.asarray(run.t, dtype=float)
        X = np.asarray(run.X, dtype=float)
        Xr = np.asarray(run.X_ref, dtype=float)
        label = _run_label(run)
        if len(runs) == 1:
            j = _get(run, "J_norm")
            if j is not None and math.isfinite(float(j)):
                label += f" (J_norm = {float(j):.3g})"
        for ax, col in zip(panels, cols):
            ax.plot(t, Xr[:, col], "--", color=color, alpha=0.8, label=f"reference {_run_label(run)}")
            ax.plot(t, X[:, col], "-", color=color, linewidth=1.6, label=label)
        X_est = _get(run, "X_est")
        if show_estimate and X_est is not None:
            Xe = np.asarray(X_est, dtype=float)
            if Xe.shape == X.shape and not np.allclose(Xe[:, :nd], X[:, :nd], rtol=0, atol=1e-12):
                for ax, col in zip(panels, cols):
                    ax.plot(t, Xe[:, col], ":", color="k" if len(runs) == 1 else color,
                            linewidth=1.1, alpha=0.8, label=f"estimate {_run_label(run)}")
        if show_robot:  # the robot's horizontal coordinates above the mass's
            for ax, col in zip(panels[:-1], cols[:-1]):
                ax.plot(t, X[:, nd + col], "-", color=color, linewidth=0.7, alpha=0.5,
                        label=f"robot {lay.state_names[nd + col]} {_run_label(run)}")
    crane = _is_crane(lay)
    if crane:  # the rail is a crane's first input; other systems' limits are not drawn
        _draw_rail(ax_x, runs, vertical=False)
    for ax, col in zip(panels, cols):
        ax.set_ylabel(f"mass {_axis_name(lay.state_names[col])} [m]" if crane
                      else lay.state_names[col])
        ax.grid(True, alpha=0.4)
    panels[-1].set_xlabel("time [s]")
    ax_x.legend(fontsize="small", loc="best")
    default = ("Mass tracking" if crane else "Tracking of the dynamic configurations")
    ax_x.set_title(_with_settings(title or f"{default}: reference (dashed) and closed loop", runs),
                   fontsize="medium")
    save_figure(fig, path, dpi=dpi)
    return fig


# --------------------------------------------------------------------------------------------
# optimizer convergence


def history_records(solution: Any) -> list[dict[str, Any]]:
    """Normalize ``solution.history`` (or a bare history sequence) to dicts.

    Each entry may be an object with attributes, a mapping, or a tuple
    ``(cost, dcost, method, armijo_exponent)``. Returns dicts with keys ``cost``, ``dcost``,
    ``method`` and ``armijo`` (the last two may be None).
    """
    hist = getattr(solution, "history", solution)
    out: list[dict[str, Any]] = []
    for entry in hist:
        if isinstance(entry, Mapping):
            rec = {
                "cost": entry.get("cost"),
                "dcost": entry.get("dcost"),
                "method": entry.get("method"),
                "armijo": entry.get("armijo", entry.get("armijo_exponent", entry.get("armijo_m"))),
            }
        elif isinstance(entry, tuple) and not hasattr(entry, "cost"):
            padded = tuple(entry) + (None,) * (4 - len(entry))
            rec = {"cost": padded[0], "dcost": padded[1], "method": padded[2], "armijo": padded[3]}
        else:
            armijo = None
            for name in ("armijo_exponent", "armijo", "armijo_m", "armijo_step"):
                if hasattr(entry, name):
                    armijo = getattr(entry, name)
                    break
            rec = {
                "cost": entry.cost,
                "dcost": entry.dcost,
                "method": getattr(entry, "method", None),
                "armijo": armijo,
            }
        if rec["cost"] is None or rec["dcost"] is None:
            raise ValueError(f"history entry without cost/dcost: {entry!r}")
        rec["cost"] = float(rec["cost"])
        rec["dcost"] = float(rec["dcost"])
        if rec["method"] is not None:
            m = rec["method"]
            rec["method"] = str(getattr(m, "name", m)).lower()
        out.append(rec)
    return out


def plot_convergence(
    solution: Any,
    *,
    path: str | Path | None = None,
    dpi: int | None = None,
    tolerance: float | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 3.6),
) -> Figure:
    """Cost and |dcost| per iteration of one optimization (log scale).

    Parameters
    ----------
    solution:
        A ``craneopt.optimize`` result, or anything with ``history`` (see
        :func:`history_records`), or the history itself.
    tolerance:
        If given, the descent tolerance is drawn as a dashed line on the |dcost| panel.

    Returns
    -------
    The figure, with two axes: ``[cost, |dcost|]``. Iterations with the steepest-descent
    direction are marked with squares, Newton iterations with circles.
    """
    require("matplotlib", "plot", "craneopt's figures")
    from matplotlib.ticker import MaxNLocator

    recs = history_records(solution)
    if not recs:
        raise ValueError("solution.history is empty: nothing to plot")
    fig, axs = _new_figure(1, 2, figsize)
    ax_c: Axes = axs[0, 0]
    ax_d: Axes = axs[0, 1]
    it = np.arange(len(recs))
    cost = np.array([r["cost"] for r in recs])
    dcost = np.abs(np.array([r["dcost"] for r in recs]))
    # Zero derivatives cannot be shown on a log axis; clip to a tiny positive value.
    tiny = np.finfo(float).tiny
    ax_c.plot(it, np.maximum(cost, tiny), "-", color="tab:blue")
    ax_d.plot(it, np.maximum(dcost, tiny), "-", color="tab:red")
    methods = [r["method"] or "" for r in recs]
    for meth, marker in (("steepest", "s"), ("newton", "o"), ("quasi", "^")):
        idx = [i for i, m in enumerate(methods) if m == meth]
        if idx:
            ax_c.plot(it[idx], np.maximum(cost[idx], tiny), marker, color="tab:blue",
                      linestyle="none", label=meth)
            ax_d.plot(it[idx], np.maximum(dcost[idx], tiny), marker, color="tab:red",
                      linestyle="none", label=meth)
    if tolerance is not None:
        ax_d.axhline(tolerance, color="k", linestyle="--", linewidth=1.0,
                     label=f"tolerance {tolerance:g}")
    ax_c.set_yscale("log")
    ax_d.set_yscale("log")
    ax_c.set_xlabel("iteration")
    ax_d.set_xlabel("iteration")
    ax_c.set_ylabel("cost J")
    ax_d.set_ylabel("|DJ · direction|")
    ax_c.set_title("Cost")
    ax_d.set_title("Directional derivative")
    for ax in (ax_c, ax_d):
        ax.grid(True, which="both", alpha=0.4)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    save_figure(fig, path, dpi=dpi)
    return fig


# --------------------------------------------------------------------------------------------
# path in the plane


def plot_path(
    results: Any,
    *,
    path: str | Path | None = None,
    dpi: int | None = None,
    show_robot: bool = True,
    robot_height: float | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (7.0, 5.5),
) -> Figure:
    """The mass path in the (x, y) plane vs the reference curve, and the robot's track.

    Parameters
    ----------
    results:
        One run or a sequence of runs.
    show_robot:
        Add a panel above the path with the robot's track on its rail: the trolley position
        xr (horizontal, the same x axis as the path) against time, next to the mass x;
        rail limits of the runs (``run.limits``) as vertical lines, the periods where
        the robot rides them shaded.
    robot_height:
        Rail height, shown in the robot panel's title; by default inferred from the states
        (:func:`infer_robot_height`).

    Returns
    -------
    The figure: with ``show_robot``, axes ``[robot track, path]``, else ``[path]``. The path
    axes has equal aspect, the reference dotted black, one solid line per run and a dot at
    each run's start. For a 3-D crane (three mass coordinates) the figure shows the two
    relevant projections instead, axes ``[top view (x, y), side view (x, z)]``, with the
    robot's track (thin) in the top view when ``show_robot``.
    """
    runs = _as_list(results)
    if not runs:
        raise ValueError("results must contain at least one run, got an empty sequence")
    lay = run_layout(runs[0])
    if lay.nd - 1 > 1:  # two horizontal directions: top and side views
        return _plot_path_views(runs, lay, path=path, dpi=dpi, show_robot=show_robot,
                                title=title, figsize=figsize)
    ax_rob: Axes | None = None
    if show_robot:
        # not sharex: with a shared x the equal aspect can only shrink y and crops tall paths
        fig, axs = _new_figure(2, 1, figsize, gridspec_kw={"height_ratios": [1.0, 1.6]})
        ax_rob = axs[0, 0]
        ax: Axes = axs[1, 0]
    else:
        fig, axs = _new_figure(1, 1, figsize)
        ax = axs[0, 0]
    first_ref = np.asarray(runs[0].X_ref, dtype=float)
    ax.plot(first_ref[:, XM], first_ref[:, YM], ":", color="k", linewidth=1.5, label="reference")
    for i, run in enumerate(runs):
        color = _FREQ_COLORS[i % len(_FREQ_COLORS)]
        X = np.asarray(run.X, dtype=float)
        ax.plot(X[:, XM], X[:, YM], "-", color=color, label=f"mass {_run_label(run)}")
        ax.plot(X[0, XM], X[0, YM], "o", color=color, markersize=4)
        if ax_rob is not None:
            t = np.asarray(run.t, dtype=float)
            ax_rob.plot(X[:, XR], t, "-", color=color, linewidth=2.0, alpha=0.7,
                        label=f"robot xr {_run_label(run)}")
            ax_rob.plot(X[:, XM], t, ":", color=color, linewidth=1.0,
                        label=f"mass xm {_run_label(run)}")
    ax.set_aspect("equal", adjustable="datalim")  # expands x or y at draw time, never crops
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize="small", loc="best")
    if ax_rob is not None:
        rob = ax_rob
        # the robot panel follows the path's x range (also after the aspect adjustment)
        ax.callbacks.connect("xlim_changed", lambda a: rob.set_xlim(a.get_xlim()))
        rob.set_xlim(ax.get_xlim())
        h0 = robot_height if robot_height is not None else infer_robot_height(
            np.asarray(runs[0].X))
        _draw_rail(ax_rob, runs, vertical=True)
        ax_rob.set_ylabel("time [s]")
        ax_rob.set_title(f"Robot track on the rail (y = {h0:.3g} m)", fontsize="medium")
        ax_rob.grid(True, alpha=0.4)
        ax_rob.legend(fontsize="x-small", loc="best")
    fig.suptitle(_with_settings(title or "Mass path in the plane", runs), fontsize="medium")
    save_figure(fig, path, dpi=dpi)
    return fig


def _plot_path_views(runs: list[Any], lay: Layout, *, path: str | Path | None, dpi: int | None,
                     show_robot: bool, title: str | None,
                     figsize: tuple[float, float]) -> Figure:
    """:func:`plot_path` of a 3-D crane: the top view (x, y) and the side view (x, z)."""
    nd = lay.nd
    views = ((0, 1, "Top view"), (0, nd - 1, "Side view"))
    fig, axs = _new_figure(1, 2, (figsize[0] * 1.6, figsize[1] * 0.8))
    first_ref = np.asarray(runs[0].X_ref, dtype=float)
    for ax, (a, b, name) in zip(axs[0], views):
        ax.plot(first_ref[:, a], first_ref[:, b], ":", color="k", linewidth=1.5,
                label="reference")
        for i, run in enumerate(runs):
            color = _FREQ_COLORS[i % len(_FREQ_COLORS)]
            X = np.asarray(run.X, dtype=float)
            ax.plot(X[:, a], X[:, b], "-", color=color, label=f"mass {_run_label(run)}")
            ax.plot(X[0, a], X[0, b], "o", color=color, markersize=4)
            if show_robot and b < nd - 1:  # the robot's horizontal track, in the top view
                ax.plot(X[:, nd + a], X[:, nd + b], "-", color=color, linewidth=0.8, alpha=0.5,
                        label=f"robot {_run_label(run)}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{_axis_name(lay.state_names[a])} [m]")
        ax.set_ylabel(f"{_axis_name(lay.state_names[b])} [m]")
        ax.set_title(name, fontsize="medium")
        ax.grid(True, alpha=0.4)
    axs[0, 0].legend(fontsize="small", loc="best")
    fig.suptitle(_with_settings(title or "Mass path: top and side views", runs),
                 fontsize="medium")
    save_figure(fig, path, dpi=dpi)
    return fig


# --------------------------------------------------------------------------------------------
# frames systems: the frame tree


def frame_tree_views(positions: NDArray[np.float64], view: str | Sequence[tuple[int, int]] = "auto",
                     ) -> list[tuple[int, int]]:
    """The projection planes to draw frame positions ``(K, n_frames, 3)`` [m] in: pairs of
    world axes (0 = x, 1 = y, 2 = z).

    ``"auto"``: the two axes that move or extend when only two do (a planar system, one
    panel), else the top view (x, y) and the side view (x, z); ``"xy"``, ``"xz"``, ``"yz"``
    one panel; or a sequence of axis pairs.
    """
    if not isinstance(view, str):
        pairs = [(int(a), int(b)) for a, b in view]
        if not pairs or any(not (0 <= a <= 2 and 0 <= b <= 2 and a != b) for a, b in pairs):
            raise ValueError(f"view must name pairs of distinct axes in 0..2, got {view!r}")
        return pairs
    if view in ("xy", "xz", "yz"):
        return [("xyz".index(view[0]), "xyz".index(view[1]))]
    if view != "auto":
        raise ValueError(f"view must be 'auto', 'xy', 'xz', 'yz' or axis pairs, got {view!r}")
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    extent = np.ptp(np.vstack([P, np.zeros((1, 3))]), axis=0)
    used = [i for i in range(3) if extent[i] > 1e-9 * max(1.0, float(extent.max()))]
    if len(used) <= 2:
        a = used + [i for i in range(3) if i not in used]
        return [tuple(sorted(a[:2]))]  # type: ignore[list-item]
    return [(0, 1), (0, 2)]


def _tree_segments(system: Any) -> tuple[list[int], list[int], list[tuple[int, int]], NDArray[np.float64]]:
    """``(parent index or −1 per frame, mass frame indices, distance pairs, masses)``."""
    frames = list(system.frames)
    index = {id(f): i for i, f in enumerate(frames)}
    parents = [index.get(id(f.parent), -1) for f in frames]
    masses = np.array([float(f.mass) for f in frames])
    heavy = [i for i, f in enumerate(frames) if f.mass or f.Ixx or f.Iyy or f.Izz]
    pairs = [(index[id(c.frame1)], index[id(c.frame2)]) for c in system.constraints]
    return parents, heavy, pairs, masses


def _tree_positions(system: Any, source: Any) -> tuple[NDArray[np.float64], NDArray[np.float64] | None,
                                                       NDArray[np.float64] | None]:
    """``(P (K, n, 3), P_ref (K, n, 3) or None, t (K,) or None)`` of a run or configurations."""
    nq = int(system.nq)
    if hasattr(source, "X"):
        X = np.asarray(source.X, dtype=float)
        P = system.frame_positions(X[:, :nq])
        Xr = getattr(source, "X_ref", None)
        P_ref = None if Xr is None else system.frame_positions(np.asarray(Xr, dtype=float)[:, :nq])
        t = getattr(source, "t", None)
        return P, P_ref, None if t is None else np.asarray(t, dtype=float)
    q = np.asarray(source, dtype=float)
    P = system.frame_positions(q.reshape(-1, nq) if q.ndim == 1 else q)
    return P, None, None


def plot_frame_tree(
    system: Any,
    source: Any,
    *,
    snapshots: int = 6,
    view: str | Sequence[tuple[int, int]] = "auto",
    path: str | Path | None = None,
    dpi: int | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (6.0, 4.8),
) -> Figure:
    """Draw the frame tree of a :class:`craneopt.frames.System` at a few instants.

    Parameters
    ----------
    system:
        The frames system (its :meth:`~craneopt.frames.System.frame_positions` give the
        frames' world positions).
    source:
        A closed-loop run of that system (``X (L+1, nx)``, ``X_ref``, ``t``: snapshots spread
        over the run, the masses' paths and their reference paths), or configurations
        ``q (nq,)`` or ``(K, nq)`` (each drawn).
    snapshots:
        How many instants of a run to draw (older ones fainter).
    view:
        The projection (:func:`frame_tree_views`): one panel per pair of world axes.

    Each frame is a point joined to its parent (the world origin for top-level frames) by a
    line; masses are filled dots (area by mass), :class:`~craneopt.frames.Distance`
    constraints dashed lines.
    """
    P, P_ref, t = _tree_positions(system, source)
    views = frame_tree_views(P, view)
    parents, heavy, pairs, masses = _tree_segments(system)
    K = P.shape[0]
    ks = sorted({int(round(k)) for k in np.linspace(0, K - 1, max(1, min(snapshots, K)))}) \
        if t is not None else list(range(K))
    fig, axs = _new_figure(1, len(views), (figsize[0] * (1 + 0.8 * (len(views) - 1)), figsize[1]))
    size = 30.0 + 120.0 * masses / max(float(masses.max()), 1e-300) if masses.size else masses
    for j, (a, b) in enumerate(views):
        ax = axs[0, j]
        if t is not None:
            for i in heavy:
                ax.plot(P[:, i, a], P[:, i, b], "-", color="tab:blue", lw=1.0, alpha=0.7,
                        label="mass path" if i == heavy[0] else None)
                if P_ref is not None:
                    ax.plot(P_ref[:, i, a], P_ref[:, i, b], "--", color="tab:red", lw=1.0,
                            label="reference" if i == heavy[0] else None)
        for n, k in enumerate(ks):
            alpha = 1.0 if len(ks) == 1 else 0.25 + 0.75 * n / (len(ks) - 1)
            for i, p in enumerate(parents):
                p0 = np.zeros(3) if p < 0 else P[k, p]
                ax.plot([p0[a], P[k, i, a]], [p0[b], P[k, i, b]], "-", color="0.3", lw=1.4,
                        alpha=alpha)
            for f1, f2 in pairs:
                ax.plot([P[k, f1, a], P[k, f2, a]], [P[k, f1, b], P[k, f2, b]], "--",
                        color="tab:green", lw=1.0, alpha=alpha,
                        label="distance" if n == len(ks) - 1 and (f1, f2) == pairs[0] else None)
            if heavy:
                ax.scatter(P[k, heavy, a], P[k, heavy, b], s=size[heavy], color="tab:blue",
                           alpha=alpha, zorder=3, edgecolors="k", linewidths=0.5)
        ax.plot([0.0], [0.0], "k+", ms=8)
        ax.set_xlabel(f"{'xyz'[a]} [m]")
        ax.set_ylabel(f"{'xyz'[b]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        if len(views) > 1:
            ax.set_title(f"{'xyz'[a]}{'xyz'[b]} view", fontsize="small")
    handles, labels = axs[0, 0].get_legend_handles_labels()
    if handles:
        axs[0, 0].legend(handles, labels, fontsize="x-small", loc="best")
    what = title or ("Frame tree" + (f" at {len(ks)} instants ({t[ks[0]]:.3g} to {t[ks[-1]]:.3g} s)"
                                     if t is not None else ""))
    fig.suptitle(what)
    save_figure(fig, path, dpi=dpi)
    return fig

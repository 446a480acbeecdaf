"""Interactive receding-horizon control: the mass follows a path drawn with the mouse.

The loop logic lives here, free of any window, so it runs headless and is testable:

* :class:`StreamingLoop` owns the plant, the controller and a
  :class:`craneopt.reference.StreamingReference`. Mouse points (timestamped mass targets)
  are :meth:`~StreamingLoop.push`-ed as they arrive and :meth:`~StreamingLoop.advance` runs
  one control period. At period k (time t_k) only the points with timestamp <= t_k are
  visible, and the reference at time tau is the drawn path at tau - w, with the delay
  w = N·dt (so the controller sees almost its whole window of the drawn path ahead of
  time); past the last visible point the reference holds it.
* :func:`run_points` feeds a whole list of recorded points through that loop, which is what
  ``craneopt interactive --replay FILE`` does; without a time budget the replay is
  deterministic (the same points give the same states, bit for bit).
* :class:`InteractiveApp` is the matplotlib window: ``motion_notify_event`` pushes points, a
  timer advances the loop in real time and redraws the crane.

Record files are the JSON of ``StreamingReference.save`` (``{"format": "craneopt-stream-v1",
"delay": ..., "robot_height": ..., "min_string_length": ..., "hold": ..., "points": [[t, xm,
ym], ...]}``) with the session settings added (``freq``, ``horizon_steps``, ``duration``,
``start``), so ``StreamingReference.load`` reads them too. The first point is the crane's
start position at t = 0.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import _core, systems
from ._optional import require
from .simulate import ControllerLog, closed_loop_cost, mass_error
from .systems import known_layout

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

__all__ = [
    "RECORD_FORMAT",
    "MousePoint",
    "StreamingLoop",
    "StreamRun",
    "run_points",
    "load_record",
    "save_record",
    "display_available",
    "InteractiveApp",
    "default_weights",
]

RECORD_FORMAT = "craneopt-stream-v1"

FloatArray = NDArray[np.float64]


def default_weights(system: Any = None) -> tuple[FloatArray, FloatArray]:
    """The default weights of ``system`` (:func:`craneopt.systems.default_weights`); for the
    planar crane (``None``) the seed's Q = diag(20, 20, 0.1, 0.1, 0.1, 0.1, 1, 1),
    R = diag(0.1, 0.1)."""
    return systems.default_weights(known_layout("PlanarCrane") if system is None else system)


@dataclass(frozen=True)
class MousePoint:
    """A mass target drawn at time ``t`` (seconds since the session started)."""

    t: float
    x: float
    y: float


def _as_points(points: Iterable[Any]) -> list[MousePoint]:
    out: list[MousePoint] = []
    for p in points:
        if isinstance(p, MousePoint):
            mp = p
        else:
            t, x, y = (float(v) for v in p)
            mp = MousePoint(t, x, y)
        if not all(math.isfinite(v) for v in (mp.t, mp.x, mp.y)):
            raise ValueError(f"points must be finite (t, x, y) triples, got {p!r}")
        out.append(mp)
    for a, b in zip(out, out[1:]):
        if b.t < a.t:
            raise ValueError(f"point timestamps must be non-decreasing, got {a.t!r} then {b.t!r}")
    return out


@dataclass(frozen=True)
class StreamRun:
    """The record of a streaming run, shaped like ``craneopt.SimulationResult``."""

    t: FloatArray
    X: FloatArray
    U: FloatArray
    X_ref: FloatArray
    U_ref: FloatArray
    X_est: FloatArray
    J_norm: float
    rms_error_m: float
    solve_times_s: FloatArray
    iterations: NDArray[np.int64]
    statuses: list[str]
    freq: float
    dt: float
    horizon_steps: int
    plant: str
    budget_s: float | None
    delay_s: float
    points: list[MousePoint] = field(default_factory=list)

    def to_json_dict(self, *, include_timing: bool = False) -> dict[str, Any]:
        """A JSON-ready dict; solve times only with ``include_timing`` (they vary run to run)."""
        d: dict[str, Any] = {
            "freq": self.freq, "dt": self.dt, "horizon_steps": self.horizon_steps,
            "delay_s": self.delay_s, "plant": self.plant, "budget_s": self.budget_s,
            "J_norm": self.J_norm, "rms_error_m": self.rms_error_m,
            "t": self.t.tolist(), "X": self.X.tolist(), "U": self.U.tolist(),
            "X_ref": self.X_ref.tolist(), "U_ref": self.U_ref.tolist(),
            "iterations": self.iterations.tolist(), "statuses": list(self.statuses),
            "points": [[p.t, p.x, p.y] for p in self.points],
        }
        if include_timing:
            d["solve_times_s"] = self.solve_times_s.tolist()
        return d


class StreamingLoop:
    """Receding-horizon control of a simulated crane against a streaming point reference.

    Parameters
    ----------
    crane:
        The model (``craneopt.PlanarCrane``); default: the seed's crane.
    freq:
        Control frequency in Hz (dt = 1/freq).
    horizon_steps:
        N; the reference delay is w = N·dt.
    tolerance, max_iterations, warm_start, budget_s, Q, R:
        Controller settings (``craneopt.RecedingHorizonController``); ``budget_s`` None
        means no time limit, which makes the loop deterministic.
    start:
        Initial mass position; the crane starts at rest with the string vertical.
    controller_factory:
        ``(vi, Q, R, horizon_steps, budget_s, tolerance, max_iterations, warm_start) ->
        controller`` (default: ``craneopt.RecedingHorizonController``); for tests.
    """

    def __init__(
        self,
        crane: Any = None,
        *,
        freq: float = 10.0,
        horizon_steps: int = 10,
        tolerance: float = 1e-6,
        max_iterations: int = 100,
        warm_start: bool = True,
        budget_s: float | None = None,
        Q: Any = None,
        R: Any = None,
        start: tuple[float, float] | None = None,
        min_string: float = 0.2,
        vi_factory: Callable[..., Any] | None = None,
        controller_factory: Callable[..., Any] | None = None,
    ) -> None:
        if not (freq > 0 and math.isfinite(freq)):
            raise ValueError(f"freq must be > 0 and finite, got {freq!r}")
        if int(horizon_steps) < 1:
            raise ValueError(f"horizon_steps must be >= 1, got {horizon_steps!r}")
        if budget_s is not None and not (budget_s > 0):
            raise ValueError(f"budget_s must be None or > 0, got {budget_s!r}")
        core = _core
        if crane is None:
            crane = core.PlanarCrane()
        self.crane = crane
        self.freq = float(freq)
        self.dt = 1.0 / self.freq
        self.horizon_steps = int(horizon_steps)
        self.budget_s = budget_s
        self.robot_height = float(getattr(crane, "robot_height", 1.0))
        self.layout = systems.layout(crane, default=known_layout("PlanarCrane"))
        if self.layout.state_names != known_layout("PlanarCrane").state_names:  # (t, x, y)
            raise ValueError(f"crane: the interactive loop is planar, got {self.layout.describe()}")
        Qd, Rd = default_weights(self.layout)
        self.Q = Qd if Q is None else np.asarray(Q, dtype=float)
        self.R = Rd if R is None else np.asarray(R, dtype=float)
        if start is None:
            start = (0.0, self.robot_height - 1.0)
        from .reference import StreamingReference

        self.min_string = float(min_string)
        mass = getattr(crane, "mass", None)
        gravity = getattr(crane, "gravity", None)
        self.reference = StreamingReference(
            self.horizon_steps * self.dt, robot_height=self.robot_height,
            min_string_length=self.min_string, hold=True,
            mass=None if mass is None else float(mass),
            gravity=None if gravity is None else float(gravity))
        self.start = (float(start[0]), float(start[1]))
        self.reference.add_point(0.0, *self.clamp(*self.start))
        self.delay_s = float(self.reference.delay)
        make_vi = vi_factory or core.MidpointVI
        self.vi = make_vi(crane, dt=self.dt)
        make_ctrl = controller_factory or core.RecedingHorizonController
        self.controller = make_ctrl(self.vi, self.Q, self.R, horizon_steps=self.horizon_steps,
                                    budget_s=budget_s, tolerance=tolerance,
                                    max_iterations=max_iterations, warm_start=warm_start)
        self._pending: list[MousePoint] = []
        self._last_push_t = 0.0
        self._points: list[MousePoint] = []
        self.k = 0
        x0 = self._ref_state(0.0)
        self._X: list[FloatArray] = [x0]
        self._X_ref: list[FloatArray] = [self._ref_row(0.0)]
        self._U: list[FloatArray] = []
        self._U_ref: list[FloatArray] = []
        self._log = ControllerLog()
        self._u_now: FloatArray | None = None

    # -- input -----------------------------------------------------------------------------
    def clamp(self, x: float, y: float) -> tuple[float, float]:
        """Clamp a target below the rail so the string stays >= ``min_string`` long."""
        return float(x), min(float(y), self.robot_height - self.min_string)

    def _ref_state(self, t: float) -> FloatArray:
        """The reference state at time ``t`` from the points visible now (p = v = 0)."""
        x = np.zeros(self.layout.nx)
        x[self.layout.configurations] = self.reference.configuration(t)
        return x

    def _ref_row(self, t: float) -> FloatArray:
        """The reference row at ``t`` as the controller's windows have it (the metrics' row:
        its momenta and velocities follow the reference's ``targets``)."""
        X, _ = self.reference.window([t - self.dt, t])
        return np.asarray(X[1], dtype=float)

    def push(self, t: float, x: float, y: float) -> None:
        """Queue a mouse point; it becomes visible at the first period with t_k >= t."""
        pt = MousePoint(float(t), float(x), float(y))
        if not all(math.isfinite(v) for v in (pt.t, pt.x, pt.y)):
            raise ValueError(f"point must be finite (t, x, y), got {(t, x, y)!r}")
        if pt.t < self._last_push_t:
            raise ValueError(f"point time {t!r} is before the previous point "
                             f"{self._last_push_t!r}")
        self._last_push_t = pt.t
        self._pending.append(pt)

    @property
    def time(self) -> float:
        """t_k, the time of the current state."""
        return self.k * self.dt

    @property
    def state(self) -> FloatArray:
        """The current plant state x_k."""
        return self._X[-1]

    @property
    def points(self) -> list[MousePoint]:
        """The points made visible so far."""
        return list(self._points)

    def _release(self) -> None:
        tk = self.time
        while self._pending and self._pending[0].t <= tk + 1e-12:
            p = self._pending.pop(0)
            self.reference.add_point(p.t, p.x, p.y)
            self._points.append(p)

    # -- one period ------------------------------------------------------------------------
    def advance(self) -> FloatArray:
        """Run period k: compute u_{k+1}, step the plant with u_k, return x_{k+1}."""
        self._release()
        k, dt, N = self.k, self.dt, self.horizon_steps
        x_k = self._X[-1]
        kin = self.layout.kinematic
        if self._u_now is None:  # first period: the reference input for t_1
            self._u_now = self._ref_state(dt)[kin].copy()
        u_k = self._u_now
        win_t = (np.arange(N + 1) + (k + 1)) * dt
        u_next = self._log.period(self.controller, self.reference, win_t, x_k, u_k)
        x_next = np.asarray(self.vi.step(x_k, u_k), dtype=float)
        self._U.append(np.asarray(u_k, dtype=float).copy())
        self._U_ref.append(self._ref_state((k + 1) * dt)[kin].copy())
        self._X.append(x_next)
        self.k += 1
        # the reference at t_{k+1} as known at t_{k+1} (needs the points up to then)
        self._release()
        self._X_ref.append(self._ref_row(self.time))
        self._u_now = np.asarray(u_next, dtype=float).copy()
        return x_next

    def target_now(self) -> FloatArray:
        """The mass reference (x, y) at the current time."""
        return np.asarray(self.reference.mass_position(self.time), dtype=float)

    # -- result ----------------------------------------------------------------------------
    def result(self) -> StreamRun:
        """The run so far, with the closed-loop cost (MODEL_SPEC §7 normalization)."""
        X = np.array(self._X)
        X_ref = np.array(self._X_ref)
        U = np.array(self._U).reshape(-1, self.layout.nu)
        U_ref = np.array(self._U_ref).reshape(-1, self.layout.nu)
        J = closed_loop_cost(X, U, X_ref, U_ref, self.Q, self.R)[0]
        rms = float(np.sqrt(np.mean(mass_error(X, X_ref, self.layout) ** 2)))
        return StreamRun(
            t=np.arange(len(X), dtype=np.float64) * self.dt, X=X, U=U, X_ref=X_ref, U_ref=U_ref, X_est=X.copy(),
            J_norm=J, rms_error_m=rms,
            solve_times_s=np.array(self._log.controller_times_s, dtype=np.float64),
            iterations=np.array(self._log.iterations, dtype=np.int64),
            statuses=list(self._log.statuses),
            freq=self.freq, dt=self.dt, horizon_steps=self.horizon_steps, plant="vi",
            budget_s=self.budget_s, delay_s=self.delay_s, points=list(self._points),
        )


def run_points(
    points: Iterable[Any],
    *,
    crane: Any = None,
    freq: float = 10.0,
    horizon_steps: int = 10,
    t_final: float | None = None,
    settle_s: float = 1.0,
    progress: bool = False,
    **loop_kwargs: Any,
) -> StreamRun:
    """Feed timestamped points (``MousePoint`` or ``(t, x, y)``) through :class:`StreamingLoop`.

    The loop runs until ``t_final`` (default: the last point's time + the delay w + ``settle_s``)
    and returns the :class:`StreamRun`. With ``budget_s=None`` (the default) the result depends
    only on the points and the settings. Without a ``start`` the crane starts at rest below
    the first point, so a recording (a CSV, say) is followed from where it begins instead of
    being reached by a jump in the first period.
    """
    pts = _as_points(points)
    if loop_kwargs.get("start") is None and pts:
        loop_kwargs["start"] = (pts[0].x, pts[0].y)
    loop = StreamingLoop(crane, freq=freq, horizon_steps=horizon_steps, **loop_kwargs)
    for p in pts:
        loop.push(p.t, p.x, p.y)
    if t_final is None:
        last = pts[-1].t if pts else 0.0
        t_final = last + loop.delay_s + settle_s
    n_steps = max(1, int(math.ceil(t_final / loop.dt - 1e-9)))
    steps: Iterable[int] = range(n_steps)
    if progress:
        from .sweep import progress_iter

        steps = progress_iter(list(steps), desc="replay", enabled=True)
    for _ in steps:
        loop.advance()
    return loop.result()


# -------------------------------------------------------------------------------------------
# record files


def save_record(path: str | Path, points: Iterable[Any], **settings: Any) -> Path:
    """Write mouse points and the session settings as a record file (JSON).

    The file is in ``StreamingReference.save``'s JSON format (``format``, ``delay``,
    ``robot_height``, ``min_string_length``, ``hold``, ``points``) plus the ``settings``
    given (``freq``, ``horizon_steps``, ``duration``, ``start``, ...). Floats round-trip
    exactly.
    """
    pts = _as_points(points)
    doc: dict[str, Any] = {"format": RECORD_FORMAT, "hold": True}
    doc.update({k: v for k, v in settings.items() if v is not None})
    doc["points"] = [[p.t, p.x, p.y] for p in pts]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(doc, indent=1) + "\n")
    return p


def load_record(path: str | Path) -> dict[str, Any]:
    """Read a record file; returns its dict with ``points`` as a list of :class:`MousePoint`.

    Accepts the JSON of :func:`save_record` / ``StreamingReference.save``, a bare JSON list
    of ``[t, x, y]`` triples, or a CSV with the header ``t,xm,ym``.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"record file not found: {str(p)!r}")
    if p.suffix.lower() == ".csv":
        from .reference import StreamingReference

        return {"format": RECORD_FORMAT, "points": _as_points(StreamingReference.read_points(p))}
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"record file {str(p)!r} is not valid JSON: {exc}") from None
    if isinstance(doc, list):
        doc = {"format": RECORD_FORMAT, "points": doc}
    if not isinstance(doc, dict) or not isinstance(doc.get("points"), list):
        raise ValueError(f"record file {str(p)!r} has no 'points' list")
    if doc.get("format", RECORD_FORMAT) != RECORD_FORMAT:
        raise ValueError(f"record file {str(p)!r} has format {doc.get('format')!r}, "
                         f"expected {RECORD_FORMAT!r}")
    doc["points"] = _as_points(doc["points"])
    return doc


# -------------------------------------------------------------------------------------------
# the window


def display_available() -> tuple[bool, str]:
    """Whether an interactive matplotlib window can be opened, and why not if it cannot."""
    matplotlib = require("matplotlib", "plot", "the interactive window")

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return False, "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"
    non_interactive = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
    try:
        from matplotlib.backends.registry import BackendFilter, backend_registry

        registry: Any = backend_registry
        non_interactive |= {b.lower() for b in
                            registry.list_builtin(BackendFilter.NON_INTERACTIVE)}
    except ImportError:  # pragma: no cover - matplotlib < 3.9
        pass
    backend = str(matplotlib.get_backend())
    if backend.lower() in non_interactive or backend.lower().startswith("module://"):
        return False, f"matplotlib backend {backend!r} is not interactive"
    return True, f"backend {backend!r}"


class InteractiveApp:
    """A window in which the mouse draws the mass's path and the crane follows in real time.

    ``motion_notify_event`` pushes (wall time, x, y) into the :class:`StreamingLoop`; a timer
    at the control period advances the loop to the wall clock (several periods if it fell
    behind) and redraws the crane. It works on any figure, so tests can drive the handlers
    with synthetic events on an Agg figure.
    """

    def __init__(self, loop: StreamingLoop, fig: Figure | None = None, *,
                 xlim: tuple[float, float] = (-1.0, 1.0), duration_s: float | None = None,
                 clock: Callable[[], float] = time.perf_counter,
                 close_when_done: bool = True) -> None:
        from .animation import CraneDrawing

        if fig is None:
            import matplotlib.pyplot as plt

            fig = plt.figure(figsize=(7.0, 6.0))
        self.fig = fig
        self.loop = loop
        self.duration_s = duration_s
        self.clock = clock
        self.close_when_done = close_when_done
        self.ax = fig.add_subplot(1, 1, 1) if not fig.axes else fig.axes[0]
        h0 = loop.robot_height
        self.drawing = CraneDrawing(self.ax, h0)
        self.ax.set_xlim(*xlim)
        self.ax.set_ylim(h0 - 1.6, h0 + 0.2)
        self.ax.set_autoscale_on(False)
        (self.mouse_line,) = self.ax.plot([], [], "-", color="tab:green", alpha=0.5,
                                          linewidth=1.0, label="drawn path")
        self.ax.set_title(f"Move the mouse to draw the mass path; close the window to stop\n"
                          f"({loop.freq:g} Hz, N = {loop.horizon_steps}, "
                          f"delay w = {loop.delay_s:g} s)", fontsize="medium")
        self.recorded: list[MousePoint] = []
        self.t0: float | None = None
        self.done = False
        self.behind_steps = 0
        self._cids = [fig.canvas.mpl_connect("motion_notify_event", self.on_motion),
                      fig.canvas.mpl_connect("close_event", self.on_close)]
        self.timer: Any = None
        self.drawing.update(loop.state, target=loop.target_now(), label="t = 0.00 s")

    def elapsed(self) -> float:
        """Seconds since the session started (the first timer tick or mouse event)."""
        now = self.clock()
        if self.t0 is None:
            self.t0 = now
        return now - self.t0

    def on_motion(self, event: Any) -> None:
        """Record the mouse position (data coordinates) as a mass target."""
        if self.done or event.inaxes is not self.ax or event.xdata is None:
            return
        t = self.elapsed()
        x, y = self.loop.clamp(float(event.xdata), float(event.ydata))
        if self.recorded and t < self.recorded[-1].t:
            t = self.recorded[-1].t
        self.recorded.append(MousePoint(t, x, y))
        self.loop.push(t, x, y)

    def on_timer(self, max_catch_up: int = 5) -> int:
        """Advance the loop to the wall clock; returns the number of periods run."""
        if self.done:
            return 0
        now = self.elapsed()
        n = 0
        while self.loop.time + self.loop.dt <= now + 1e-9 and n < max_catch_up:
            if self.duration_s is not None and self.loop.time >= self.duration_s - 1e-9:
                break
            self.loop.advance()
            n += 1
        lag = now - self.loop.time
        self.behind_steps = int(lag / self.loop.dt)
        X = np.array(self.loop._X)
        label = f"t = {self.loop.time:5.2f} s"
        if self.behind_steps > 1:
            label += f"  (behind real time by {self.behind_steps} periods)"
        self.drawing.update(self.loop.state, target=self.loop.target_now(),
                            trail_xy=(X[:, 0], X[:, 1]), label=label)
        if self.recorded:
            self.mouse_line.set_data([p.x for p in self.recorded], [p.y for p in self.recorded])
        self.fig.canvas.draw_idle()
        if self.duration_s is not None and self.loop.time >= self.duration_s - 1e-9:
            self.stop()
            if self.close_when_done:
                import matplotlib.pyplot as plt

                plt.close(self.fig)  # ends plt.show(); a figure outside pyplot is unaffected
        return n

    def start(self) -> None:
        """Start the timer (call before ``plt.show()``)."""
        interval_ms = max(1, int(round(1000.0 * self.loop.dt)))
        self.timer = self.fig.canvas.new_timer(interval=interval_ms)
        self.timer.add_callback(self._tick)
        self.timer.start()

    def _tick(self) -> None:
        # matplotlib removes a timer callback that returns 0: never return on_timer's count
        self.on_timer()

    def stop(self) -> None:
        """Stop the timer and ignore further events."""
        self.done = True
        if self.timer is not None:
            self.timer.stop()

    def on_close(self, event: Any) -> None:
        """The window was closed: stop."""
        self.stop()

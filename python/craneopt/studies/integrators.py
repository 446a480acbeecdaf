"""Which integrator properties matter inside the optimizer (issue 16).

:func:`study_integrators` runs the same receding-horizon task with different controller
models — the midpoint variational integrator (``"vi"``: symplectic, momentum-consistent,
the string constraint exact at every step, second order), classical RK4 in minimal
coordinates (fourth order, not symplectic, the constraint exact by construction) with one
and several substeps, and forward Euler (first order, energy-increasing) — on the **true
continuous plant**, tracking the superellipse, with the same horizon in seconds, converged
solves (no time budget), at control rates from 2 Hz to 30 Hz, in two conditions: ideal
measurements and noisy measurements through the EKF. Beside the closed loops it measures
each model's open-loop behaviour (a free swing without damping over a long run: energy
drift and phase error against the continuous plant) and the compute time per RHC step.

Every closed loop uses the same cost (Q, R on the crane's tracking output
``[xm, ym, xr, r, pxm, pym, vxr, vr]``, :func:`craneopt.systems.default_weights`), the same
reference rows and the same metric (``J_norm`` and the RMS mass error on the plant's states
at the sample times), so the differences come from the model alone.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .executors import map_cases

#: The controller models compared: (label, integrator, substeps).
INTEGRATOR_VARIANTS: tuple[tuple[str, str, int], ...] = (
    ("vi", "vi", 1),
    ("rk4", "rk4", 1),
    ("rk4x4", "rk4", 4),
    ("euler", "euler", 1),
    ("eulerx4", "euler", 4),
)

#: The control rates of the full study [Hz].
STUDY_RATES_HZ: tuple[float, ...] = (2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0)

#: The closed-loop conditions: ``"ideal"`` (exact measurements) and ``"noise_ekf"``
#: (Gaussian noise on the measured configurations, the EKF's estimate).
CONDITIONS: tuple[str, ...] = ("ideal", "noise_ekf")


@dataclass(frozen=True)
class IntegratorRow:
    """One closed loop of :func:`study_integrators` (SI units; ``*_ms`` in milliseconds).

    ``J_norm`` and ``rms_mm`` are the run's :class:`craneopt.SimulationResult` metrics;
    ``solve_ms_*`` the optimizer's time per RHC step (mean, median, 95th percentile),
    ``step_ms_mean`` the controller call's wall time; ``iterations_mean`` the accepted
    optimizer steps per window; ``converged_frac`` the share of windows that ended
    ``CONVERGED``; ``fallbacks`` the degraded steps; ``error`` the plant's failure, if any
    (then the metrics cover the periods before it and ``periods`` is less than planned).
    """

    condition: str
    freq_hz: float
    dt: float
    horizon_steps: int
    label: str
    integrator: str
    substeps: int
    J_norm: float
    rms_mm: float
    solve_ms_mean: float
    solve_ms_median: float
    solve_ms_p95: float
    step_ms_mean: float
    iterations_mean: float
    converged_frac: float
    fallbacks: int
    periods: int
    error: str


@dataclass(frozen=True)
class OpenLoopRow:
    """One model's free swing (no damping, robot and string held) at one rate.

    The energy is the pendulum's, ``E = ½ m r² ω² + m g r (1 − cos θ)``, from each model's
    angle and rate (for the VI: the angle of the mass and its momentum normal to the string,
    ``RK4.state_from_output``; the along-string part of its discrete momentum is an O(dt)
    offset of the constraint impulse, not motion): ``energy_drift_rel = max_t |E − E0| / E0``
    and ``energy_trend_rel`` the mean over the last swing period minus E0, over E0 (< 0: the
    model loses energy, > 0: it gains); ``energy_secular_rel`` the mean over the last swing
    period minus the mean over the first, over E0: the secular part of the drift (about 0
    for a model whose energy error stays bounded, as a symplectic one's does). ``period_error_rel`` is the mean
    swing period (from the zero crossings) relative to the exact one (the pendulum's,
    ``4 sqrt(r/g) K(sin²(θ0/2))``), ``phase_error_deg`` the accumulated phase error at
    ``t_final``, ``360° · t_final · (1/P − 1/P_exact)`` (> 0: the model swings fast)."""

    freq_hz: float
    label: str
    integrator: str
    substeps: int
    t_final: float
    energy_drift_rel: float
    energy_trend_rel: float
    energy_secular_rel: float
    phase_error_deg: float
    period_error_rel: float


@dataclass(frozen=True)
class IntegratorStudy:
    """The result of :func:`study_integrators`: the closed loops and the open-loop runs."""

    closed_loop: list[IntegratorRow]
    open_loop: list[OpenLoopRow]
    meta: dict[str, Any]


def _horizon_steps(freq: float, horizon_s: float) -> int:
    return max(1, int(round(horizon_s * freq)))


def _closed_loop_case(case: tuple[str, float, str, str, int], *, horizon_s: float, t_final: float,
                      noise_std: float, seed: int, tolerance: float,
                      max_iterations: int) -> IntegratorRow:
    """One closed loop (a module-level function: it runs on process pools)."""
    from .. import PlanarCrane, Superellipse, simulate_rhc

    condition, freq, label, integrator, substeps = case
    N = _horizon_steps(freq, horizon_s)
    noisy = condition == "noise_ekf"
    from .._core import CraneoptError

    try:
        run = simulate_rhc(
            PlanarCrane(), Superellipse(), freq=freq, horizon_steps=N, tolerance=tolerance,
            plant="continuous", budget_s=None, t_final=t_final, max_iterations=max_iterations,
            noise_std=noise_std if noisy else 0.0, estimator="ekf" if noisy else None,
            seed=seed, integrator=integrator, substeps=substeps,
        )
    except CraneoptError as e:
        # A run that cannot proceed (the EKF's VI step failing at a long period) is a
        # result of the study: a row with NaN metrics and the error.
        nan = math.nan
        return IntegratorRow(
            condition=condition, freq_hz=float(freq), dt=1.0 / freq, horizon_steps=N,
            label=label, integrator=integrator, substeps=substeps, J_norm=nan, rms_mm=nan,
            solve_ms_mean=nan, solve_ms_median=nan, solve_ms_p95=nan, step_ms_mean=nan, iterations_mean=nan,
            converged_frac=nan, fallbacks=0, periods=0, error=f"{type(e).__name__}: {e}")
    st = np.asarray(run.solve_times_s, dtype=np.float64)
    st = st[np.isfinite(st)]
    statuses = list(run.statuses)
    return IntegratorRow(
        condition=condition, freq_hz=float(freq), dt=1.0 / freq, horizon_steps=N, label=label,
        integrator=integrator, substeps=substeps, J_norm=float(run.J_norm),
        rms_mm=1e3 * float(run.rms_error_m),
        solve_ms_mean=1e3 * float(np.mean(st)) if st.size else math.nan,
        solve_ms_median=1e3 * float(np.median(st)) if st.size else math.nan,
        solve_ms_p95=1e3 * float(np.percentile(st, 95)) if st.size else math.nan,
        step_ms_mean=1e3 * float(np.mean(run.controller_times_s)) if len(statuses) else math.nan,
        iterations_mean=float(np.mean(run.iterations)) if len(statuses) else math.nan,
        converged_frac=(sum(s == "CONVERGED" for s in statuses) / len(statuses)) if statuses
        else math.nan,
        fallbacks=int(run.fallbacks), periods=len(statuses), error=run.error or "",
    )


def _swing_period(t: NDArray[Any], th: NDArray[Any]) -> float:
    """The mean period [s] of a swing ``th(t)`` from its upward zero crossings (linear
    interpolation); NaN with fewer than two."""
    up = np.nonzero((th[:-1] < 0.0) & (th[1:] >= 0.0))[0]
    tc = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    return float((tc[-1] - tc[0]) / (tc.size - 1)) if tc.size >= 2 else math.nan


def exact_pendulum_period(theta0: float, r: float, gravity: float) -> float:
    """The period [s] of the undamped pendulum of length ``r`` [m] swinging from ``theta0``
    [rad]: ``4 sqrt(r/g) K(sin²(theta0/2))`` (complete elliptic integral, scipy)."""
    from .._optional import require

    special = require("scipy.special", "sim", "exact_pendulum_period")
    return float(4.0 * math.sqrt(r / gravity) * special.ellipk(math.sin(theta0 / 2.0) ** 2))


def open_loop_swing(freq: float, t_final: float = 100.0, theta0: float = 0.3,
                    variants: Sequence[tuple[str, str, int]] = INTEGRATOR_VARIANTS
                    ) -> list[OpenLoopRow]:
    """The free swing (no damping, robot and string held) of each model at ``freq`` [Hz]
    from the angle ``theta0`` [rad] at rest over ``t_final`` [s], against the exact
    pendulum: see :class:`OpenLoopRow`."""
    from .. import RK4, MidpointVI, PlanarCrane
    from .._explicit import controller_model

    crane = PlanarCrane(damping=0.0)
    dt = 1.0 / freq
    n = int(round(t_final * freq))
    t = np.arange(n + 1) * dt
    r, m, g = 1.0, crane.mass, crane.gravity
    minimal = RK4(crane, dt)
    y0 = minimal.output(np.array([theta0, 0.0, 0.0, r, 0.0, 0.0]))
    U = np.tile([0.0, r], (n, 1))
    p_exact = exact_pendulum_period(theta0, r, g)
    e0 = m * g * r * (1.0 - math.cos(theta0))
    rows = []
    for label, integrator, substeps in variants:
        model = controller_model(crane, integrator, dt, substeps)
        if isinstance(model, MidpointVI):
            # The mass at rest: p = 0 is a valid VI state. Its (theta, omega) from the mass
            # position and the momentum normal to the string (the along-string part of the
            # VI's discrete momentum is its O(dt) constraint-impulse offset).
            Y = model.rollout(y0, U)
            X = np.array([minimal.state_from_output(y) for y in Y])
        else:
            X = model.rollout(model.state_from_output(y0), U)
        th, om = X[:, 0], X[:, 1]
        E = 0.5 * m * r**2 * om**2 + m * g * r * (1.0 - np.cos(th))
        period = _swing_period(t, np.angle(np.exp(1j * th)))
        last = max(1, int(round(p_exact * freq)))
        rows.append(OpenLoopRow(
            freq_hz=float(freq), label=label, integrator=integrator, substeps=substeps,
            t_final=float(t_final),
            energy_drift_rel=float(np.max(np.abs(E - e0)) / e0),
            energy_trend_rel=float((np.mean(E[-last:]) - e0) / e0),
            energy_secular_rel=float((np.mean(E[-last:]) - np.mean(E[: last + 1])) / e0),
            phase_error_deg=float(360.0 * t_final * (1.0 / period - 1.0 / p_exact)),
            period_error_rel=float(period / p_exact - 1.0),
        ))
    return rows


def study_integrators(
    rates_hz: Sequence[float] = STUDY_RATES_HZ,
    *,
    variants: Sequence[tuple[str, str, int]] = INTEGRATOR_VARIANTS,
    conditions: Sequence[str] = CONDITIONS,
    horizon_s: float = 2.0,
    t_final: float = 10.0,
    noise_std: float = 0.005,
    seed: int = 0,
    tolerance: float = 1e-6,
    max_iterations: int = 100,
    open_loop_t_final: float = 100.0,
    executor: Any = None,
    progress: bool = False,
) -> IntegratorStudy:
    """The integrator comparison (see the module documentation).

    Parameters
    ----------
    rates_hz
        Control rates [Hz]; each sets dt = 1/rate for the model and the controller.
    variants
        ``(label, integrator, substeps)`` of the controller models
        (:data:`INTEGRATOR_VARIANTS`; integrator ``"vi"``, ``"rk4"`` or ``"euler"``).
    conditions
        A subset of :data:`CONDITIONS`.
    horizon_s
        The horizon in seconds; N = round(horizon_s · rate) steps (at least 1).
    t_final
        Simulated time of each closed loop [s] (on the continuous plant, the superellipse
        of period 10 s).
    noise_std
        Measurement noise std [m] of the ``"noise_ekf"`` condition (seed ``seed``).
    tolerance, max_iterations
        Optimizer stop (no time budget: converged solves).
    open_loop_t_final
        Duration of the open-loop free swing [s].
    executor
        Where the closed loops run (:func:`craneopt.studies.map_cases`: None, a
        ``concurrent.futures`` executor or a dask client). Results do not depend on it,
        except the timing columns.
    progress
        Report each finished case.
    """
    bad = [c for c in conditions if c not in CONDITIONS]
    if bad:
        raise ValueError(f"conditions must be among {CONDITIONS}, got {bad}")
    rates = [float(f) for f in rates_hz]
    if not rates or any(not (math.isfinite(f) and f > 0) for f in rates):
        raise ValueError(f"rates_hz must be positive rates [Hz], got {list(rates_hz)!r}")
    if not (math.isfinite(horizon_s) and horizon_s > 0):
        raise ValueError(f"horizon_s must be > 0 (s), got {horizon_s!r}")
    t0 = time.perf_counter()
    cases = [(c, f, lab, integ, sub) for c in conditions for f in rates
             for (lab, integ, sub) in variants]
    fn = partial(_closed_loop_case, horizon_s=float(horizon_s), t_final=float(t_final),
                 noise_std=float(noise_std), seed=int(seed), tolerance=float(tolerance),
                 max_iterations=int(max_iterations))
    closed = map_cases(fn, cases, executor, progress=progress, desc="integrators")
    open_rows = [row for f in rates for row in open_loop_swing(f, open_loop_t_final,
                                                                variants=variants)]
    meta = {"rates_hz": rates, "variants": [list(v) for v in variants],
            "conditions": list(conditions), "horizon_s": horizon_s, "t_final": t_final,
            "noise_std": noise_std, "seed": seed, "tolerance": tolerance,
            "max_iterations": max_iterations, "open_loop_t_final": open_loop_t_final,
            "plant": "continuous", "reference": "Superellipse()",
            "elapsed_s": time.perf_counter() - t0}
    return IntegratorStudy(closed_loop=closed, open_loop=open_rows, meta=meta)


def write_integrator_tables(study: IntegratorStudy, out: str | Path) -> list[Path]:
    """``integrators.csv`` (closed loops) and ``integrators_open_loop.csv`` in ``out``."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, rows, cls in (("integrators.csv", study.closed_loop, IntegratorRow),
                            ("integrators_open_loop.csv", study.open_loop, OpenLoopRow)):
        p = d / name
        with p.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=[f.name for f in fields(cls)])
            w.writeheader()
            for r in rows:
                w.writerow(asdict(r))
        paths.append(p)
    return paths


def plot_integrators(study: IntegratorStudy, out: str | Path, fmt: str = "png") -> list[Path]:
    """``integrators_closed_loop.<fmt>`` (J_norm, RMS error and solve time per step against
    the rate, one row per condition) and ``integrators_open_loop.<fmt>`` (energy drift and
    phase error against the rate) in ``out``."""
    from .._optional import require

    require("matplotlib", "plot", "plot_integrators")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    def rate_axis(ax: Any, rates: list[float]) -> None:
        ax.set_xscale("log")
        ax.set_xticks(rates)
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())

    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    labels = list(dict.fromkeys(r.label for r in study.closed_loop + study.open_loop))
    conds = list(dict.fromkeys(r.condition for r in study.closed_loop))
    fig, axes = plt.subplots(max(1, len(conds)), 3, figsize=(13, 3.6 * max(1, len(conds))),
                             squeeze=False)
    for i, c in enumerate(conds):
        for lab in labels:
            rs = sorted((r for r in study.closed_loop if r.condition == c and r.label == lab),
                        key=lambda r: r.freq_hz)
            f = [r.freq_hz for r in rs]
            for ax, vals in zip(axes[i], ([r.J_norm for r in rs], [r.rms_mm for r in rs],
                                          [r.solve_ms_median for r in rs]), strict=True):
                ax.plot(f, vals, "o-", label=lab)
        for ax, name in zip(axes[i], ("J_norm", "RMS mass error [mm]", "median solve time / step [ms]"),
                            strict=True):
            rate_axis(ax, sorted({r.freq_hz for r in study.closed_loop}))
            ax.set_yscale("log")
            ax.set_xlabel("control rate [Hz]")
            ax.set_title(f"{c}: {name}")
            ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend()
    fig.tight_layout()
    p1 = d / f"integrators_closed_loop.{fmt}"
    fig.savefig(p1, dpi=120)
    plt.close(fig)
    fig, axes2 = plt.subplots(1, 2, figsize=(10, 3.8))
    for lab in labels:
        ol = sorted((o for o in study.open_loop if o.label == lab), key=lambda o: o.freq_hz)
        f = [o.freq_hz for o in ol]
        axes2[0].plot(f, [max(o.energy_drift_rel, 1e-16) for o in ol], "o-", label=lab)
        axes2[1].plot(f, [max(abs(o.phase_error_deg), 1e-6) for o in ol], "o-", label=lab)
    for ax, name in zip(axes2, ("max |E - E0| / swing energy", "|phase error| at T [deg]"),
                        strict=True):
        rate_axis(ax, sorted({o.freq_hz for o in study.open_loop}))
        ax.set_yscale("log")
        ax.set_xlabel("rate [Hz]")
        ax.set_title(f"open loop: {name}")
        ax.grid(True, which="both", alpha=0.3)
    axes2[0].legend()
    fig.tight_layout()
    p2 = d / f"integrators_open_loop.{fmt}"
    fig.savefig(p2, dpi=120)
    plt.close(fig)
    return [p1, p2]

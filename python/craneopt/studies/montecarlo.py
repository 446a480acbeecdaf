"""Monte-Carlo robustness studies: closed loops whose plant differs from the controller's model.

Each run draws a plant (mass and damping scale factors of the model crane, an offset of its
robot's height and of its string length), a measurement noise level and a dropout rate from
given distributions, simulates the receding-horizon loop with ``simulate_rhc(...,
plant_crane=..., input_offset=...)`` and is summarized as a :class:`MonteCarloRow` (with
the worst limit violations and the periods at which a limit binds when ``limits`` are
given). The draws are made up front from ``SeedSequence(seed).spawn(n_runs)``
(one child per run), so the table is the same on one or many workers and in any order.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import require
from .executors import map_cases

__all__ = [
    "DistributionError",
    "Fixed",
    "Uniform",
    "Normal",
    "Distribution",
    "MonteCarloRow",
    "TIMING_FIELDS",
    "BIND_TOL",
    "limit_record",
    "draw_cases",
    "run_monte_carlo",
    "write_table_csv",
    "write_table_parquet",
    "plot_robustness",
]


class DistributionError(ValueError):
    """A distribution with invalid parameters (the message names the parameter)."""


def _finite(name: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
        raise DistributionError(f"{name} must be a real number, got {type(v).__name__}")
    f = float(v)
    if not math.isfinite(f):
        raise DistributionError(f"{name} must be finite, got {f!r}")
    return f


@dataclass(frozen=True)
class Fixed:
    """Always ``value``."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _finite("Fixed.value", self.value))

    def sample(self, rng: np.random.Generator) -> float:
        """One draw (consumes one uniform variate, so the other draws do not shift)."""
        rng.random()
        return self.value

    def support(self) -> tuple[float, float]:
        """The interval holding every draw."""
        return self.value, self.value


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]`` (``low <= high``)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        lo, hi = _finite("Uniform.low", self.low), _finite("Uniform.high", self.high)
        if lo > hi:
            raise DistributionError(f"Uniform.low must be <= high, got low={lo!r}, high={hi!r}")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)

    def sample(self, rng: np.random.Generator) -> float:
        """One draw."""
        return float(self.low + (self.high - self.low) * rng.random())

    def support(self) -> tuple[float, float]:
        """The interval holding every draw."""
        return self.low, self.high


@dataclass(frozen=True)
class Normal:
    """Normal with ``mean`` and ``std >= 0``, truncated to ``[low, high]`` by rejection."""

    mean: float
    std: float
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self) -> None:
        m, s = _finite("Normal.mean", self.mean), _finite("Normal.std", self.std)
        if s < 0:
            raise DistributionError(f"Normal.std must be >= 0, got {s!r}")
        lo, hi = float(self.low), float(self.high)
        if math.isnan(lo) or math.isnan(hi) or not lo <= m <= hi:
            raise DistributionError(
                f"Normal: need low <= mean <= high, got low={lo!r}, mean={m!r}, high={hi!r}"
            )
        for k, v in (("mean", m), ("std", s), ("low", lo), ("high", hi)):
            object.__setattr__(self, k, v)

    def sample(self, rng: np.random.Generator) -> float:
        """One draw (rejection sampling into [low, high])."""
        while True:  # the mean is inside [low, high], so this ends quickly
            x = float(self.mean + self.std * rng.standard_normal())
            if self.low <= x <= self.high:
                return x

    def support(self) -> tuple[float, float]:
        """The interval holding every draw."""
        return self.low, self.high


#: A distribution of one drawn quantity.
Distribution = Fixed | Uniform | Normal


def _dist(name: str, d: object, low: float, high: float, high_open: bool = False) -> Distribution:
    """``d`` as a distribution (a number is Fixed) whose support lies in [low, high]."""
    if not isinstance(d, (Fixed, Uniform, Normal)):
        if isinstance(d, (int, float)) and not isinstance(d, bool):
            try:
                d = Fixed(float(d))
            except DistributionError as e:
                raise DistributionError(f"{name}: {e}") from None
        else:
            raise TypeError(f"{name} must be a number, Fixed, Uniform or Normal, got "
                            f"{type(d).__name__}")
    a, b = d.support()
    if a < low or b > high or (high_open and b >= high):
        raise DistributionError(
            f"{name}: the support [{a:g}, {b:g}] must lie in [{low:g}, {high:g}"
            f"{')' if high_open else ']'} (bound a Normal with low/high)"
        )
    return d


#: Fields of :class:`MonteCarloRow` that are wall-clock measurements (they differ between
#: repeated runs; every other field is reproducible from the seed).
TIMING_FIELDS: tuple[str, ...] = ("time_mean_s", "time_median_s", "time_max_s")


#: Distance, in the limit's unit (m, m/s, the state's), within which an input, speed or state
#: counts as at its limit (``limit_bound_periods``): the optimizer's log barrier keeps an
#: optimum that presses on a bound slightly inside it (by about the final barrier weight
#: over the bound's multiplier, 1e-6 to 1e-4 on the crane).
BIND_TOL: float = 1e-3


@dataclass(frozen=True)
class MonteCarloRow:
    """One Monte-Carlo run: its draws, seed and outcome.

    ``mass_scale``/``damping_scale`` multiply the model crane's mass [kg] and damping [kg/s]
    to give the plant's (``plant_mass``, ``plant_damping``); ``robot_height_offset_m`` [m]
    moves the plant's robot up (``plant_robot_height``) and ``string_offset_m`` [m] makes the
    plant's string longer than the length the controller commands and measures (the
    winch's calibration error, ``simulate_rhc(input_offset=...)``); ``noise_std`` [m] and
    ``dropout_rate`` are the measurement's. ``J_norm`` (the closed-loop cost),
    ``rms_error_m``/``max_error_m`` (the mass's tracking error [m]), ``settled_max_error_m``
    its maximum over the second half of the run (after the start-up transient); ``time_*`` the solve
    times [s]; ``statuses`` counts of the solver statuses (``NAME:count;...``);
    ``fallbacks`` the controller's degraded periods; ``error`` the plant failure (empty:
    none); ``success``: no plant failure and ``settled_max_error_m <= success_tol_m``.

    With ``limits`` (:func:`craneopt.studies.limit_record`, on the plant's side: its kinematic
    configurations, i.e. the commands plus the offsets, and its states):
    ``input_violation_max`` [m] the worst excess over the input box, ``rate_violation_max``
    [m/s] over the rate limit, ``state_violation_max`` (the state's units) over the state
    box (0.0: every limit held), and ``limit_bound_periods`` the number of periods whose
    commanded input is at (within :data:`craneopt.studies.BIND_TOL` of) an input or rate limit, or whose
    plant state ends at or beyond a state limit. Without limits all four are 0 (nothing to
    violate; rows stay comparable with ``==``, which NaN would break).
    """

    run: int
    seed: int
    mass_scale: float
    damping_scale: float
    plant_mass: float
    plant_damping: float
    robot_height_offset_m: float
    string_offset_m: float
    plant_robot_height: float
    noise_std: float
    dropout_rate: float
    J_norm: float
    rms_error_m: float
    max_error_m: float
    settled_max_error_m: float
    time_mean_s: float
    time_median_s: float
    time_max_s: float
    n_steps: int
    n_converged: int
    statuses: str
    fallbacks: int
    input_violation_max: float
    rate_violation_max: float
    state_violation_max: float
    limit_bound_periods: int
    error: str
    success: bool
    success_tol_m: float

    def as_dict(self) -> dict[str, Any]:
        """The row as a plain dict."""
        return dataclasses.asdict(self)


def _excess(v: np.ndarray, lower: Any, upper: Any) -> np.ndarray:
    """Per row, the largest excess of ``v (K, n)`` over ``[lower, upper]`` (0 inside)."""
    out = np.zeros(v.shape[0])
    if lower is not None:
        out = np.maximum(out, np.max(np.asarray(lower) - v, axis=1))
    if upper is not None:
        out = np.maximum(out, np.max(v - np.asarray(upper), axis=1))
    return out


def _at_bound(v: np.ndarray, lower: Any, upper: Any) -> np.ndarray:
    """Per row of ``v (K, n)``: some entry is within BIND_TOL of a bound or beyond it."""
    near = np.zeros(v.shape[0], dtype=bool)
    if lower is not None:
        near |= np.any(v - np.asarray(lower) <= BIND_TOL, axis=1)
    if upper is not None:
        near |= np.any(np.asarray(upper) - v <= BIND_TOL, axis=1)
    return near


def limit_record(run: Any, limits: Any,
                 input_offset: Any = None) -> tuple[float, float, float, int]:
    """``(input_violation_max, rate_violation_max, state_violation_max, limit_bound_periods)``
    of a :func:`craneopt.simulate_rhc` result ``run`` under a :class:`craneopt.Limits`.

    The input [m] and rate [m/s] excesses are those of the plant's kinematic configurations
    ``U + input_offset`` (``(nu,)``, default 0) from ``X[0]``'s on, the state excess that of
    the plant states ``X`` (0.0: the limit held). Period k binds when the commanded ``U[k]``
    is within :data:`craneopt.studies.BIND_TOL` of an input bound or its speed within it of the rate limit, or
    the plant state
    ``X[k+1]`` is within it of a state bound or beyond. Without limits:
    ``(0.0, 0.0, 0.0, 0)``.
    """
    if limits is None:
        return 0.0, 0.0, 0.0, 0
    from ..systems import run_layout

    lay = run_layout(run)
    U = np.asarray(run.U, dtype=float)
    X = np.asarray(run.X, dtype=float)
    off = np.zeros(lay.nu) if input_offset is None else np.asarray(input_offset, dtype=float)
    q = np.vstack([X[:1, lay.kinematic], U + off])  # the plant's kinematic path (L+1, nu)
    u_exc = _excess(q[1:], limits.u_lower, limits.u_upper)
    bound = _at_bound(U, limits.u_lower, limits.u_upper)
    r_exc = np.zeros(U.shape[0])
    if limits.rate_max is not None:
        move = np.abs(np.diff(q, axis=0))  # per period [m]; the same for U as for U + off
        cap = np.asarray(limits.rate_max) * float(run.dt)
        r_exc = np.maximum(np.max(move - cap, axis=1), 0.0) / float(run.dt)
        bound |= np.any(cap - move <= BIND_TOL * float(run.dt), axis=1)
    x_exc = _excess(X, limits.x_lower, limits.x_upper)
    if limits.x_lower is not None or limits.x_upper is not None:
        bound |= _at_bound(X, limits.x_lower, limits.x_upper)[1:]

    def worst(a: np.ndarray) -> float:
        return float(a.max()) if a.size else 0.0

    return worst(u_exc), worst(r_exc), worst(x_exc), int(bound.sum())


def _status_name(s: Any) -> str:
    return str(getattr(s, "name", s)).split(".")[-1]


def _run_case(settings: dict[str, Any], case: dict[str, Any]) -> MonteCarloRow:
    """One closed loop (module level: it is pickled to the workers)."""
    from ..simulate import simulate_rhc

    crane = settings["crane"]
    plant_mass = crane.mass * case["mass_scale"]
    plant_damping = crane.damping * case["damping_scale"]
    plant_height = crane.robot_height + case["robot_height_offset"]
    plant_crane = type(crane)(mass=plant_mass, gravity=crane.gravity, damping=plant_damping,
                              robot_height=plant_height)
    nu = len(crane.input_names)
    offset = np.zeros(nu)
    offset[nu - 1] = case["string_offset"]  # the string length is the crane's last input
    limits = settings["sim"].get("limits")
    run = simulate_rhc(
        crane, settings["ref"], plant_crane=plant_crane, seed=case["sim_seed"],
        noise_std=case["noise_std"], dropout_rate=case["dropout_rate"],
        input_offset=offset if case["string_offset"] != 0.0 else None, **settings["sim"],
    )
    err = np.asarray(run.mass_error_m, dtype=float)
    times = np.asarray(run.solve_times_s, dtype=float)
    counts = Counter(_status_name(s) for s in run.statuses)
    max_err = float(err.max()) if err.size else float("nan")
    settled = float(err[len(err) // 2 :].max()) if err.size else float("nan")
    tol = settings["success_tol_m"]
    u_v, r_v, x_v, n_bound = limit_record(run, limits, offset)
    return MonteCarloRow(
        run=case["run"],
        seed=case["sim_seed"],
        mass_scale=case["mass_scale"],
        damping_scale=case["damping_scale"],
        plant_mass=plant_mass,
        plant_damping=plant_damping,
        robot_height_offset_m=case["robot_height_offset"],
        string_offset_m=case["string_offset"],
        plant_robot_height=plant_height,
        noise_std=case["noise_std"],
        dropout_rate=case["dropout_rate"],
        J_norm=float(run.J_norm),
        rms_error_m=float(run.rms_error_m),
        max_error_m=max_err,
        settled_max_error_m=settled,
        time_mean_s=float(times.mean()) if times.size else float("nan"),
        time_median_s=float(np.median(times)) if times.size else float("nan"),
        time_max_s=float(times.max()) if times.size else float("nan"),
        n_steps=int(times.size),
        n_converged=int(sum(v for k, v in counts.items() if k.upper() == "CONVERGED")),
        statuses=";".join(f"{k}:{counts[k]}" for k in sorted(counts)),
        fallbacks=int(run.fallbacks),
        input_violation_max=u_v,
        rate_violation_max=r_v,
        state_violation_max=x_v,
        limit_bound_periods=n_bound,
        error=run.error or "",
        success=bool(run.error is None and settled <= tol),
        success_tol_m=float(tol),
    )


def draw_cases(
    n_runs: int,
    seed: int,
    mass_scale: Distribution,
    damping_scale: Distribution,
    noise_std: Distribution,
    dropout_rate: Distribution,
    robot_height_offset: Distribution = Fixed(0.0),
    string_offset: Distribution = Fixed(0.0),
) -> list[dict[str, Any]]:
    """The per-run draws: run ``i`` uses only ``SeedSequence(seed).spawn(n_runs)[i]``.

    The offsets are drawn after the other quantities, so a study without them draws what
    it drew before they existed."""
    cases = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n_runs)):
        rng = np.random.default_rng(child)
        case: dict[str, Any] = {
            "run": i,
            "mass_scale": mass_scale.sample(rng),
            "damping_scale": damping_scale.sample(rng),
            "noise_std": noise_std.sample(rng),
            "dropout_rate": dropout_rate.sample(rng),
        }
        case["robot_height_offset"] = robot_height_offset.sample(rng)
        case["string_offset"] = string_offset.sample(rng)
        # the noise/dropout seed of simulate_rhc, from the same child
        case["sim_seed"] = int(child.generate_state(1, np.uint32)[0])
        cases.append(case)
    return cases


def run_monte_carlo(
    crane: Any,
    ref: Any,
    n_runs: int = 100,
    *,
    mass_scale: float | Distribution = 1.0,
    damping_scale: float | Distribution = 1.0,
    noise_std: float | Distribution = 0.0,
    dropout_rate: float | Distribution = 0.0,
    robot_height_offset: float | Distribution = 0.0,
    string_offset: float | Distribution = 0.0,
    seed: int = 0,
    executor: Any = None,
    progress: bool = False,
    success_tol_m: float = 0.08,
    freq: float = 10.0,
    horizon_steps: int = 10,
    plant: str = "vi",
    t_final: float = 10.0,
    **sim_kwargs: Any,
) -> list[MonteCarloRow]:
    """Run ``n_runs`` closed loops with drawn plant mismatch, noise and dropouts.

    Parameters
    ----------
    crane, ref
        The controller's model (a :class:`craneopt.PlanarCrane` or
        :class:`craneopt.SpatialCrane`) and the reference.
    n_runs
        The number of runs (>= 1).
    mass_scale, damping_scale
        Distributions (or fixed numbers) of the plant's mass and damping relative to the
        model's (support in (0, 100] and [0, 100]).
    robot_height_offset
        Distribution of the plant's robot height minus the model's [m] (finite support).
    string_offset
        Distribution of the plant's string length minus the length the controller commands
        and measures [m] (``simulate_rhc(input_offset=...)``); its support must lie above
        minus the reference's initial string length (the plant's string stays > 0).
    noise_std
        Distribution of the measurement noise std [m] (support >= 0).
    dropout_rate
        Distribution of the measurement dropout probability (support in [0, 1)).
    seed
        The study seed; the table depends on it only (not on ``executor``).
    executor
        None, a ``concurrent.futures.Executor`` or a ``dask.distributed.Client``
        (:func:`craneopt.studies.map_cases`).
    success_tol_m
        A run succeeds when the plant did not fail and the mass error over the second half
        of the run stays at most this [m] (the nominal loop's is 0.05 m at 10 Hz, N = 10).
    freq, horizon_steps, plant, t_final, sim_kwargs
        Passed to :func:`craneopt.simulate_rhc` (``estimator``, ``budget_s``, ``limits``,
        ...); with ``limits`` the rows record their violations (:func:`craneopt.studies.limit_record`).

    Returns
    -------
    One row per run, in run order.
    """
    from .. import _core

    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ValueError(f"n_runs must be an int >= 1, got {n_runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    cranes = tuple(c for c in (getattr(_core, "PlanarCrane", None),
                               getattr(_core, "SpatialCrane", None)) if c is not None)
    if type(crane) not in cranes:
        raise TypeError("crane must be a craneopt.PlanarCrane or SpatialCrane, got "
                        f"{type(crane).__name__}")
    if not (success_tol_m > 0 and math.isfinite(success_tol_m)):
        raise ValueError(f"success_tol_m must be > 0 (m), got {success_tol_m!r}")
    if "input_offset" in sim_kwargs or "plant_crane" in sim_kwargs:
        raise TypeError("run_monte_carlo draws the plant: give robot_height_offset, "
                        "string_offset, mass_scale, damping_scale, not plant_crane or "
                        "input_offset")
    # the reference's initial string length bounds the string offset from below
    r0 = _initial_string_length(ref, crane, freq)
    s_dist = _dist("string_offset", string_offset, -math.inf, math.inf)
    if not s_dist.support()[0] > -r0:
        raise DistributionError(
            f"string_offset: the support's low end {s_dist.support()[0]:g} m must be above "
            f"-{r0:g} m (minus the reference's initial string length: the plant's string "
            "must stay longer than 0)"
        )
    dists = (
        _dist("mass_scale", mass_scale, 1e-9, 100.0),
        _dist("damping_scale", damping_scale, 0.0, 100.0),
        _dist("noise_std", noise_std, 0.0, math.inf),
        _dist("dropout_rate", dropout_rate, 0.0, 1.0, high_open=True),
        _dist("robot_height_offset", robot_height_offset, -math.inf, math.inf),
        s_dist,
    )
    cases = draw_cases(int(n_runs), int(seed), *dists)
    settings = {
        "crane": crane, "ref": ref,
        "success_tol_m": float(success_tol_m),
        "sim": dict(freq=freq, horizon_steps=horizon_steps, plant=plant, t_final=t_final,
                    **sim_kwargs),
    }
    # validate the settings once here, so a bad argument fails before any case is sent
    f = float(freq) if isinstance(freq, (int, float)) and not isinstance(freq, bool) else 0.0
    check_tf = 1.0 / f if f > 0 and math.isfinite(f) else t_final  # one period, or its error
    _run_case({**settings, "sim": {**settings["sim"], "t_final": check_tf}}, cases[0])
    fn = functools.partial(_run_case, settings)
    return map_cases(fn, cases, executor, progress=progress, desc="montecarlo")


def _initial_string_length(ref: Any, crane: Any, freq: Any) -> float:
    """The reference's string length at t = 0 [m] (inf when the reference cannot tell, so
    that simulate_rhc reports the bad reference or frequency itself)."""
    try:
        f = float(freq)
        X, _ = ref.window(np.array([0.0, 1.0 / f]))
        nq = np.asarray(X).shape[1] // 2
        return float(np.asarray(X)[0, nq - 1])
    except Exception:  # noqa: BLE001 -- reported by the simulation's own checks
        return math.inf


_FIELDS = [f.name for f in dataclasses.fields(MonteCarloRow)]


def write_table_csv(rows: Iterable[MonteCarloRow], path: str | Path) -> Path:
    """Write the rows as CSV (floats as ``repr``, exact); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow(r.as_dict())
    return p


def write_table_parquet(rows: Sequence[MonteCarloRow], path: str | Path) -> Path:
    """Write the rows as Parquet (needs pyarrow: the ``distributed`` extra); returns the path."""
    pa = require("pyarrow", "distributed", "write_table_parquet")
    pq = require("pyarrow.parquet", "distributed", "write_table_parquet")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = {k: [getattr(r, k) for r in rows] for k in _FIELDS}
    pq.write_table(pa.table(cols), str(p))
    return p


def plot_robustness(rows: Sequence[MonteCarloRow], path: str | Path | None = None) -> Any:
    """Two panels: RMS error vs mass mismatch [%], and success rate vs noise std [mm].

    Returns the matplotlib figure (saved to ``path`` when given).
    """
    require("matplotlib", "plot", "plot_robustness")
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if not rows:
        raise ValueError("rows must contain at least one run, got none")
    mm = np.array([100.0 * (r.mass_scale - 1.0) for r in rows])
    rms = np.array([1e3 * r.rms_error_m for r in rows])
    noise = np.array([1e3 * r.noise_std for r in rows])
    ok = np.array([r.success for r in rows], dtype=float)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    sc = a.scatter(mm, rms, c=noise, s=14, cmap="viridis")
    fig.colorbar(sc, ax=a, label="noise std [mm]")
    a.set_xlabel("plant mass − model mass [%]")
    a.set_ylabel("RMS tracking error [mm]")
    a.set_title("Tracking error vs mass mismatch")
    edges = np.unique(np.quantile(noise, np.linspace(0, 1, min(8, len(rows)) + 1)))
    if edges.size < 2:
        edges = np.array([noise.min(), noise.min() + 1e-9])
    idx = np.clip(np.searchsorted(edges, noise, side="right") - 1, 0, edges.size - 2)
    centers, rates, counts = [], [], []
    for j in range(edges.size - 1):
        sel = idx == j
        if sel.any():
            centers.append(0.5 * (edges[j] + edges[j + 1]))
            rates.append(100.0 * ok[sel].mean())
            counts.append(int(sel.sum()))
    b.plot(centers, rates, "o-")
    b.set_ylim(-5, 105)
    b.set_xlabel("noise std [mm]")
    b.set_ylabel(f"success rate [%] (settled error ≤ {1e3 * rows[0].success_tol_m:g} mm)")
    b.set_title(f"Success rate vs noise ({len(rows)} runs)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig

"""Parallel studies: the same rows serially, on a process pool and on a real dask cluster;
Monte-Carlo reproducibility, its physical response to model mismatch, and bad input."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import concurrent.futures as cf
import dataclasses
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import distributed  # the distributed extra (scripts/env.sh installs it for the tests)
import numpy as np
import pytest
from craneopt import PlanarCrane, Superellipse, cli, simulate_rhc
from craneopt.studies import (
    TIMING_FIELDS,
    DistributionError,
    Fixed,
    MonteCarloRow,
    Normal,
    SchedulerUnreachableError,
    Uniform,
    draw_cases,
    map_cases,
    open_executor,
    plot_robustness,
    run_monte_carlo,
    write_table_csv,
    write_table_parquet,
)
from craneopt.sweep import SweepRow, run_sweep

SWEEP_TIMES = {"time_mean_s", "time_std_s", "time_median_s", "time_max_s",
               "ctrl_time_mean_s", "ctrl_time_max_s", "feasible", "feasible_max"}


@pytest.fixture(scope="module")
def pool() -> Iterator[cf.ProcessPoolExecutor]:
    with cf.ProcessPoolExecutor(max_workers=2) as ex:
        yield ex


@pytest.fixture(scope="module")
def dask_client() -> Iterator[Any]:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        yield client


def _square(x: int) -> int:
    return x * x


def _slow_first(x: int) -> int:
    time.sleep(0.3 if x == 0 else 0.0)  # finishes last: the order must still be the cases'
    return -x


def _boom(x: int) -> int:
    if x == 2:
        raise ValueError("case 2 failed")
    return x


def _sweep_key(r: SweepRow) -> dict[str, Any]:
    return {k: v for k, v in r.as_dict().items() if k not in SWEEP_TIMES}


def _mc_key(r: MonteCarloRow) -> dict[str, Any]:
    return {k: v for k, v in r.as_dict().items() if k not in TIMING_FIELDS}


def test_map_cases_order_on_every_executor(pool: Any, dask_client: Any) -> None:
    cases = list(range(7))
    for ex in (None, pool, dask_client):
        assert map_cases(_square, cases, ex) == [c * c for c in cases]
        assert map_cases(_slow_first, cases, ex, progress=True) == [-c for c in cases]
        with pytest.raises(ValueError, match="case 2 failed"):  # a case's error reaches us
            map_cases(_boom, cases, ex)


class _Recording(cf.Executor):
    """Runs each case at once in this process and records the order of submission."""

    def __init__(self) -> None:
        self.submitted: list[Any] = []

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        self.submitted.append(args[0])
        fut: cf.Future[Any] = cf.Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


def test_longest_cases_are_submitted_first() -> None:
    ex = _Recording()
    cases = [3, 1, 4, 1, 5, 9, 2, 6]
    assert map_cases(_square, cases, ex, cost=float) == [c * c for c in cases]
    assert ex.submitted == [9, 6, 5, 4, 3, 2, 1, 1]
    ex = _Recording()
    assert map_cases(_square, cases, ex) == [c * c for c in cases]
    assert ex.submitted == cases  # no cost: case order
    # the sweep submits its longest loops (30 Hz, long horizons) first, its rows stay in order
    ex = _Recording()
    crane, ref = PlanarCrane(), Superellipse()
    rows = run_sweep(crane, ref, freqs=(10.0, 30.0), horizons_s=(0.2, 0.4), t_final=0.3,
                     executor=ex)
    assert [(r.freq, r.horizon_steps) for r in rows] == [(10.0, 2), (10.0, 4), (30.0, 6),
                                                        (30.0, 12)]
    assert ex.submitted == [(30.0, 12), (30.0, 6), (10.0, 4), (10.0, 2)]


def _session_and_env(_: int) -> tuple[int, int, str | None]:
    time.sleep(0.2)  # hold this worker so that the next case goes to the other one
    return os.getpid(), os.getsid(0), os.environ.get("OPENBLAS_NUM_THREADS")


def test_pool_workers_run_in_sessions_of_their_own() -> None:
    """Linux's autogroup scheduler shares the CPUs between sessions: the pool's workers each
    lead a session of their own (and use one BLAS thread)."""
    from craneopt.studies import WORKER_ENV, process_pool

    with process_pool(2) as ex:
        got = map_cases(_session_and_env, [0, 1], ex)
    assert len({pid for pid, _, _ in got}) == 2
    for pid, sid, blas in got:
        assert sid == pid != os.getsid(0)
        assert blas == WORKER_ENV["OPENBLAS_NUM_THREADS"] == "1"
    with open_executor(local_cluster=1) as client:  # dask's local workers too
        (sid, pid), = client.run(lambda: (os.getsid(0), os.getpid())).values()
        assert sid == pid != os.getsid(0)
    with process_pool(2, own_session=False) as ex:
        assert all(sid == os.getsid(0) for _, sid, _ in map_cases(_session_and_env, [0, 1], ex))
    with pytest.raises(ValueError, match="workers"):
        with process_pool(0):
            pass


def test_sweep_identical_serial_pool_dask(pool: Any, dask_client: Any) -> None:
    crane, ref = PlanarCrane(), Superellipse()
    kw: dict[str, Any] = dict(freqs=(10.0, 20.0), horizons_s=(0.2, 0.5), t_final=1.0)
    serial = run_sweep(crane, ref, **kw)
    assert len(serial) == 4
    seen: list[SweepRow] = []
    for ex in (pool, dask_client):
        rows = run_sweep(crane, ref, executor=ex, on_run=lambda r, run: seen.append(r), **kw)
        assert [_sweep_key(r) for r in rows] == [_sweep_key(r) for r in serial]
    assert [(r.freq, r.horizon_steps) for r in seen[:4]] == [(10.0, 2), (10.0, 5), (20.0, 4),
                                                            (20.0, 10)]
    # an independent check of one row: the direct simulation
    direct = simulate_rhc(crane, ref, freq=20.0, horizon_steps=4, t_final=1.0)
    assert serial[2].J_norm == direct.J_norm and serial[2].rms_error_m == direct.rms_error_m


MC = dict(mass_scale=Uniform(0.6, 1.6), damping_scale=Normal(1.0, 0.3, low=0.0, high=3.0),
          noise_std=Uniform(0.0, 0.004), dropout_rate=Uniform(0.0, 0.3), freq=10.0,
          horizon_steps=5, t_final=1.0)


def test_monte_carlo_same_table_on_1_or_many_workers(
    pool: Any, dask_client: Any, tmp_path: Path
) -> None:
    crane, ref = PlanarCrane(), Superellipse()
    serial = run_monte_carlo(crane, ref, 6, seed=7, **MC)  # type: ignore[arg-type]
    assert [r.run for r in serial] == list(range(6))
    assert len({r.seed for r in serial}) == 6 and len({r.mass_scale for r in serial}) == 6
    for ex in (pool, dask_client):
        rows = run_monte_carlo(crane, ref, 6, seed=7, executor=ex, **MC)  # type: ignore[arg-type]
        assert [_mc_key(r) for r in rows] == [_mc_key(r) for r in serial]
    # a prefix of a larger study is the smaller study (one SeedSequence child per run)
    more = run_monte_carlo(crane, ref, 8, seed=7, **MC)  # type: ignore[arg-type]
    assert [_mc_key(r) for r in more[:6]] == [_mc_key(r) for r in serial]
    other = run_monte_carlo(crane, ref, 6, seed=8, **MC)  # type: ignore[arg-type]
    assert [r.mass_scale for r in other] != [r.mass_scale for r in serial]
    # each row is the simulation of its draws
    r = serial[3]
    plant = PlanarCrane(mass=crane.mass * r.mass_scale, damping=crane.damping * r.damping_scale)
    run = simulate_rhc(crane, ref, freq=10.0, horizon_steps=5, t_final=1.0, plant_crane=plant,
                       noise_std=r.noise_std, dropout_rate=r.dropout_rate, seed=r.seed)
    assert run.J_norm == r.J_norm and float(np.max(run.mass_error_m)) == r.max_error_m
    # CSV bytes are the same once the wall-clock columns are fixed
    nan = float("nan")
    no_times: dict[str, Any] = dict.fromkeys(TIMING_FIELDS, nan)
    fixed = [[dataclasses.replace(x, **no_times) for x in rows_]
             for rows_ in (serial, more[:6])]
    a = write_table_csv(fixed[0], tmp_path / "a.csv").read_bytes()
    b = write_table_csv(fixed[1], tmp_path / "b.csv").read_bytes()
    assert a == b and a.count(b"\n") == 7
    pq = pytest.importorskip("pyarrow.parquet")
    t = pq.read_table(str(write_table_parquet(serial, tmp_path / "t.parquet")))
    assert t.num_rows == 6 and t.column("J_norm").to_pylist() == [x.J_norm for x in serial]
    assert t.column("statuses").to_pylist() == [x.statuses for x in serial]
    plot_robustness(serial, tmp_path / "rob.png")
    assert (tmp_path / "rob.png").stat().st_size > 0


def test_draws_follow_their_distributions() -> None:
    cases = draw_cases(4000, 3, Uniform(0.5, 1.5), Normal(1.0, 0.2, low=0.0, high=2.0),
                       Fixed(0.01), Uniform(0.0, 0.2))
    m = np.array([c["mass_scale"] for c in cases])
    d = np.array([c["damping_scale"] for c in cases])
    assert m.min() >= 0.5 and m.max() <= 1.5 and abs(m.mean() - 1.0) < 0.02
    assert abs(m.var() - 1.0 / 12.0) < 0.005  # uniform variance (b - a)^2 / 12
    assert abs(d.mean() - 1.0) < 0.02 and abs(d.std() - 0.2) < 0.01
    assert all(c["noise_std"] == 0.01 for c in cases)


def test_rms_grows_with_mass_mismatch() -> None:
    """The controller's model is exact at mass_scale = 1: a plant 2x lighter or heavier
    tracks worse on average over seeded noisy runs, and the cost grows with |mismatch|."""
    crane, ref = PlanarCrane(), Superellipse()

    def mean_of(scale: float) -> tuple[float, float]:
        rows = run_monte_carlo(crane, ref, 3, seed=11, mass_scale=scale, noise_std=0.002,
                               freq=10.0, horizon_steps=5, t_final=3.0)
        return (float(np.mean([r.rms_error_m for r in rows])),
                float(np.mean([r.J_norm for r in rows])))

    rms1, j1 = mean_of(1.0)
    rms_light, j_light = mean_of(0.5)
    rms_heavy, j_heavy = mean_of(2.0)
    rms_bit, j_bit = mean_of(1.2)
    assert rms_light > rms1 and rms_heavy > rms1
    assert j_heavy > j_bit > j1 and j_light > j1


def test_plant_crane_equal_to_model_is_the_plain_run() -> None:
    crane, ref = PlanarCrane(), Superellipse()
    a = simulate_rhc(crane, ref, t_final=1.0)
    b = simulate_rhc(crane, ref, t_final=1.0, plant_crane=PlanarCrane())
    np.testing.assert_array_equal(a.X, b.X)
    c = simulate_rhc(crane, ref, t_final=1.0, plant_crane=PlanarCrane(damping=0.2))
    assert not np.array_equal(a.X, c.X)
    d = simulate_rhc(crane, ref, t_final=1.0, input_offset=[0.0, 0.0])  # zero offsets
    np.testing.assert_array_equal(a.X, d.X)
    np.testing.assert_array_equal(a.U, d.U)
    with pytest.raises(TypeError, match="plant_crane"):
        simulate_rhc(crane, ref, t_final=1.0, plant_crane=object())
    with pytest.raises(ValueError, match="input_offset"):
        simulate_rhc(crane, ref, t_final=1.0, input_offset=[0.0, 0.0, 0.1])
    with pytest.raises(ValueError, match="input_offset"):
        simulate_rhc(crane, ref, t_final=1.0, input_offset=[0.0, float("nan")])
    with pytest.raises(ValueError, match="input_offset"):  # the plant's string would be <= 0
        simulate_rhc(crane, ref, t_final=1.0, input_offset=[0.0, -1.0])


class _ReferenceInputs:
    """A controller that ignores its state estimate: it returns the reference input, so the
    commanded inputs are known in advance and the plant can be checked open loop."""

    horizon_steps = 4

    def step(self, x_est: Any, X_ref: Any, U_ref: Any, u_now: Any = None) -> Any:
        self.seen.append(np.array(x_est))
        return np.array(U_ref[0])

    def __init__(self) -> None:
        self.seen: list[Any] = []


@pytest.mark.parametrize("system", ["planar", "spatial"])
def test_robot_height_and_string_offset_reach_the_plant(system: str) -> None:
    """The plant of a mismatched robot height and actuator offsets, checked open loop
    against the plant's own integrator: it starts with the mass hanging on its own string
    (the reference starts at rest, the robot above the mass), is driven by the commands
    plus the offsets, and the controller sees its configurations less the offsets."""
    from craneopt import MidpointVI, SpatialCrane, run_closed_loop
    from craneopt.reference import Lissajous3D

    dh, f = 0.04, 10.0
    crane: Any
    ref: Any
    if system == "planar":
        crane, ref, off = PlanarCrane(), Superellipse(), np.array([0.015, 0.03])
    else:
        crane, ref, off = SpatialCrane(), Lissajous3D(), np.array([0.015, -0.01, 0.03])
    plant = type(crane)(robot_height=crane.robot_height + dh, damping=0.08)
    ctrl = _ReferenceInputs()
    vi = MidpointVI(crane, dt=1.0 / f)
    run = run_closed_loop(crane, ref, vi, ctrl, freq=f, horizon_steps=4, t_final=1.5,
                          first_input="reference", plant_crane=plant, input_offset=off)
    nu = off.size
    nd = nu
    X_ref, U_ref = ref.window(run.t)
    np.testing.assert_allclose(run.U, U_ref, rtol=0, atol=1e-12)  # the reference inputs
    # the plant's start, by hand: robot at the reference's (kinematic + offset, h + dh),
    # string r + dr, the mass straight below it (the reference's start hangs straight down)
    qk = X_ref[0, nd:nd + nu] + off
    x0 = np.zeros(2 * (nd + nu))
    x0[nd:nd + nu] = qk
    x0[:nd - 1] = qk[:-1]
    x0[nd - 1] = crane.robot_height + dh - qk[-1]
    np.testing.assert_allclose(run.X[0], x0, rtol=0, atol=1e-12)
    expected = MidpointVI(plant, dt=1.0 / f).rollout(x0, U_ref + off)
    np.testing.assert_allclose(run.X, expected, rtol=0, atol=1e-12)
    q_seen = np.array(run.X[:, : nd + nu])
    q_seen[:, nd:] -= off
    np.testing.assert_allclose(run.Z, q_seen, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.array(ctrl.seen)[:, : nd + nu], q_seen[1:], atol=1e-15)
    # the metrics are the plant's: the mass error against the reference
    err = np.linalg.norm(run.X[:, :nd] - X_ref[:, :nd], axis=1)
    np.testing.assert_allclose(run.mass_error_m, err, rtol=1e-12, atol=1e-15)


def test_offsets_in_the_monte_carlo_table_and_their_effect() -> None:
    crane, ref = PlanarCrane(), Superellipse()
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=5, t_final=3.0, noise_std=0.001)
    rows = run_monte_carlo(crane, ref, 4, seed=5, robot_height_offset=Uniform(-0.05, 0.05),
                           string_offset=Normal(0.0, 0.02, low=-0.04, high=0.04), **kw)
    assert all(-0.05 <= r.robot_height_offset_m <= 0.05 for r in rows)
    assert all(-0.04 <= r.string_offset_m <= 0.04 for r in rows)
    assert len({r.string_offset_m for r in rows}) == 4
    for r in rows:
        assert r.plant_robot_height == crane.robot_height + r.robot_height_offset_m
        assert (r.input_violation_max, r.state_violation_max, r.limit_bound_periods) == (
            0.0, 0.0, 0)  # no limits
    # the offsets are drawn after the other quantities: the other draws are unchanged
    plain = run_monte_carlo(crane, ref, 4, seed=5, **kw)
    assert [r.seed for r in plain] == [r.seed for r in rows]
    assert [r.noise_std for r in plain] == [r.noise_std for r in rows]
    # a row is the simulation of its draws
    r = rows[2]
    run = simulate_rhc(crane, ref, freq=10.0, horizon_steps=5, t_final=3.0,
                       plant_crane=PlanarCrane(robot_height=r.plant_robot_height),
                       input_offset=[0.0, r.string_offset_m], noise_std=r.noise_std,
                       seed=r.seed)
    assert run.J_norm == r.J_norm and run.rms_error_m == r.rms_error_m

    # the tracking error grows with either offset (the controller's model is exact at 0)
    def rms(**off: Any) -> float:
        return float(np.mean([x.rms_error_m for x in
                              run_monte_carlo(crane, ref, 2, seed=3, **off, **kw)]))

    base = rms()
    assert rms(robot_height_offset=0.05) > base and rms(robot_height_offset=-0.05) > base
    assert rms(string_offset=0.04) > base and rms(string_offset=-0.04) > base


def test_limit_columns_of_the_monte_carlo_table(tmp_path: Path) -> None:
    from craneopt import Limits
    from craneopt.studies import BIND_TOL, limit_record

    crane, ref = PlanarCrane(), Superellipse()
    r_max = 1.02
    lim = Limits(u_lower=[-0.3, 0.5], u_upper=[0.3, r_max], rate_max=[0.5, 1.0])
    kw: dict[str, Any] = dict(freq=10.0, horizon_steps=5, t_final=2.0, limits=lim)
    rows = run_monte_carlo(crane, ref, 2, seed=1, **kw)
    run = simulate_rhc(crane, ref, freq=10.0, horizon_steps=5, t_final=2.0, limits=lim,
                       seed=rows[0].seed)
    U = np.asarray(run.U)
    q = np.vstack([run.X[:1, 2:4], U])
    speed = np.abs(np.diff(q, axis=0)) * 10.0
    # by hand: the periods whose input sits on the rail, string or speed limit
    at = ((np.abs(np.abs(U[:, 0]) - 0.3) <= BIND_TOL) | (np.abs(U[:, 1] - r_max) <= BIND_TOL)
          | (np.abs(U[:, 1] - 0.5) <= BIND_TOL) | np.any(np.array([0.5, 1.0]) - speed
                                                           <= BIND_TOL, axis=1))
    assert at.sum() >= 5  # the limits bind (the unconstrained loop goes past 0.3 m, 1.02 m)
    assert rows[0].limit_bound_periods == int(at.sum())
    for r in rows:  # input limits are hard: the plant's inputs are the commands here
        assert r.input_violation_max == 0.0 and r.rate_violation_max == 0.0
        assert r.state_violation_max == 0.0
    # a winch 2 cm long: the plant's string exceeds r_max by the offset while the
    # commands press on it
    dr = 0.02
    long = run_monte_carlo(crane, ref, 1, seed=1, string_offset=dr, **kw)[0]
    assert dr - BIND_TOL <= long.input_violation_max <= dr
    # a state limit the plant passes: |pxm| <= 0.02 (the loop needs more), measured by hand
    xl = np.full(8, -np.inf)
    xu = np.full(8, np.inf)
    xl[4], xu[4] = -0.02, 0.02
    slim = Limits(x_lower=xl, x_upper=xu)
    srun = simulate_rhc(crane, ref, freq=10.0, horizon_steps=5, t_final=2.0, limits=slim)
    u_v, r_v, x_v, n = limit_record(srun, slim)
    assert (u_v, r_v) == (0.0, 0.0)
    assert x_v == pytest.approx(max(0.0, float(np.abs(srun.X[:, 4]).max()) - 0.02), abs=1e-15)
    assert n == int(np.sum(np.abs(srun.X[1:, 4]) >= 0.02 - BIND_TOL))
    # both tables carry the columns
    cols = ("input_violation_max", "rate_violation_max", "state_violation_max",
            "limit_bound_periods", "robot_height_offset_m", "string_offset_m")
    header = write_table_csv(rows, tmp_path / "l.csv").read_text().splitlines()[0].split(",")
    assert all(c in header for c in cols)
    pq = pytest.importorskip("pyarrow.parquet")
    t = pq.read_table(str(write_table_parquet(rows, tmp_path / "l.parquet")))
    assert t.column("limit_bound_periods").to_pylist() == [r.limit_bound_periods for r in rows]


def test_bad_input() -> None:
    crane, ref = PlanarCrane(), Superellipse()
    with pytest.raises(TypeError, match="executor"):
        map_cases(_square, [1], executor="pool")
    with pytest.raises(TypeError, match="executor"):
        run_sweep(crane, ref, freqs=(10.0,), horizons_s=(0.2,), t_final=0.5, executor=4)
    with pytest.raises(DistributionError, match="low"):
        Uniform(2.0, 1.0)
    with pytest.raises(DistributionError, match="std"):
        Normal(1.0, -0.1)
    with pytest.raises(DistributionError, match="finite"):
        Fixed(float("nan"))
    with pytest.raises(DistributionError, match="dropout_rate"):
        run_monte_carlo(crane, ref, 2, dropout_rate=Uniform(0.0, 1.0))
    with pytest.raises(DistributionError, match="mass_scale"):
        run_monte_carlo(crane, ref, 2, mass_scale=Normal(1.0, 0.1))  # unbounded below 0
    with pytest.raises(ValueError, match="n_runs"):
        run_monte_carlo(crane, ref, 0)
    with pytest.raises(ValueError, match="horizon_steps"):
        run_monte_carlo(crane, ref, 2, horizon_steps=0)
    with pytest.raises(ValueError, match="freq"):
        run_monte_carlo(crane, ref, 2, freq=0.0)
    with pytest.raises(TypeError, match="crane"):
        run_monte_carlo(object(), ref, 2)
    with pytest.raises(DistributionError, match="string_offset"):  # unbounded below
        run_monte_carlo(crane, ref, 2, string_offset=Normal(0.0, 0.01))
    with pytest.raises(DistributionError, match="string_offset"):  # the string would be <= 0
        run_monte_carlo(crane, ref, 2, string_offset=Uniform(-1.5, 0.0))
    with pytest.raises(DistributionError, match="robot_height_offset"):
        run_monte_carlo(crane, ref, 2, robot_height_offset=float("inf"))
    with pytest.raises(TypeError, match="robot_height_offset"):
        run_monte_carlo(crane, ref, 2, robot_height_offset="0.1")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="plant_crane"):
        run_monte_carlo(crane, ref, 2, plant_crane=PlanarCrane())
    with pytest.raises(ValueError, match="workers"):
        with open_executor(workers=0):
            pass
    with pytest.raises(ValueError, match="at most one"):
        with open_executor(workers=2, local_cluster=2):
            pass


def test_unreachable_scheduler_fails_within_timeout(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    t0 = time.perf_counter()
    with pytest.raises(SchedulerUnreachableError, match="scheduler 'tcp://127.0.0.1:9'"):
        with open_executor(scheduler="tcp://127.0.0.1:9", timeout_s=1.0):
            pass
    assert time.perf_counter() - t0 < 30.0  # generous: a loaded machine, but not forever
    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "--quick", "--scheduler", "tcp://127.0.0.1:9",
                     "--scheduler-timeout", "1", "--out", str(out), "-q"]) == 2
    assert "scheduler" in capsys.readouterr().err
    assert not (out / "montecarlo.csv").exists()


def test_cli_montecarlo_and_sweep_workers(tmp_path: Path) -> None:
    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "--runs", "4", "--t-final", "1", "--horizon-steps", "5",
                     "--workers", "2", "--out", str(out), "-q", "--no-progress"]) == 0
    for name in ("montecarlo.csv", "montecarlo.parquet", "robustness.png",
                 "montecarlo_summary.json"):
        assert (out / name).stat().st_size > 0
    serial = tmp_path / "mc1"
    assert cli.main(["montecarlo", "--runs", "4", "--t-final", "1", "--horizon-steps", "5",
                     "--out", str(serial), "-q", "--no-progress"]) == 0

    def body(p: Path) -> list[list[str]]:
        lines = [ln.split(",") for ln in p.read_text().splitlines()]
        drop = [lines[0].index(k) for k in TIMING_FIELDS]
        return [[v for j, v in enumerate(ln) if j not in drop] for ln in lines]

    assert body(out / "montecarlo.csv") == body(serial / "montecarlo.csv")
    sw = tmp_path / "sw"
    assert cli.main(["sweep", "--freqs", "10", "--horizons", "0.2", "0.5", "--t-final", "1",
                     "--workers", "2", "--out", str(sw), "-q", "--no-progress"]) == 0
    assert (sw / "sweep.csv").read_text().count("\n") == 3


def test_cli_montecarlo_offsets_and_limits(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    import csv
    import json

    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "--runs", "3", "--t-final", "1.5", "--horizon-steps", "5",
                     "--height-offset", "0.03", "--string-offset", "0.02", "--rail", "-0.15",
                     "0.15", "--out", str(out), "-q", "--no-progress"]) == 0
    rows = list(csv.DictReader((out / "montecarlo.csv").open()))
    assert len(rows) == 3
    for r in rows:
        assert abs(float(r["robot_height_offset_m"])) <= 0.03
        assert abs(float(r["string_offset_m"])) <= 0.02
        assert float(r["input_violation_max"]) == 0.0  # the rail is xr, which has no offset
        assert int(r["limit_bound_periods"]) > 0  # the superellipse leaves x = ±0.15 m
    assert len({r["string_offset_m"] for r in rows}) == 3
    summary = json.loads((out / "montecarlo_summary.json").read_text())
    assert summary["height_offset"] == 0.03 and summary["rail"] == [-0.15, 0.15]
    assert cli.main(["montecarlo", "--runs", "2", "--string-offset", "1.5", "--out",
                     str(tmp_path / "bad"), "-q"]) == 2
    assert "--string-offset" in capsys.readouterr().err


def _sleep_long(_: int) -> int:
    time.sleep(60.0)
    return 0


def test_pool_workers_are_terminated_on_an_error() -> None:
    """Own-session workers get no Ctrl-C from the terminal: an exception (KeyboardInterrupt
    included) in the ``with`` block terminates them instead of waiting for their cases."""
    from craneopt.studies import process_pool

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with process_pool(2) as ex:
            futs = [ex.submit(_sleep_long, i) for i in range(2)]
            time.sleep(0.5)  # the cases are running
            raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 30.0  # not the 60 s of the cases (generous: load)
    for fut in futs:
        with pytest.raises(Exception):  # noqa: B017 -- broken pool or cancelled
            fut.result(timeout=30.0)

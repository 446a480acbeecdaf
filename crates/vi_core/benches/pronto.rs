//! The optimizer on the crane VI (10 Hz, seed crane, superellipse reference, seed weights):
//!
//! * `iteration/N`: one newton iteration (linearize, projection gains, Newton model, LQ,
//!   Armijo projections; here one trial) at the iterate after the first steepest step,
//!   measured as a solve capped at one accepted step minus a solve stopped by a zero budget
//!   (initial rollout only); divide by N for the per-stage cost.
//! * `solve/N`: a converged window solve (tolerance 1e-6, steepest then newton) from the
//!   reference rollout, the paper's initial iterate.
//! * `rhc_warm/N`: one receding-horizon step (prediction, warm start, converged solve at
//!   tolerance 1e-6) inside a closed loop with the VI as the plant.
//! * `spatial_iteration/N`, `spatial_rhc_warm/N`: the same for the spatial crane
//!   (`SpatialCraneVI`, 10 Hz) tracking a closed 3-D figure-eight (the Python layer's
//!   `Lissajous3D` defaults, periodic), with the planar weights extended to three axes.

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::limits::{BarrierSchedule, KinematicMap, Limits};
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane, SpatialCrane, SpatialCraneVI};

const DT: f64 = 0.1;

/// MODEL_SPEC §5 superellipse (periodic: no hold after one period).
fn q_ref(t: f64) -> [f64; 4] {
    let (rx, ry, n, per, r0, h0) = (0.5, 0.125, 2.5, 10.0, 1.0, 1.0);
    let th = 2.0 * PI * t / per + PI / 2.0;
    let (c, s) = (th.cos(), th.sin());
    let xm = rx * c.abs().powf(2.0 / n) * c.signum();
    let ym = ry * s.abs().powf(2.0 / n) * s.signum() + (h0 - r0) - ry;
    [xm, ym, xm, h0 - ym]
}

fn x_ref(i: usize) -> SVector<f64, 8> {
    let q = q_ref(i as f64 * DT);
    SVector::from_column_slice(&[q[0], q[1], q[2], q[3], 0.0, 0.0, 0.0, 0.0])
}

fn u_ref(i: usize) -> SVector<f64, 2> {
    let q = q_ref((i + 1) as f64 * DT);
    SVector::<f64, 2>::new(q[2], q[3])
}

fn weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    (
        SMatrix::from_diagonal(&SVector::from_column_slice(&[
            20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
        ])),
        SMatrix::identity() * 0.1,
    )
}

fn vi() -> CraneVI {
    CraneVI::new(PlanarCrane::SEED, DT).unwrap()
}

/// `Lissajous3D` (ax 0.4, ay 0.2, az 0.05, period 10 s, r0 = h0 = 1) made periodic: the
/// mass configuration `(xm, ym, zm)` and the robot above it, `[xm, ym, zm, xr, yr, r]`.
fn q_ref_3d(t: f64) -> [f64; 6] {
    let (ax, ay, az, per, r0, h0) = (0.4, 0.2, 0.05, 10.0, 1.0, 1.0);
    let th = 2.0 * PI * t / per;
    let (xm, ym) = (ax * th.sin(), ay * (2.0 * th).sin());
    let zm = (h0 - r0) - az * (1.0 - th.cos());
    [xm, ym, zm, xm, ym, h0 - zm]
}

fn x_ref_3d(i: usize) -> SVector<f64, 12> {
    let mut x = SVector::<f64, 12>::zeros();
    x.fixed_rows_mut::<6>(0)
        .copy_from_slice(&q_ref_3d(i as f64 * DT));
    x
}

fn u_ref_3d(i: usize) -> SVector<f64, 3> {
    let q = q_ref_3d((i + 1) as f64 * DT);
    SVector::<f64, 3>::new(q[3], q[4], q[5])
}

/// A tracking problem: the system, its reference by stage and its weights.
struct Problem<S, const NX: usize, const NU: usize> {
    vi: S,
    x_ref: fn(usize) -> SVector<f64, NX>,
    u_ref: fn(usize) -> SVector<f64, NU>,
    q: SMatrix<f64, NX, NX>,
    r: SMatrix<f64, NU, NU>,
}

fn planar() -> Problem<CraneVI, 8, 2> {
    let (q, r) = weights();
    Problem {
        vi: vi(),
        x_ref,
        u_ref,
        q,
        r,
    }
}

/// The planar weights on each axis: 20 on the mass position, 0.1 on the robot, the string
/// and the momenta, 1 on the kinematic velocities, 0.1 on the inputs.
fn spatial() -> Problem<SpatialCraneVI, 12, 3> {
    Problem {
        vi: SpatialCraneVI::new(SpatialCrane::SEED, DT).unwrap(),
        x_ref: x_ref_3d,
        u_ref: u_ref_3d,
        q: SMatrix::from_diagonal(&SVector::from_column_slice(&[
            20.0, 20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0,
        ])),
        r: SMatrix::identity() * 0.1,
    }
}

impl<S, const NX: usize, const NU: usize> Problem<S, NX, NU>
where
    S: DiscreteSystem<NX, NU> + Clone,
{
    fn optimizer(
        &self,
        n: usize,
        max_iterations: usize,
        first_method: Method,
    ) -> (Pronto<S, NX, NU>, Vec<SVector<f64, NU>>) {
        let xr: Vec<_> = (0..=n).map(self.x_ref).collect();
        let ur: Vec<_> = (0..n).map(self.u_ref).collect();
        let mut c = TrackingCost::new(self.q, self.r, self.q, n).unwrap();
        c.set_reference(&xr, &ur).unwrap();
        let s = Settings {
            tolerance: 1e-6,
            max_iterations,
            first_method,
            ..Settings::default()
        };
        (Pronto::new(self.vi.clone(), c, s).unwrap(), ur)
    }
}

const HORIZONS: [usize; 6] = [10, 20, 30, 100, 300, 1000];

fn bench_iteration(c: &mut Criterion) {
    iteration_group(c, "iteration", &planar(), &HORIZONS);
    iteration_group(c, "spatial_iteration", &spatial(), &HORIZONS);
}

fn iteration_group<S, const NX: usize, const NU: usize>(
    c: &mut Criterion,
    name: &str,
    problem: &Problem<S, NX, NU>,
    horizons: &[usize],
) where
    S: DiscreteSystem<NX, NU> + Clone,
{
    let mut g = c.benchmark_group(name);
    for &n in horizons {
        // A newton iteration from the iterate after the first (steepest) one, as in a solve.
        let (mut p0, ur) = problem.optimizer(n, 1, Method::Steepest);
        let x0 = (problem.x_ref)(0);
        p0.solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
            .unwrap();
        let u1 = p0.u().to_vec();
        let (mut p, _) = problem.optimizer(n, 1, Method::Newton);
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let t = Instant::now();
                    black_box(
                        p.solve(&x0, InitialGuess::Inputs(&u1), Budget::Unlimited)
                            .unwrap(),
                    );
                    let full = t.elapsed();
                    let t = Instant::now();
                    black_box(
                        p.solve(&x0, InitialGuess::Inputs(&u1), Budget::Time(Duration::ZERO))
                            .unwrap(),
                    );
                    total += full.saturating_sub(t.elapsed());
                }
                total
            })
        });
    }
    g.finish();
}

fn bench_solve(c: &mut Criterion) {
    let mut g = c.benchmark_group("solve");
    let problem = planar();
    for n in HORIZONS {
        let (mut p, ur) = problem.optimizer(n, 50, Method::Steepest);
        let x0 = x_ref(0);
        let info = p
            .solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
            .unwrap();
        eprintln!(
            "solve N={n}: {:?}, {} iterations",
            info.status, info.iterations
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                black_box(
                    p.solve(&x0, InitialGuess::Inputs(&ur), Budget::Unlimited)
                        .unwrap(),
                )
            })
        });
    }
    g.finish();
}

fn bench_rhc(c: &mut Criterion) {
    rhc_group(c, "rhc_warm", &planar(), 1, &HORIZONS);
    // The same with newton from the first iteration (`first_method_iterations = 0`).
    rhc_group(c, "rhc_warm_newton", &planar(), 0, &[10, 20, 30, 100]);
    // The 3-D crane's warm converged step at 10 Hz.
    rhc_group(c, "spatial_rhc_warm", &spatial(), 1, &[10, 20, 30]);
}

fn rhc_group<S, const NX: usize, const NU: usize>(
    c: &mut Criterion,
    name: &str,
    problem: &Problem<S, NX, NU>,
    first_method_iterations: usize,
    horizons: &[usize],
) where
    S: DiscreteSystem<NX, NU> + Clone,
{
    let mut g = c.benchmark_group(name);
    let (q, r) = (problem.q, problem.r);
    for &n in horizons {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            warm_start: true,
            settings: Settings {
                tolerance: 1e-6,
                max_iterations: 100,
                first_method_iterations,
                ..Settings::default()
            },
            ..RhcConfig::default()
        };
        let plant = problem.vi.clone();
        let mut ctrl = RecedingHorizonController::new(problem.vi.clone(), q, r, q, cfg).unwrap();
        let xr: Vec<_> = (0..100 + n + 2).map(problem.x_ref).collect();
        let ur: Vec<_> = (0..100 + n + 2).map(problem.u_ref).collect();
        let mut x = (problem.x_ref)(0);
        let mut u = (problem.u_ref)(0);
        let mut k = 0usize;
        let mut iters_total = 0usize;
        let mut steps = 0usize;
        let mut not_converged = 0usize;
        let mut step = |ctrl: &mut RecedingHorizonController<S, NX, NU>| {
            // The reference is periodic with 100 steps: window k starts at stage k + 1.
            let kk = k % 100;
            let un = ctrl
                .step(
                    &x,
                    &xr[kk + 1..kk + 2 + n],
                    &ur[kk + 1..kk + 1 + n],
                    Some(&u),
                )
                .unwrap();
            x = plant.step(&x, &u, &mut Default::default()).unwrap();
            u = un;
            k += 1;
            un
        };
        for _ in 0..20 {
            step(&mut ctrl);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let t = Instant::now();
                    black_box(step(&mut ctrl));
                    total += t.elapsed();
                    let info = ctrl.last_solution().unwrap();
                    iters_total += info.iterations;
                    steps += 1;
                    if info.status != SolveStatus::Converged {
                        not_converged += 1;
                    }
                }
                total
            })
        });
        eprintln!(
            "{name} N={n}: mean iterations {:.2} per step, {not_converged} of {steps} steps not converged",
            iters_total as f64 / steps.max(1) as f64
        );
    }
    g.finish();
}

/// Issue 10's speed goal: a constrained warm RHC step at 30 Hz, N = 30 against an
/// unconstrained one, in the same run (rail ±0.42 m against the reference's ±0.5 m, string
/// range [0.9, 1.1] m, drive speeds ≤ 1 m/s).
fn bench_rhc_limits(c: &mut Criterion) {
    let mut g = c.benchmark_group("rhc_limits_30hz_n30");
    let (q, r) = weights();
    let (dt, n, period) = (1.0 / 30.0, 30usize, 300usize);
    let xr: Vec<_> = (0..period + n + 2)
        .map(|i| {
            let q = q_ref(i as f64 * dt);
            SVector::from_column_slice(&[q[0], q[1], q[2], q[3], 0.0, 0.0, 0.0, 0.0])
        })
        .collect();
    let ur: Vec<_> = (0..period + n + 2)
        .map(|i| {
            let q = q_ref((i + 1) as f64 * dt);
            SVector::<f64, 2>::new(q[2], q[3])
        })
        .collect();
    let vi = CraneVI::new(PlanarCrane::SEED, dt).unwrap();
    let limits = Limits::new(
        Some(SVector::<f64, 2>::new(-0.42, 0.9)),
        Some(SVector::<f64, 2>::new(0.42, 1.1)),
        Some(SVector::<f64, 2>::new(1.0, 1.0)),
        None,
        None,
    )
    .unwrap()
    .with_kinematics(KinematicMap::of_midpoint(&vi))
    .unwrap();
    for (label, lim) in [("free", None), ("limits", Some(limits))] {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            warm_start: true,
            settings: Settings {
                max_iterations: 100,
                ..Settings::default()
            },
            ..RhcConfig::default()
        };
        let mut ctrl = RecedingHorizonController::new(vi, q, r, q, cfg).unwrap();
        ctrl.set_limits(lim).unwrap();
        // A warm start is near the last weight's optimum: continue from a small weight.
        ctrl.optimizer_mut()
            .set_barrier_schedule(BarrierSchedule {
                initial_weight: 1e-4,
                factor: 0.1,
                final_weight: 1e-6,
            })
            .unwrap();
        let mut x = xr[0];
        let mut u = ur[0];
        let mut k = 0usize;
        let (mut iters, mut steps) = (0usize, 0usize);
        let mut step = |ctrl: &mut RecedingHorizonController<CraneVI, 8, 2>| {
            let kk = k % period;
            let un = ctrl
                .step(
                    &x,
                    &xr[kk + 1..kk + 2 + n],
                    &ur[kk + 1..kk + 1 + n],
                    Some(&u),
                )
                .unwrap();
            x = vi.step(&x, &u, &mut Default::default()).unwrap();
            u = un;
            k += 1;
            un
        };
        for _ in 0..20 {
            step(&mut ctrl);
        }
        g.bench_function(label, |b| {
            b.iter_custom(|it| {
                let mut total = Duration::ZERO;
                for _ in 0..it {
                    let t = Instant::now();
                    black_box(step(&mut ctrl));
                    total += t.elapsed();
                    iters += ctrl.last_solution().map_or(0, |i| i.iterations);
                    steps += 1;
                }
                total
            })
        });
        eprintln!(
            "rhc_limits {label}: mean iterations {:.2} per step",
            iters as f64 / steps.max(1) as f64
        );
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_iteration,
    bench_solve,
    bench_rhc,
    bench_rhc_limits
);
criterion_main!(benches);

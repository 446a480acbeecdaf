//! One optimizer iteration next to its floor (`benches/floor/iteration.rs`), the scaling
//! with the horizon and the worker threads, and the warm receding-horizon step at 30 Hz
//! (issue 15). The planar crane at 30 Hz on the superellipse, the seed weights; an
//! "iteration" is one newton iteration (direction and its Armijo trial) at the iterate
//! after the first steepest step, measured as a one-iteration solve minus the same solve
//! stopped by a zero budget (its initial rollout), in alternating batches so that the
//! shared machine's load swings hit every variant of a round alike.
//!
//! ```text
//! cargo run --release -p vi_core --example iteration -- ratio      # N = 300: craneopt / floor
//! cargo run --release -p vi_core --example iteration -- scaling    # N = 10..10000, threads 1, 2
//! cargo run --release -p vi_core --example iteration -- scaling 2000 10000  # those horizons only
//! cargo run --release -p vi_core --example iteration -- rhc        # warm RHC step, N = 10000
//! cargo run --release -p vi_core --example iteration -- rhc 10000 200 30  # 30 ms pause between steps
//! valgrind --tool=callgrind target/release/examples/iteration count  # instructions
//! ```
#![allow(missing_docs)]

#[path = "../benches/floor/mod.rs"]
mod floor;

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::{Duration, Instant};

use floor::iteration::{Buffers, iteration as floor_iteration};
use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::pronto::{Budget, InitialGuess, Method, Pronto, Settings, SolveStatus, rollout};
use vi_core::rhc::{RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

const DT: f64 = 1.0 / 30.0;
type X = SVector<f64, 8>;
type U = SVector<f64, 2>;

/// MODEL_SPEC §5 superellipse (period 10 s).
fn q_ref(t: f64) -> [f64; 4] {
    let (rx, ry, n, per, r0, h0) = (0.5, 0.125, 2.5, 10.0, 1.0, 1.0);
    let th = 2.0 * PI * t / per + PI / 2.0;
    let (c, s) = (th.cos(), th.sin());
    let xm = rx * c.abs().powf(2.0 / n) * c.signum();
    let ym = ry * s.abs().powf(2.0 / n) * s.signum() + (h0 - r0) - ry;
    [xm, ym, xm, h0 - ym]
}

fn x_ref(i: usize) -> X {
    let q = q_ref(i as f64 * DT);
    X::from_column_slice(&[q[0], q[1], q[2], q[3], 0.0, 0.0, 0.0, 0.0])
}

fn u_ref(i: usize) -> U {
    let q = q_ref((i + 1) as f64 * DT);
    U::new(q[2], q[3])
}

fn weights() -> (SMatrix<f64, 8, 8>, SMatrix<f64, 2, 2>) {
    (
        SMatrix::from_diagonal(&X::from_column_slice(&[
            20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
        ])),
        SMatrix::identity() * 0.1,
    )
}

fn vi() -> CraneVI {
    CraneVI::new(PlanarCrane::SEED, DT).unwrap()
}

fn cost(n: usize) -> TrackingCost<8, 2> {
    let (q, r) = weights();
    let xr: Vec<_> = (0..=n).map(x_ref).collect();
    let ur: Vec<_> = (0..n).map(u_ref).collect();
    let mut c = TrackingCost::new(q, r, q, n).unwrap();
    c.set_reference(&xr, &ur).unwrap();
    c
}

fn optimizer(n: usize, first: Method, resolve: bool, threads: usize) -> Pronto<CraneVI, 8, 2> {
    let s = Settings {
        tolerance: 1e-6,
        max_iterations: 1,
        first_method: first,
        resolve_stages: resolve,
        threads,
        ..Settings::default()
    };
    Pronto::new(vi(), cost(n), s).unwrap()
}

/// The iterate after the first (steepest) step from the reference inputs.
fn first_iterate(n: usize) -> Vec<U> {
    let mut p = optimizer(n, Method::Steepest, false, 1);
    let ur: Vec<_> = (0..n).map(u_ref).collect();
    p.solve(&x_ref(0), InitialGuess::Inputs(&ur), Budget::Unlimited)
        .unwrap();
    p.u().to_vec()
}

/// One newton iteration of `p` from `u1` minus its initial rollout, in seconds.
struct Iter<'a> {
    p: Pronto<CraneVI, 8, 2>,
    u1: &'a [U],
}

impl Iter<'_> {
    #[inline(never)]
    fn full(&mut self) {
        let info = self
            .p
            .solve(&x_ref(0), InitialGuess::Inputs(self.u1), Budget::Unlimited)
            .unwrap();
        black_box(info);
    }
    #[inline(never)]
    fn rollout_only(&mut self) {
        let info = self
            .p
            .solve(
                &x_ref(0),
                InitialGuess::Inputs(self.u1),
                Budget::Time(Duration::ZERO),
            )
            .unwrap();
        black_box(info);
    }
    fn time(&mut self, reps: usize) -> f64 {
        let t = Instant::now();
        for _ in 0..reps {
            self.full();
        }
        let full = t.elapsed().as_secs_f64();
        let t = Instant::now();
        for _ in 0..reps {
            self.rollout_only();
        }
        (full - t.elapsed().as_secs_f64()) / reps as f64
    }
}

/// A solve's second newton iteration: a two-iteration solve from `u1` minus a one-iteration
/// one. Unlike the first iteration (whose start is a plain rollout), it starts at an
/// accepted trial, which worker threads linearized behind its projection.
struct Next<'a> {
    one: Pronto<CraneVI, 8, 2>,
    two: Pronto<CraneVI, 8, 2>,
    u1: &'a [U],
}

impl Next<'_> {
    fn new(n: usize, threads: usize, u1: &[U]) -> Next<'_> {
        let mut two = optimizer(n, Method::Newton, false, threads);
        let s = Settings {
            max_iterations: 2,
            ..two.settings().clone()
        };
        two.set_settings(s).unwrap();
        Next {
            one: optimizer(n, Method::Newton, false, threads),
            two,
            u1,
        }
    }
    fn time(&mut self, reps: usize) -> f64 {
        let solve = |p: &mut Pronto<CraneVI, 8, 2>| {
            let t = Instant::now();
            for _ in 0..reps {
                let info = p
                    .solve(&x_ref(0), InitialGuess::Inputs(self.u1), Budget::Unlimited)
                    .unwrap();
                assert_eq!(info.directions, p.settings().max_iterations);
                black_box(info);
            }
            t.elapsed().as_secs_f64()
        };
        let two = solve(&mut self.two);
        (two - solve(&mut self.one)) / reps as f64
    }
}

/// The floor iteration's inputs: the iterate `u1` rolled out (the optimizer's roots).
struct Floor {
    vi: CraneVI,
    cr: floor::Crane,
    cost: TrackingCost<8, 2>,
    x: Vec<X>,
    u: Vec<U>,
    data: Vec<MidpointStageData<4, 1>>,
    w: Buffers,
}

impl Floor {
    fn new(n: usize, u1: &[U]) -> Self {
        let vi = vi();
        let mut x = vec![X::zeros(); n + 1];
        let mut data = vec![MidpointStageData::default(); n];
        rollout(&vi, &x_ref(0), u1, &mut x, &mut data).unwrap();
        let cr = floor::matching(&vi, &x[n / 2], &u1[n / 2]);
        Self {
            vi,
            cr,
            cost: cost(n),
            x,
            u: u1.to_vec(),
            data,
            w: Buffers::new(n),
        }
    }
    #[inline(never)]
    fn run(&mut self) -> (f64, f64) {
        floor_iteration(
            &self.vi,
            &self.cr,
            &self.cost,
            &self.x,
            &self.u,
            &self.data,
            &mut self.w,
        )
    }
    fn time(&mut self, reps: usize) -> f64 {
        let t = Instant::now();
        for _ in 0..reps {
            black_box(self.run());
        }
        t.elapsed().as_secs_f64() / reps as f64
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// The floor does the optimizer's work: the one-iteration solve (re-solve off) accepts the
/// full step, and the floor's trial is that iterate up to the floor step's round-off.
fn check_floor(n: usize, u1: &[U], fl: &mut Floor) {
    let mut p = optimizer(n, Method::Newton, false, 1);
    let info = p
        .solve(&x_ref(0), InitialGuess::Inputs(u1), Budget::Unlimited)
        .unwrap();
    assert_eq!(info.iterations, 1);
    assert_eq!(info.trials, 1, "the newton step is accepted at λ = 1");
    let (dcost, jt) = fl.run();
    let h = p.history()[0];
    assert!(
        (dcost - h.dcost).abs() <= 1e-9 * h.dcost.abs(),
        "{dcost} {}",
        h.dcost
    );
    assert!(
        (jt - info.cost).abs() <= 1e-9 * info.cost,
        "{jt} {}",
        info.cost
    );
    let dx = p
        .x()
        .iter()
        .zip(&fl.w.xt)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(dx < 1e-9, "floor trial differs from the iterate by {dx}");
}

fn ratio() {
    let n = 300;
    let u1 = first_iterate(n);
    let mut fl = Floor::new(n, &u1);
    check_floor(n, &u1, &mut fl);
    let mut fast = Iter {
        p: optimizer(n, Method::Newton, false, 1),
        u1: &u1,
    };
    let mut exact = Iter {
        p: optimizer(n, Method::Newton, true, 1),
        u1: &u1,
    };
    let reps = 20;
    let rounds = 101;
    let names = ["floor", "craneopt (default)", "craneopt, resolve_stages"];
    let mut times = vec![Vec::new(); 3];
    let mut ratios = vec![Vec::new(); 3];
    for _ in 0..rounds {
        let t = [fl.time(reps), fast.time(reps), exact.time(reps)];
        for i in 0..3 {
            times[i].push(t[i]);
            ratios[i].push(t[i] / t[0]);
        }
    }
    println!(
        "N = {n}, 30 Hz, one newton iteration; medians of {rounds} rounds of {reps}; ratio to the floor in the same round"
    );
    println!(
        "{:<28} {:>12} {:>12} {:>8}",
        "", "per iter", "per stage", "ratio"
    );
    for i in 0..3 {
        let t = median(times[i].clone());
        println!(
            "{:<28} {:>9.1} µs {:>9.3} µs {:>8.3}",
            names[i],
            t * 1e6,
            t * 1e6 / n as f64,
            median(ratios[i].clone())
        );
    }
}

fn scaling() {
    // `scaling N1 N2 ...`: those horizons only.
    let mut horizons: Vec<usize> = std::env::args()
        .skip(2)
        .filter_map(|s| s.parse().ok())
        .collect();
    if horizons.is_empty() {
        horizons = vec![10, 30, 100, 200, 300, 1000, 2000, 3000, 10000];
    }
    println!(
        "newton iterations, 30 Hz; medians over rounds alternating threads = 1 / 2; ratios in the same round"
    );
    println!(
        "first: the solve's first iteration (from a rollout); next: its second (from an accepted trial)"
    );
    println!(
        "{:>6} {:>14} {:>12} {:>14} {:>10} {:>14} {:>14} {:>10}",
        "N",
        "first, 1 thr",
        "per stage",
        "first, 2 thr",
        "2 / 1",
        "next, 1 thr",
        "next, 2 thr",
        "2 / 1"
    );
    for n in horizons {
        let u1 = first_iterate(n);
        let mut one = Iter {
            p: optimizer(n, Method::Newton, false, 1),
            u1: &u1,
        };
        let mut two = Iter {
            p: optimizer(n, Method::Newton, false, 2),
            u1: &u1,
        };
        // Same iterate bit for bit.
        one.full();
        two.full();
        assert_eq!(one.p.x(), two.p.x());
        assert_eq!(one.p.u(), two.p.u());
        let (mut next1, mut next2) = (Next::new(n, 1, &u1), Next::new(n, 2, &u1));
        let reps = (20_000 / n).max(2);
        let rounds = if n >= 3000 { 21 } else { 41 };
        let (mut t1, mut t2, mut r) = (Vec::new(), Vec::new(), Vec::new());
        let (mut s1, mut s2, mut rs) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..rounds {
            let a = one.time(reps);
            let b = two.time(reps);
            t1.push(a);
            t2.push(b);
            r.push(b / a);
            let a = next1.time(reps);
            let b = next2.time(reps);
            s1.push(a);
            s2.push(b);
            rs.push(b / a);
        }
        let (a, b) = (median(t1), median(t2));
        println!(
            "{n:>6} {:>11.1} µs {:>9.3} µs {:>11.1} µs {:>10.3} {:>11.1} µs {:>11.1} µs {:>10.3}",
            a * 1e6,
            a * 1e6 / n as f64,
            b * 1e6,
            median(r),
            median(s1) * 1e6,
            median(s2) * 1e6,
            median(rs)
        );
    }
}

fn rhc() {
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let steps: usize = std::env::args()
        .nth(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    // An optional pause between steps (ms), as between the periods of a real controller.
    let gap: u64 = std::env::args()
        .nth(4)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let (q, r) = weights();
    let period = 300;
    let xr: Vec<_> = (0..period + n + 2).map(|i| x_ref(i % period)).collect();
    let ur: Vec<_> = (0..period + n + 2).map(|i| u_ref(i % period)).collect();
    println!(
        "warm RHC step, 30 Hz, N = {n}, tolerance 1e-6, {steps} steps after 10 warm-up steps, {gap} ms between steps"
    );
    println!(
        "{:>8} {:>10} {:>10} {:>10} {:>10} {:>12}",
        "threads", "p50", "p90", "p99", "max", "iterations"
    );
    let mut plans: Vec<Vec<U>> = Vec::new();
    for threads in [1usize, 2] {
        let cfg = RhcConfig {
            horizon: n,
            budget: None,
            warm_start: true,
            settings: Settings {
                tolerance: 1e-6,
                max_iterations: 100,
                threads,
                ..Settings::default()
            },
            ..RhcConfig::default()
        };
        let plant = vi();
        let mut ctrl = RecedingHorizonController::new(vi(), q, r, q, cfg).unwrap();
        let mut x = xr[0];
        let mut u = ur[0];
        let mut times = Vec::new();
        let mut iters = 0usize;
        let mut not_converged = 0usize;
        let mut plan = Vec::new();
        for k in 0..steps + 10 {
            let kk = k % period;
            let t = Instant::now();
            let un = ctrl
                .step(
                    &x,
                    &xr[kk + 1..kk + 2 + n],
                    &ur[kk + 1..kk + 1 + n],
                    Some(&u),
                )
                .unwrap();
            let dt = t.elapsed().as_secs_f64();
            let info = ctrl.last_solution().unwrap();
            if k >= 10 {
                times.push(dt);
                iters += info.iterations;
                if info.status != SolveStatus::Converged {
                    not_converged += 1;
                }
            }
            plan.push(un);
            if gap > 0 {
                std::thread::sleep(Duration::from_millis(gap));
            }
            x = plant.step(&x, &u, &mut Default::default()).unwrap();
            u = un;
        }
        plans.push(plan);
        println!(
            "{threads:>8} {:>7.2} ms {:>7.2} ms {:>7.2} ms {:>7.2} ms {:>12.2}{}",
            quantile(times.clone(), 0.5) * 1e3,
            quantile(times.clone(), 0.9) * 1e3,
            quantile(times.clone(), 0.99) * 1e3,
            quantile(times, 1.0) * 1e3,
            iters as f64 / steps as f64,
            if not_converged > 0 {
                format!(" ({not_converged} not converged)")
            } else {
                String::new()
            }
        );
    }
    assert_eq!(plans[0], plans[1], "threads = 1 and 2 give the same inputs");
}

/// Instruction counts (run under callgrind): `REPS` iterations of each kind.
fn count() {
    const REPS: usize = 20;
    let n = 300;
    let u1 = first_iterate(n);
    let mut fl = Floor::new(n, &u1);
    let mut fast = Iter {
        p: optimizer(n, Method::Newton, false, 1),
        u1: &u1,
    };
    let mut exact = Iter {
        p: optimizer(n, Method::Newton, true, 1),
        u1: &u1,
    };
    count_floor(&mut fl, REPS);
    count_default(&mut fast, REPS);
    count_resolve(&mut exact, REPS);
    count_rollout(&mut fast, REPS);
    println!("{REPS} iterations each at N = {n}");
}

#[inline(never)]
fn count_floor(f: &mut Floor, reps: usize) {
    for _ in 0..reps {
        black_box(f.run());
    }
}
#[inline(never)]
fn count_default(it: &mut Iter<'_>, reps: usize) {
    for _ in 0..reps {
        it.full();
    }
}
#[inline(never)]
fn count_resolve(it: &mut Iter<'_>, reps: usize) {
    // (A body of its own, so that the linker does not fold it into `count_default`.)
    for i in 0..reps {
        it.full();
        black_box(i);
    }
}
#[inline(never)]
fn count_rollout(it: &mut Iter<'_>, reps: usize) {
    for _ in 0..reps {
        it.rollout_only();
    }
}

fn main() {
    match std::env::args().nth(1).as_deref() {
        None | Some("ratio") => ratio(),
        Some("scaling") => scaling(),
        Some("rhc") => rhc(),
        Some("count") => count(),
        Some(other) => panic!("unknown mode {other}: ratio, scaling, rhc or count"),
    }
}

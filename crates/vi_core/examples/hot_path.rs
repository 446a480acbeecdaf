//! The VI's hot functions next to the bare-metal floor (`benches/floor`), measured two
//! ways that survive the shared machine's load swings:
//!
//! * `hot_path` (no argument) makes `REPS` calls of each inside its own `count_*`
//!   function, for callgrind's instruction counts (`scripts/callgrind.sh` runs it and
//!   divides), for the planar crane and (`count_spatial_*`) the spatial crane;
//! * `hot_path ratio` times `step` and the floor in alternating batches and prints the
//!   median of the per-round ratios `step / floor` (load slows both alike within a round).
#![allow(missing_docs)]

#[path = "../benches/floor/mod.rs"]
mod floor;

use std::hint::black_box;

use nalgebra::{SMatrix, SVector};
use vi_core::lqr::tv_lqr;
use vi_core::{
    CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane, SpatialCrane, SpatialCraneVI,
};

const REPS: usize = 1000;

type X = SVector<f64, 8>;
type U = SVector<f64, 2>;

// Each operation sits behind a call boundary, as in real use, so that a benchmark loop
// cannot hoist the per-call setup (which depends only on the integrator) out of its calls.

#[inline(never)]
fn op_step<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &mut S::StageData,
) -> SVector<f64, NX> {
    vi.step(x, u, d).unwrap()
}

#[inline(never)]
fn op_linearize<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &S::StageData,
    a: &mut SMatrix<f64, NX, NX>,
    b: &mut SMatrix<f64, NX, NU>,
) {
    vi.linearize(x, u, d, a, b).unwrap();
}

#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn op_second_order<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &S::StageData,
    z: &SVector<f64, NX>,
    fxx: &mut SMatrix<f64, NX, NX>,
    fxu: &mut SMatrix<f64, NX, NU>,
    fuu: &mut SMatrix<f64, NU, NU>,
) {
    vi.second_order(x, u, d, z, fxx, fxu, fuu).unwrap();
}

// The `count_*` loops: `REPS` calls each, one named function per system and operation, for
// callgrind's inclusive counts (the generic bodies are inlined into each).

#[inline(always)]
fn reps_step<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &mut S::StageData,
) {
    for _ in 0..REPS {
        black_box(op_step(vi, black_box(x), black_box(u), d));
    }
}

#[inline(always)]
fn reps_linearize<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &S::StageData,
) {
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for _ in 0..REPS {
        op_linearize(vi, black_box(x), black_box(u), black_box(d), &mut a, &mut b);
        black_box((&a, &b));
    }
}

#[inline(always)]
fn reps_second_order<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    d: &S::StageData,
    z: &SVector<f64, NX>,
) {
    let mut fxx = SMatrix::<f64, NX, NX>::zeros();
    let mut fxu = SMatrix::<f64, NX, NU>::zeros();
    let mut fuu = SMatrix::<f64, NU, NU>::zeros();
    for _ in 0..REPS {
        op_second_order(
            vi,
            black_box(x),
            black_box(u),
            black_box(d),
            black_box(z),
            &mut fxx,
            &mut fxu,
            &mut fuu,
        );
        black_box((&fxx, &fxu, &fuu));
    }
}

#[inline(never)]
fn count_step(vi: &CraneVI, x: &X, u: &U, d: &mut MidpointStageData<4, 1>) {
    reps_step(vi, x, u, d);
}

#[inline(never)]
fn count_floor(cr: &floor::Crane, x: &[f64; 8], u: &[f64; 2]) {
    for _ in 0..REPS {
        black_box(floor::step(cr, black_box(x), black_box(u)).unwrap());
    }
}

#[inline(never)]
fn count_linearize(vi: &CraneVI, x: &X, u: &U, d: &MidpointStageData<4, 1>) {
    reps_linearize(vi, x, u, d);
}

#[inline(never)]
fn count_second_order(vi: &CraneVI, x: &X, u: &U, d: &MidpointStageData<4, 1>, z: &X) {
    reps_second_order(vi, x, u, d, z);
}

type X3 = SVector<f64, 12>;
type U3 = SVector<f64, 3>;

#[inline(never)]
fn count_spatial_step(vi: &SpatialCraneVI, x: &X3, u: &U3, d: &mut MidpointStageData<6, 1>) {
    reps_step(vi, x, u, d);
}

#[inline(never)]
fn count_spatial_linearize(vi: &SpatialCraneVI, x: &X3, u: &U3, d: &MidpointStageData<6, 1>) {
    reps_linearize(vi, x, u, d);
}

#[inline(never)]
fn count_spatial_second_order(
    vi: &SpatialCraneVI,
    x: &X3,
    u: &U3,
    d: &MidpointStageData<6, 1>,
    z: &X3,
) {
    reps_second_order(vi, x, u, d, z);
}

/// Nanoseconds per call of `f` over a batch of `n` calls.
fn batch_ns(n: usize, mut f: impl FnMut()) -> f64 {
    let t = std::time::Instant::now();
    for _ in 0..n {
        f();
    }
    t.elapsed().as_nanos() as f64 / n as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let (x, u, z) = floor::swinging();
    let mut d = MidpointStageData::default();
    vi.step(&x, &u, &mut d).unwrap();
    let cr = floor::matching(&vi, &x, &u);
    let (xa, ua) = (floor::arr(&x), floor::arr(&u));
    if std::env::args().nth(1).as_deref() == Some("ratio") {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SMatrix::<f64, 8, 2>::zeros();
        let mut fxx = SMatrix::<f64, 8, 8>::zeros();
        let mut fxu = SMatrix::<f64, 8, 2>::zeros();
        let mut fuu = SMatrix::<f64, 2, 2>::zeros();
        let mut d2 = d;
        // tv_lqr over N = 100 crane linearizations along a lateral move, per stage.
        const N: usize = 100;
        let (la, lb) = floor::lateral_linearizations(&vi, N);
        let (q, r) = (
            SMatrix::<f64, 8, 8>::identity(),
            SMatrix::<f64, 2, 2>::identity(),
        );
        let mut gains = vec![SMatrix::<f64, 2, 8>::zeros(); N];
        let mut cost_to_go = vec![SMatrix::<f64, 8, 8>::zeros(); N + 1];
        // At rest the step takes a single Newton update: the per-call overhead.
        let (x_rest, u_rest) = floor::at_rest();
        let (xa_rest, ua_rest) = (floor::arr(&x_rest), floor::arr(&u_rest));
        let names = [
            "floor",
            "step",
            "step+linearize",
            "second_order",
            "tv_lqr stage",
            "floor, at rest",
            "step, at rest",
        ];
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
        let n = 20_000;
        for _ in 0..201 {
            let t = [
                batch_ns(n, || {
                    black_box(floor::step(&cr, black_box(&xa), black_box(&ua)).unwrap());
                }),
                batch_ns(n, || {
                    black_box(op_step(&vi, black_box(&x), black_box(&u), &mut d));
                }),
                batch_ns(n, || {
                    let xn = op_step(&vi, black_box(&x), black_box(&u), &mut d2);
                    op_linearize(&vi, &x, &u, &d2, &mut a, &mut b);
                    black_box((&xn, &a, &b));
                }),
                batch_ns(n, || {
                    let d = black_box(&d);
                    op_second_order(&vi, &x, &u, d, &z, &mut fxx, &mut fxu, &mut fuu);
                    black_box((&fxx, &fxu, &fuu));
                }),
                batch_ns(n / N, || {
                    let (a, b) = (black_box(&la), black_box(&lb));
                    tv_lqr(a, b, &q, &r, &q, &mut gains, &mut cost_to_go).unwrap();
                    black_box(&gains);
                }) / N as f64,
                batch_ns(n, || {
                    black_box(floor::step(&cr, black_box(&xa_rest), black_box(&ua_rest)).unwrap());
                }),
                batch_ns(n, || {
                    black_box(op_step(&vi, black_box(&x_rest), black_box(&u_rest), &mut d));
                }),
            ];
            for (i, ti) in t.iter().enumerate() {
                times[i].push(*ti);
                ratios[i].push(ti / t[0]);
            }
        }
        // The targets, in ns on the machine where its floor step took 55 ns.
        let targets = [55.0, 90.0, 200.0, 400.0, 650.0, f64::NAN, f64::NAN];
        println!("medians of 201 rounds of {n} calls each; ratio: to the floor in the same round");
        println!(
            "{:<16} {:>9} {:>8} {:>16}",
            "", "ns", "ratio", "target ratio"
        );
        for (i, name) in names.iter().enumerate() {
            println!(
                "{name:<16} {:9.1} {:8.3} {:>16}",
                median(times[i].clone()),
                median(ratios[i].clone()),
                if targets[i].is_nan() {
                    String::new()
                } else {
                    format!("<= {:.2}", targets[i] / targets[0])
                },
            );
        }
        return;
    }
    count_step(&vi, &x, &u, &mut d);
    count_floor(&cr, &xa, &ua);
    count_linearize(&vi, &x, &u, &d);
    count_second_order(&vi, &x, &u, &d, &z);
    // The spatial crane at a 3-D swing (`floor::spatial_swinging`).
    let vi3 = SpatialCraneVI::new(SpatialCrane::SEED, 0.1).unwrap();
    let (x3, u3, z3) = floor::spatial_swinging();
    let mut d3 = MidpointStageData::default();
    vi3.step(&x3, &u3, &mut d3).unwrap();
    count_spatial_step(&vi3, &x3, &u3, &mut d3);
    count_spatial_linearize(&vi3, &x3, &u3, &d3);
    count_spatial_second_order(&vi3, &x3, &u3, &d3, &z3);
    println!(
        "{REPS} calls each; {} Newton updates per planar step, {} per spatial step",
        d.iterations(),
        d3.iterations()
    );
}

//! One time-varying LQR backward pass and one LQ-subproblem pass (NX = 8, NU = 2, N = 100,
//! crane VI linearizations); divide the reported time by 100 for the per-stage cost.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::lqr::{LqProblem, lq_forward, solve_tv_lq, tv_lqr, tv_lqr_gains};
use vi_core::{CraneVI, PlanarCrane};

const NX: usize = 8;
const NU: usize = 2;
const N: usize = 100;

#[path = "floor/mod.rs"]
mod floor;

fn bench(c: &mut Criterion) {
    let (a, b) = floor::lateral_linearizations(&CraneVI::new(PlanarCrane::SEED, 0.1).unwrap(), N);
    let q = SMatrix::<f64, NX, NX>::identity();
    let r = SMatrix::<f64, NU, NU>::identity();
    let mut k = vec![SMatrix::<f64, NU, NX>::zeros(); N];
    let mut p = vec![SMatrix::<f64, NX, NX>::zeros(); N + 1];
    c.bench_function("tv_lqr N=100 (8x2)", |bch| {
        bch.iter(|| tv_lqr(black_box(&a), black_box(&b), &q, &r, &q, &mut k, &mut p).unwrap())
    });
    c.bench_function("tv_lqr_gains N=100 (8x2)", |bch| {
        bch.iter(|| tv_lqr_gains(black_box(&a), black_box(&b), &q, &r, &q, &mut k).unwrap())
    });
    let qxx = vec![q; N + 1];
    let sxu = vec![SMatrix::<f64, NX, NU>::from_element(0.01); N];
    let ruu = vec![r; N];
    let qx = vec![SVector::<f64, NX>::from_element(0.1); N + 1];
    let ru = vec![SVector::<f64, NU>::from_element(0.1); N];
    let mut cc = vec![SVector::<f64, NU>::zeros(); N];
    let mut dx = vec![SVector::<f64, NX>::zeros(); N + 1];
    let mut du = vec![SVector::<f64, NU>::zeros(); N];
    c.bench_function("tv_lq + forward N=100 (8x2)", |bch| {
        bch.iter(|| {
            let prob = LqProblem {
                a: black_box(&a),
                b: black_box(&b),
                q_xx: &qxx,
                s_xu: &sxu,
                r_uu: &ruu,
                q_x: &qx,
                r_u: &ru,
            };
            solve_tv_lq(&prob, &mut k, &mut cc).unwrap();
            lq_forward(&a, &b, &k, &cc, &mut dx, &mut du);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Criterion benches of the explicit integrators (RK4, Euler; 1 and 2 substeps) next to the
//! midpoint VI, in one run, at the same swinging crane state as `vi.rs` (10 Hz): `step`,
//! `linearize` and `second_order`.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::integrators::{ExplicitEuler, Rk4};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

const DT: f64 = 0.1;

/// The swinging state of `vi.rs` in both layouts, its input and costates.
#[allow(clippy::type_complexity)]
fn swinging() -> (
    SVector<f64, 8>,
    SVector<f64, 6>,
    SVector<f64, 2>,
    SVector<f64, 8>,
    SVector<f64, 6>,
) {
    let (th, r, xr, vx, vr) = (0.35f64, 0.9, 0.1, 0.2, -0.1);
    let p = (0.06, 0.02);
    let x_vi = SVector::<f64, 8>::from_column_slice(&[
        xr + r * th.sin(),
        1.0 - r * th.cos(),
        xr,
        r,
        p.0,
        p.1,
        vx,
        vr,
    ]);
    // ω from the momentum normal to the string: m (vx cos θ + r ω).
    let m = PlanarCrane::SEED.mass();
    let om = ((p.0 * th.cos() + p.1 * th.sin()) / m - vx * th.cos()) / r;
    let x_min = SVector::<f64, 6>::new(th, om, xr, r, vx, vr);
    let u = SVector::<f64, 2>::new(xr + 0.02, r - 0.01);
    let z_vi = SVector::<f64, 8>::from_column_slice(&[0.3, -0.7, 0.2, 0.5, 1.1, -0.4, 0.25, -0.6]);
    let z_min = SVector::<f64, 6>::new(0.3, -0.7, 0.2, 0.5, 0.25, -0.6);
    (x_vi, x_min, u, z_vi, z_min)
}

fn bench_system<S: DiscreteSystem<NX, 2>, const NX: usize>(
    c: &mut Criterion,
    name: &str,
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, 2>,
    z: &SVector<f64, NX>,
) {
    let mut data = S::StageData::default();
    s.step(x, u, &mut data).unwrap();
    c.bench_function(&format!("{name}/step"), |b| {
        let mut d = S::StageData::default();
        b.iter(|| s.step(black_box(x), black_box(u), &mut d).unwrap())
    });
    c.bench_function(&format!("{name}/linearize"), |b| {
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut bm = SMatrix::<f64, NX, 2>::zeros();
        b.iter(|| {
            s.linearize(
                black_box(x),
                black_box(u),
                black_box(&data),
                &mut a,
                &mut bm,
            )
            .unwrap();
            black_box((&a, &bm));
        })
    });
    c.bench_function(&format!("{name}/second_order"), |b| {
        let mut fxx = SMatrix::<f64, NX, NX>::zeros();
        let mut fxu = SMatrix::<f64, NX, 2>::zeros();
        let mut fuu = SMatrix::<f64, 2, 2>::zeros();
        b.iter(|| {
            s.second_order(
                black_box(x),
                black_box(u),
                black_box(&data),
                black_box(z),
                &mut fxx,
                &mut fxu,
                &mut fuu,
            )
            .unwrap();
            black_box((&fxx, &fxu, &fuu));
        })
    });
}

fn bench(c: &mut Criterion) {
    let (x_vi, x_min, u, z_vi, z_min) = swinging();
    let crane = PlanarCrane::SEED;
    let vi = CraneVI::new(crane, DT).unwrap();
    bench_system(c, "vi", &vi, &x_vi, &u, &z_vi);
    for n in [1, 2] {
        let rk = Rk4::new(crane, DT, n).unwrap();
        bench_system(c, &format!("rk4_sub{n}"), &rk, &x_min, &u, &z_min);
        let eu = ExplicitEuler::new(crane, DT, n).unwrap();
        bench_system(c, &format!("euler_sub{n}"), &eu, &x_min, &u, &z_min);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);

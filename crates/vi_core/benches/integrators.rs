//! Criterion benches of the explicit integrators (RK4, Euler; 1 and 2 substeps) next to the
//! midpoint VI, in one run, at the same swinging crane state as `vi.rs` (10 Hz): `step`,
//! `linearize` and `second_order`; for the spatial crane RK4 (1 substep, derivatives by
//! num-dual through the stages) next to the spatial VI, at the planar state swung out of
//! the plane.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::integrators::{ExplicitEuler, Rk4};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane, SpatialCrane, SpatialCraneVI};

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

fn bench_system<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    c: &mut Criterion,
    name: &str,
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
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
        let mut bm = SMatrix::<f64, NX, NU>::zeros();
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
        let mut fxu = SMatrix::<f64, NX, NU>::zeros();
        let mut fuu = SMatrix::<f64, NU, NU>::zeros();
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
    // The spatial crane: the string swung by a = 0.35, b = -0.2 rad, moving in both.
    let sc = SpatialCrane::SEED;
    let rk = Rk4::new(sc, DT, 1).unwrap();
    let x_s = SVector::<f64, 10>::from([0.35, -0.2, 0.3, 0.4, 0.1, -0.1, 0.9, 0.2, 0.1, -0.1]);
    let u_s = SVector::<f64, 3>::new(0.12, -0.09, 0.89);
    let z_s = SVector::<f64, 10>::from_fn(|i, _| 0.3 - 0.1 * i as f64);
    let vi_s = SpatialCraneVI::new(sc, DT).unwrap();
    let y = vi_core::integrators::OutputMap::output(&rk, &x_s);
    let z_vis = SVector::<f64, 12>::from_fn(|i, _| 0.3 - 0.07 * i as f64);
    bench_system(c, "spatial_vi", &vi_s, &y, &u_s, &z_vis);
    bench_system(c, "spatial_rk4_sub1", &rk, &x_s, &u_s, &z_s);
}

criterion_group!(benches, bench);
criterion_main!(benches);

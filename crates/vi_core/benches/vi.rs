//! Criterion benches of the midpoint VI for the planar crane at a typical swinging state
//! (10 Hz): `step`, `step + linearize`, `second_order`, and the bare-metal floor of the
//! step (`floor/mod.rs`) for the ratio; the same calls for the spatial crane (`spatial_*`)
//! at a swinging 3-D state. `examples/hot_path.rs` times the planar calls in alternation,
//! which is steadier on a loaded machine.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::{
    CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane, SpatialCrane, SpatialCraneVI,
};

#[path = "floor/mod.rs"]
mod floor;

fn bench(c: &mut Criterion) {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let (x, u, z) = floor::swinging();
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    println!("bench state: {} Newton iterations", data.iterations());
    let cr = floor::matching(&vi, &x, &u);
    let (xa, ua) = (floor::arr(&x), floor::arr(&u));

    c.bench_function("step_floor_plain_rust", |b| {
        b.iter(|| floor::step(&cr, black_box(&xa), black_box(&ua)).unwrap())
    });

    c.bench_function("step", |b| {
        let mut d = MidpointStageData::default();
        b.iter(|| vi.step(black_box(&x), black_box(&u), &mut d).unwrap())
    });
    c.bench_function("step_rest_1_iteration", |b| {
        let mut d = MidpointStageData::default();
        let (x0, u0) = floor::at_rest();
        b.iter(|| vi.step(black_box(&x0), black_box(&u0), &mut d).unwrap())
    });
    c.bench_function("step+linearize", |b| {
        let mut d = MidpointStageData::default();
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut bm = SMatrix::<f64, 8, 2>::zeros();
        b.iter(|| {
            let xn = vi.step(black_box(&x), black_box(&u), &mut d).unwrap();
            vi.linearize(&x, &u, &d, &mut a, &mut bm).unwrap();
            black_box((&xn, &a, &bm));
        })
    });
    bench_derivatives(c, "", &vi, &x, &u, &z, &data);
}

fn bench_spatial(c: &mut Criterion) {
    let vi = SpatialCraneVI::new(SpatialCrane::SEED, 0.1).unwrap();
    let (x, u, z) = floor::spatial_swinging();
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    println!(
        "spatial bench state: {} Newton iterations",
        data.iterations()
    );

    c.bench_function("spatial_step", |b| {
        let mut d = MidpointStageData::default();
        b.iter(|| vi.step(black_box(&x), black_box(&u), &mut d).unwrap())
    });
    bench_derivatives(c, "spatial_", &vi, &x, &u, &z, &data);
}

/// `linearize` and `second_order` of `vi` at a converged stage, named `{prefix}linearize`
/// and `{prefix}second_order`.
fn bench_derivatives<S, const NX: usize, const NU: usize>(
    c: &mut Criterion,
    prefix: &str,
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    z: &SVector<f64, NX>,
    data: &S::StageData,
) where
    S: DiscreteSystem<NX, NU>,
{
    c.bench_function(&format!("{prefix}linearize"), |b| {
        let mut a = SMatrix::<f64, NX, NX>::zeros();
        let mut bm = SMatrix::<f64, NX, NU>::zeros();
        b.iter(|| {
            vi.linearize(black_box(x), black_box(u), black_box(data), &mut a, &mut bm)
                .unwrap();
            black_box((&a, &bm));
        })
    });
    c.bench_function(&format!("{prefix}second_order"), |b| {
        let mut fxx = SMatrix::<f64, NX, NX>::zeros();
        let mut fxu = SMatrix::<f64, NX, NU>::zeros();
        let mut fuu = SMatrix::<f64, NU, NU>::zeros();
        b.iter(|| {
            vi.second_order(
                black_box(x),
                black_box(u),
                black_box(data),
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

criterion_group!(benches, bench, bench_spatial);
criterion_main!(benches);

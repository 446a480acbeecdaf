//! Criterion benches of a frames system against the built-in crane: the planar crane built
//! from frames (small size class, one padded dynamic configuration, exact derivatives by
//! forward-mode dual numbers) and `CraneVI` at the same swinging state (10 Hz): `step`,
//! `step + linearize` and `second_order`. The ratio frames / built-in of the medians is
//! the cost of generality; `benches/README.md` records it.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use vi_core::mechanics::frames::{
    ConfigSpec, DistanceLength, DistanceSpec, Embedding, FrameKind, FrameSpec, FrameSystem,
    FrameValue, FramesMechanicsSmall, FramesSpec, FramesVISmall,
};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

#[path = "floor/mod.rs"]
mod floor;

/// The planar crane of the issue text, as frames.
fn crane_frames() -> Arc<FrameSystem> {
    let cfg = |name: &str, kinematic| ConfigSpec {
        name: name.into(),
        kinematic,
    };
    let frame = |name: &str, parent, kind, value, mass| FrameSpec {
        name: name.into(),
        parent,
        kind,
        value,
        mass,
        inertia: [0.0; 3],
    };
    let spec = FramesSpec {
        configs: vec![
            cfg("xm", false),
            cfg("ym", false),
            cfg("xr", true),
            cfg("r", true),
        ],
        frames: vec![
            frame("x-mass", None, FrameKind::Tx, FrameValue::Config(0), 0.0),
            frame(
                "y-mass",
                Some(0),
                FrameKind::Ty,
                FrameValue::Config(1),
                0.1244,
            ),
            frame(
                "robot_plane",
                None,
                FrameKind::Ty,
                FrameValue::Fixed(1.0),
                0.0,
            ),
            frame(
                "x-robot",
                Some(2),
                FrameKind::Tx,
                FrameValue::Config(2),
                0.0,
            ),
        ],
        gravity: [0.0, -9.81, 0.0],
        damping: vec![0.05; 4],
        distances: vec![DistanceSpec {
            frame_a: 1,
            frame_b: 3,
            length: DistanceLength::Config(3),
        }],
        forces: vec![],
    };
    Arc::new(FrameSystem::new(spec).unwrap())
}

fn pad<const N: usize>(index: &[usize], v: &[f64]) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    Embedding::scatter(index, v, out.as_mut_slice());
    out
}

fn bench(c: &mut Criterion) {
    let builtin = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let m = FramesMechanicsSmall::new(crane_frames()).unwrap();
    let emb = m.embedding().clone();
    let frames = FramesVISmall::new(m, 0.1).unwrap();
    let (x, u, z) = floor::swinging();
    let (xf, uf, zf) = (
        pad::<12>(&emb.states, x.as_slice()),
        pad::<4>(&emb.inputs, u.as_slice()),
        pad::<12>(&emb.states, z.as_slice()),
    );

    c.bench_function("frames_builtin_step", |b| {
        let mut d = Default::default();
        b.iter(|| builtin.step(black_box(&x), black_box(&u), &mut d).unwrap())
    });
    c.bench_function("frames_crane_step", |b| {
        let mut d = Default::default();
        b.iter(|| frames.step(black_box(&xf), black_box(&uf), &mut d).unwrap())
    });
    c.bench_function("frames_builtin_step+linearize", |b| {
        let mut d = Default::default();
        let (mut a, mut bm) = (SMatrix::<f64, 8, 8>::zeros(), SMatrix::<f64, 8, 2>::zeros());
        b.iter(|| {
            let xn = builtin.step(black_box(&x), black_box(&u), &mut d).unwrap();
            builtin.linearize(&x, &u, &d, &mut a, &mut bm).unwrap();
            black_box((&xn, &a, &bm));
        })
    });
    c.bench_function("frames_crane_step+linearize", |b| {
        let mut d = Default::default();
        let (mut a, mut bm) = (
            SMatrix::<f64, 12, 12>::zeros(),
            SMatrix::<f64, 12, 4>::zeros(),
        );
        b.iter(|| {
            let xn = frames.step(black_box(&xf), black_box(&uf), &mut d).unwrap();
            frames.linearize(&xf, &uf, &d, &mut a, &mut bm).unwrap();
            black_box((&xn, &a, &bm));
        })
    });
    let mut d = Default::default();
    builtin.step(&x, &u, &mut d).unwrap();
    c.bench_function("frames_builtin_second_order", |b| {
        let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        b.iter(|| {
            builtin
                .second_order(&x, &u, &d, black_box(&z), &mut fxx, &mut fxu, &mut fuu)
                .unwrap();
            black_box((&fxx, &fxu, &fuu));
        })
    });
    let mut df = Default::default();
    frames.step(&xf, &uf, &mut df).unwrap();
    c.bench_function("frames_crane_second_order", |b| {
        let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        b.iter(|| {
            frames
                .second_order(&xf, &uf, &df, black_box(&zf), &mut fxx, &mut fxu, &mut fuu)
                .unwrap();
            black_box((&fxx, &fxu, &fuu));
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! The hot calls of a frames system (the VI's step, linearize and second_order, and every
//! `Mechanics` derivative) allocate nothing: a counting global allocator (this test binary
//! only, `tests/common/alloc.rs`) checks the heap is untouched.

mod common;
mod frames_support;

use common::alloc::{Counting, count};
use frames_support::*;
use nalgebra::{SMatrix, SVector};
use vi_core::mechanics::frames::{
    FramesMechanicsMedium, FramesMechanicsSmall, FramesVIMedium, FramesVISmall,
};
use vi_core::{DiscreteSystem, Mechanics};

#[global_allocator]
static GLOBAL: Counting = Counting;

fn hot<S: DiscreteSystem<NX, NU>, const NX: usize, const NU: usize>(
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> f64 {
    let z = SVector::<f64, NX>::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    let mut d = S::StageData::default();
    let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    let mut acc = 0.0;
    for _ in 0..5 {
        let xn = s.step(x, u, &mut d).unwrap();
        s.linearize(x, u, &d, &mut a, &mut b).unwrap();
        s.second_order(x, u, &d, &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();
        acc += xn[0] + a[(0, 0)] + b[(0, 0)] + fxx[(0, 0)] + fxu[(0, 0)] + fuu[(0, 0)];
    }
    acc
}

#[test]
fn the_crane_allocates_nothing() {
    let m = FramesMechanicsSmall::new(planar_crane(0.1244, 9.81, 0.05, 1.0)).unwrap();
    let emb = m.embedding().clone();
    let vi = FramesVISmall::new(m, 0.1).unwrap();
    let x: SVector<f64, 12> = scatter(&emb.states, &[0.1, 0.05, 0.0, 0.95, 0.01, -0.03, 0.0, 0.0]);
    let u: SVector<f64, 4> = scatter(&emb.inputs, &[0.05, 0.97]);
    hot(&vi, &x, &u); // warm-up
    let (acc, n) = count(|| hot(&vi, &x, &u));
    assert!(acc.is_finite());
    assert_eq!(n, 0, "frames crane hot calls allocated {n} times");
}

#[test]
fn the_rich_tree_allocates_nothing() {
    let sys = rich_tree(true);
    let m = FramesMechanicsMedium::new(sys.clone()).unwrap();
    let emb = m.embedding().clone();
    let q = on_manifold(&sys, 0.3, 0.2, -0.4, 0.1);
    let mut xu = q.clone();
    xu.extend([0.02, -0.01, 0.03, 0.0, 0.0, 0.0]);
    let x: SVector<f64, 20> = scatter(&emb.states, &xu);
    let u: SVector<f64, 6> = scatter(&emb.inputs, &[0.2, -0.1, q[4] + 0.01, q[5]]);
    let vi = FramesVIMedium::new(m.clone(), 0.02).unwrap();
    hot(&vi, &x, &u);
    let (acc, n) = count(|| hot(&vi, &x, &u));
    assert!(acc.is_finite());
    assert_eq!(n, 0, "rich tree hot calls allocated {n} times");
    // Every Mechanics derivative directly.
    let qv = x.fixed_rows::<10>(0).into_owned();
    let vv = SVector::<f64, 10>::repeat(0.2);
    let uf = SVector::<f64, 2>::new(0.1, 0.2);
    let lam = SVector::<f64, 2>::new(0.3, -0.2);
    let w = SVector::<f64, 6>::repeat(0.5);
    let (s, n) = count(|| {
        let mut s = m.lagrangian(&qv, &vv);
        s += m.lagrangian_gradient(&qv, &vv).q[0];
        s += m.lagrangian_hessian(&qv, &vv).qq[(0, 0)];
        s += m.lagrangian_hessian_dynamic(&qv, &vv).vv[(0, 0)];
        s += m.lagrangian_third(&qv, &vv, &vv, &qv).qv[(0, 1)];
        s += m.force(&qv, &vv)[0] + m.force_jacobian(&qv, &vv).v[(0, 0)];
        s += m.input_force(&qv, &vv, &uf)[0] + m.input_force_jacobian(&qv, &vv, &uf).u[(0, 0)];
        s += m.force_hessian(&qv, &vv, &w).qq[(0, 0)];
        s += m.constraint(&qv)[0] + m.constraint_jacobian(&qv)[(0, 0)];
        s += m.constraint_hessian(&qv, &lam)[(0, 0)] + m.constraint_hessian_dir(&qv, &vv)[(0, 0)];
        s += m.constraint_third(&qv, &lam, &vv)[(0, 0)];
        s
    });
    assert!(s.is_finite());
    assert_eq!(n, 0, "Mechanics derivatives allocated {n} times");
}

//! The explicit integrators' step and derivatives allocate nothing: a counting global
//! allocator (this test binary only) checks the heap is untouched, including the output
//! map and the dual-number checks (the allocator lives in `tests/common/alloc.rs`).

mod common;

use common::alloc::{Counting, count};
use nalgebra::{SMatrix, SVector};
use vi_core::integrators::{ExplicitEuler, ExplicitRk, ExplicitScheme, OutputMap, Rk4};
use vi_core::{DiscreteSystem, PlanarCrane, SpatialCrane};

#[global_allocator]
static GLOBAL: Counting = Counting;

fn hot_calls<S: ExplicitScheme>(s: &ExplicitRk<S, PlanarCrane>) -> f64 {
    let x = SVector::<f64, 6>::new(0.35, 0.3, 0.1, 0.9, 0.2, -0.1);
    let u = SVector::<f64, 2>::new(0.12, 0.89);
    let z = SVector::<f64, 6>::new(0.3, -0.7, 0.2, 0.5, 0.25, -0.6);
    let w = SVector::<f64, 8>::repeat(0.5);
    let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    let mut acc = 0.0;
    for _ in 0..10 {
        let xn = s.step(&x, &u, &mut ()).unwrap();
        s.linearize(&x, &u, &(), &mut a, &mut b).unwrap();
        s.second_order(&x, &u, &(), &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();
        let (ad, _) = s.linearize_dual(&x, &u);
        let hd = s.second_order_dual(&x, &u, &z);
        let y = s.output(&xn);
        let j = s.output_jacobian(&xn);
        let h = s.output_hessian_contracted(&xn, &w);
        acc += xn[0]
            + a[(1, 0)]
            + fxx[(0, 0)]
            + ad[(0, 0)]
            + hd[(0, 0)]
            + y[0]
            + j[(0, 0)]
            + h[(0, 0)];
    }
    acc
}

fn spatial_hot_calls<S: ExplicitScheme>(s: &ExplicitRk<S, SpatialCrane>) -> f64 {
    let x = SVector::<f64, 10>::from([0.35, -0.2, 0.3, 0.4, 0.1, -0.1, 0.9, 0.2, 0.1, -0.1]);
    let u = SVector::<f64, 3>::new(0.12, -0.09, 0.89);
    let z = SVector::<f64, 10>::from_fn(|i, _| 0.3 - 0.1 * i as f64);
    let w = SVector::<f64, 12>::repeat(0.5);
    let (mut a, mut b) = (SMatrix::zeros(), SMatrix::zeros());
    let (mut fxx, mut fxu, mut fuu) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
    let mut acc = 0.0;
    for _ in 0..10 {
        let xn = s.step(&x, &u, &mut ()).unwrap();
        s.linearize(&x, &u, &(), &mut a, &mut b).unwrap();
        s.second_order(&x, &u, &(), &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();
        let y = s.output(&xn);
        let j = s.output_jacobian(&xn);
        let h = s.output_hessian_contracted(&xn, &w);
        let back = s.state_from_output(&y);
        acc += xn[0] + a[(1, 0)] + fxx[(0, 0)] + y[0] + j[(0, 0)] + h[(0, 0)] + back[0];
    }
    acc
}

/// The spatial crane's step, derivatives (dual numbers through the stages) and output map
/// allocate nothing.
#[test]
fn spatial_step_and_derivatives_allocate_nothing() {
    for n in [1, 3] {
        let rk = Rk4::new(SpatialCrane::SEED, 0.1, n).unwrap();
        let eu = ExplicitEuler::new(SpatialCrane::SEED, 0.1, n).unwrap();
        let (v, allocs) = count(|| spatial_hot_calls(&rk) + spatial_hot_calls(&eu));
        assert!(v.is_finite());
        assert_eq!(allocs, 0, "allocations with {n} substeps");
    }
}

#[test]
fn step_and_derivatives_allocate_nothing() {
    for n in [1, 3] {
        let rk = Rk4::new(PlanarCrane::SEED, 0.1, n).unwrap();
        let eu = ExplicitEuler::new(PlanarCrane::SEED, 0.1, n).unwrap();
        let (v, allocs) = count(|| hot_calls(&rk) + hot_calls(&eu));
        assert!(v.is_finite());
        assert_eq!(allocs, 0, "allocations with {n} substeps");
    }
}

/// A whole optimizer solve on the cost on the tracking output (after construction): the
/// output map's value, Jacobian and curvature in the Newton model allocate nothing.
#[test]
fn pronto_on_the_output_cost_allocates_nothing() {
    use vi_core::cost::OutputCost;
    use vi_core::pronto::{Budget, InitialGuess, Pronto, Settings, SolveStatus};
    let n = 15;
    let rk = Rk4::new(PlanarCrane::SEED, 0.1, 2).unwrap();
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&SVector::from([
        20.0, 20.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0,
    ]));
    let r = SMatrix::<f64, 2, 2>::identity() * 0.1;
    let mut cost = OutputCost::with_weights(rk, q, r, q, n).unwrap();
    let yref: Vec<SVector<f64, 8>> = (0..=n)
        .map(|k| {
            rk.output(&SVector::<f64, 6>::new(
                0.0,
                0.0,
                0.02 * k as f64,
                1.0,
                0.2,
                0.0,
            ))
        })
        .collect();
    let uref: Vec<SVector<f64, 2>> = (0..n)
        .map(|k| SVector::<f64, 2>::new(0.02 * (k + 1) as f64, 1.0))
        .collect();
    cost.set_reference(&yref, &uref).unwrap();
    let s = Settings {
        tolerance: 1e-10,
        max_iterations: 50,
        ..Settings::default()
    };
    let mut p = Pronto::new(rk, cost, s).unwrap();
    let x0 = SVector::<f64, 6>::new(0.1, 0.0, 0.0, 1.0, 0.0, 0.0);
    // Warm up once (nothing lazy should remain), then count.
    p.solve(&x0, InitialGuess::Inputs(&uref), Budget::Unlimited)
        .unwrap();
    let (info, allocs) = count(|| {
        p.solve(&x0, InitialGuess::Inputs(&uref), Budget::Unlimited)
            .unwrap()
    });
    assert_eq!(info.status, SolveStatus::Converged);
    assert!(info.iterations >= 1);
    assert_eq!(allocs, 0);
}

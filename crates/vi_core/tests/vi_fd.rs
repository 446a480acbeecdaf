//! Finite-difference checks of the exact first and second derivatives of the midpoint VI,
//! for the planar crane with random parameters and for a test system whose Lagrangian,
//! force and constraint have non-vanishing third derivatives (so every term of the general
//! second-order formula is exercised).

mod common;

use common::fd::fd_errors;
use common::{amax, worst};

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::mechanics::{Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian};
use vi_core::{MidpointVI, PlanarCrane};

const DTS: [f64; 3] = [0.1, 1.0 / 30.0, 0.01];

proptest! {
    // 64 cases each; the crane draws outside the Newton domain are rejected (about 0.3 %).
    #![proptest_config(common::proptest_config(64, 32))]

    #[test]
    fn crane_derivatives_match_finite_differences(
        mass in 0.03f64..0.5, gravity in 5.0f64..15.0, damping in 0.0f64..0.2,
        h0 in 0.5f64..2.0, dti in 0usize..3,
        xr in -1.0f64..1.0, r in 0.3f64..2.0, theta in -1.2f64..1.2,
        vx in -1.5f64..1.5, vy in -1.0f64..1.0, vk0 in -1.0f64..1.0, vk1 in -1.0f64..1.0,
        dxr in -0.05f64..0.05, dr in -0.03f64..0.03,
        zs in proptest::array::uniform8(-1.0f64..1.0),
    ) {
        let dt = DTS[dti];
        prop_assume!(
            common::crane_step_in_newton_domain(vx.hypot(vy), dxr.hypot(dr), dt, r),
            "the mass moves more than half a string length per step: Newton may not converge"
        );
        let crane = PlanarCrane::new(mass, gravity, damping, h0).unwrap();
        let vi = MidpointVI::<_, 4, 2, 2, 1, 3, 8>::new(crane, dt).unwrap()
            .with_tolerance(1e-13).unwrap()
            .with_constraint_tolerance(1e-13).unwrap();
        let x = SVector::<f64, 8>::from_column_slice(&[
            xr + r * theta.sin(), h0 - r * theta.cos(), xr, r,
            mass * vx, mass * vy, vk0, vk1,
        ]);
        let u = SVector::<f64, 2>::new(xr + dxr, r + dr);
        let z = SVector::<f64, 8>::from_column_slice(&zs);
        let (e1, e2) = fd_errors(&vi, &x, &u, &z);
        prop_assert!(e1 < 2e-6, "A/B FD error {e1:e}");
        prop_assert!(e2 < 2e-6, "second-order FD error {e2:e}");
    }

    #[test]
    fn general_system_derivatives_match_finite_differences(
        q0 in -0.6f64..0.6, q1 in -0.6f64..0.6,
        v0 in -1.0f64..1.0, v1 in -1.0f64..1.0, vk in -1.0f64..1.0,
        du in -0.05f64..0.05, dti in 0usize..3,
        zs in proptest::array::uniform6(-1.0f64..1.0),
    ) {
        let vi = MidpointVI::<_, 3, 2, 1, 1, 3, 6>::new(Nonlinear, DTS[dti]).unwrap()
            .with_tolerance(1e-13).unwrap()
            .with_constraint_tolerance(1e-13).unwrap();
        let q2 = q0.sin() + q1 * q1 * q1 / 3.0;
        let x = SVector::<f64, 6>::from_column_slice(&[q0, q1, q2, v0, v1, vk]);
        let u = SVector::<f64, 1>::new(q2 + du);
        let z = SVector::<f64, 6>::from_column_slice(&zs);
        let (e1, e2) = fd_errors(&vi, &x, &u, &z);
        prop_assert!(e1 < 2e-6, "A/B FD error {e1:e}");
        prop_assert!(e2 < 2e-6, "second-order FD error {e2:e}");
    }
}

/// A test system with configurations `(q0, q1 | q2)` (two dynamic, one kinematic):
///
/// * `L = ½ m v0² + ½ m v1² + α q0 v1² + κ v0 v2 − β (1 − cos(q0 − q2)) − γ q1³/3`
/// * `F = (−c (1 + q1²) v0, −c v1 − η v0 v1)`
/// * `h = sin q0 + q1³/3 − q2`
///
/// Every derivative block the second-order formula uses is non-zero somewhere.
#[derive(Debug, Clone, Copy)]
struct Nonlinear;

const M: f64 = 1.0;
const ALPHA: f64 = 0.3;
const KAPPA: f64 = 0.2;
const BETA: f64 = 2.0;
const GAMMA: f64 = 0.5;
const C: f64 = 0.1;
const ETA: f64 = 0.2;
const SIGMA: [f64; 3] = [1.0, 0.0, -1.0];

impl Mechanics<3, 2, 1, 1> for Nonlinear {
    fn lagrangian(&self, q: &SVector<f64, 3>, v: &SVector<f64, 3>) -> f64 {
        0.5 * M * (v[0] * v[0] + v[1] * v[1]) + ALPHA * q[0] * v[1] * v[1] + KAPPA * v[0] * v[2]
            - BETA * (1.0 - (q[0] - q[2]).cos())
            - GAMMA * q[1].powi(3) / 3.0
    }

    fn lagrangian_gradient(&self, q: &SVector<f64, 3>, v: &SVector<f64, 3>) -> PhaseGradient<3> {
        let s = BETA * (q[0] - q[2]).sin();
        PhaseGradient {
            q: SVector::<f64, 3>::new(ALPHA * v[1] * v[1] - s, -GAMMA * q[1] * q[1], s),
            v: SVector::<f64, 3>::new(
                M * v[0] + KAPPA * v[2],
                M * v[1] + 2.0 * ALPHA * q[0] * v[1],
                KAPPA * v[0],
            ),
        }
    }

    fn lagrangian_hessian(&self, q: &SVector<f64, 3>, v: &SVector<f64, 3>) -> PhaseHessian<3> {
        let cd = BETA * (q[0] - q[2]).cos();
        let sg = SVector::<f64, 3>::from_column_slice(&SIGMA);
        let mut h = PhaseHessian::zeros();
        h.qq = -(sg * sg.transpose()) * cd;
        h.qq[(1, 1)] = -2.0 * GAMMA * q[1];
        h.qv[(0, 1)] = 2.0 * ALPHA * v[1];
        h.vv[(0, 0)] = M;
        h.vv[(1, 1)] = M + 2.0 * ALPHA * q[0];
        h.vv[(0, 2)] = KAPPA;
        h.vv[(2, 0)] = KAPPA;
        h
    }

    fn lagrangian_third(
        &self,
        q: &SVector<f64, 3>,
        _v: &SVector<f64, 3>,
        cq: &SVector<f64, 3>,
        cv: &SVector<f64, 3>,
    ) -> PhaseHessian<3> {
        let sd = BETA * (q[0] - q[2]).sin();
        let sg = SVector::<f64, 3>::from_column_slice(&SIGMA);
        let mut h = PhaseHessian::zeros();
        // −V''' = β sin(d) σσσ; −(γ q1³/3)''' = −2γ.
        h.qq = (sg * sg.transpose()) * (sd * sg.dot(cq));
        h.qq[(1, 1)] -= 2.0 * GAMMA * cq[1];
        // α q0 v1²: ∂³/∂q0∂v1∂v1 = 2α.
        h.qv[(0, 1)] += 2.0 * ALPHA * cv[1];
        h.vv[(1, 1)] += 2.0 * ALPHA * cq[0];
        h
    }

    fn force(&self, q: &SVector<f64, 3>, v: &SVector<f64, 3>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(
            -C * (1.0 + q[1] * q[1]) * v[0],
            -C * v[1] - ETA * v[0] * v[1],
        )
    }

    fn force_jacobian(&self, q: &SVector<f64, 3>, v: &SVector<f64, 3>) -> PhaseJacobian<2, 3> {
        let mut j = PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::zeros(),
        };
        j.q[(0, 1)] = -2.0 * C * q[1] * v[0];
        j.v[(0, 0)] = -C * (1.0 + q[1] * q[1]);
        j.v[(1, 1)] = -C - ETA * v[0];
        j.v[(1, 0)] = -ETA * v[1];
        j
    }

    fn force_hessian(
        &self,
        q: &SVector<f64, 3>,
        v: &SVector<f64, 3>,
        w: &SVector<f64, 2>,
    ) -> PhaseHessian<3> {
        let mut h = PhaseHessian::zeros();
        h.qq[(1, 1)] = -2.0 * C * v[0] * w[0];
        h.qv[(1, 0)] = -2.0 * C * q[1] * w[0];
        h.vv[(0, 1)] = -ETA * w[1];
        h.vv[(1, 0)] = -ETA * w[1];
        h
    }

    fn constraint(&self, q: &SVector<f64, 3>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(q[0].sin() + q[1].powi(3) / 3.0 - q[2])
    }

    fn constraint_jacobian(&self, q: &SVector<f64, 3>) -> SMatrix<f64, 1, 3> {
        SMatrix::<f64, 1, 3>::new(q[0].cos(), q[1] * q[1], -1.0)
    }

    fn constraint_hessian(&self, q: &SVector<f64, 3>, l: &SVector<f64, 1>) -> SMatrix<f64, 3, 3> {
        SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(
            -l[0] * q[0].sin(),
            2.0 * l[0] * q[1],
            0.0,
        ))
    }

    fn constraint_third(
        &self,
        q: &SVector<f64, 3>,
        l: &SVector<f64, 1>,
        w: &SVector<f64, 3>,
    ) -> SMatrix<f64, 3, 3> {
        SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(
            -l[0] * q[0].cos() * w[0],
            2.0 * l[0] * w[1],
            0.0,
        ))
    }
}

#[test]
fn general_system_energy_and_gradient_consistency() {
    // The analytic gradient/Hessian of the test system against finite differences, so the
    // FD test above checks the integrator rather than the test system.
    let q = SVector::<f64, 3>::new(0.3, -0.2, 0.1);
    let v = SVector::<f64, 3>::new(0.4, -0.7, 0.5);
    let s = Nonlinear;
    let h = 1e-6;
    let g = s.lagrangian_gradient(&q, &v);
    let hs = s.lagrangian_hessian(&q, &v);
    let cq = SVector::<f64, 3>::new(0.2, -0.5, 0.9);
    let cv = SVector::<f64, 3>::new(-0.3, 0.6, 0.1);
    let t = s.lagrangian_third(&q, &v, &cq, &cv);
    for i in 0..3 {
        let mut e = SVector::<f64, 3>::zeros();
        e[i] = h;
        let dq = (s.lagrangian(&(q + e), &v) - s.lagrangian(&(q - e), &v)) / (2.0 * h);
        let dv = (s.lagrangian(&q, &(v + e)) - s.lagrangian(&q, &(v - e))) / (2.0 * h);
        assert!((dq - g.q[i]).abs() < 1e-8 && (dv - g.v[i]).abs() < 1e-8);
        let gqp = s.lagrangian_gradient(&(q + e), &v);
        let gqm = s.lagrangian_gradient(&(q - e), &v);
        let gvp = s.lagrangian_gradient(&q, &(v + e));
        let gvm = s.lagrangian_gradient(&q, &(v - e));
        for j in 0..3 {
            assert!(((gqp.q[j] - gqm.q[j]) / (2.0 * h) - hs.qq[(j, i)]).abs() < 1e-7);
            assert!(((gvp.q[j] - gvm.q[j]) / (2.0 * h) - hs.qv[(j, i)]).abs() < 1e-7);
            assert!(((gvp.v[j] - gvm.v[j]) / (2.0 * h) - hs.vv[(j, i)]).abs() < 1e-7);
        }
    }
    // Third derivative contraction: directional derivative of the Hessian along (cq, cv).
    let hp = s.lagrangian_hessian(&(q + cq * h), &(v + cv * h));
    let hm = s.lagrangian_hessian(&(q - cq * h), &(v - cv * h));
    assert!(amax(&((hp.qq - hm.qq) / (2.0 * h) - t.qq)) < 1e-7);
    assert!(amax(&((hp.qv - hm.qv) / (2.0 * h) - t.qv)) < 1e-7);
    assert!(amax(&((hp.vv - hm.vv) / (2.0 * h) - t.vv)) < 1e-7);
    // Force Hessian contraction.
    let w = SVector::<f64, 2>::new(0.7, -1.3);
    let fh = s.force_hessian(&q, &v, &w);
    for i in 0..3 {
        let mut e = SVector::<f64, 3>::zeros();
        e[i] = h;
        let jqp = s.force_jacobian(&(q + e), &v);
        let jqm = s.force_jacobian(&(q - e), &v);
        let jvp = s.force_jacobian(&q, &(v + e));
        let jvm = s.force_jacobian(&q, &(v - e));
        let rq = (jqp.q - jqm.q).transpose() * w / (2.0 * h);
        let rv = (jvp.v - jvm.v).transpose() * w / (2.0 * h);
        let rqv = (jvp.q - jvm.q).transpose() * w / (2.0 * h);
        for j in 0..3 {
            assert!((rq[j] - fh.qq[(j, i)]).abs() < 1e-7);
            assert!((rv[j] - fh.vv[(j, i)]).abs() < 1e-7);
            assert!((rqv[j] - fh.qv[(j, i)]).abs() < 1e-7);
        }
        let fp = s.force(&(q + e), &v);
        let fm = s.force(&(q - e), &v);
        assert!(amax(&((fp - fm) / (2.0 * h) - s.force_jacobian(&q, &v).q.column(i))) < 1e-7);
        // Constraint derivatives.
        let l = SVector::<f64, 1>::new(0.8);
        let dh = (s.constraint(&(q + e)) - s.constraint(&(q - e)))[0] / (2.0 * h);
        assert!((dh - s.constraint_jacobian(&q)[i]).abs() < 1e-8);
        let d2 = (s.constraint_jacobian(&(q + e)) - s.constraint_jacobian(&(q - e)))
            * (l[0] / (2.0 * h));
        for j in 0..3 {
            assert!((d2[j] - s.constraint_hessian(&q, &l)[(j, i)]).abs() < 1e-7);
        }
    }
    let wq = SVector::<f64, 3>::new(0.4, 1.1, -0.6);
    let l = SVector::<f64, 1>::new(0.8);
    let d3 = (s.constraint_hessian(&(q + wq * h), &l) - s.constraint_hessian(&(q - wq * h), &l))
        / (2.0 * h);
    assert!(amax(&(d3 - s.constraint_third(&q, &l, &wq))) < 1e-7);
}

/// Prints the largest finite-difference discrepancies over a deterministic sample of
/// crane states (the proptest above asserts the bound on random ones).
#[test]
fn crane_fd_error_summary() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = |lo: f64, hi: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut w1, mut w2) = (0.0f64, 0.0f64);
    for k in 0..150 {
        let dt = DTS[k % 3];
        let mass = rnd(0.03, 0.5);
        let h0 = rnd(0.5, 2.0);
        let crane = PlanarCrane::new(mass, rnd(5.0, 15.0), rnd(0.0, 0.2), h0).unwrap();
        let vi = MidpointVI::<_, 4, 2, 2, 1, 3, 8>::new(crane, dt)
            .unwrap()
            .with_tolerance(1e-13)
            .unwrap()
            .with_constraint_tolerance(1e-13)
            .unwrap();
        let (xr, r, th) = (rnd(-1.0, 1.0), rnd(0.3, 2.0), rnd(-1.2, 1.2));
        let x = SVector::<f64, 8>::from_column_slice(&[
            xr + r * th.sin(),
            h0 - r * th.cos(),
            xr,
            r,
            mass * rnd(-1.5, 1.5),
            mass * rnd(-1.0, 1.0),
            rnd(-1.0, 1.0),
            rnd(-1.0, 1.0),
        ]);
        let u = SVector::<f64, 2>::new(xr + rnd(-0.05, 0.05), r + rnd(-0.03, 0.03));
        let z = SVector::<f64, 8>::from_fn(|_, _| rnd(-1.0, 1.0));
        let (e1, e2) = fd_errors(&vi, &x, &u, &z);
        w1 = worst(w1, e1);
        w2 = worst(w2, e2);
    }
    println!(
        "crane FD check over 150 random cases: A/B {w1:.3e}, second order {w2:.3e} (bound 2e-6)"
    );
    assert!(w1 < 2e-6 && w2 < 2e-6);
}

//! The constant-Newton-block path of the midpoint VI (`Mechanics::CONSTANT_DYNAMIC_HESSIAN`):
//! the crane's declaration holds, and the cached path computes what the general path
//! computes for the same crane.

mod common;

use common::{amax, crane_step_in_newton_domain, proptest_config, rel_err, worst};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::mechanics::{Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, MidpointVI, PlanarCrane};

type V4 = SVector<f64, 4>;

/// The crane without the declaration: the integrator takes its general path.
struct GeneralCrane(PlanarCrane);

impl Mechanics<4, 2, 2, 1> for GeneralCrane {
    fn lagrangian(&self, q: &V4, v: &V4) -> f64 {
        self.0.lagrangian(q, v)
    }
    fn lagrangian_gradient(&self, q: &V4, v: &V4) -> PhaseGradient<4> {
        self.0.lagrangian_gradient(q, v)
    }
    fn lagrangian_hessian(&self, q: &V4, v: &V4) -> PhaseHessian<4> {
        self.0.lagrangian_hessian(q, v)
    }
    fn lagrangian_third(&self, q: &V4, v: &V4, cq: &V4, cv: &V4) -> PhaseHessian<4> {
        self.0.lagrangian_third(q, v, cq, cv)
    }
    fn force(&self, q: &V4, v: &V4) -> SVector<f64, 2> {
        self.0.force(q, v)
    }
    fn force_jacobian(&self, q: &V4, v: &V4) -> PhaseJacobian<2, 4> {
        self.0.force_jacobian(q, v)
    }
    fn force_hessian(&self, q: &V4, v: &V4, w: &SVector<f64, 2>) -> PhaseHessian<4> {
        self.0.force_hessian(q, v, w)
    }
    fn constraint(&self, q: &V4) -> SVector<f64, 1> {
        self.0.constraint(q)
    }
    fn constraint_jacobian(&self, q: &V4) -> SMatrix<f64, 1, 4> {
        self.0.constraint_jacobian(q)
    }
    fn constraint_hessian(&self, q: &V4, l: &SVector<f64, 1>) -> SMatrix<f64, 4, 4> {
        self.0.constraint_hessian(q, l)
    }
    fn constraint_third(&self, q: &V4, l: &SVector<f64, 1>, w: &V4) -> SMatrix<f64, 4, 4> {
        self.0.constraint_third(q, l, w)
    }
}

fn state(h0: f64, xr: f64, r: f64, th: f64, p: (f64, f64)) -> SVector<f64, 8> {
    SVector::from_column_slice(&[
        xr + r * th.sin(),
        h0 - r * th.cos(),
        xr,
        r,
        p.0,
        p.1,
        0.0,
        0.0,
    ])
}

proptest! {
    // 64 cases; about 7 % of the draws fall outside the Newton domain and are rejected.
    #![proptest_config(proptest_config(64, 24))]

    #[test]
    fn crane_newton_block_is_constant_and_both_paths_agree(
        mass in 0.03f64..0.5, damping in 0.0f64..0.2, h0 in 0.5f64..2.0,
        dt in 0.005f64..0.2,
        xr in -1.0f64..1.0, r in 0.3f64..2.0, th in -1.2f64..1.2,
        px in -0.3f64..0.3, py in -0.3f64..0.3,
        dxr in -0.05f64..0.05, dr in -0.03f64..0.03,
        qa in proptest::array::uniform2(-2.0f64..2.0),
        qb in proptest::array::uniform2(-2.0f64..2.0),
    ) {
        prop_assume!(
            crane_step_in_newton_domain(px.hypot(py) / mass, dxr.hypot(dr), dt, r),
            "the mass moves more than half a string length per step: Newton may not converge"
        );
        let crane = PlanarCrane::new(mass, 9.81, damping, h0).unwrap();
        let fast = CraneVI::new(crane, dt).unwrap();
        let general = MidpointVI::<_, 4, 2, 2, 1, 3, 8>::new(GeneralCrane(crane), dt).unwrap();
        let x = state(h0, xr, r, th, (px, py));
        let u = SVector::<f64, 2>::new(xr + dxr, r + dr);
        // The declaration: the dynamic block of the DEL Jacobian is the same everywhere.
        let ka = fast.del_jacobian(&x, &u, &SVector::from(qa)).fixed_view::<2, 2>(0, 0).into_owned();
        let kb = fast.del_jacobian(&x, &u, &SVector::from(qb)).fixed_view::<2, 2>(0, 0).into_owned();
        prop_assert_eq!(ka, kb);
        // Both paths: the same step, iterations, multipliers and derivatives.
        let (mut df, mut dg) = (MidpointStageData::default(), MidpointStageData::default());
        let xf = fast.step(&x, &u, &mut df).unwrap();
        let xg = general.step(&x, &u, &mut dg).unwrap();
        prop_assert_eq!(df.iterations(), dg.iterations());
        prop_assert!(amax(&(xf - xg)) < 1e-14);
        prop_assert!(amax(&(df.lambda() - dg.lambda())) < 1e-12 * df.lambda().amax().max(1.0));
        let (mut af, mut bf) = (SMatrix::zeros(), SMatrix::zeros());
        let (mut ag, mut bg) = (SMatrix::zeros(), SMatrix::zeros());
        fast.linearize(&x, &u, &df, &mut af, &mut bf).unwrap();
        general.linearize(&x, &u, &dg, &mut ag, &mut bg).unwrap();
        let e = worst(rel_err(&af, &ag), rel_err(&bf, &bg));
        prop_assert!(e < 1e-10, "A/B: {e:e}");
        // A new time step refactors the constant block.
        let fast2 = fast.with_dt(dt * 0.5).unwrap();
        let general2 = general.with_dt(dt * 0.5).unwrap();
        let xf2 = fast2.step(&x, &u, &mut df).unwrap();
        let xg2 = general2.step(&x, &u, &mut dg).unwrap();
        prop_assert_eq!(df.iterations(), dg.iterations());
        prop_assert!(amax(&(xf2 - xg2)) < 1e-14);
    }
}

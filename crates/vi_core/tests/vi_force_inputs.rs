//! Force inputs (`NF > 0`): the discrete input is `u = [u_f; ρ]` (forces first, as in
//! trep), the force acts at the midpoint on the `p_k` side, and the linearizations include
//! the force columns exactly.
//!
//! * A force-driven cart (a point mass on a line): its midpoint VI map is linear, and `A`,
//!   `B` are known in closed form.
//! * A cart carrying a pendulum of kinematic length, driven by two force inputs with a
//!   nonlinear actuator gain (every block of the force-input Hessian non-zero): exact
//!   derivatives against central finite differences, on both Newton paths (constant and
//!   general `K`).
//! * A system that declares `CONSTANT_DYNAMIC_HESSIAN` falsely is caught.

mod common;

use common::fd::fd_errors;

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::mechanics::{
    InputForceHessian, InputForceJacobian, Mechanics, PhaseGradient, PhaseHessian, PhaseJacobian,
};
use vi_core::{DiscreteSystem, MidpointStageData, MidpointVI};

/// The `Mechanics` methods of a one-configuration system without constraints whose force
/// is linear in `(q, q̇)`: zero force Hessian, no constraint rows.
macro_rules! linear_forces_no_constraints_1d {
    () => {
        fn force_hessian(
            &self,
            _q: &SVector<f64, 1>,
            _v: &SVector<f64, 1>,
            _w: &SVector<f64, 1>,
        ) -> PhaseHessian<1> {
            PhaseHessian::zeros()
        }
        fn constraint(&self, _q: &SVector<f64, 1>) -> SVector<f64, 0> {
            SVector::zeros()
        }
        fn constraint_jacobian(&self, _q: &SVector<f64, 1>) -> SMatrix<f64, 0, 1> {
            SMatrix::zeros()
        }
        fn constraint_hessian(
            &self,
            _q: &SVector<f64, 1>,
            _l: &SVector<f64, 0>,
        ) -> SMatrix<f64, 1, 1> {
            SMatrix::zeros()
        }
        fn constraint_third(
            &self,
            _q: &SVector<f64, 1>,
            _l: &SVector<f64, 0>,
            _w: &SVector<f64, 1>,
        ) -> SMatrix<f64, 1, 1> {
            SMatrix::zeros()
        }
    };
}

/// A point mass `m` on a line with viscous damping `c`, pushed by the force input `u`:
/// `L = ½ m q̇²`, `F = −c q̇ + u`. No constraint, no kinematic configuration.
#[derive(Debug, Clone, Copy)]
struct Cart {
    m: f64,
    c: f64,
}

impl Mechanics<1, 1, 0, 0, 1> for Cart {
    const CONSTANT_DYNAMIC_HESSIAN: bool = true;

    fn lagrangian(&self, _q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> f64 {
        0.5 * self.m * v[0] * v[0]
    }
    fn lagrangian_gradient(&self, _q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> PhaseGradient<1> {
        PhaseGradient {
            q: SVector::zeros(),
            v: SVector::<f64, 1>::new(self.m * v[0]),
        }
    }
    fn lagrangian_hessian(&self, _q: &SVector<f64, 1>, _v: &SVector<f64, 1>) -> PhaseHessian<1> {
        let mut h = PhaseHessian::zeros();
        h.vv[(0, 0)] = self.m;
        h
    }
    fn lagrangian_third(
        &self,
        _q: &SVector<f64, 1>,
        _v: &SVector<f64, 1>,
        _cq: &SVector<f64, 1>,
        _cv: &SVector<f64, 1>,
    ) -> PhaseHessian<1> {
        PhaseHessian::zeros()
    }
    fn force(&self, _q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(-self.c * v[0])
    }
    fn force_jacobian(&self, _q: &SVector<f64, 1>, _v: &SVector<f64, 1>) -> PhaseJacobian<1, 1> {
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::<f64, 1, 1>::new(-self.c),
        }
    }
    fn input_force(
        &self,
        _q: &SVector<f64, 1>,
        _v: &SVector<f64, 1>,
        uf: &SVector<f64, 1>,
    ) -> SVector<f64, 1> {
        *uf
    }
    fn input_force_jacobian(
        &self,
        _q: &SVector<f64, 1>,
        _v: &SVector<f64, 1>,
        _uf: &SVector<f64, 1>,
    ) -> InputForceJacobian<1, 1, 1> {
        let mut j = InputForceJacobian::zeros();
        j.u[(0, 0)] = 1.0;
        j
    }
    fn input_force_hessian(
        &self,
        _q: &SVector<f64, 1>,
        _v: &SVector<f64, 1>,
        _uf: &SVector<f64, 1>,
        _w: &SVector<f64, 1>,
    ) -> InputForceHessian<1, 1> {
        InputForceHessian::zeros()
    }
    linear_forces_no_constraints_1d!();
}

/// State `[q, p]`, input `[force]`.
type CartVI = MidpointVI<Cart, 1, 1, 0, 0, 1, 2, 1, 1>;

#[test]
fn force_driven_cart_has_the_closed_form_linear_map() {
    // p_k − m (q2 − q1)/Δt − c (q2 − q1) + Δt u = 0 and p_{k+1} = m (q2 − q1)/Δt give
    // q2 = q1 + β (p + Δt u), p2 = α (p + Δt u) with α = m/(m + cΔt), β = Δt/(m + cΔt).
    let (m, c) = (0.7, 0.3);
    for dt in [0.1, 0.02] {
        let vi = CartVI::new(Cart { m, c }, dt).unwrap();
        let (alpha, beta) = (m / (m + c * dt), dt / (m + c * dt));
        let a_exact = SMatrix::<f64, 2, 2>::new(1.0, beta, 0.0, alpha);
        let b_exact = SMatrix::<f64, 2, 1>::new(beta * dt, alpha * dt);
        let mut x = SVector::<f64, 2>::new(0.4, -0.2);
        let mut data = MidpointStageData::default();
        for k in 0..50 {
            let u = SVector::<f64, 1>::new((0.3 * k as f64).sin() * 2.0);
            let xn = vi.step(&x, &u, &mut data).unwrap();
            let expected = a_exact * x + b_exact * u;
            assert!(
                (xn - expected).amax() < 1e-13,
                "step {k}: {xn} vs {expected}"
            );
            // The map is linear: one Newton update reaches the root.
            assert_eq!(data.iterations(), 1);
            let mut a = SMatrix::<f64, 2, 2>::repeat(f64::NAN);
            let mut b = SMatrix::<f64, 2, 1>::repeat(f64::NAN);
            vi.linearize(&x, &u, &data, &mut a, &mut b).unwrap();
            assert!((a - a_exact).amax() < 1e-14, "A {a} vs {a_exact}");
            assert!((b - b_exact).amax() < 1e-14, "B {b} vs {b_exact}");
            let z = SVector::<f64, 2>::new(0.8, -1.3);
            let mut fxx = SMatrix::<f64, 2, 2>::repeat(f64::NAN);
            let mut fxu = SMatrix::<f64, 2, 1>::repeat(f64::NAN);
            let mut fuu = SMatrix::<f64, 1, 1>::repeat(f64::NAN);
            vi.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu)
                .unwrap();
            assert!(fxx.amax() < 1e-14 && fxu.amax() < 1e-14 && fuu.amax() < 1e-14);
            x = xn;
        }
    }
}

#[test]
fn a_constant_force_accelerates_the_undamped_cart_exactly() {
    // Without damping, from rest at q = 0, the step gives p_k = k Δt u (the impulse: the
    // force enters on the p_k side, p_{k+1} = p_k + Δt u) and q_k = Δt² u k (k + 1) / (2m).
    let (m, u0, dt) = (2.0, 0.6, 0.05);
    let vi = CartVI::new(Cart { m, c: 0.0 }, dt).unwrap();
    let u = SVector::<f64, 1>::new(u0);
    let xs = vi.rollout(&SVector::zeros(), &[u; 40]).unwrap();
    for (k, x) in xs.iter().enumerate() {
        let kf = k as f64;
        assert!((x[1] - kf * dt * u0).abs() < 1e-13, "p_{k} {}", x[1]);
        assert!(
            (x[0] - dt * dt * u0 * kf * (kf + 1.0) / (2.0 * m)).abs() < 1e-13,
            "q_{k} {}",
            x[0]
        );
    }
}

/// A cart (mass `MC`, damping `C`, position `xc`) carrying a pendulum mass `MP` at
/// `(xp, yp)` on a string of kinematic length `r` hinged at `(xc, 0)`; `q = (xc, xp, yp | r)`.
/// Two force inputs: `u1` on the cart through a nonlinear actuator gain, `u2` horizontally
/// on the pendulum mass with a height-dependent gain:
///
/// * `F_u = ((1 + a cos(xp − xc)) u1 + b ẋc u1², (1 + e yp) u2, 0)`.
///
/// With `LINEAR` the gains are constant (`a = b = e = 0`), `K` is constant and declared so.
#[derive(Debug, Clone, Copy)]
struct CartPendulum<const LINEAR: bool>;

const MC: f64 = 1.0;
const MP: f64 = 0.3;
const G: f64 = 9.81;
const C: f64 = 0.1;

impl<const LINEAR: bool> CartPendulum<LINEAR> {
    fn gains(&self) -> (f64, f64, f64) {
        if LINEAR {
            (0.0, 0.0, 0.0)
        } else {
            (0.3, 0.1, 0.2)
        }
    }
}

impl<const LINEAR: bool> Mechanics<4, 3, 1, 1, 2> for CartPendulum<LINEAR> {
    const CONSTANT_DYNAMIC_HESSIAN: bool = LINEAR;

    fn kinematic_in_domain(&self, qk: &SVector<f64, 1>) -> bool {
        qk[0] > 0.0
    }
    fn lagrangian(&self, q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> f64 {
        0.5 * MC * v[0] * v[0] + 0.5 * MP * (v[1] * v[1] + v[2] * v[2]) - MP * G * q[2]
    }
    fn lagrangian_gradient(&self, _q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> PhaseGradient<4> {
        PhaseGradient {
            q: SVector::<f64, 4>::new(0.0, 0.0, -MP * G, 0.0),
            v: SVector::<f64, 4>::new(MC * v[0], MP * v[1], MP * v[2], 0.0),
        }
    }
    fn lagrangian_hessian(&self, _q: &SVector<f64, 4>, _v: &SVector<f64, 4>) -> PhaseHessian<4> {
        let mut h = PhaseHessian::zeros();
        h.vv[(0, 0)] = MC;
        h.vv[(1, 1)] = MP;
        h.vv[(2, 2)] = MP;
        h
    }
    fn lagrangian_third(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
        _cq: &SVector<f64, 4>,
        _cv: &SVector<f64, 4>,
    ) -> PhaseHessian<4> {
        PhaseHessian::zeros()
    }
    fn force(&self, _q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(-C * v[0], 0.0, 0.0)
    }
    fn force_jacobian(&self, _q: &SVector<f64, 4>, _v: &SVector<f64, 4>) -> PhaseJacobian<3, 4> {
        let mut j = PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::zeros(),
        };
        j.v[(0, 0)] = -C;
        j
    }
    fn force_hessian(
        &self,
        _q: &SVector<f64, 4>,
        _v: &SVector<f64, 4>,
        _w: &SVector<f64, 3>,
    ) -> PhaseHessian<4> {
        PhaseHessian::zeros()
    }
    fn input_force(
        &self,
        q: &SVector<f64, 4>,
        v: &SVector<f64, 4>,
        uf: &SVector<f64, 2>,
    ) -> SVector<f64, 3> {
        let (a, b, e) = self.gains();
        let d = q[1] - q[0];
        SVector::<f64, 3>::new(
            (1.0 + a * d.cos()) * uf[0] + b * v[0] * uf[0] * uf[0],
            (1.0 + e * q[2]) * uf[1],
            0.0,
        )
    }
    fn input_force_jacobian(
        &self,
        q: &SVector<f64, 4>,
        v: &SVector<f64, 4>,
        uf: &SVector<f64, 2>,
    ) -> InputForceJacobian<3, 4, 2> {
        let (a, b, e) = self.gains();
        let d = q[1] - q[0];
        let mut j = InputForceJacobian::zeros();
        j.q[(0, 0)] = a * d.sin() * uf[0];
        j.q[(0, 1)] = -a * d.sin() * uf[0];
        j.v[(0, 0)] = b * uf[0] * uf[0];
        j.u[(0, 0)] = 1.0 + a * d.cos() + 2.0 * b * v[0] * uf[0];
        j.q[(1, 2)] = e * uf[1];
        j.u[(1, 1)] = 1.0 + e * q[2];
        j
    }
    fn input_force_hessian(
        &self,
        q: &SVector<f64, 4>,
        v: &SVector<f64, 4>,
        uf: &SVector<f64, 2>,
        w: &SVector<f64, 3>,
    ) -> InputForceHessian<4, 2> {
        let (a, b, e) = self.gains();
        let d = q[1] - q[0];
        let mut h = InputForceHessian::zeros();
        let cu = w[0] * a * d.cos() * uf[0];
        h.phase.qq[(0, 0)] = -cu;
        h.phase.qq[(1, 1)] = -cu;
        h.phase.qq[(0, 1)] = cu;
        h.phase.qq[(1, 0)] = cu;
        h.qu[(0, 0)] = w[0] * a * d.sin();
        h.qu[(1, 0)] = -w[0] * a * d.sin();
        h.qu[(2, 1)] = w[1] * e;
        h.vu[(0, 0)] = 2.0 * w[0] * b * uf[0];
        h.uu[(0, 0)] = 2.0 * w[0] * b * v[0];
        h
    }
    fn constraint(&self, q: &SVector<f64, 4>) -> SVector<f64, 1> {
        let d = q[1] - q[0];
        SVector::<f64, 1>::new(d * d + q[2] * q[2] - q[3] * q[3])
    }
    fn constraint_jacobian(&self, q: &SVector<f64, 4>) -> SMatrix<f64, 1, 4> {
        let d = q[1] - q[0];
        SMatrix::<f64, 1, 4>::new(-2.0 * d, 2.0 * d, 2.0 * q[2], -2.0 * q[3])
    }
    fn constraint_hessian(&self, _q: &SVector<f64, 4>, l: &SVector<f64, 1>) -> SMatrix<f64, 4, 4> {
        let l2 = 2.0 * l[0];
        #[rustfmt::skip]
        let h = SMatrix::<f64, 4, 4>::new(
             l2, -l2, 0.0, 0.0,
            -l2,  l2, 0.0, 0.0,
            0.0, 0.0,  l2, 0.0,
            0.0, 0.0, 0.0, -l2,
        );
        h
    }
    fn constraint_third(
        &self,
        _q: &SVector<f64, 4>,
        _l: &SVector<f64, 1>,
        _w: &SVector<f64, 4>,
    ) -> SMatrix<f64, 4, 4> {
        SMatrix::zeros()
    }
}

/// State `[xc, xp, yp, r, pc, pxp, pyp, vr]`, input `[u1, u2, r(k+1)]`.
type CartPendulumVI<const LINEAR: bool> = MidpointVI<CartPendulum<LINEAR>, 4, 3, 1, 1, 4, 8, 2, 3>;

const DTS: [f64; 3] = [0.1, 1.0 / 30.0, 0.01];

#[allow(clippy::too_many_arguments)]
fn cart_pendulum_case(
    xc: f64,
    r: f64,
    theta: f64,
    vc: f64,
    vx: f64,
    vy: f64,
    vr: f64,
) -> SVector<f64, 8> {
    SVector::<f64, 8>::from_column_slice(&[
        xc,
        xc + r * theta.sin(),
        -r * theta.cos(),
        r,
        MC * vc,
        MP * vx,
        MP * vy,
        vr,
    ])
}

proptest! {
    #![proptest_config(common::proptest_config(64, 32))]

    #[test]
    fn force_driven_cart_pendulum_derivatives_match_finite_differences(
        linear in proptest::bool::ANY, dti in 0usize..3,
        xc in -1.0f64..1.0, r in 0.3f64..2.0, theta in -1.2f64..1.2,
        vc in -1.0f64..1.0, vx in -1.0f64..1.0, vy in -1.0f64..1.0, vr in -1.0f64..1.0,
        u1 in -2.0f64..2.0, u2 in -1.0f64..1.0, dr in -0.03f64..0.03,
        zs in proptest::array::uniform8(-1.0f64..1.0),
    ) {
        let dt = DTS[dti];
        // The pendulum mass relative to the hinge moves at most half a string length.
        prop_assume!(
            common::crane_step_in_newton_domain((vx - vc).hypot(vy), dr.abs() + vc.abs() * dt, dt, r),
            "the pendulum moves more than half a string length per step"
        );
        let x = cart_pendulum_case(xc, r, theta, vc, vx, vy, vr);
        let u = SVector::<f64, 3>::new(u1, u2, r + dr);
        let z = SVector::<f64, 8>::from_column_slice(&zs);
        let (e1, e2) = if linear {
            let vi = CartPendulumVI::<true>::new(CartPendulum, dt).unwrap()
                .with_tolerance(1e-13).unwrap().with_constraint_tolerance(1e-13).unwrap();
            fd_errors(&vi, &x, &u, &z)
        } else {
            let vi = CartPendulumVI::<false>::new(CartPendulum, dt).unwrap()
                .with_tolerance(1e-13).unwrap().with_constraint_tolerance(1e-13).unwrap();
            fd_errors(&vi, &x, &u, &z)
        };
        prop_assert!(e1 < 2e-6, "A/B FD error {e1:e}");
        prop_assert!(e2 < 2e-6, "second-order FD error {e2:e}");
    }
}

#[test]
fn force_columns_respond_and_kinematic_columns_are_structural() {
    // The force columns of B are the response to a push (so the FD check is not vacuous),
    // and the kinematic input keeps its structural rows.
    let dt = 0.05;
    let vi = CartPendulumVI::<false>::new(CartPendulum, dt).unwrap();
    let x = cart_pendulum_case(0.2, 0.8, 0.3, 0.1, -0.2, 0.1, 0.0);
    let u = SVector::<f64, 3>::new(0.5, -0.4, 0.8);
    let mut data = MidpointStageData::default();
    vi.step(&x, &u, &mut data).unwrap();
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SMatrix::<f64, 8, 3>::zeros();
    vi.linearize(&x, &u, &data, &mut a, &mut b).unwrap();
    // Pushing the cart forward moves it (and its momentum) forward; so does u2 the mass.
    assert!(b[(0, 0)] > 0.0 && b[(4, 0)] > 0.0, "{b}");
    assert!(b[(1, 1)] > 0.0, "{b}");
    // Kinematic rows: r(k+1) = u[2], v_r = (u[2] − r)/Δt.
    assert_eq!(b[(3, 2)], 1.0);
    assert_eq!(b[(7, 2)], 1.0 / dt);
    assert_eq!(
        (b[(3, 0)], b[(3, 1)], b[(7, 0)], b[(7, 1)]),
        (0.0, 0.0, 0.0, 0.0)
    );
    // In the domain: r > 0 only (forces are free).
    assert!(vi.input_in_domain(&SVector::<f64, 3>::new(-1e3, 1e3, 0.5)));
    assert!(!vi.input_in_domain(&SVector::<f64, 3>::new(0.0, 0.0, -0.5)));
}

/// A 1-D system whose mass grows with the configuration, `L = ½ (1 + q²) q̇²`, declared
/// (falsely) to have a constant dynamic Hessian.
#[derive(Debug, Clone, Copy)]
struct LyingMass;

impl Mechanics<1, 1, 0, 0> for LyingMass {
    const CONSTANT_DYNAMIC_HESSIAN: bool = true;

    fn lagrangian(&self, q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> f64 {
        0.5 * (1.0 + q[0] * q[0]) * v[0] * v[0]
    }
    fn lagrangian_gradient(&self, q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> PhaseGradient<1> {
        PhaseGradient {
            q: SVector::<f64, 1>::new(q[0] * v[0] * v[0]),
            v: SVector::<f64, 1>::new((1.0 + q[0] * q[0]) * v[0]),
        }
    }
    fn lagrangian_hessian(&self, q: &SVector<f64, 1>, v: &SVector<f64, 1>) -> PhaseHessian<1> {
        PhaseHessian {
            qq: SMatrix::<f64, 1, 1>::new(v[0] * v[0]),
            qv: SMatrix::<f64, 1, 1>::new(2.0 * q[0] * v[0]),
            vv: SMatrix::<f64, 1, 1>::new(1.0 + q[0] * q[0]),
        }
    }
    fn lagrangian_third(
        &self,
        _q: &SVector<f64, 1>,
        _v: &SVector<f64, 1>,
        _cq: &SVector<f64, 1>,
        _cv: &SVector<f64, 1>,
    ) -> PhaseHessian<1> {
        unimplemented!("not needed by the step")
    }
    fn force(&self, _q: &SVector<f64, 1>, _v: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::zeros()
    }
    fn force_jacobian(&self, _q: &SVector<f64, 1>, _v: &SVector<f64, 1>) -> PhaseJacobian<1, 1> {
        PhaseJacobian {
            q: SMatrix::zeros(),
            v: SMatrix::zeros(),
        }
    }
    linear_forces_no_constraints_1d!();
}

type LyingVI = MidpointVI<LyingMass, 1, 1, 0, 0, 1, 2>;

#[test]
fn a_false_constant_hessian_declaration_is_detected() {
    // The check itself (in every build): K at q = 1 is not the K at q = 0.
    let vi = LyingVI::new(LyingMass, 0.1).unwrap();
    let u = SVector::<f64, 0>::zeros();
    let x = SVector::<f64, 2>::new(1.0, 0.3);
    assert!(!vi.constant_dynamic_hessian_holds(&x, &u, &SVector::<f64, 1>::new(1.05)));
    assert!(vi.constant_dynamic_hessian_holds(&SVector::zeros(), &u, &SVector::<f64, 1>::zeros()));
    // The true declarations hold away from the origin.
    let cart = CartVI::new(Cart { m: 0.7, c: 0.3 }, 0.1).unwrap();
    assert!(cart.constant_dynamic_hessian_holds(
        &SVector::<f64, 2>::new(3.0, -1.0),
        &SVector::<f64, 1>::new(2.0),
        &SVector::<f64, 1>::new(2.9)
    ));
    let spatial = vi_core::SpatialCraneVI::new(vi_core::SpatialCrane::SEED, 0.1).unwrap();
    let xs = SVector::<f64, 12>::from_fn(|i, _| 0.1 * i as f64 + 0.05);
    assert!(spatial.constant_dynamic_hessian_holds(
        &xs,
        &SVector::<f64, 3>::new(0.3, 0.4, 0.9),
        &SVector::<f64, 3>::new(0.2, -0.1, 0.3)
    ));
}

/// Debug builds check the declaration at every step's root: the lying system's step panics
/// (release builds skip the check; `cargo test` without `--release` runs this).
#[test]
#[cfg_attr(
    not(debug_assertions),
    ignore = "the check is a debug assertion: run without --release"
)]
#[should_panic(expected = "CONSTANT_DYNAMIC_HESSIAN")]
fn a_false_constant_hessian_declaration_panics_in_debug_builds() {
    let vi = LyingVI::new(LyingMass, 0.1).unwrap();
    let mut data = MidpointStageData::default();
    let _ = vi.step(
        &SVector::<f64, 2>::new(1.0, 0.3),
        &SVector::<f64, 0>::zeros(),
        &mut data,
    );
}

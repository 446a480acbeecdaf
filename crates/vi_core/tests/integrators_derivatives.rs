//! Finite-difference checks of the explicit integrators' exact first and second
//! derivatives (RK4 and Euler, several substep counts, random crane parameters and states
//! drawn with a fixed seed) and of the output map's Jacobian and contracted Hessian.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use vi_core::integrators::{ExplicitEuler, OutputMap, Rk4};
use vi_core::{CraneVI, DiscreteSystem, PlanarCrane};

/// Max over entries of |a − b| / max(1, |b|).
fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// (error of A, B vs central differences of f; error of fxx, fxu, fuu vs central
/// differences of Aᵀz, Bᵀz). Outputs start NaN so every entry must be written.
fn fd_errors<S: DiscreteSystem<6, 2>>(
    s: &S,
    x: &SVector<f64, 6>,
    u: &SVector<f64, 2>,
    z: &SVector<f64, 6>,
) -> (f64, f64) {
    let mut d = S::StageData::default();
    s.step(x, u, &mut d).expect("step");
    let lin = |x: &SVector<f64, 6>, u: &SVector<f64, 2>| {
        let mut a = SMatrix::<f64, 6, 6>::repeat(f64::NAN);
        let mut b = SMatrix::<f64, 6, 2>::repeat(f64::NAN);
        let mut dd = S::StageData::default();
        s.step(x, u, &mut dd).unwrap();
        s.linearize(x, u, &dd, &mut a, &mut b).unwrap();
        (a, b)
    };
    let f = |x: &SVector<f64, 6>, u: &SVector<f64, 2>| {
        s.step(x, u, &mut S::StageData::default()).unwrap()
    };
    let (a, b) = lin(x, u);
    let mut fxx = SMatrix::<f64, 6, 6>::repeat(f64::NAN);
    let mut fxu = SMatrix::<f64, 6, 2>::repeat(f64::NAN);
    let mut fuu = SMatrix::<f64, 2, 2>::repeat(f64::NAN);
    s.second_order(x, u, &d, z, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();

    let (h1, h2) = (1e-6, 1e-5);
    let mut a_fd = SMatrix::<f64, 6, 6>::zeros();
    let mut b_fd = SMatrix::<f64, 6, 2>::zeros();
    let mut fxx_fd = SMatrix::<f64, 6, 6>::zeros();
    let mut fux_fd = SMatrix::<f64, 2, 6>::zeros();
    let mut fuu_fd = SMatrix::<f64, 2, 2>::zeros();
    for j in 0..8 {
        let (mut xp, mut up) = (*x, *u);
        let (mut xm, mut um) = (*x, *u);
        let (mut xp2, mut up2) = (*x, *u);
        let (mut xm2, mut um2) = (*x, *u);
        if j < 6 {
            xp[j] += h1;
            xm[j] -= h1;
            xp2[j] += h2;
            xm2[j] -= h2;
        } else {
            up[j - 6] += h1;
            um[j - 6] -= h1;
            up2[j - 6] += h2;
            um2[j - 6] -= h2;
        }
        let col = (f(&xp, &up) - f(&xm, &um)) / (2.0 * h1);
        let (ap, bp) = lin(&xp2, &up2);
        let (am, bm) = lin(&xm2, &um2);
        // Column j of ∂(Aᵀz)/∂· is row j of the Hessian block.
        let ga = (ap.transpose() * z - am.transpose() * z) / (2.0 * h2);
        let gb = (bp.transpose() * z - bm.transpose() * z) / (2.0 * h2);
        if j < 6 {
            a_fd.set_column(j, &col);
            fxx_fd.set_column(j, &ga);
            fux_fd.set_column(j, &gb);
        } else {
            b_fd.set_column(j - 6, &col);
            fuu_fd.set_column(j - 6, &gb);
        }
    }
    let e1 = rel(&a, &a_fd).max(rel(&b, &b_fd));
    // fxu is ∂²(z·f)/∂x∂u: the x-derivative of Bᵀz, i.e. fux_fdᵀ.
    let e2 = rel(&fxx, &fxx_fd)
        .max(rel(&fxu, &fux_fd.transpose()))
        .max(rel(&fuu, &fuu_fd));
    (e1, e2)
}

fn output_fd_errors<O: OutputMap<6, 8>>(
    o: &O,
    x: &SVector<f64, 6>,
    w: &SVector<f64, 8>,
) -> (f64, f64) {
    let jac = o.output_jacobian(x);
    let hess = o.output_hessian_contracted(x, w);
    let (h1, h2) = (1e-6, 1e-5);
    let mut jac_fd = SMatrix::<f64, 8, 6>::zeros();
    let mut hess_fd = SMatrix::<f64, 6, 6>::zeros();
    for j in 0..6 {
        let mut e = SVector::<f64, 6>::zeros();
        e[j] = h1;
        jac_fd.set_column(j, &((o.output(&(x + e)) - o.output(&(x - e))) / (2.0 * h1)));
        e[j] = h2;
        let g = |x: &SVector<f64, 6>| o.output_jacobian(x).transpose() * w;
        hess_fd.set_column(j, &((g(&(x + e)) - g(&(x - e))) / (2.0 * h2)));
    }
    (rel(&jac, &jac_fd), rel(&hess, &hess_fd))
}

type Lin = (SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>);

/// Max relative differences of (A, B) and of the full Hessian of z·f over (x, u).
fn analytic_vs_dual<S: DiscreteSystem<6, 2>>(
    s: &S,
    x: &SVector<f64, 6>,
    u: &SVector<f64, 2>,
    z: &SVector<f64, 6>,
    lin_dual: impl Fn(&SVector<f64, 6>, &SVector<f64, 2>) -> Lin,
    hess_dual: impl Fn(&SVector<f64, 6>, &SVector<f64, 2>, &SVector<f64, 6>) -> SMatrix<f64, 8, 8>,
) -> (f64, f64) {
    let mut d = S::StageData::default();
    s.step(x, u, &mut d).unwrap();
    let mut a = SMatrix::<f64, 6, 6>::repeat(f64::NAN);
    let mut b = SMatrix::<f64, 6, 2>::repeat(f64::NAN);
    s.linearize(x, u, &d, &mut a, &mut b).unwrap();
    let mut fxx = SMatrix::<f64, 6, 6>::repeat(f64::NAN);
    let mut fxu = SMatrix::<f64, 6, 2>::repeat(f64::NAN);
    let mut fuu = SMatrix::<f64, 2, 2>::repeat(f64::NAN);
    s.second_order(x, u, &d, z, &mut fxx, &mut fxu, &mut fuu)
        .unwrap();
    let (ad, bd) = lin_dual(x, u);
    let hd = hess_dual(x, u, z);
    let mut h = SMatrix::<f64, 8, 8>::zeros();
    h.fixed_view_mut::<6, 6>(0, 0).copy_from(&fxx);
    h.fixed_view_mut::<6, 2>(0, 6).copy_from(&fxu);
    h.fixed_view_mut::<2, 6>(6, 0).copy_from(&fxu.transpose());
    h.fixed_view_mut::<2, 2>(6, 6).copy_from(&fuu);
    (rel(&a, &ad).max(rel(&b, &bd)), rel(&h, &hd))
}

prop_compose! {
    /// A crane, a period, a state and an input with a positive string length over the
    /// period, and a costate.
    fn case()(
        mass in 0.05..2.0f64,
        gravity in 5.0..15.0f64,
        damping in 0.0..0.5f64,
        height in 0.5..2.0f64,
        dt in 0.02..0.2f64,
        th in -1.2..1.2f64,
        om in -3.0..3.0f64,
        xr in -1.0..1.0f64,
        r in 0.3..1.5f64,
        vx in -1.5..1.5f64,
        vr in -1.0..1.0f64,
        dxr in -1.5..1.5f64,
        dr in -1.0..1.0f64,
        z in proptest::array::uniform6(-1.0..1.0f64),
    ) -> (PlanarCrane, f64, SVector<f64, 6>, SVector<f64, 2>, SVector<f64, 6>) {
        let crane = PlanarCrane::new(mass, gravity, damping, height).unwrap();
        let x = SVector::<f64, 6>::new(th, om, xr, r, vx, vr);
        let u = SVector::<f64, 2>::new(xr + dxr * dt, r + dr * dt);
        (crane, dt, x, u, SVector::from(z))
    }
}

fn config() -> Config {
    Config {
        cases: 48,
        rng_seed: RngSeed::Fixed(16),
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn rk4_derivatives_match_finite_differences(
        (crane, dt, x, u, z) in case(),
        substeps in 1usize..4,
    ) {
        let rk = Rk4::new(crane, dt, substeps).unwrap();
        let (e1, e2) = fd_errors(&rk, &x, &u, &z);
        prop_assert!(e1 < 1e-7, "A, B vs FD: {e1:e}");
        prop_assert!(e2 < 1e-6, "Hessians vs FD: {e2:e}");
    }

    #[test]
    fn euler_derivatives_match_finite_differences(
        (crane, dt, x, u, z) in case(),
        substeps in 1usize..4,
    ) {
        let eu = ExplicitEuler::new(crane, dt, substeps).unwrap();
        let (e1, e2) = fd_errors(&eu, &x, &u, &z);
        prop_assert!(e1 < 1e-7, "A, B vs FD: {e1:e}");
        prop_assert!(e2 < 1e-6, "Hessians vs FD: {e2:e}");
    }

    /// The analytic chain rule through the stages equals dual-number differentiation of
    /// the same stages (`num-dual`) to round-off.
    #[test]
    fn analytic_derivatives_equal_dual_numbers(
        (crane, dt, x, u, z) in case(),
        substeps in 1usize..8,
    ) {
        let rk = Rk4::new(crane, dt, substeps).unwrap();
        let eu = ExplicitEuler::new(crane, dt, substeps).unwrap();
        let (e_rk1, e_rk2) = analytic_vs_dual(&rk, &x, &u, &z, |x, u| rk.linearize_dual(x, u), |x, u, z| rk.second_order_dual(x, u, z));
        let (e_eu1, e_eu2) = analytic_vs_dual(&eu, &x, &u, &z, |x, u| eu.linearize_dual(x, u), |x, u, z| eu.second_order_dual(x, u, z));
        prop_assert!(e_rk1 < 1e-12 && e_eu1 < 1e-12, "A, B: {e_rk1:e} {e_eu1:e}");
        prop_assert!(e_rk2 < 1e-11 && e_eu2 < 1e-11, "Hessians: {e_rk2:e} {e_eu2:e}");
    }

    #[test]
    fn output_map_derivatives_match_finite_differences(
        (crane, dt, x, _u, _z) in case(),
        w in proptest::array::uniform8(-1.0..1.0f64),
    ) {
        let rk = Rk4::new(crane, dt, 1).unwrap();
        let (ej, eh) = output_fd_errors(&rk, &x, &SVector::from(w));
        prop_assert!(ej < 1e-8, "output Jacobian vs FD: {ej:e}");
        prop_assert!(eh < 1e-7, "output Hessian vs FD: {eh:e}");
    }
}

/// The output is the mass position and momentum of the harness's convention, checked at a
/// hand-computed state.
#[test]
fn output_map_at_a_known_state() {
    let crane = PlanarCrane::new(0.5, 9.81, 0.0, 1.2).unwrap();
    let rk = Rk4::new(crane, 0.1, 1).unwrap();
    let th = std::f64::consts::FRAC_PI_6;
    let (om, xr, r, vx, vr) = (0.4, 0.3, 0.8, -0.2, 0.1);
    let y = rk.output(&SVector::<f64, 6>::new(th, om, xr, r, vx, vr));
    let (s, c) = (0.5, 3f64.sqrt() / 2.0);
    let expect = [
        xr + r * s,
        1.2 - r * c,
        xr,
        r,
        0.5 * (vx + vr * s + r * c * om),
        0.5 * (-vr * c + r * s * om),
        vx,
        vr,
    ];
    for (a, b) in y.iter().zip(expect) {
        assert!((a - b).abs() < 1e-15, "{y:?} vs {expect:?}");
    }
}

/// The VI's state is its output: identity Jacobian, no curvature.
#[test]
fn vi_output_map_is_the_identity() {
    let vi = CraneVI::new(PlanarCrane::SEED, 0.1).unwrap();
    let x = SVector::<f64, 8>::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    assert_eq!(vi.output(&x), x);
    assert_eq!(vi.output_jacobian(&x), SMatrix::<f64, 8, 8>::identity());
    assert_eq!(
        vi.output_hessian_contracted(&x, &x),
        SMatrix::<f64, 8, 8>::zeros()
    );
}

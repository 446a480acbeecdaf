//! The spatial crane: restricted to the plane `y = 0` it is the planar crane to round-off
//! (steps, A/B, second-order terms, Newton iteration counts); its exact derivatives match
//! central finite differences; without damping and with the robot at rest its energy error
//! stays bounded and its angular momentum about the robot's vertical axis is conserved.

mod common;

use common::fd::fd_errors;
use common::{rel_err, worst};

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::{
    CraneVI, DiscreteSystem, Mechanics, MidpointStageData, PlanarCrane, SpatialCrane,
    SpatialCraneVI,
};

const DTS: [f64; 3] = [0.1, 1.0 / 30.0, 0.01];

/// Planar state index -> spatial state index: q (xm, ym->zm, xr, r), p (pxm, pym->pzm),
/// kinematic velocities (vxr, vr).
const X_MAP: [usize; 8] = [0, 2, 3, 5, 6, 8, 9, 11];
/// Planar input index -> spatial input index: (xr, r).
const U_MAP: [usize; 2] = [0, 2];
/// The spatial state indices that the plane y = 0 sets to zero.
const Y_IDX: [usize; 4] = [1, 4, 7, 10];

fn embed_x(xp: &SVector<f64, 8>) -> SVector<f64, 12> {
    let mut x = SVector::<f64, 12>::zeros();
    for (i, &j) in X_MAP.iter().enumerate() {
        x[j] = xp[i];
    }
    x
}

fn embed_u(up: &SVector<f64, 2>) -> SVector<f64, 3> {
    SVector::<f64, 3>::new(up[0], 0.0, up[1])
}

/// The planar sub-block of a spatial matrix.
fn restrict<const R: usize, const C: usize, const RS: usize, const CS: usize>(
    m: &SMatrix<f64, RS, CS>,
    rows: &[usize; R],
    cols: &[usize; C],
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| m[(rows[i], cols[j])])
}

struct Derivs<const NX: usize, const NU: usize> {
    f: SVector<f64, NX>,
    iterations: usize,
    a: SMatrix<f64, NX, NX>,
    b: SMatrix<f64, NX, NU>,
    fxx: SMatrix<f64, NX, NX>,
    fxu: SMatrix<f64, NX, NU>,
    fuu: SMatrix<f64, NU, NU>,
}

fn derivs<S, const NQ: usize, const NC: usize, const NX: usize, const NU: usize>(
    s: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    z: &SVector<f64, NX>,
) -> Derivs<NX, NU>
where
    S: DiscreteSystem<NX, NU, StageData = MidpointStageData<NQ, NC>>,
{
    let mut data = MidpointStageData::default();
    let f = s.step(x, u, &mut data).expect("step");
    let mut d = Derivs {
        f,
        iterations: data.iterations(),
        a: SMatrix::repeat(f64::NAN),
        b: SMatrix::repeat(f64::NAN),
        fxx: SMatrix::repeat(f64::NAN),
        fxu: SMatrix::repeat(f64::NAN),
        fuu: SMatrix::repeat(f64::NAN),
    };
    s.linearize(x, u, &data, &mut d.a, &mut d.b).unwrap();
    s.second_order(x, u, &data, z, &mut d.fxx, &mut d.fxu, &mut d.fuu)
        .unwrap();
    d
}

/// The worst relative difference (max |a − b| / max(1, |b|)) between the spatial crane's
/// step and derivatives restricted to y = 0 and the planar crane's.
#[allow(clippy::too_many_arguments)]
fn embedding_error(
    mass: f64,
    gravity: f64,
    damping: f64,
    h0: f64,
    dt: f64,
    xp: &SVector<f64, 8>,
    up: &SVector<f64, 2>,
    zs: &SVector<f64, 12>,
) -> f64 {
    let planar = CraneVI::new(PlanarCrane::new(mass, gravity, damping, h0).unwrap(), dt).unwrap();
    let spatial =
        SpatialCraneVI::new(SpatialCrane::new(mass, gravity, damping, h0).unwrap(), dt).unwrap();
    let zp = SVector::<f64, 8>::from_fn(|i, _| zs[X_MAP[i]]);
    let p = derivs(&planar, xp, up, &zp);
    let s = derivs(&spatial, &embed_x(xp), &embed_u(up), zs);
    assert_eq!(p.iterations, s.iterations, "Newton iteration counts");
    // The motion stays in the plane exactly.
    for i in Y_IDX {
        assert_eq!(s.f[i], 0.0, "y component {i} of the next state");
    }
    let fp = SVector::<f64, 8>::from_fn(|i, _| s.f[X_MAP[i]]);
    [
        rel_err(&restrict(&s.a, &X_MAP, &X_MAP), &p.a),
        rel_err(&restrict(&s.b, &X_MAP, &U_MAP), &p.b),
        rel_err(&restrict(&s.fxx, &X_MAP, &X_MAP), &p.fxx),
        rel_err(&restrict(&s.fxu, &X_MAP, &U_MAP), &p.fxu),
        rel_err(&restrict(&s.fuu, &U_MAP, &U_MAP), &p.fuu),
    ]
    .into_iter()
    .fold(rel_err(&fp, &p.f), worst)
}

/// A planar crane state with the string at angle `theta` from the vertical.
#[allow(clippy::too_many_arguments)]
fn planar_state(
    mass: f64,
    h0: f64,
    xr: f64,
    r: f64,
    theta: f64,
    vx: f64,
    vy: f64,
    vk: (f64, f64),
) -> SVector<f64, 8> {
    SVector::<f64, 8>::from_column_slice(&[
        xr + r * theta.sin(),
        h0 - r * theta.cos(),
        xr,
        r,
        mass * vx,
        mass * vy,
        vk.0,
        vk.1,
    ])
}

proptest! {
    #![proptest_config(common::proptest_config(64, 32))]

    #[test]
    fn restricted_to_a_vertical_plane_it_is_the_planar_crane(
        mass in 0.03f64..0.5, gravity in 5.0f64..15.0, damping in 0.0f64..0.2,
        h0 in 0.5f64..2.0, dti in 0usize..3,
        xr in -1.0f64..1.0, r in 0.3f64..2.0, theta in -1.2f64..1.2,
        vx in -1.5f64..1.5, vy in -1.0f64..1.0, vk0 in -1.0f64..1.0, vk1 in -1.0f64..1.0,
        dxr in -0.05f64..0.05, dr in -0.03f64..0.03,
        zs in proptest::array::uniform12(-1.0f64..1.0),
    ) {
        let dt = DTS[dti];
        prop_assume!(
            common::crane_step_in_newton_domain(vx.hypot(vy), dxr.hypot(dr), dt, r),
            "the mass moves more than half a string length per step: Newton may not converge"
        );
        let xp = planar_state(mass, h0, xr, r, theta, vx, vy, (vk0, vk1));
        let up = SVector::<f64, 2>::new(xr + dxr, r + dr);
        let e = embedding_error(mass, gravity, damping, h0, dt, &xp, &up, &SVector::from(zs));
        prop_assert!(e <= 1e-12, "spatial vs planar {e:e}");
    }

    #[test]
    fn spatial_crane_derivatives_match_finite_differences(
        mass in 0.03f64..0.5, gravity in 5.0f64..15.0, damping in 0.0f64..0.2,
        h0 in 0.5f64..2.0, dti in 0usize..3,
        xr in -1.0f64..1.0, yr in -1.0f64..1.0, r in 0.3f64..2.0,
        theta in -1.2f64..1.2, phi in 0.0f64..std::f64::consts::TAU,
        vm in proptest::array::uniform3(-1.0f64..1.0),
        vk in proptest::array::uniform3(-1.0f64..1.0),
        du in proptest::array::uniform3(-0.04f64..0.04),
        zs in proptest::array::uniform12(-1.0f64..1.0),
    ) {
        let dt = DTS[dti];
        let speed = SVector::from(vm).norm();
        let dun = SVector::from(du).norm();
        prop_assume!(
            common::crane_step_in_newton_domain(speed, dun, dt, r),
            "the mass moves more than half a string length per step: Newton may not converge"
        );
        let crane = SpatialCrane::new(mass, gravity, damping, h0).unwrap();
        let vi = SpatialCraneVI::new(crane, dt).unwrap()
            .with_tolerance(1e-13).unwrap()
            .with_constraint_tolerance(1e-13).unwrap();
        let (st, ct) = theta.sin_cos();
        let x = SVector::<f64, 12>::from_column_slice(&[
            xr + r * st * phi.cos(), yr + r * st * phi.sin(), h0 - r * ct, xr, yr, r,
            mass * vm[0], mass * vm[1], mass * vm[2], vk[0], vk[1], vk[2],
        ]);
        let u = SVector::<f64, 3>::new(xr + du[0], yr + du[1], r + du[2]);
        let (e1, e2) = fd_errors(&vi, &x, &u, &SVector::from(zs));
        prop_assert!(e1 < 2e-6, "A/B FD error {e1:e}");
        prop_assert!(e2 < 2e-6, "second-order FD error {e2:e}");
    }
}

#[test]
fn spatial_crane_model_derivatives_are_exact() {
    // The model's own derivatives against central differences at an arbitrary point.
    let c = SpatialCrane::new(0.3, 9.0, 0.07, 1.3).unwrap();
    let q = SVector::<f64, 6>::from_column_slice(&[0.3, -0.2, 0.4, 0.1, 0.05, 0.9]);
    let v = SVector::<f64, 6>::from_column_slice(&[0.2, -0.4, 0.3, 0.5, -0.1, 0.2]);
    let h = 1e-6;
    let g = c.lagrangian_gradient(&q, &v);
    let hl = c.lagrangian_hessian(&q, &v);
    let dh = c.constraint_jacobian(&q);
    let lam = SVector::<f64, 1>::new(0.7);
    let hh = c.constraint_hessian(&q, &lam);
    let jf = c.force_jacobian(&q, &v);
    let mut worst_err = 0.0f64;
    for i in 0..6 {
        let mut e = SVector::<f64, 6>::zeros();
        e[i] = h;
        let dq = (c.lagrangian(&(q + e), &v) - c.lagrangian(&(q - e), &v)) / (2.0 * h);
        let dv = (c.lagrangian(&q, &(v + e)) - c.lagrangian(&q, &(v - e))) / (2.0 * h);
        worst_err = worst(worst_err, (dq - g.q[i]).abs().max((dv - g.v[i]).abs()));
        let gvq = (c.lagrangian_gradient(&(q + e), &v).v - c.lagrangian_gradient(&(q - e), &v).v)
            / (2.0 * h);
        let gvv = (c.lagrangian_gradient(&q, &(v + e)).v - c.lagrangian_gradient(&q, &(v - e)).v)
            / (2.0 * h);
        worst_err = worst(worst_err, (gvq - hl.qv.row(i).transpose()).amax());
        worst_err = worst(worst_err, (gvv - hl.vv.column(i)).amax());
        let hq = (c.constraint(&(q + e)) - c.constraint(&(q - e))) / (2.0 * h);
        worst_err = worst(worst_err, (hq[0] - dh[(0, i)]).abs());
        let dhq = (c.constraint_jacobian(&(q + e)) - c.constraint_jacobian(&(q - e))) / (2.0 * h)
            * lam[0];
        worst_err = worst(worst_err, (dhq.transpose() - hh.column(i)).amax());
        let fv = (c.force(&q, &(v + e)) - c.force(&q, &(v - e))) / (2.0 * h);
        let fq = (c.force(&(q + e), &v) - c.force(&(q - e), &v)) / (2.0 * h);
        worst_err = worst(worst_err, (fv - jf.v.column(i)).amax());
        worst_err = worst(worst_err, (fq - jf.q.column(i)).amax());
    }
    // The direction form agrees with the contracted Hessian.
    let w = SVector::<f64, 6>::from_column_slice(&[0.1, 0.2, -0.3, 0.4, -0.5, 0.6]);
    let unit = c.constraint_hessian(&q, &SVector::<f64, 1>::new(1.0));
    worst_err = worst(
        worst_err,
        (c.constraint_hessian_dir(&q, &w).transpose() - unit * w).amax(),
    );
    assert!(worst_err < 1e-8, "model derivative error {worst_err:e}");
}

#[test]
fn spatial_energy_is_bounded_and_vertical_angular_momentum_conserved() {
    // An undamped spherical pendulum (robot at rest at the origin): the midpoint VI keeps
    // the energy error bounded (no drift between the first and the last tenth of the run)
    // and, by the discrete Noether theorem, conserves L_z = xm p_ym − ym p_xm.
    const STEPS: usize = 50_000;
    const DT: f64 = 0.05;
    let (m, g, h0, r, th0) = (0.1244, 9.81, 1.0, 1.0, 0.6f64);
    let crane = SpatialCrane::new(m, g, 0.0, h0).unwrap();
    let vi = SpatialCraneVI::new(crane, DT).unwrap();
    let rho = SVector::<f64, 3>::new(0.0, 0.0, r);
    // Tangential speed below the conical-orbit speed: the string angle oscillates.
    let v0 = 0.6 * (g * r * th0.sin() * th0.tan()).sqrt();
    let mut x = SVector::<f64, 12>::from_column_slice(&[
        r * th0.sin(),
        0.0,
        h0 - r * th0.cos(),
        0.0,
        0.0,
        r,
        0.0,
        m * v0,
        0.0,
        0.0,
        0.0,
        0.0,
    ]);
    let lz = |x: &SVector<f64, 12>| x[0] * x[7] - x[1] * x[6];
    let lz0 = lz(&x);
    let mut data = MidpointStageData::default();
    let mut energies = Vec::with_capacity(STEPS);
    let (mut max_h, mut max_dl) = (0.0f64, 0.0f64);
    for _ in 0..STEPS {
        let xn = vi.step(&x, &rho, &mut data).unwrap();
        let q1 = x.fixed_rows::<6>(0).into_owned();
        let q2 = xn.fixed_rows::<6>(0).into_owned();
        energies.push(crane.energy(&((q1 + q2) * 0.5), &((q2 - q1) / DT)));
        max_h = worst(max_h, crane.constraint(&q2)[0].abs());
        max_dl = worst(max_dl, (lz(&xn) - lz0).abs());
        x = xn;
    }
    let e_exact = 0.5 * m * v0 * v0 + m * g * (h0 - r * th0.cos());
    let w = STEPS / 10;
    let e0 = energies[0];
    let err = |s: &[f64]| s.iter().map(|e| (e - e0).abs()).fold(0.0, worst);
    let (first, last) = (err(&energies[..w]), err(&energies[STEPS - w..]));
    println!(
        "spatial energy E = {e_exact:.6} J: max |E - E0| first 10% {first:.3e}, last 10% \
         {last:.3e}; max |h| {max_h:.1e}; max |Lz - Lz0| {max_dl:.1e} (Lz0 = {lz0:.4e})"
    );
    assert!(max_h <= 1e-10, "|h| {max_h:e}");
    assert!(last <= 1.5 * first + 1e-9, "energy error grew");
    assert!(last < 0.05 * e_exact, "energy error {last:e}");
    // The energy does vary (the check is not vacuous) but stays well within the bound.
    assert!(first > 0.0);
    assert!(max_dl < 1e-9 * lz0.abs().max(1.0), "Lz drift {max_dl:e}");
}

type V6 = SVector<f64, 6>;

/// The spatial crane without its structure declarations or shortcuts: the integrator takes
/// its general path (full 6 × 6 blocks, third derivatives, dense constraint Hessian).
struct GeneralSpatial(SpatialCrane);

impl Mechanics<6, 3, 3, 1> for GeneralSpatial {
    fn lagrangian(&self, q: &V6, v: &V6) -> f64 {
        self.0.lagrangian(q, v)
    }
    fn lagrangian_gradient(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseGradient<6> {
        self.0.lagrangian_gradient(q, v)
    }
    fn lagrangian_hessian(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseHessian<6> {
        self.0.lagrangian_hessian(q, v)
    }
    fn lagrangian_third(
        &self,
        q: &V6,
        v: &V6,
        cq: &V6,
        cv: &V6,
    ) -> vi_core::mechanics::PhaseHessian<6> {
        self.0.lagrangian_third(q, v, cq, cv)
    }
    fn force(&self, q: &V6, v: &V6) -> SVector<f64, 3> {
        self.0.force(q, v)
    }
    fn force_jacobian(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseJacobian<3, 6> {
        self.0.force_jacobian(q, v)
    }
    fn force_hessian(
        &self,
        q: &V6,
        v: &V6,
        w: &SVector<f64, 3>,
    ) -> vi_core::mechanics::PhaseHessian<6> {
        self.0.force_hessian(q, v, w)
    }
    fn constraint(&self, q: &V6) -> SVector<f64, 1> {
        self.0.constraint(q)
    }
    fn constraint_jacobian(&self, q: &V6) -> SMatrix<f64, 1, 6> {
        self.0.constraint_jacobian(q)
    }
    fn constraint_hessian(&self, q: &V6, l: &SVector<f64, 1>) -> SMatrix<f64, 6, 6> {
        self.0.constraint_hessian(q, l)
    }
    fn constraint_third(&self, q: &V6, l: &SVector<f64, 1>, w: &V6) -> SMatrix<f64, 6, 6> {
        self.0.constraint_third(q, l, w)
    }
}

proptest! {
    #![proptest_config(common::proptest_config(48, 24))]

    /// The structured derivatives (KINEMATICS_ONLY_IN_CONSTRAINTS, ZERO_THIRD_DERIVATIVES,
    /// CONSTANT_DYNAMIC_HESSIAN, the sparse constraint Hessian) against the general path
    /// for the same crane: the same step, A/B and second-order terms to round-off.
    #[test]
    fn structured_derivatives_equal_the_general_path(
        mass in 0.03f64..0.5, damping in 0.0f64..0.2, h0 in 0.5f64..2.0, dti in 0usize..3,
        xr in -1.0f64..1.0, yr in -1.0f64..1.0, r in 0.3f64..2.0,
        theta in -1.2f64..1.2, phi in 0.0f64..std::f64::consts::TAU,
        vm in proptest::array::uniform3(-1.0f64..1.0),
        vk in proptest::array::uniform3(-1.0f64..1.0),
        du in proptest::array::uniform3(-0.04f64..0.04),
        zs in proptest::array::uniform12(-1.0f64..1.0),
    ) {
        let dt = DTS[dti];
        prop_assume!(
            common::crane_step_in_newton_domain(
                SVector::from(vm).norm(), SVector::from(du).norm(), dt, r),
            "the mass moves more than half a string length per step: Newton may not converge"
        );
        let crane = SpatialCrane::new(mass, 9.81, damping, h0).unwrap();
        let fast = SpatialCraneVI::new(crane, dt).unwrap();
        let general =
            vi_core::MidpointVI::<_, 6, 3, 3, 1, 4, 12>::new(GeneralSpatial(crane), dt).unwrap();
        let (st, ct) = theta.sin_cos();
        let x = SVector::<f64, 12>::from_column_slice(&[
            xr + r * st * phi.cos(), yr + r * st * phi.sin(), h0 - r * ct, xr, yr, r,
            mass * vm[0], mass * vm[1], mass * vm[2], vk[0], vk[1], vk[2],
        ]);
        let u = SVector::<f64, 3>::new(xr + du[0], yr + du[1], r + du[2]);
        let z = SVector::from(zs);
        let df = derivs(&fast, &x, &u, &z);
        let dg = derivs(&general, &x, &u, &z);
        prop_assert_eq!(df.iterations, dg.iterations);
        let e = [
            rel_err(&df.f, &dg.f),
            rel_err(&df.a, &dg.a),
            rel_err(&df.b, &dg.b),
            rel_err(&df.fxx, &dg.fxx),
            rel_err(&df.fxu, &dg.fxu),
            rel_err(&df.fuu, &dg.fuu),
        ]
        .into_iter()
        .fold(0.0, worst);
        prop_assert!(e < 1e-10, "structured vs general path {e:e}");
    }
}

#[test]
fn declared_structure_holds_for_both_cranes() {
    // What KINEMATICS_ONLY_IN_CONSTRAINTS and ZERO_THIRD_DERIVATIVES promise, at an
    // arbitrary point, and constraint_hessian_mul against the dense product.
    let c = SpatialCrane::new(0.3, 9.0, 0.07, 1.3).unwrap();
    const { assert!(<SpatialCrane as Mechanics<6, 3, 3, 1>>::KINEMATICS_ONLY_IN_CONSTRAINTS) };
    const { assert!(<SpatialCrane as Mechanics<6, 3, 3, 1>>::ZERO_THIRD_DERIVATIVES) };
    let q = V6::from_column_slice(&[0.3, -0.2, 0.4, 0.1, 0.05, 0.9]);
    let v = V6::from_column_slice(&[0.2, -0.4, 0.3, 0.5, -0.1, 0.2]);
    let w = V6::from_column_slice(&[0.1, 0.2, -0.3, 0.4, -0.5, 0.6]);
    let lam = SVector::<f64, 1>::new(0.7);
    let h = c.lagrangian_hessian(&q, &v);
    let hd = c.lagrangian_hessian_dynamic(&q, &v);
    let f = c.force_jacobian(&q, &v);
    let fd = c.force_jacobian_dynamic(&q, &v);
    for (full, dynamic) in [(h.qq, hd.qq), (h.qv, hd.qv), (h.vv, hd.vv)] {
        let mut rest = full;
        rest.fixed_view_mut::<3, 3>(0, 0).fill(0.0);
        assert_eq!(rest.amax(), 0.0);
        assert_eq!(full.fixed_view::<3, 3>(0, 0), dynamic);
    }
    for (full, dynamic) in [(f.q, fd.q), (f.v, fd.v)] {
        assert_eq!(full.fixed_columns::<3>(3).amax(), 0.0);
        assert_eq!(full.fixed_columns::<3>(0), dynamic);
    }
    let l3 = c.lagrangian_third(&q, &v, &w, &v);
    let f2 = c.force_hessian(&q, &v, &SVector::<f64, 3>::new(1.0, -2.0, 0.5));
    for m in [
        l3.qq,
        l3.qv,
        l3.vv,
        f2.qq,
        f2.qv,
        f2.vv,
        c.constraint_third(&q, &lam, &w),
    ] {
        assert_eq!(m.amax(), 0.0);
    }
    let x = SMatrix::<f64, 6, 4>::from_fn(|i, j| ((i * 4 + j) as f64 * 0.37).sin());
    let dense = c.constraint_hessian(&q, &lam) * x;
    assert!((c.constraint_hessian_mul(&q, &lam, &x) - dense).amax() < 1e-15);
    let p = PlanarCrane::new(0.3, 9.0, 0.07, 1.3).unwrap();
    let q4 = SVector::<f64, 4>::new(0.3, 0.4, 0.1, 0.9);
    let x4 = SMatrix::<f64, 4, 5>::from_fn(|i, j| ((i * 5 + j) as f64 * 0.41).cos());
    let dense4 = p.constraint_hessian(&q4, &lam) * x4;
    assert!((p.constraint_hessian_mul(&q4, &lam, &x4) - dense4).amax() < 1e-15);
}

/// The spatial crane with one false structure declaration: `KIN` declares
/// KINEMATICS_ONLY_IN_CONSTRAINTS while `L` couples the robot's velocity to the mass
/// position; otherwise ZERO_THIRD_DERIVATIVES is declared while `lagrangian_third` is not
/// zero.
struct Lying<const KIN: bool>(SpatialCrane);

impl<const KIN: bool> Mechanics<6, 3, 3, 1> for Lying<KIN> {
    const KINEMATICS_ONLY_IN_CONSTRAINTS: bool = KIN;
    const ZERO_THIRD_DERIVATIVES: bool = !KIN;
    fn lagrangian(&self, q: &V6, v: &V6) -> f64 {
        self.0.lagrangian(q, v)
    }
    fn lagrangian_gradient(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseGradient<6> {
        self.0.lagrangian_gradient(q, v)
    }
    fn lagrangian_hessian(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseHessian<6> {
        let mut h = self.0.lagrangian_hessian(q, v);
        h.qv[(0, 3)] = 0.01;
        h
    }
    fn lagrangian_third(
        &self,
        q: &V6,
        v: &V6,
        cq: &V6,
        cv: &V6,
    ) -> vi_core::mechanics::PhaseHessian<6> {
        let mut t = self.0.lagrangian_third(q, v, cq, cv);
        t.qq[(0, 0)] = 0.01 * cq[0];
        t
    }
    fn force(&self, q: &V6, v: &V6) -> SVector<f64, 3> {
        self.0.force(q, v)
    }
    fn force_jacobian(&self, q: &V6, v: &V6) -> vi_core::mechanics::PhaseJacobian<3, 6> {
        self.0.force_jacobian(q, v)
    }
    fn force_hessian(
        &self,
        q: &V6,
        v: &V6,
        w: &SVector<f64, 3>,
    ) -> vi_core::mechanics::PhaseHessian<6> {
        self.0.force_hessian(q, v, w)
    }
    fn constraint(&self, q: &V6) -> SVector<f64, 1> {
        self.0.constraint(q)
    }
    fn constraint_jacobian(&self, q: &V6) -> SMatrix<f64, 1, 6> {
        self.0.constraint_jacobian(q)
    }
    fn constraint_hessian(&self, q: &V6, l: &SVector<f64, 1>) -> SMatrix<f64, 6, 6> {
        self.0.constraint_hessian(q, l)
    }
    fn constraint_third(&self, q: &V6, l: &SVector<f64, 1>, w: &V6) -> SMatrix<f64, 6, 6> {
        self.0.constraint_third(q, l, w)
    }
}

fn lying_derivatives<const KIN: bool>() {
    let vi =
        vi_core::MidpointVI::<_, 6, 3, 3, 1, 4, 12>::new(Lying::<KIN>(SpatialCrane::SEED), 0.1)
            .unwrap();
    let x = SVector::<f64, 12>::from_column_slice(&[
        0.2, 0.1, 0.05, 0.0, 0.0, 1.0, 0.01, 0.02, 0.0, 0.0, 0.0, 0.0,
    ]);
    let u = SVector::<f64, 3>::new(0.01, 0.0, 1.0);
    let _ = derivs(&vi, &x, &u, &SVector::repeat(0.5));
}

/// Debug builds check both declarations at every evaluation (release builds skip the
/// checks; `cargo test` without `--release` runs these).
#[test]
#[cfg_attr(
    not(debug_assertions),
    ignore = "the check is a debug assertion: run without --release"
)]
#[should_panic(expected = "KINEMATICS_ONLY_IN_CONSTRAINTS")]
fn a_false_kinematics_declaration_panics_in_debug_builds() {
    lying_derivatives::<true>();
}

#[test]
#[cfg_attr(
    not(debug_assertions),
    ignore = "the check is a debug assertion: run without --release"
)]
#[should_panic(expected = "ZERO_THIRD_DERIVATIVES")]
fn a_false_third_derivative_declaration_panics_in_debug_builds() {
    lying_derivatives::<false>();
}

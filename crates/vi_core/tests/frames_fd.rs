//! Finite-difference checks of every `Mechanics` derivative of a frames system, and of the
//! midpoint VI's linearization and second-order derivatives, on a richer tree: rotations
//! about all three axes, rigid bodies with inertia, fixed offsets and a fixed rotation, a
//! distance of fixed length, a distance to a kinematic length, two force inputs,
//! per-configuration damping and a kinematic frame configuration (see
//! `frames_support::rich_tree`). Random states from a fixed seed. The kinematics
//! themselves (the velocity recursion) are checked against finite differences of the frame
//! poses, through the kinetic energy.

mod common;
mod frames_support;

use common::fd::fd_errors;
use common::proptest_config;
use frames_support::*;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use vi_core::Mechanics;
use vi_core::mechanics::PhaseHessian;
use vi_core::mechanics::frames::{FrameSystem, FramesMechanicsMedium, FramesVIMedium};

type Mech = FramesMechanicsMedium;
const NQ: usize = 10;
const ND: usize = 6;
const NC: usize = 2;
const NF: usize = 2;

fn mech() -> Mech {
    Mech::new(rich_tree(true)).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn mat_rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| rel(*x, *y))
        .fold(0.0, f64::max)
}

fn hess_rel<const N: usize>(a: &PhaseHessian<N>, b: &PhaseHessian<N>) -> f64 {
    mat_rel(&a.qq, &b.qq)
        .max(mat_rel(&a.qv, &b.qv))
        .max(mat_rel(&a.vv, &b.vv))
}

fn unit<const N: usize>(i: usize, h: f64) -> SVector<f64, N> {
    let mut e = SVector::zeros();
    e[i] = h;
    e
}

/// Checks every derivative at (q, v); returns the worst relative error.
fn mechanics_errors(
    m: &Mech,
    q: &SVector<f64, NQ>,
    v: &SVector<f64, NQ>,
    c: &[SVector<f64, NQ>; 3],
    uf: &SVector<f64, NF>,
) -> f64 {
    let (cq, cv, w) = (&c[0], &c[1], &c[2]);
    let h = 1e-6;
    let mut err = 0.0f64;
    // Gradient vs the Lagrangian.
    let g = m.lagrangian_gradient(q, v);
    for i in 0..NQ {
        let e = unit::<NQ>(i, h);
        let dq = (m.lagrangian(&(q + e), v) - m.lagrangian(&(q - e), v)) / (2.0 * h);
        let dv = (m.lagrangian(q, &(v + e)) - m.lagrangian(q, &(v - e))) / (2.0 * h);
        err = err.max(rel(g.q[i], dq)).max(rel(g.v[i], dv));
    }
    // Hessian vs the gradient.
    let hs = m.lagrangian_hessian(q, v);
    let mut fd = PhaseHessian::<NQ>::zeros();
    for j in 0..NQ {
        let e = unit::<NQ>(j, h);
        let (gp, gm) = (
            m.lagrangian_gradient(&(q + e), v),
            m.lagrangian_gradient(&(q - e), v),
        );
        fd.qq.set_column(j, &((gp.q - gm.q) / (2.0 * h)));
        let (gp, gm) = (
            m.lagrangian_gradient(q, &(v + e)),
            m.lagrangian_gradient(q, &(v - e)),
        );
        fd.vv.set_column(j, &((gp.v - gm.v) / (2.0 * h)));
        fd.qv.set_column(j, &((gp.q - gm.q) / (2.0 * h)));
    }
    err = err.max(hess_rel(&hs, &fd));
    // The dynamic blocks are the full Hessian's.
    let hd = m.lagrangian_hessian_dynamic(q, v);
    let hd_full = PhaseHessian::<ND> {
        qq: hs.qq.fixed_view::<ND, ND>(0, 0).into_owned(),
        qv: hs.qv.fixed_view::<ND, ND>(0, 0).into_owned(),
        vv: hs.vv.fixed_view::<ND, ND>(0, 0).into_owned(),
    };
    assert!(hess_rel(&hd, &hd_full) < 1e-13);
    // Third derivative vs the Hessian along (cq, cv).
    let t = m.lagrangian_third(q, v, cq, cv);
    let (hp, hm) = (
        m.lagrangian_hessian(&(q + cq * h), &(v + cv * h)),
        m.lagrangian_hessian(&(q - cq * h), &(v - cv * h)),
    );
    let fd3 = PhaseHessian::<NQ> {
        qq: (hp.qq - hm.qq) / (2.0 * h),
        qv: (hp.qv - hm.qv) / (2.0 * h),
        vv: (hp.vv - hm.vv) / (2.0 * h),
    };
    err = err.max(hess_rel(&t, &fd3));
    // Forces.
    let fj = m.force_jacobian(q, v);
    let ij = m.input_force_jacobian(q, v, uf);
    for j in 0..NQ {
        let e = unit::<NQ>(j, h);
        let d = (m.force(q, &(v + e)) - m.force(q, &(v - e))) / (2.0 * h);
        let dq = (m.force(&(q + e), v) - m.force(&(q - e), v)) / (2.0 * h);
        for i in 0..ND {
            err = err
                .max(rel(fj.v[(i, j)], d[i]))
                .max(rel(fj.q[(i, j)], dq[i]));
        }
    }
    for j in 0..NF {
        let e = unit::<NF>(j, h);
        let d = (m.input_force(q, v, &(uf + e)) - m.input_force(q, v, &(uf - e))) / (2.0 * h);
        for i in 0..ND {
            err = err.max(rel(ij.u[(i, j)], d[i]));
        }
    }
    // Constraints.
    let jac = m.constraint_jacobian(q);
    let lambda = SVector::<f64, NC>::new(0.8, -1.3);
    let ch = m.constraint_hessian(q, &lambda);
    let chd = m.constraint_hessian_dir(q, w);
    let mut ch_fd = SMatrix::<f64, NQ, NQ>::zeros();
    for j in 0..NQ {
        let e = unit::<NQ>(j, h);
        let d = (m.constraint(&(q + e)) - m.constraint(&(q - e))) / (2.0 * h);
        for k in 0..NC {
            err = err.max(rel(jac[(k, j)], d[k]));
        }
        let dj = (m.constraint_jacobian(&(q + e)) - m.constraint_jacobian(&(q - e))) / (2.0 * h);
        ch_fd.set_column(j, &(dj.transpose() * lambda));
    }
    err = err.max(mat_rel(&ch, &ch_fd));
    let dir_fd =
        (m.constraint_jacobian(&(q + w * h)) - m.constraint_jacobian(&(q - w * h))) / (2.0 * h);
    err = err.max(mat_rel(&chd, &dir_fd));
    let c3 = m.constraint_third(q, &lambda, w);
    let c3_fd = (m.constraint_hessian(&(q + w * h), &lambda)
        - m.constraint_hessian(&(q - w * h), &lambda))
        / (2.0 * h);
    err = err.max(mat_rel(&c3, &c3_fd));
    // Energy: the Legendre form v·∂L/∂v − L is T + V.
    let sys = m.system();
    let emb = m.embedding();
    let qu: Vec<f64> = emb.configs.iter().map(|&i| q[i]).collect();
    let vu: Vec<f64> = emb.configs.iter().map(|&i| v[i]).collect();
    let pad_ke: f64 = (sys.nd()..ND).map(|j| 0.5 * v[j] * v[j]).sum();
    err = err.max(rel(m.energy(q, v) - pad_ke, sys.energy(&qu, &vu).unwrap()));
    err
}

/// The kinetic energy from finite differences of the frame poses (independent of the
/// velocity recursion): ½ m |ṗ|² + ½ ω_bᵀ I ω_b with ṗ, and ω_b from Rᵀ Ṙ.
fn kinetic_from_poses(sys: &FrameSystem, q: &[f64], v: &[f64]) -> f64 {
    let h = 1e-6;
    let qp: Vec<f64> = q.iter().zip(v).map(|(a, b)| a + h * b).collect();
    let qm: Vec<f64> = q.iter().zip(v).map(|(a, b)| a - h * b).collect();
    let (pp, pm) = (
        sys.frame_positions(&qp).unwrap(),
        sys.frame_positions(&qm).unwrap(),
    );
    let (rp, rm) = (
        sys.frame_orientations(&qp).unwrap(),
        sys.frame_orientations(&qm).unwrap(),
    );
    let r0 = sys.frame_orientations(q).unwrap();
    let mut t = 0.0;
    for (f, spec) in sys.spec().frames.iter().enumerate() {
        let pd: Vec<f64> = (0..3).map(|k| (pp[f][k] - pm[f][k]) / (2.0 * h)).collect();
        t += 0.5 * spec.mass * pd.iter().map(|x| x * x).sum::<f64>();
        // Ω = Rᵀ Ṙ (columns r[k] are the axes): Ω_ij = r_i · ṙ_j; ω_b = (Ω_21, Ω_02, Ω_10).
        let rd = |j: usize, k: usize| (rp[f][j][k] - rm[f][j][k]) / (2.0 * h);
        let om = |i: usize, j: usize| (0..3).map(|k| r0[f][i][k] * rd(j, k)).sum::<f64>();
        let wb = [om(2, 1), om(0, 2), om(1, 0)];
        for (ik, wk) in spec.inertia.iter().zip(wb) {
            t += 0.5 * ik * wk * wk;
        }
    }
    t
}

fn vec_strategy<const N: usize>(lo: f64, hi: f64) -> impl Strategy<Value = SVector<f64, N>> {
    prop::collection::vec(lo..hi, N).prop_map(|v| SVector::from_column_slice(&v))
}

proptest! {
    #![proptest_config(proptest_config(32, 0))]

    #[test]
    fn mechanics_derivatives_match_finite_differences(
        q in vec_strategy::<NQ>(-1.5, 1.5), v in vec_strategy::<NQ>(-2.0, 2.0),
        cq in vec_strategy::<NQ>(-1.0, 1.0), cv in vec_strategy::<NQ>(-1.0, 1.0),
        w in vec_strategy::<NQ>(-1.0, 1.0), uf in vec_strategy::<NF>(-2.0, 2.0),
    ) {
        let m = mech();
        let e = mechanics_errors(&m, &q, &v, &[cq, cv, w], &uf);
        prop_assert!(e < 2e-7, "worst relative FD error {e:e}");
    }

    #[test]
    fn kinetic_energy_matches_pose_differences(
        q in prop::collection::vec(-1.5f64..1.5, 6), v in prop::collection::vec(-2.0f64..2.0, 6),
    ) {
        let sys = rich_tree(false);
        let zero = vec![0.0; 6];
        // The kinetic energy is E(q, v) − E(q, 0) (V does not depend on v).
        let t = sys.energy(&q, &v).unwrap() - sys.energy(&q, &zero).unwrap();
        let t_fd = kinetic_from_poses(&sys, &q, &v);
        prop_assert!(rel(t, t_fd) < 1e-8, "T {t} vs pose differences {t_fd}");
    }
}

proptest! {
    #![proptest_config(proptest_config(16, 0))]

    #[test]
    fn vi_derivatives_match_finite_differences(
        th1 in -1.0f64..1.0, phi in -1.0f64..1.0, psi in -1.0f64..1.0, k in -0.5f64..0.5,
        p in prop::collection::vec(-0.2f64..0.2, 4), uf in prop::collection::vec(-1.0f64..1.0, 2),
        du in prop::collection::vec(-0.02f64..0.02, 2), z in vec_strategy::<20>(-1.0, 1.0),
    ) {
        let m = mech();
        let sys = m.system().clone();
        let emb = m.embedding().clone();
        let vi = FramesVIMedium::with_options(m, 0.02, 1e-13, 1e-13, 50).unwrap();
        let q = on_manifold(&sys, th1, phi, psi, k);
        let mut x = q.clone();
        x.extend(&p);
        x.extend([0.1, -0.2]);
        let u = [uf[0], uf[1], q[4] + du[0], q[5] + du[1]];
        let xp: SVector<f64, 20> = scatter(&emb.states, &x);
        let up: SVector<f64, 6> = scatter(&emb.inputs, &u);
        // z on the real slots only (padded outputs are inert).
        let zu = gather(&emb.states, &z);
        let zp: SVector<f64, 20> = scatter(&emb.states, &zu);
        let (e1, e2) = fd_errors(&vi, &xp, &up, &zp);
        prop_assert!(e1 < 2e-6, "A/B FD error {e1:e}");
        prop_assert!(e2 < 2e-5, "second-order FD error {e2:e}");
    }
}

//! The floor of one optimizer iteration: the work of one newton iteration of `Pronto` on
//! the planar crane written as straight loops over the core's kernels, with none of the
//! optimizer's machinery (no settings, no method dispatch or fallback, no budget, no
//! history, no re-solve of the stages before linearizing) and the hand-written floor step
//! (`super::step`) for the line search's trial rollout:
//!
//! 1. `linearize` every stage at the rollout's roots;
//! 2. projection gains (`tv_lqr_gains`);
//! 3. cost gradients;
//! 4. the newton model backwards (`second_order` contracted with the adjoint `z`);
//! 5. the LQ subproblem (`solve_tv_lq`, `lq_forward`) and `DJ·(dX, dU)`;
//! 6. one Armijo trial (`λ = 1`): the projection `u = ū + du − K(x − x̄ − dx)` rolled out
//!    with the floor step, and its cost.
//!
//! `check` runs it next to a one-iteration `Pronto` solve (re-solve off) and asserts that
//! both reach the same iterate: a floor is only a floor if it does the same work.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use vi_core::cost::TrackingCost;
use vi_core::lqr::{LqProblem, lq_forward, solve_tv_lq, tv_lqr_gains};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData};

type X = SVector<f64, 8>;
type U = SVector<f64, 2>;
type D = MidpointStageData<4, 1>;

/// Buffers of the floor iteration for horizon `n`.
pub struct Buffers {
    pub a: Vec<SMatrix<f64, 8, 8>>,
    pub b: Vec<SMatrix<f64, 8, 2>>,
    pub kp: Vec<SMatrix<f64, 2, 8>>,
    pub qx: Vec<X>,
    pub ru: Vec<U>,
    pub qxx: Vec<SMatrix<f64, 8, 8>>,
    pub sxu: Vec<SMatrix<f64, 8, 2>>,
    pub ruu: Vec<SMatrix<f64, 2, 2>>,
    pub kl: Vec<SMatrix<f64, 2, 8>>,
    pub cl: Vec<U>,
    pub dx: Vec<X>,
    pub du: Vec<U>,
    pub xt: Vec<X>,
    pub ut: Vec<U>,
}

impl Buffers {
    pub fn new(n: usize) -> Self {
        Self {
            a: vec![SMatrix::zeros(); n],
            b: vec![SMatrix::zeros(); n],
            kp: vec![SMatrix::zeros(); n],
            qx: vec![SVector::zeros(); n + 1],
            ru: vec![SVector::zeros(); n],
            qxx: vec![SMatrix::zeros(); n + 1],
            sxu: vec![SMatrix::zeros(); n],
            ruu: vec![SMatrix::zeros(); n],
            kl: vec![SMatrix::zeros(); n],
            cl: vec![SVector::zeros(); n],
            dx: vec![SVector::zeros(); n + 1],
            du: vec![SVector::zeros(); n],
            xt: vec![SVector::zeros(); n + 1],
            ut: vec![SVector::zeros(); n],
        }
    }
}

/// One newton iteration's work at the iterate `(x, u, data)`; the trial is left in
/// `w.xt`, `w.ut`. Returns `(dcost, trial cost)`.
#[inline(never)]
pub fn iteration(
    vi: &CraneVI,
    cr: &super::Crane,
    cost: &TrackingCost<8, 2>,
    x: &[X],
    u: &[U],
    data: &[D],
    w: &mut Buffers,
) -> (f64, f64) {
    let n = u.len();
    let id8 = SMatrix::<f64, 8, 8>::identity();
    let id2 = SMatrix::<f64, 2, 2>::identity();
    for k in 0..n {
        vi.linearize(&x[k], &u[k], &data[k], &mut w.a[k], &mut w.b[k])
            .unwrap();
    }
    tv_lqr_gains(&w.a, &w.b, &id8, &id2, &id8, &mut w.kp).unwrap();
    for k in 0..n {
        let (lx, lu) = cost.stage_gradient(k, &x[k], &u[k]);
        w.qx[k] = lx;
        w.ru[k] = lu;
    }
    w.qx[n] = cost.terminal_gradient(&x[n]);
    let mut z = w.qx[n];
    w.qxx[n] = *cost.qf();
    let mut fxx = SMatrix::<f64, 8, 8>::zeros();
    let mut fxu = SMatrix::<f64, 8, 2>::zeros();
    let mut fuu = SMatrix::<f64, 2, 2>::zeros();
    for k in (0..n).rev() {
        vi.second_order(&x[k], &u[k], &data[k], &z, &mut fxx, &mut fxu, &mut fuu)
            .unwrap();
        w.qxx[k] = cost.q() + fxx;
        w.sxu[k] = fxu;
        w.ruu[k] = cost.r() + fuu;
        let acl = w.a[k] - w.b[k] * w.kp[k];
        z = w.qx[k] - w.kp[k].tr_mul(&w.ru[k]) + acl.tr_mul(&z);
    }
    let prob = LqProblem {
        a: &w.a,
        b: &w.b,
        q_xx: &w.qxx,
        s_xu: &w.sxu,
        r_uu: &w.ruu,
        q_x: &w.qx,
        r_u: &w.ru,
    };
    solve_tv_lq(&prob, &mut w.kl, &mut w.cl).unwrap();
    lq_forward(&w.a, &w.b, &w.kl, &w.cl, &mut w.dx, &mut w.du);
    let mut dcost = w.qx[n].dot(&w.dx[n]);
    for k in 0..n {
        dcost += w.qx[k].dot(&w.dx[k]) + w.ru[k].dot(&w.du[k]);
    }
    // The trial λ = 1, rolled out with the floor step.
    w.xt[0] = x[0];
    let mut j = 0.0;
    for k in 0..n {
        let ut = u[k] + w.du[k] - w.kp[k] * (w.xt[k] - x[k] - w.dx[k]);
        let xa: [f64; 8] = w.xt[k].as_slice().try_into().unwrap();
        let (xn, _) = super::step(cr, &xa, &[ut[0], ut[1]]).unwrap();
        j += cost.stage(k, &w.xt[k], &ut);
        w.ut[k] = ut;
        w.xt[k + 1] = X::from_column_slice(&xn);
    }
    (dcost, j + cost.terminal(&w.xt[n]))
}

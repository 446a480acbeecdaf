//! The newton direction's backward passes, fused chunk by chunk and pipelined over two
//! threads (issue 15).
//!
//! A newton direction runs three recursions backwards along the horizon: the projection
//! gains' Riccati recursion with the adjoint `z_k = q_k − K_kᵀr_k + (A_k − B_kK_k)ᵀz_{k+1}`
//! (stage `k` needs `K_k`), and, per stage, the second-order terms contracted with
//! `z_{k+1}` followed by the LQ subproblem's Riccati step. Each recursion stays
//! sequential, but the second needs only what the first has already produced, so the
//! horizon is cut into fixed chunks of [`PIPELINE_CHUNK`] stages and, while the first
//! recursion works on chunk `j`, the second works on chunk `j + 1` (the one above it). With
//! one thread the same chunks run in the same order one after the other: every stage is
//! computed by the same code from the same inputs, so any thread count gives the same bits.
//!
//! Failures follow the serial passes: a projection-gain failure ends the pass (no
//! direction); a second-order or LQ failure stops the second recursion only (the gains are
//! still needed by the fallback model).

use nalgebra::{SMatrix, SVector};

use super::settings::Settings;
use super::workspace::Workspace;
use crate::cost::{CostHessian, Objective};
use crate::limits::Barrier;
use crate::lqr::{lq_step, multiversion, riccati_step};
use crate::parallel::Stages;
use crate::system::DiscreteSystem;

/// Stages per pipeline chunk (fixed: independent of the thread count).
pub(super) const PIPELINE_CHUNK: usize = 64;

/// How the fused backward pass ended.
pub(super) struct Fused {
    /// The projection gains exist (`ws.kproj`, and the adjoint `ws.z`).
    pub gains: bool,
    /// The newton model was built at every stage (`ws.qxx`, `ws.sxu`, `ws.ruu`).
    pub model: bool,
    /// The LQ subproblem was solved (`ws.klq`, `ws.clq`).
    pub lq: bool,
}

/// Projection gains, adjoint, newton model (with the barrier's Hessians) and LQ backward
/// pass at the stored iterate, whose linearizations (`ws.a`, `ws.b`) and linear terms
/// (`ws.qx`, `ws.ru`, barrier included) are computed.
pub(super) fn newton_backward<S, L, const NX: usize, const NU: usize>(
    system: &S,
    cost: &L,
    s: &Settings<NX, NU>,
    st: Stages,
    ws: &mut Workspace<S::StageData, NX, NU>,
    barrier: Option<&Barrier<'_, NX, NU>>,
) -> Fused
where
    S: DiscreteSystem<NX, NU>,
    L: Objective<NX, NU>,
{
    let n = cost.horizon();
    let c = PIPELINE_CHUNK;
    let m = n.div_ceil(c);
    let Workspace {
        x,
        u,
        data,
        a,
        b,
        kproj,
        qx,
        ru,
        qxx,
        sxu,
        ruu,
        klq,
        clq,
        z,
        ..
    } = ws;
    let (x, u, data, a, b, qx, ru) = (&x[..], &u[..], &data[..], &a[..], &b[..], &qx[..], &ru[..]);
    z[n] = qx[n];
    qxx[n] = cost.terminal_hessian(&x[n], CostHessian::Exact);
    if let Some(bar) = barrier {
        let h = bar.terminal_derivatives(&x[n]).1;
        for i in 0..NX {
            qxx[n][(i, i)] += h[i];
        }
    }
    let (pq, pr) = (&s.projection_q, &s.projection_r);
    let mut pg = *pq;
    let mut pl = qxx[n];
    let mut bv = qx[n];
    let (mut gains, mut second) = (true, true);
    let (mut model, mut lq) = (true, true);
    for t in 0..=m {
        // First recursion on chunk m − 1 − t, the second on chunk m − t (above it).
        let bnd = ((m - t) * c).min(n);
        let (zl, zu) = z.split_at_mut(bnd);
        let zu: &[SVector<f64, NX>] = zu;
        let first_chunk = (t < m).then(|| (m - 1 - t) * c);
        let second_chunk = (t >= 1 && second).then(|| (bnd, (bnd + c).min(n)));
        let kproj = &mut kproj[..];
        let (pg, pl, bv) = (&mut pg, &mut pl, &mut bv);
        let (qxx, sxu, ruu, klq, clq) = (
            &mut qxx[..],
            &mut sxu[..],
            &mut ruu[..],
            &mut klq[..],
            &mut clq[..],
        );
        let first = move || -> bool {
            match first_chunk {
                Some(lo) => gains_chunk(a, b, pq, pr, pg, qx, ru, kproj, zl, zu, lo, bnd),
                None => true,
            }
        };
        let second_fn = move || -> (bool, bool) {
            match second_chunk {
                Some((lo, hi)) => model_lq_chunk(
                    system, cost, barrier, x, u, data, a, b, qx, ru, zu, bnd, lo, hi, qxx, sxu,
                    ruu, klq, clq, pl, bv,
                ),
                None => (true, true),
            }
        };
        let (g, (mo, l)) = st.join(first, second_fn);
        if !(mo && l) {
            second = false;
            model &= mo;
            lq &= l;
        }
        if !g {
            gains = false;
            break;
        }
    }
    Fused { gains, model, lq }
}

multiversion! {
    fn gains_chunk / gains_chunk_fast = gains_chunk_kernel<const NX: usize, const NU: usize>(
        a: &[SMatrix<f64, NX, NX>],
        b: &[SMatrix<f64, NX, NU>],
        pq: &SMatrix<f64, NX, NX>,
        pr: &SMatrix<f64, NU, NU>,
        pg: &mut SMatrix<f64, NX, NX>,
        qx: &[SVector<f64, NX>],
        ru: &[SVector<f64, NU>],
        kproj: &mut [SMatrix<f64, NU, NX>],
        zl: &mut [SVector<f64, NX>],
        zu: &[SVector<f64, NX>],
        lo: usize,
        bnd: usize,
    ) -> bool
}

/// The projection gains and the adjoint on stages `lo..bnd` (backwards), continuing from
/// `pg = P_bnd` and `zu[0] = z_bnd`; `false` when a gain does not exist (or on a
/// cancellation request).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gains_chunk_kernel<const NX: usize, const NU: usize>(
    a: &[SMatrix<f64, NX, NX>],
    b: &[SMatrix<f64, NX, NU>],
    pq: &SMatrix<f64, NX, NX>,
    pr: &SMatrix<f64, NU, NU>,
    pg: &mut SMatrix<f64, NX, NX>,
    qx: &[SVector<f64, NX>],
    ru: &[SVector<f64, NU>],
    kproj: &mut [SMatrix<f64, NU, NX>],
    zl: &mut [SVector<f64, NX>],
    zu: &[SVector<f64, NX>],
    lo: usize,
    bnd: usize,
) -> bool {
    for k in (lo..bnd).rev() {
        if crate::cancel::at(k) {
            return false;
        }
        let Some(kk) = riccati_step(&a[k], &b[k], pq, pr, pg) else {
            return false;
        };
        kproj[k] = kk;
        let zn = if k + 1 == bnd { &zu[0] } else { &zl[k + 1] };
        let acl = a[k] - b[k] * kk;
        zl[k] = qx[k] - kk.tr_mul(&ru[k]) + acl.tr_mul(zn);
    }
    true
}

multiversion! {
    fn model_lq_chunk / model_lq_chunk_fast = model_lq_chunk_kernel<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        barrier: Option<&Barrier<'_, NX, NU>>,
        x: &[SVector<f64, NX>],
        u: &[SVector<f64, NU>],
        data: &[S::StageData],
        a: &[SMatrix<f64, NX, NX>],
        b: &[SMatrix<f64, NX, NU>],
        qx: &[SVector<f64, NX>],
        ru: &[SVector<f64, NU>],
        zu: &[SVector<f64, NX>],
        bnd: usize,
        lo: usize,
        hi: usize,
        qxx: &mut [SMatrix<f64, NX, NX>],
        sxu: &mut [SMatrix<f64, NX, NU>],
        ruu: &mut [SMatrix<f64, NU, NU>],
        klq: &mut [SMatrix<f64, NU, NX>],
        clq: &mut [SVector<f64, NU>],
        pl: &mut SMatrix<f64, NX, NX>,
        bv: &mut SVector<f64, NX>,
    ) -> (bool, bool)
}

/// The newton model (second-order terms with `z_{k+1} = zu[k + 1 − bnd]`, the barrier's
/// Hessians) and the LQ backward step on stages `lo..hi` (backwards), continuing from
/// `pl = P_hi`, `bv = b_hi`; returns `(model built, LQ solved)` so far.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn model_lq_chunk_kernel<S, L, const NX: usize, const NU: usize>(
    system: &S,
    cost: &L,
    barrier: Option<&Barrier<'_, NX, NU>>,
    x: &[SVector<f64, NX>],
    u: &[SVector<f64, NU>],
    data: &[S::StageData],
    a: &[SMatrix<f64, NX, NX>],
    b: &[SMatrix<f64, NX, NU>],
    qx: &[SVector<f64, NX>],
    ru: &[SVector<f64, NU>],
    zu: &[SVector<f64, NX>],
    bnd: usize,
    lo: usize,
    hi: usize,
    qxx: &mut [SMatrix<f64, NX, NX>],
    sxu: &mut [SMatrix<f64, NX, NU>],
    ruu: &mut [SMatrix<f64, NU, NU>],
    klq: &mut [SMatrix<f64, NU, NX>],
    clq: &mut [SVector<f64, NU>],
    pl: &mut SMatrix<f64, NX, NX>,
    bv: &mut SVector<f64, NX>,
) -> (bool, bool)
where
    S: DiscreteSystem<NX, NU>,
    L: Objective<NX, NU>,
{
    for k in (lo..hi).rev() {
        let mut fxx = SMatrix::<f64, NX, NX>::zeros();
        let mut fuu = SMatrix::<f64, NU, NU>::zeros();
        if system
            .second_order(
                &x[k],
                &u[k],
                &data[k],
                &zu[k + 1 - bnd],
                &mut fxx,
                &mut sxu[k],
                &mut fuu,
            )
            .is_err()
        {
            return (false, true);
        }
        // The cost's exact Hessians (for a cost on an output, with its curvature terms).
        let (lxx, lxu, luu) = cost.stage_hessian(k, &x[k], &u[k], CostHessian::Exact);
        qxx[k] = lxx + fxx;
        sxu[k] += lxu;
        ruu[k] = luu + fuu;
        if let Some(bar) = barrier {
            let d = bar.stage_derivatives(k, &x[k], &u[k]);
            qxx[k] += d.lxx;
            sxu[k] += d.lxu;
            ruu[k] += d.luu;
        }
        if crate::cancel::at(k) {
            return (true, false);
        }
        match lq_step(
            &a[k], &b[k], &qxx[k], &sxu[k], &ruu[k], &qx[k], &ru[k], pl, bv,
        ) {
            Some((kk, cc)) => {
                klq[k] = kk;
                clq[k] = cc;
            }
            None => return (true, false),
        }
    }
    (true, true)
}

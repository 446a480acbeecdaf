//! The newton direction's backward passes, fused chunk by chunk and pipelined over two
//! threads (issue 15).
//!
//! A newton direction runs three pieces of work backwards along the horizon: the
//! projection gains' Riccati recursion with the adjoint
//! `z_k = q_k − K_kᵀr_k + (A_k − B_kK_k)ᵀz_{k+1}` (stage `k` needs `K_k`), the newton
//! model of each stage (the second-order terms contracted with `z_{k+1}`, the cost's and
//! the barrier's Hessians: independent from stage to stage once the adjoint is known), and
//! the LQ subproblem's Riccati recursion over that model. The two recursions stay
//! sequential, but each needs only what the previous piece has already produced, so the
//! horizon is cut into fixed chunks of [`PIPELINE_CHUNK`] stages and run as a three-stage
//! pipeline: while the gains recursion works on chunk `j`, the model is built on chunk
//! `j + 1` and the LQ recursion works on chunk `j + 2`. Each step of the pipeline has two
//! pieces ([`Stages::steps`]): the gains chunk with the lower [`MODEL_SPLIT`] stages of the
//! model chunk, and the rest of the model chunk with the LQ chunk (the two recursions cost
//! about the same, the model is split between them to balance the pieces); two threads
//! run a step's pieces at the same time. With one thread the same pieces run in the same
//! order one after the other: every stage is computed by the same code from the same
//! inputs, so any thread count gives the same bits.
//!
//! Failures follow the serial passes: a projection-gain failure ends the pass (no
//! direction); a model or LQ failure stops the model and the LQ recursion only (the gains
//! are still needed by the fallback model).

use nalgebra::{SMatrix, SVector};

use super::settings::Settings;
use super::workspace::Workspace;
use crate::cost::{CostHessian, Objective};
use crate::limits::Barrier;
use crate::lqr::{lq_step, multiversion, riccati_step};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::parallel::{SharedSlice, Stages, lock};
use crate::system::DiscreteSystem;

/// Stages per pipeline chunk (fixed: independent of the thread count).
pub(super) const PIPELINE_CHUNK: usize = 64;

/// Stages of each model chunk built by the gains recursion's thread (the lower ones; the
/// LQ recursion's thread builds the rest). Fixed: it only decides where a stage's model is
/// computed, never its value.
pub(super) const MODEL_SPLIT: usize = PIPELINE_CHUNK / 2;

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
    st: Stages<'_>,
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
    // The two recursions' states, each used by one piece of a step at a time.
    let gains_state = Mutex::new(*pq);
    let lq_state = Mutex::new((qxx[n], qx[n]));
    // The first step at which each piece of work failed (`usize::MAX`: none). A step only
    // acts on the failures of earlier steps, so its two pieces agree whatever their timing.
    let (gains_failed, model_failed, lq_failed) = (
        AtomicUsize::new(usize::MAX),
        AtomicUsize::new(usize::MAX),
        AtomicUsize::new(usize::MAX),
    );
    let ok_before = |failed: &AtomicUsize, t: usize| failed.load(Ordering::Relaxed) >= t;
    let (z, kproj, qxx, sxu, ruu, klq, clq) = (
        SharedSlice::new(z),
        SharedSlice::new(kproj),
        SharedSlice::new(qxx),
        SharedSlice::new(sxu),
        SharedSlice::new(ruu),
        SharedSlice::new(klq),
        SharedSlice::new(clq),
    );
    let lo = |j: usize| (j * c).min(n);
    // Step t: gains on chunk m − 1 − t, model on chunk m − t, LQ on chunk m + 1 − t
    // (chunk j: stages j·c .. min((j + 1)·c, n)). Piece 0 (lane 0) runs the gains chunk and
    // the lower MODEL_SPLIT stages of the model chunk, piece 1 (lane 1) the rest of the
    // model chunk and the LQ chunk. Lane 0 of step t needs only lane 0 of step t − 1 (the
    // gains recursion and its adjoint), lane 1 needs both lanes of step t − 1 (the adjoint
    // of its model stages, the model of its LQ chunk), so lane 0 may run ahead of lane 1
    // (`Stages::steps`). Lane 0 at step t writes the adjoint on chunk m − 1 − t (below
    // `zs`) and the model on the lower part of chunk m − t, and reads the adjoint from `zs`
    // on; lane 1 at step t' <= t writes the model on the upper part of chunk m − t' and
    // the LQ chunk m + 1 − t', and reads the adjoint from lo(m − t') >= zs and the model
    // from lo(m + 1 − t') on: no entry is written by one and touched by the other.
    // A step acts only on failures of earlier steps that its lane waited for, so the
    // pieces agree whatever their timing: both lanes stop after a failed gain; the LQ
    // recursion stops after a failed model stage or LQ step (the model is still built on
    // every chunk then, which only costs time on that failure path).
    st.steps(m + 2, 2, |t, piece| {
        if !ok_before(&gains_failed, t) {
            return;
        }
        let zs = if t <= m { lo(m - t) } else { 0 };
        let ms = if t >= 1 { lo(m + 1 - t) } else { n };
        let m_chunk = (1..=m).contains(&t).then(|| m - t);
        let (mlo, mhi) = m_chunk.map_or((ms, ms), |j| (lo(j), lo(j + 1)));
        let mmid = (mlo + MODEL_SPLIT).min(mhi);
        // SAFETY (every access below): the ranges follow the split described above.
        let zu = unsafe { z.slice(zs..n + 1) };
        let (mfrom, mto) = if piece == 0 { (mlo, mmid) } else { (mmid, mhi) };
        let built = model_chunk(
            system,
            cost,
            barrier,
            x,
            u,
            data,
            zu,
            zs,
            mfrom,
            unsafe { qxx.slice_mut(mfrom..mto) },
            unsafe { sxu.slice_mut(mfrom..mto) },
            unsafe { ruu.slice_mut(mfrom..mto) },
        );
        if !built {
            model_failed.fetch_min(t, Ordering::Relaxed);
        }
        if piece == 0 {
            if t < m {
                let j = m - 1 - t;
                let mut pg = lock(&gains_state);
                let zl = unsafe { z.slice_mut(0..zs) };
                let kproj = unsafe { kproj.slice_mut(0..n) };
                if !gains_chunk(a, b, pq, pr, &mut pg, qx, ru, kproj, zl, zu, lo(j), zs) {
                    gains_failed.fetch_min(t, Ordering::Relaxed);
                }
            }
        } else if ok_before(&model_failed, t)
            && ok_before(&lq_failed, t)
            && (2..=m + 1).contains(&t)
        {
            let j = m + 1 - t;
            let mut state = lock(&lq_state);
            let (pl, bv) = &mut *state;
            let solved = lq_chunk(
                a,
                b,
                unsafe { qxx.slice(ms..n + 1) },
                unsafe { sxu.slice(ms..n) },
                unsafe { ruu.slice(ms..n) },
                ms,
                qx,
                ru,
                unsafe { klq.slice_mut(0..n) },
                unsafe { clq.slice_mut(0..n) },
                lo(j),
                lo(j + 1),
                pl,
                bv,
            );
            if !solved {
                lq_failed.fetch_min(t, Ordering::Relaxed);
            }
        }
    });
    Fused {
        gains: gains_failed.into_inner() == usize::MAX,
        model: model_failed.into_inner() == usize::MAX,
        lq: lq_failed.into_inner() == usize::MAX,
    }
}

multiversion! {
    /// The projection gains and the adjoint on stages `lo..bnd` (backwards), continuing from
    /// `pg = P_bnd` and `zu[0] = z_bnd`; `false` when a gain does not exist (or on a
    /// cancellation request).
    fn gains_chunk / gains_chunk_fast<const NX: usize, const NU: usize>(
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
}

multiversion! {
    /// The newton model on the stages `lo..lo + qxx.len()` into `qxx`, `sxu`, `ruu` (entry `i`
    /// is stage `lo + i`): the second-order terms with `z_{k+1} = zu[k + 1 − zbase]`, the
    /// cost's exact Hessians and the barrier's. `false` when a second-order evaluation fails.
    fn model_chunk / model_chunk_fast<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        barrier: Option<&Barrier<'_, NX, NU>>,
        x: &[SVector<f64, NX>],
        u: &[SVector<f64, NU>],
        data: &[S::StageData],
        zu: &[SVector<f64, NX>],
        zbase: usize,
        lo: usize,
        qxx: &mut [SMatrix<f64, NX, NX>],
        sxu: &mut [SMatrix<f64, NX, NU>],
        ruu: &mut [SMatrix<f64, NU, NU>],
    ) -> bool {
        for (i, ((qxx, sxu), ruu)) in qxx.iter_mut().zip(sxu).zip(ruu).enumerate() {
            let k = lo + i;
            let mut fxx = SMatrix::<f64, NX, NX>::zeros();
            let mut fuu = SMatrix::<f64, NU, NU>::zeros();
            if system
                .second_order(
                    &x[k],
                    &u[k],
                    &data[k],
                    &zu[k + 1 - zbase],
                    &mut fxx,
                    sxu,
                    &mut fuu,
                )
                .is_err()
            {
                return false;
            }
            // The cost's exact Hessians (for a cost on an output, with its curvature terms).
            let (lxx, lxu, luu) = cost.stage_hessian(k, &x[k], &u[k], CostHessian::Exact);
            *qxx = lxx + fxx;
            *sxu += lxu;
            *ruu = luu + fuu;
            if let Some(bar) = barrier {
                let d = bar.stage_derivatives(k, &x[k], &u[k]);
                *qxx += d.lxx;
                *sxu += d.lxu;
                *ruu += d.luu;
            }
        }
        true
    }
}

multiversion! {
    /// The LQ backward step on stages `lo..hi` (backwards) over the model
    /// `qxx[k − mbase]`, `sxu[k − mbase]`, `ruu[k − mbase]`, continuing from `pl = P_hi`,
    /// `bv = b_hi`; `false` when `Γ` is singular (or on a cancellation request).
    fn lq_chunk / lq_chunk_fast<const NX: usize, const NU: usize>(
        a: &[SMatrix<f64, NX, NX>],
        b: &[SMatrix<f64, NX, NU>],
        qxx: &[SMatrix<f64, NX, NX>],
        sxu: &[SMatrix<f64, NX, NU>],
        ruu: &[SMatrix<f64, NU, NU>],
        mbase: usize,
        qx: &[SVector<f64, NX>],
        ru: &[SVector<f64, NU>],
        klq: &mut [SMatrix<f64, NU, NX>],
        clq: &mut [SVector<f64, NU>],
        lo: usize,
        hi: usize,
        pl: &mut SMatrix<f64, NX, NX>,
        bv: &mut SVector<f64, NX>,
    ) -> bool {
        for k in (lo..hi).rev() {
            if crate::cancel::at(k) {
                return false;
            }
            let i = k - mbase;
            match lq_step(
                &a[k], &b[k], &qxx[i], &sxu[i], &ruu[i], &qx[k], &ru[k], pl, bv,
            ) {
                Some((kk, cc)) => {
                    klq[k] = kk;
                    clq[k] = cc;
                }
                None => return false,
            }
        }
        true
    }
}

//! The descent direction (MODEL_SPEC §6 steps 1–6): linearization, projection gains, the
//! quadratic model of the requested method, the LQ subproblem and the fallback on
//! non-descent.

use nalgebra::{SMatrix, SVector};

use crate::error::StepError;

use super::fused::newton_backward;
use super::settings::{Method, Settings};
use super::workspace::Workspace;
use crate::cost::{CostHessian, Objective};
use crate::limits::Barrier;
use crate::lqr::{LqProblem, lq_forward, multiversion, solve_tv_lq, tv_lqr_gains};
use crate::parallel::Stages;
use crate::system::{DiscreteSystem, StepGuess};

multiversion! {
    /// One descent-direction computation at the stored iterate (MODEL_SPEC §6 steps 1–6).
    /// Returns `(dcost, method used)`, or `Err(dcost)` when no method gives a descent direction
    /// (or the projection LQR fails, with `dcost = NaN`).
    pub(super) fn direction / direction_fast<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        s: &Settings<NX, NU>,
        st: Stages<'_>,
        ws: &mut Workspace<S::StageData, NX, NU>,
        requested: Method,
        barrier: Option<&Barrier<'_, NX, NU>>,
        has_gains: &mut bool,
    ) -> Result<(f64, Method), f64> {
        let n = cost.horizon();
        // 1. Linearize along the iterate and 2. the linear terms, stage by stage on the pool's
        // threads. With `resolve_stages`, like the reference, each step is re-solved from the
        // known next state first (for an implicit step this moves the root only within the
        // solver tolerance; if the re-solve fails, the rollout's own root is kept). With
        // limits the stage cost is `l + μB` (the barrier's terms add to the cost's). When the
        // workers linearized the iterate behind its projection (or an earlier direction at
        // this iterate did), only the linear terms are left.
        let resolve = s.resolve_stages;
        let linearized = !resolve && ws.take_spare_linearization();
        let (x, u) = (&ws.x, &ws.u);
        let lin = if linearized {
            st.for_each((&mut ws.qx[..n], &mut ws.ru[..]), |k, (qx, ru)| {
                gradient_stage(cost, barrier, k, &x[k], &u[k], qx, ru);
                Ok::<(), StepError>(())
            })
        } else {
            st.for_each(
                (
                    &mut ws.data[..],
                    &mut ws.a[..],
                    &mut ws.b[..],
                    &mut ws.qx[..n],
                    &mut ws.ru[..],
                ),
                |k, (data, a, b, qx, ru)| {
                    linearize_stage(
                        system,
                        cost,
                        barrier,
                        resolve,
                        k,
                        &x[k],
                        &u[k],
                        &x[k + 1],
                        data,
                        a,
                        b,
                        qx,
                        ru,
                    )
                },
            )
        };
        // No derivatives at a root (singular DEL Jacobian): no direction.
        if lin.is_err() {
            ws.linearized = false;
            return Err(f64::NAN);
        }
        ws.linearized = true;
        ws.qx[n] = cost.terminal_gradient(&ws.x[n]);
        if let Some(b) = barrier {
            ws.qx[n] += b.terminal_derivatives(&ws.x[n]).0;
        }

        // Projection gains: a newton direction computes them in its fused backward pass, the
        // other methods next to their first LQ subproblem (below).
        let mut gains_due = requested != Method::Newton;
        let mut method = requested;
        loop {
            let mut model_ok = true;
            // `Some(solved)` when the fused newton pass also solved the LQ subproblem (with the
            // barrier's Hessians).
            let mut fused = None;
            // 3. Quadratic model.
            match method {
                Method::Steepest => {
                    let model = (&mut ws.qxx[..n], &mut ws.sxu[..], &mut ws.ruu[..]);
                    let _ = st.for_each(model, |_, (qxx, sxu, ruu)| {
                        *qxx = SMatrix::identity();
                        *sxu = SMatrix::zeros();
                        *ruu = SMatrix::identity();
                        Ok::<(), ()>(())
                    });
                    ws.qxx[n] = SMatrix::identity();
                }
                // The cost's own Hessians (Gauss–Newton for a cost on an output).
                Method::Quasi => {
                    let (x, u) = (&ws.x, &ws.u);
                    let model = (&mut ws.qxx[..n], &mut ws.sxu[..], &mut ws.ruu[..]);
                    let _ = st.for_each(model, |k, (qxx, sxu, ruu)| {
                        (*qxx, *sxu, *ruu) =
                            cost.stage_hessian(k, &x[k], &u[k], CostHessian::GaussNewton);
                        Ok::<(), ()>(())
                    });
                    ws.qxx[n] = cost.terminal_hessian(&ws.x[n], CostHessian::GaussNewton);
                }
                Method::Newton => {
                    let f = newton_backward(system, cost, s, st, ws, barrier);
                    if !f.gains {
                        *has_gains = false;
                        return Err(f64::NAN);
                    }
                    *has_gains = true;
                    model_ok = f.model;
                    fused = Some(f.model && f.lq);
                }
            }
            if let (Some(b), true, None) = (barrier, method != Method::Steepest, fused) {
                for k in 0..n {
                    let d = b.stage_derivatives(k, &ws.x[k], &ws.u[k]);
                    ws.qxx[k] += d.lxx;
                    ws.sxu[k] += d.lxu;
                    ws.ruu[k] += d.luu;
                }
                let h = b.terminal_derivatives(&ws.x[n]).1;
                for i in 0..NX {
                    ws.qxx[n][(i, i)] += h[i];
                }
            }
            // 4. LQ subproblem and descent direction.
            let solved = match fused {
                Some(solved) => solved,
                None => {
                    let Workspace {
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
                        ..
                    } = &mut *ws;
                    let (a, b): (&[_], &[_]) = (a, b);
                    let prob = LqProblem {
                        a,
                        b,
                        q_xx: qxx,
                        s_xu: sxu,
                        r_uu: ruu,
                        q_x: qx,
                        r_u: ru,
                    };
                    if gains_due {
                        gains_due = false;
                        // The projection gains' recursion does not involve this model: the
                        // two backward recursions run side by side.
                        let (pq, pr) = (&s.projection_q, &s.projection_r);
                        let gains = move || tv_lqr_gains(a, b, pq, pr, pq, kproj).is_ok();
                        let lq = move || model_ok && solve_tv_lq(&prob, klq, clq).is_ok();
                        let (g, l) = st.join(gains, lq);
                        if !g {
                            *has_gains = false;
                            return Err(f64::NAN);
                        }
                        *has_gains = true;
                        l
                    } else {
                        model_ok && solve_tv_lq(&prob, klq, clq).is_ok()
                    }
                }
            };
            let dcost = if solved {
                lq_forward(&ws.a, &ws.b, &ws.klq, &ws.clq, &mut ws.dx, &mut ws.du);
                // 5. dcost = DJ·(dX, dU) with the linear terms already computed.
                let mut d = ws.qx[n].dot(&ws.dx[n]);
                for k in 0..n {
                    d += ws.qx[k].dot(&ws.dx[k]) + ws.ru[k].dot(&ws.du[k]);
                }
                d
            } else {
                f64::NAN
            };
            // 6. Fallback on non-descent.
            if dcost > 0.0 || dcost.is_nan() {
                match method.fallback() {
                    Some(m) => method = m,
                    None => return Err(dcost),
                }
            } else {
                return Ok((dcost, method));
            }
        }
    }
}

multiversion! {
    /// Stage `k` of steps 1–2: the optional re-solve, the linear terms and the linearization.
    fn linearize_stage / linearize_stage_fast<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        barrier: Option<&Barrier<'_, NX, NU>>,
        resolve: bool,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        x_next: &SVector<f64, NX>,
        data: &mut S::StageData,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
        qx: &mut SVector<f64, NX>,
        ru: &mut SVector<f64, NU>,
    ) -> Result<(), StepError> {
        if resolve {
            let mut fresh = S::StageData::default();
            if system
                .step_guessed(x, u, StepGuess::Near(x_next), &mut fresh)
                .is_ok()
            {
                *data = fresh;
            }
        }
        gradient_stage(cost, barrier, k, x, u, qx, ru);
        system.linearize(x, u, data, a, b)
    }
}

/// The linear terms of stage `k`: the cost's gradient and, with limits, the barrier's.
#[inline(always)]
fn gradient_stage<L: Objective<NX, NU>, const NX: usize, const NU: usize>(
    cost: &L,
    barrier: Option<&Barrier<'_, NX, NU>>,
    k: usize,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    qx: &mut SVector<f64, NX>,
    ru: &mut SVector<f64, NU>,
) {
    (*qx, *ru) = cost.stage_gradient(k, x, u);
    if let Some(bar) = barrier {
        let d = bar.stage_derivatives(k, x, u);
        *qx += d.lx;
        *ru += d.lu;
    }
}

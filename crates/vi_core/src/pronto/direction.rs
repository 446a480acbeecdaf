//! The descent direction (MODEL_SPEC §6 steps 1–6): linearization, projection gains, the
//! quadratic model of the requested method, the LQ subproblem and the fallback on
//! non-descent.

use nalgebra::SMatrix;

use super::settings::{Method, Settings};
use super::workspace::Workspace;
use crate::cost::{CostHessian, Objective};
use crate::limits::Barrier;
use crate::lqr::{LqProblem, lq_forward, multiversion, solve_tv_lq, tv_lqr_gains};
use crate::system::{DiscreteSystem, StepGuess};

multiversion! {
    pub(super) fn direction / direction_fast = direction_kernel<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        s: &Settings<NX, NU>,
        ws: &mut Workspace<S::StageData, NX, NU>,
        requested: Method,
        barrier: Option<&Barrier<'_, NX, NU>>,
        has_gains: &mut bool,
    ) -> Result<(f64, Method), f64>
}

/// One descent-direction computation at the stored iterate (MODEL_SPEC §6 steps 1–6).
/// Returns `(dcost, method used)`, or `Err(dcost)` when no method gives a descent direction
/// (or the projection LQR fails, with `dcost = NaN`).
#[inline(always)]
fn direction_kernel<S, L, const NX: usize, const NU: usize>(
    system: &S,
    cost: &L,
    s: &Settings<NX, NU>,
    ws: &mut Workspace<S::StageData, NX, NU>,
    requested: Method,
    barrier: Option<&Barrier<'_, NX, NU>>,
    has_gains: &mut bool,
) -> Result<(f64, Method), f64>
where
    S: DiscreteSystem<NX, NU>,
    L: Objective<NX, NU>,
{
    let n = cost.horizon();
    // 1. Linearize along the iterate. Like the reference, each step is re-solved from the
    // known next state first (for an implicit step this moves the root only within the
    // solver tolerance; if the re-solve fails, the rollout's own root is kept).
    for k in 0..n {
        let mut fresh = S::StageData::default();
        if system
            .step_guessed(
                &ws.x[k],
                &ws.u[k],
                StepGuess::Near(&ws.x[k + 1]),
                &mut fresh,
            )
            .is_ok()
        {
            ws.data[k] = fresh;
        }
        // No derivatives at this root (singular DEL Jacobian): no direction.
        if system
            .linearize(&ws.x[k], &ws.u[k], &ws.data[k], &mut ws.a[k], &mut ws.b[k])
            .is_err()
        {
            return Err(f64::NAN);
        }
    }
    // Projection gains.
    if tv_lqr_gains(
        &ws.a,
        &ws.b,
        &s.projection_q,
        &s.projection_r,
        &s.projection_q,
        &mut ws.kproj,
    )
    .is_err()
    {
        *has_gains = false;
        return Err(f64::NAN);
    }
    *has_gains = true;
    // 2. Linear terms.
    for k in 0..n {
        let (lx, lu) = cost.stage_gradient(k, &ws.x[k], &ws.u[k]);
        ws.qx[k] = lx;
        ws.ru[k] = lu;
    }
    ws.qx[n] = cost.terminal_gradient(&ws.x[n]);
    // With limits the stage cost is `l + μB` (the barrier's terms add to the cost's).
    if let Some(b) = barrier {
        for k in 0..n {
            let d = b.stage_derivatives(k, &ws.x[k], &ws.u[k]);
            ws.qx[k] += d.lx;
            ws.ru[k] += d.lu;
        }
        ws.qx[n] += b.terminal_derivatives(&ws.x[n]).0;
    }

    let mut method = requested;
    loop {
        let mut model_ok = true;
        // 3. Quadratic model.
        match method {
            Method::Steepest => {
                ws.qxx.iter_mut().for_each(|m| *m = SMatrix::identity());
                ws.sxu.iter_mut().for_each(|m| *m = SMatrix::zeros());
                ws.ruu.iter_mut().for_each(|m| *m = SMatrix::identity());
            }
            // The cost's own Hessians (Gauss–Newton for a cost on an output).
            Method::Quasi => {
                for k in 0..n {
                    let (lxx, lxu, luu) =
                        cost.stage_hessian(k, &ws.x[k], &ws.u[k], CostHessian::GaussNewton);
                    ws.qxx[k] = lxx;
                    ws.sxu[k] = lxu;
                    ws.ruu[k] = luu;
                }
                ws.qxx[n] = cost.terminal_hessian(&ws.x[n], CostHessian::GaussNewton);
            }
            Method::Newton => {
                let mut z = ws.qx[n];
                ws.qxx[n] = cost.terminal_hessian(&ws.x[n], CostHessian::Exact);
                let mut fxx = SMatrix::<f64, NX, NX>::zeros();
                let mut fxu = SMatrix::<f64, NX, NU>::zeros();
                let mut fuu = SMatrix::<f64, NU, NU>::zeros();
                for k in (0..n).rev() {
                    // Cannot fail where `linearize` succeeded (same root Jacobian); if it
                    // does, fall back as from a non-descent model.
                    if system
                        .second_order(
                            &ws.x[k],
                            &ws.u[k],
                            &ws.data[k],
                            &z,
                            &mut fxx,
                            &mut fxu,
                            &mut fuu,
                        )
                        .is_err()
                    {
                        model_ok = false;
                        break;
                    }
                    let (lxx, lxu, luu) =
                        cost.stage_hessian(k, &ws.x[k], &ws.u[k], CostHessian::Exact);
                    ws.qxx[k] = lxx + fxx;
                    ws.sxu[k] = lxu + fxu;
                    ws.ruu[k] = luu + fuu;
                    let kp = &ws.kproj[k];
                    let acl = ws.a[k] - ws.b[k] * kp;
                    z = ws.qx[k] - kp.tr_mul(&ws.ru[k]) + acl.tr_mul(&z);
                }
            }
        }
        if let (Some(b), true) = (barrier, method != Method::Steepest) {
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
        let prob = LqProblem {
            a: &ws.a,
            b: &ws.b,
            q_xx: &ws.qxx,
            s_xu: &ws.sxu,
            r_uu: &ws.ruu,
            q_x: &ws.qx,
            r_u: &ws.ru,
        };
        let solved = model_ok && solve_tv_lq(&prob, &mut ws.klq, &mut ws.clq).is_ok();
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

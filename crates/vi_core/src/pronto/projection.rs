//! The projection operator (MODEL_SPEC §6, Algorithm 2's `P`): a curve `(x̄, ū)` is mapped
//! to a trajectory of the system by the LQR feedback `u = ū − K(x − x̄)`.

use nalgebra::{SMatrix, SVector};

use crate::cost::Objective;
use crate::error::StepError;
use crate::limits::Barrier;
use crate::lqr::multiversion;
use crate::system::{DiscreteSystem, rollout_stage};

/// `(dX, dU, λ)` of an Armijo trial, or `None` to project `(x̄, ū)` itself.
type TrialStep<'a, const NX: usize, const NU: usize> =
    Option<(&'a [SVector<f64, NX>], &'a [SVector<f64, NU>], f64)>;

multiversion! {
    /// Projection of `(x̄ + λdx, ū + λdu)` (or of `(x̄, ū)` without a direction) under the
    /// feedback `K` from `x0`, into `(xo, uo, data)`; returns the tracking cost `J` and the
    /// unweighted barrier `B` of the result (`B = 0` without limits, `+∞` when a state leaves
    /// the limits).
    ///
    /// With limits every input is saturated into the strict interior of its window (input box ∩
    /// rate window, [`crate::limits::Limits::saturate`]) before the step: the result is still a
    /// trajectory of the system (the saturated feedback is a feedback law, so this is again a
    /// projection onto the trajectories, one whose image satisfies the input limits), and the
    /// input limits hold by construction. Where the feedback input is strictly inside its
    /// window it is not changed, so near a strictly feasible iterate (every iterate of the
    /// barrier method) the projection and its derivative are the unsaturated ones and the
    /// method's convergence is kept.
    pub(super) fn project / project_fast<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>, L: Objective<NX, NU>>(
        system: &S,
        cost: &L,
        x0: &SVector<f64, NX>,
        xb: &[SVector<f64, NX>],
        ub: &[SVector<f64, NU>],
        k: &[SMatrix<f64, NU, NX>],
        dir: TrialStep<'_, NX, NU>,
        barrier: Option<&Barrier<'_, NX, NU>>,
        xo: &mut [SVector<f64, NX>],
        uo: &mut [SVector<f64, NU>],
        data: &mut [S::StageData],
    ) -> Result<(f64, f64), (usize, StepError)> {
        let n = ub.len();
        xo[0] = *x0;
        let mut j = 0.0;
        let mut bsum = 0.0;
        for i in 0..n {
            let (bx, bu) = match dir {
                Some((dx, du, lam)) => (xb[i] + dx[i] * lam, ub[i] + du[i] * lam),
                None => (xb[i], ub[i]),
            };
            let mut u = bu - k[i] * (xo[i] - bx);
            if !u.iter().all(|v| v.is_finite()) {
                return Err((i, StepError::NonFinite("input")));
            }
            if let Some(b) = barrier {
                u = b.limits.saturate(&xo[i], &u);
            }
            // A trial that leaves the domain is infeasible: the line search shrinks the step.
            if !system.input_in_domain(&u) {
                return Err((i, StepError::OutOfDomain("input")));
            }
            let (guess, stage) = rollout_stage(data, i);
            let xn = system
                .step_guessed(&xo[i], &u, guess, stage)
                .map_err(|e| (i, e))?;
            if !xn.iter().all(|v| v.is_finite()) {
                return Err((i, StepError::NonFinite("state")));
            }
            j += cost.stage(i, &xo[i], &u);
            if let Some(b) = barrier {
                bsum += b.stage(i, &xo[i], &u);
            }
            uo[i] = u;
            xo[i + 1] = xn;
        }
        if let Some(b) = barrier {
            bsum += b.terminal(&xo[n]);
        }
        Ok((j + cost.terminal(&xo[n]), bsum))
    }
}

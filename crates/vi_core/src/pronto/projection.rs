//! The projection operator (MODEL_SPEC §6, Algorithm 2's `P`): a curve `(x̄, ū)` is mapped
//! to a trajectory of the system by the LQR feedback `u = ū − K(x − x̄)`.
//!
//! The projection is a sequential loop along the horizon; with worker threads they
//! linearize the new trajectory behind it ([`Stages::lead`]), so that the next direction
//! finds its linearizations done when the trial is accepted.

use nalgebra::{SMatrix, SVector};

use crate::cost::Objective;
use crate::error::StepError;
use crate::limits::Barrier;
use crate::lqr::multiversion;
use crate::parallel::{Progress, SharedSlice, Stages};
use crate::system::{DiscreteSystem, Trajectory, continued_stage, rollout_into};

/// A projection's tracking cost and barrier, or the failing stage and why.
pub(super) type Projected = Result<(f64, f64), (usize, StepError)>;

/// Room for a trajectory's linearizations `(A_k, B_k)`.
pub(super) type Linearizations<'a, const NX: usize, const NU: usize> = (
    &'a mut [SMatrix<f64, NX, NX>],
    &'a mut [SMatrix<f64, NX, NU>],
);

/// `(dX, dU, λ)` of an Armijo trial, or `None` to project `(x̄, ū)` itself.
pub(super) type TrialStep<'a, const NX: usize, const NU: usize> =
    Option<(&'a [SVector<f64, NX>], &'a [SVector<f64, NU>], f64)>;

/// What a projection maps to a trajectory: the curve `(x̄ + λdx, ū + λdu)` (or `(x̄, ū)`)
/// from `x0` under the feedback gains `k`.
#[derive(Clone, Copy)]
pub(super) struct Curve<'a, const NX: usize, const NU: usize> {
    pub x0: &'a SVector<f64, NX>,
    pub xb: &'a [SVector<f64, NX>],
    pub ub: &'a [SVector<f64, NU>],
    pub k: &'a [SMatrix<f64, NU, NX>],
    pub dir: TrialStep<'a, NX, NU>,
}

/// Projects like [`project`] into `(xo, uo, data)` and, with parallel stages and room for
/// them (`lin`), linearizes the result behind the projection into `lin`; returns the
/// projection's result and whether `lin` holds the linearization at every stage (the same
/// bits as the direction's own linearization: the same function of the same inputs).
#[allow(clippy::too_many_arguments)]
pub(super) fn project_linearized<S, L, const NX: usize, const NU: usize>(
    st: Stages<'_>,
    system: &S,
    cost: &L,
    curve: Curve<'_, NX, NU>,
    barrier: Option<&Barrier<'_, NX, NU>>,
    xo: &mut [SVector<f64, NX>],
    uo: &mut [SVector<f64, NU>],
    data: &mut [S::StageData],
    lin: Option<Linearizations<'_, NX, NU>>,
) -> (Projected, bool)
where
    S: DiscreteSystem<NX, NU>,
    L: Objective<NX, NU>,
{
    let out = Trajectory::new(xo, uo, data);
    linearized_behind(st, system, &out, lin, |progress| {
        project(system, cost, curve, barrier, &out, progress)
    })
}

/// Rolls `us` out from `x0` into `(xs, data)` like [`crate::system::rollout`], linearizing
/// behind it as [`project_linearized`] does.
pub(super) fn rollout_linearized<S, const NX: usize, const NU: usize>(
    st: Stages<'_>,
    system: &S,
    x0: &SVector<f64, NX>,
    us: &mut [SVector<f64, NU>],
    xs: &mut [SVector<f64, NX>],
    data: &mut [S::StageData],
    lin: Option<Linearizations<'_, NX, NU>>,
) -> (Result<(), (usize, StepError)>, bool)
where
    S: DiscreteSystem<NX, NU>,
{
    let out = Trajectory::new(xs, us, data);
    // SAFETY: the rollout only reads the inputs.
    let us = unsafe { out.u.slice(0..out.stages()) };
    linearized_behind(st, system, &out, lin, |progress| {
        rollout_into(system, x0, us, &out.x, &out.data, progress)
    })
}

/// Runs `lead` (a loop that fills `out` and publishes its progress) and linearizes `out`
/// behind it into `lin` when the stages are parallel and `lin` has room for every stage.
fn linearized_behind<S, T, const NX: usize, const NU: usize>(
    st: Stages<'_>,
    system: &S,
    out: &Trajectory<'_, S::StageData, NX, NU>,
    lin: Option<Linearizations<'_, NX, NU>>,
    lead: impl FnOnce(Option<&Progress>) -> Result<T, (usize, StepError)>,
) -> (Result<T, (usize, StepError)>, bool)
where
    S: DiscreteSystem<NX, NU>,
{
    let n = out.stages();
    let lin = lin.filter(|(a, b)| st.is_parallel() && a.len() == n && b.len() == n);
    let Some((a, b)) = lin else {
        return (lead(None), false);
    };
    let (a, b) = (SharedSlice::new(a), SharedSlice::new(b));
    let (res, linearized) = st.lead(
        n,
        |progress| lead(Some(progress)),
        |i| {
            let (x, u, d) = out.published(i);
            // SAFETY: each stage of `a`, `b` is written by the one thread that follows it.
            let (ai, bi) =
                unsafe { (&mut a.slice_mut(i..i + 1)[0], &mut b.slice_mut(i..i + 1)[0]) };
            system.linearize(x, u, d, ai, bi).is_ok()
        },
    );
    let linearized = linearized && res.is_ok();
    (res, linearized)
}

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
        curve: Curve<'_, NX, NU>,
        barrier: Option<&Barrier<'_, NX, NU>>,
        out: &Trajectory<'_, S::StageData, NX, NU>,
        progress: Option<&Progress>,
    ) -> Projected {
        let Curve { x0, xb, ub, k, dir } = curve;
        let n = ub.len();
        // SAFETY (every access to `out`): this loop is its only writer; it writes stage `i`
        // (`u_i`, `data_i`, `x_{i+1}`) before publishing `i + 1` and then only reads it.
        unsafe { out.x.slice_mut(0..1)[0] = *x0 };
        let mut j = 0.0;
        let mut bsum = 0.0;
        for i in 0..n {
            let xi = unsafe { out.x.slice(i..i + 1)[0] };
            let (bx, bu) = match dir {
                Some((dx, du, lam)) => (xb[i] + dx[i] * lam, ub[i] + du[i] * lam),
                None => (xb[i], ub[i]),
            };
            let mut u = bu - k[i] * (xi - bx);
            if !u.iter().all(|v| v.is_finite()) {
                return Err((i, StepError::NonFinite("input")));
            }
            if let Some(b) = barrier {
                u = b.limits.saturate(&xi, &u);
            }
            // A trial that leaves the domain is infeasible: the line search shrinks the step.
            if !system.input_in_domain(&u) {
                return Err((i, StepError::OutOfDomain("input")));
            }
            let (guess, stage) = unsafe { continued_stage(&out.data, i) };
            let xn = system
                .step_guessed(&xi, &u, guess, stage)
                .map_err(|e| (i, e))?;
            if !xn.iter().all(|v| v.is_finite()) {
                return Err((i, StepError::NonFinite("state")));
            }
            j += cost.stage(i, &xi, &u);
            if let Some(b) = barrier {
                bsum += b.stage(i, &xi, &u);
            }
            unsafe {
                out.u.slice_mut(i..i + 1)[0] = u;
                out.x.slice_mut(i + 1..i + 2)[0] = xn;
            }
            if let Some(p) = progress {
                p.stage_done(i + 1, n);
            }
        }
        let xn = unsafe { out.x.slice(n..n + 1)[0] };
        if let Some(b) = barrier {
            bsum += b.terminal(&xn);
        }
        Ok((j + cost.terminal(&xn), bsum))
    }
}

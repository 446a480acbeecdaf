//! The Armijo line search through the projection (MODEL_SPEC §6 step 7): trial steps
//! `λ = β^i` of the direction are projected to trajectories and the first one with
//! sufficient decrease is accepted.

use std::time::{Duration, Instant};

use nalgebra::SVector;

use super::budget::{Clock, UnitStats};
use super::projection::{Curve, project_linearized};
use super::settings::Settings;
use super::workspace::Workspace;
use crate::cost::Objective;
use crate::limits::Barrier;
use crate::parallel::Stages;
use crate::system::DiscreteSystem;

/// How one line search ended.
pub(super) struct Armijo {
    /// The accepted exponent `i`, the trial's tracking cost and barrier (the trial is in
    /// the trial buffers).
    pub accepted: Option<(u32, f64, f64)>,
    /// The budget stopped the search before a trial was accepted.
    pub timed_out: bool,
    /// Trial projections run (failed rollouts included).
    pub trials: u32,
}

/// Whether a unit predicted to take `pred` from `now` would end past the deadline.
pub(super) fn stop_before(deadline: Option<Instant>, now: Instant, pred: Duration) -> bool {
    match deadline {
        Some(dl) => now.checked_add(pred).is_none_or(|t| t > dl),
        None => false,
    }
}

/// Armijo with projection from `x0` along the direction `(ws.dx, ws.du)` of the iterate
/// `(ws.x, ws.u)` of merit `cost` (`J + μB` with limits) and directional derivative `dcost`
/// of the merit. A trial outside the limits (barrier `+∞`) is rejected like a failed
/// rollout, so every accepted iterate is strictly feasible. Each trial's duration
/// is recorded in `trial_stats`; before any was measured it is predicted as `roll` (one
/// initial projection). With worker threads they linearize each trial behind its
/// projection (not with `resolve_stages`, whose direction re-solves the stages first).
#[allow(clippy::too_many_arguments)]
pub(super) fn armijo<S, C, L, const NX: usize, const NU: usize>(
    st: Stages<'_>,
    system: &S,
    tracking: &L,
    s: &Settings<NX, NU>,
    clock: &C,
    deadline: Option<Instant>,
    x0: &SVector<f64, NX>,
    ws: &mut Workspace<S::StageData, NX, NU>,
    cost: f64,
    dcost: f64,
    barrier: Option<&Barrier<'_, NX, NU>>,
    trial_stats: &mut UnitStats,
    roll: Duration,
) -> Armijo
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    let mut accepted: Option<(u32, f64, f64)> = None;
    let mu = barrier.map_or(0.0, |b| b.weight);
    let mut timed_out = false;
    let mut trials = 0u32;
    for i in 0..s.armijo_max_steps {
        let now = clock.now();
        let pred = trial_stats.predict(s.predictor).unwrap_or(roll);
        if stop_before(deadline, now, pred) {
            timed_out = true;
            break;
        }
        let lam = s.armijo_beta.powf(i as f64);
        let lin = (!s.resolve_stages).then_some((&mut ws.at[..], &mut ws.bt[..]));
        let (res, linearized) = project_linearized(
            st,
            system,
            tracking,
            Curve {
                x0,
                xb: &ws.x,
                ub: &ws.u,
                k: &ws.kproj,
                dir: Some((&ws.dx, &ws.du, lam)),
            },
            barrier,
            &mut ws.xt,
            &mut ws.ut,
            &mut ws.datat,
            lin,
        );
        ws.trial_linearized = linearized;
        trial_stats.push(clock.now().saturating_duration_since(now));
        trials += 1;
        if let Ok((jt, bt)) = res
            && bt < f64::INFINITY
            && jt + mu * bt < cost + s.armijo_alpha * lam * dcost
        {
            accepted = Some((i as u32, jt, bt));
            break;
        }
    }
    Armijo {
        accepted,
        timed_out,
        trials,
    }
}

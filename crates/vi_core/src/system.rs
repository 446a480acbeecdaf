//! The discrete-system view `x_{k+1} = f(x_k, u_k)` used by LQR, the projection and the
//! optimizer.

use nalgebra::{SMatrix, SVector};

use crate::error::StepError;
use crate::parallel::{Progress, SharedSlice};

/// A discrete-time system `x_{k+1} = f(x_k, u_k)` with exact first and second derivatives.
///
/// Systems are `Sync`: the optimizer's worker threads ([`crate::parallel`]) call one system
/// from several threads at once (every method takes `&self`).
///
/// The system itself is immutable (`&self`); whatever a step computes that its derivatives
/// need (for the midpoint VI: the converged root and multipliers) is kept in a per-stage
/// [`DiscreteSystem::StageData`] that the caller owns. This is the model/data split: a
/// trajectory of `N` stages keeps `N` data values, allocated once, and derivatives along a
/// rollout reuse the roots the rollout found instead of re-solving.
pub trait DiscreteSystem<const NX: usize, const NU: usize>: Sync {
    /// Per-stage cache written by [`DiscreteSystem::step`] and read by the derivatives.
    type StageData: Clone + Default + Send + Sync;

    /// The system's domain in words, for error messages (the crane: `r > 0`).
    const DOMAIN: &'static str = "any state and input";

    /// Whether `u` lies in the domain of the inputs. Rollouts, projections and the
    /// optimizer's line search treat an input outside it as a failed step, so no trajectory
    /// they return leaves it. Called once per stage: keep it to a few comparisons. Default:
    /// every input.
    #[inline(always)]
    fn input_in_domain(&self, u: &SVector<f64, NU>) -> bool {
        let _ = u;
        true
    }

    /// Whether `x` lies in the domain of the states (checked on initial states; a step
    /// from a state in the domain with an input in the domain must stay in it). Default:
    /// every state.
    #[inline(always)]
    fn state_in_domain(&self, x: &SVector<f64, NX>) -> bool {
        let _ = x;
        true
    }

    /// Computes `x_next = f(x, u)` and fills `data` for later derivative calls.
    fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError>;

    /// Like [`DiscreteSystem::step`], with a hint of where the solution lies for systems
    /// whose step is an implicit solve (the midpoint VI). Explicit systems ignore the hint
    /// (the default). The optimizer and the rollouts pass [`StepGuess::Continue`] along a
    /// rollout and [`StepGuess::Near`] when they re-solve a known trajectory before
    /// linearizing it, which are the reference library's (trep's) conventions; they move
    /// the converged roots only within the solver tolerance.
    #[inline]
    fn step_guessed(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        guess: StepGuess<'_, NX, Self::StageData>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError> {
        let _ = guess;
        self.step(x, u, data)
    }

    /// First derivatives `A = ∂f/∂x` and `B = ∂f/∂u` at `(x, u)`, where `data` was filled
    /// by a successful `step(x, u, data)`.
    ///
    /// # Errors
    /// When the derivatives do not exist there (for the midpoint VI: the DEL Jacobian is
    /// singular at the root; it is factored here, not in `step`, which needs only the
    /// Newton iterates' Jacobians) or `data` holds no root. `a` and `b` are then
    /// unspecified.
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
    ) -> Result<(), StepError>;

    /// Second derivatives of the scalar `z · f(x, u)`: `fxx = ∂²(z·f)/∂x²`,
    /// `fxu = ∂²(z·f)/∂x∂u`, `fuu = ∂²(z·f)/∂u²`, where `data` was filled by a successful
    /// `step(x, u, data)`.
    ///
    /// # Errors
    /// As [`DiscreteSystem::linearize`].
    #[allow(clippy::too_many_arguments)]
    fn second_order(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NU>,
        fuu: &mut SMatrix<f64, NU, NU>,
    ) -> Result<(), StepError>;
}

/// Where the solver of an implicit step starts.
#[derive(Debug)]
pub enum StepGuess<'a, const NX: usize, D> {
    /// No prior information (what [`DiscreteSystem::step`] does).
    Cold,
    /// Continuing a rollout: the data of the previous stage, whose step produced `x`.
    Continue(&'a D),
    /// The next state is known to lie near this one (re-solving a known trajectory).
    Near(&'a SVector<f64, NX>),
}

impl<const NX: usize, D> Clone for StepGuess<'_, NX, D> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<const NX: usize, D> Copy for StepGuess<'_, NX, D> {}

/// A trajectory being written by a sequential loop along the horizon (a rollout or a
/// projection: `N + 1` states, `N` inputs, stage data), shared with the threads that follow
/// it ([`crate::parallel::Stages::lead`]): the loop writes stage `k` (`u_k`, `data_k`,
/// `x_{k+1}`) before it publishes `k + 1` and never writes a published stage again, and the
/// followers read only published stages.
pub(crate) struct Trajectory<'a, D, const NX: usize, const NU: usize> {
    pub(crate) x: SharedSlice<'a, SVector<f64, NX>>,
    pub(crate) u: SharedSlice<'a, SVector<f64, NU>>,
    pub(crate) data: SharedSlice<'a, D>,
}

impl<'a, D, const NX: usize, const NU: usize> Trajectory<'a, D, NX, NU> {
    pub(crate) fn new(
        x: &'a mut [SVector<f64, NX>],
        u: &'a mut [SVector<f64, NU>],
        data: &'a mut [D],
    ) -> Self {
        Self {
            x: SharedSlice::new(x),
            u: SharedSlice::new(u),
            data: SharedSlice::new(data),
        }
    }

    /// Number of stages `N`.
    pub(crate) fn stages(&self) -> usize {
        self.u.len()
    }

    /// `(x_k, u_k, data_k)` of a stage the loop has published.
    pub(crate) fn published(&self, k: usize) -> (&SVector<f64, NX>, &SVector<f64, NU>, &D) {
        // SAFETY: the caller follows the loop: stage `k` is published, so nothing writes it.
        unsafe {
            (
                &self.x.slice(k..k + 1)[0],
                &self.u.slice(k..k + 1)[0],
                &self.data.slice(k..k + 1)[0],
            )
        }
    }
}

/// Stage `k` of a sequential loop over shared stage data: the guess that continues from
/// stage `k − 1`'s root (cold at `k = 0`) and stage `k`'s data to fill.
///
/// # Safety
/// The calling loop is the only one writing `data` at `k` and reading it at `k − 1` for
/// writing (see [`Trajectory`]).
#[allow(clippy::mut_from_ref)] // a `SharedSlice` hands out disjoint entries mutably
pub(crate) unsafe fn continued_stage<'s, const NX: usize, D>(
    data: &'s SharedSlice<'_, D>,
    k: usize,
) -> (StepGuess<'s, NX, D>, &'s mut D) {
    // SAFETY: the caller's contract.
    unsafe {
        let guess = match k {
            0 => StepGuess::Cold,
            _ => StepGuess::Continue(&data.slice(k - 1..k)[0]),
        };
        (guess, &mut data.slice_mut(k..k + 1)[0])
    }
}

/// [`rollout`] into shared states and stage data, publishing its progress a chunk at a
/// time when `progress` is given (see [`Trajectory`]).
pub(crate) fn rollout_into<S, const NX: usize, const NU: usize>(
    system: &S,
    x0: &SVector<f64, NX>,
    us: &[SVector<f64, NU>],
    xs: &SharedSlice<'_, SVector<f64, NX>>,
    data: &SharedSlice<'_, S::StageData>,
    progress: Option<&Progress>,
) -> Result<(), (usize, StepError)>
where
    S: DiscreteSystem<NX, NU> + ?Sized,
{
    let n = us.len();
    assert!(xs.len() == n + 1 && data.len() == n, "rollout: lengths");
    if !system.state_in_domain(x0) {
        return Err((0, StepError::OutOfDomain("state")));
    }
    // SAFETY (every access to `xs`, `data`): this loop is their only writer, and it writes
    // stage `k` (`data_k`, `x_{k+1}`) before publishing `k + 1`.
    unsafe { xs.slice_mut(0..1)[0] = *x0 };
    for (k, uk) in us.iter().enumerate() {
        if !system.input_in_domain(uk) {
            return Err((k, StepError::OutOfDomain("input")));
        }
        let xk = unsafe { xs.slice(k..k + 1)[0] };
        let (guess, stage) = unsafe { continued_stage(data, k) };
        let xn = system
            .step_guessed(&xk, uk, guess, stage)
            .map_err(|e| (k, e))?;
        if !xn.iter().all(|v| v.is_finite()) {
            return Err((k, StepError::NonFinite("state")));
        }
        unsafe { xs.slice_mut(k + 1..k + 2)[0] = xn };
        if let Some(p) = progress {
            p.stage_done(k + 1, n);
        }
    }
    Ok(())
}

/// Rolls out `us` from `x0` with [`StepGuess::Continue`] from the second step on:
/// `xs[0] = x0`, `xs[k+1] = f(xs[k], us[k])`, filling `data[k]`.
///
/// # Errors
/// `(k, e)` when the step from stage `k` fails or produces a non-finite state, and
/// [`StepError::OutOfDomain`] at stage 0 for `x0` or at stage `k` for `us[k]` outside the
/// system's domain.
///
/// # Panics
/// When `xs.len() != us.len() + 1` or `data.len() != us.len()`.
pub fn rollout<S, const NX: usize, const NU: usize>(
    system: &S,
    x0: &SVector<f64, NX>,
    us: &[SVector<f64, NU>],
    xs: &mut [SVector<f64, NX>],
    data: &mut [S::StageData],
) -> Result<(), (usize, StepError)>
where
    S: DiscreteSystem<NX, NU> + ?Sized,
{
    rollout_into(
        system,
        x0,
        us,
        &SharedSlice::new(xs),
        &SharedSlice::new(data),
        None,
    )
}

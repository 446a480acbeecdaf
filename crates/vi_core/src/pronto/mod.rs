//! Discrete projection-based trajectory optimization (PRONTO, trep `DOptimizer`,
//! MODEL_SPEC §6) with a hard wall-clock budget.
//!
//! [`Pronto`] owns a workspace sized at construction for horizon `N` and reused by every
//! [`Pronto::solve`]: a solve allocates nothing.
//!
//! # Anytime contract
//! | Situation | Return |
//! |---|---|
//! | `|DJ·(dX, dU)| < tolerance` | `Ok`, [`SolveStatus::Converged`] |
//! | `max_iterations` accepted steps | `Ok`, [`SolveStatus::MaxIterations`] |
//! | budget would be exceeded by the next unit | `Ok`, [`SolveStatus::TimeLimit`] (the projected initial iterate if no step was accepted) |
//! | no descent direction after `newton → quasi → steepest`, or no Armijo trial accepted | `Ok`, [`SolveStatus::LineSearchFailed`] |
//! | the initial projection fails (or bad arguments) | `Err` |
//!
//! On every `Ok` path the stored iterate ([`Pronto::x`], [`Pronto::u`]) is the best
//! feasible one found: a projected trajectory, `x_{k+1} = f(x_k, u_k)` exactly as
//! computed by the system's `step` (accepted steps strictly decrease the cost), inside the
//! system's domain ([`DiscreteSystem::input_in_domain`]): `x0` and the initial inputs are
//! validated, and a projection that leaves the domain fails like a failed step.

mod budget;
mod settings;

use std::time::{Duration, Instant};

use nalgebra::{SMatrix, SVector};

use budget::UnitStats;
pub use budget::{
    Budget, Clock, FakeClock, MAX_BUDGET_SECS, Predictor, StdClock, duration_from_secs,
};
pub use settings::{
    MAX_ARMIJO_STEPS, MAX_FIRST_DIRECTION_FACTOR, MAX_ITERATIONS, Method, Settings,
};

use crate::cost::{TrackingCost, check_finite, check_len, try_vec};
use crate::error::{InputError, StepError};
use crate::lqr::{LqProblem, lq_forward, multiversion, solve_tv_lq, tv_lqr_gains};
use crate::system::{DiscreteSystem, StepGuess, rollout_stage};

/// How a solve ended. Every variant comes with a feasible iterate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolveStatus {
    /// `|DJ·(dX, dU)| < tolerance` at the returned iterate.
    Converged,
    /// `max_iterations` steps were accepted.
    MaxIterations,
    /// The budget would have been exceeded by the next unit (direction or Armijo trial).
    TimeLimit,
    /// No descent direction (steepest gave `dcost > 0`, or the LQ subproblem was singular
    /// for every method) or no Armijo trial satisfied the sufficient-decrease test.
    LineSearchFailed,
}

impl SolveStatus {
    /// Upper-case name as in the Python API (`"CONVERGED"`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            SolveStatus::Converged => "CONVERGED",
            SolveStatus::MaxIterations => "MAX_ITERATIONS",
            SolveStatus::TimeLimit => "TIME_LIMIT",
            SolveStatus::LineSearchFailed => "LINE_SEARCH_FAILED",
        }
    }
}

/// One descent-direction computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryEntry {
    /// Cost of the iterate at which the direction was computed (before the step).
    pub cost: f64,
    /// Directional derivative `DJ·(dX, dU)` there (`NaN` if every LQ solve was singular).
    pub dcost: f64,
    /// Method the schedule asked for.
    pub requested_method: Method,
    /// Method that produced `dcost` (after fallbacks; the tried chain runs from
    /// `requested_method` to `method` along `newton → quasi → steepest`).
    pub method: Method,
    /// Accepted Armijo exponent `i` (step `β^i`), `None` when no step was taken
    /// (converged, time stop, line-search failure).
    pub armijo_exponent: Option<u32>,
    /// Cost after the step (`= cost` when no step was taken).
    pub cost_after: f64,
    /// Armijo trial projections run in this iteration (skipped rollout failures included).
    pub trials: u32,
}

/// Summary of one solve (`Copy`; the trajectories stay in the optimizer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    /// How the solve ended.
    pub status: SolveStatus,
    /// Accepted steps.
    pub iterations: usize,
    /// Direction computations (= `history().len()`).
    pub directions: usize,
    /// Cost of the returned iterate.
    pub cost: f64,
    /// Cost of the projected initial iterate.
    pub initial_cost: f64,
    /// `dcost` of the last direction computation (`NaN` if none).
    pub dcost: f64,
    /// Armijo trial projections run (the initial projection not included).
    pub trials: usize,
    /// Wall time of the whole solve (on the optimizer's clock).
    pub solve_time: Duration,
    /// Whether [`Pronto::gains`] holds projection gains of this solve (false only when no
    /// direction was computed).
    pub has_gains: bool,
}

impl SolveInfo {
    /// `status == Converged`.
    pub fn converged(&self) -> bool {
        self.status == SolveStatus::Converged
    }
}

/// The initial iterate of a solve.
#[derive(Debug, Clone, Copy)]
pub enum InitialGuess<'a, const NX: usize, const NU: usize> {
    /// Roll out these `N` inputs from `x0` (the paper's / trep's initial iterate).
    Inputs(&'a [SVector<f64, NU>]),
    /// Project a trajectory `(x̄, ū)` (`N + 1`, `N`) with gains `K` (`N`):
    /// `x_0 = x0`, `u_k = ū_k − K_k(x_k − x̄_k)`, `x_{k+1} = f(x_k, u_k)`.
    Project {
        /// `x̄`, `N + 1` states.
        x: &'a [SVector<f64, NX>],
        /// `ū`, `N` inputs.
        u: &'a [SVector<f64, NU>],
        /// `K`, `N` gains.
        k: &'a [SMatrix<f64, NU, NX>],
    },
    /// Warm start: the stored solution shifted by `shift` stages (the last input, state and
    /// gain held), projected from `x0` with the shifted gains of that solution (zero gains
    /// if it had none). `shift = 0` re-projects it unshifted.
    Previous {
        /// Stages to drop from the front.
        shift: usize,
    },
}

/// Why a solve returned no trajectory at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProntoError {
    /// Bad arguments.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The initial projection failed, so no feasible trajectory exists.
    #[error("initial rollout failed at stage {stage}: {source}")]
    InitialRollout {
        /// Stage `k` whose step `x_k → x_{k+1}` failed.
        stage: usize,
        /// The system's error.
        source: StepError,
    },
    /// [`InitialGuess::Previous`] without a stored solution.
    #[error("warm start requested but there is no previous solution")]
    NoPreviousSolution,
}

/// Views of the last direction computation (for diagnostics and reference tests).
#[derive(Debug, Clone, Copy)]
pub struct DirectionView<'a, const NX: usize, const NU: usize> {
    /// `A_k`, `N`.
    pub a: &'a [SMatrix<f64, NX, NX>],
    /// `B_k`, `N`.
    pub b: &'a [SMatrix<f64, NX, NU>],
    /// Projection gains, `N`.
    pub k_proj: &'a [SMatrix<f64, NU, NX>],
    /// Model `Q_k`, `N + 1` (terminal last).
    pub q_model: &'a [SMatrix<f64, NX, NX>],
    /// Model `S_k`, `N`.
    pub s_model: &'a [SMatrix<f64, NX, NU>],
    /// Model `R_k`, `N`.
    pub r_model: &'a [SMatrix<f64, NU, NU>],
    /// `dX`, `N + 1` (`dX_0 = 0`).
    pub dx: &'a [SVector<f64, NX>],
    /// `dU`, `N`.
    pub du: &'a [SVector<f64, NU>],
}

/// The byte budget of one optimizer's workspace (4 GiB): a horizon that needs more is
/// refused with [`InputError::TooLarge`] before anything is allocated.
pub const MAX_WORKSPACE_BYTES: usize = 1 << 32;

struct Workspace<D, const NX: usize, const NU: usize> {
    x: Vec<SVector<f64, NX>>,
    u: Vec<SVector<f64, NU>>,
    data: Vec<D>,
    xt: Vec<SVector<f64, NX>>,
    ut: Vec<SVector<f64, NU>>,
    datat: Vec<D>,
    a: Vec<SMatrix<f64, NX, NX>>,
    b: Vec<SMatrix<f64, NX, NU>>,
    kproj: Vec<SMatrix<f64, NU, NX>>,
    qx: Vec<SVector<f64, NX>>,
    ru: Vec<SVector<f64, NU>>,
    qxx: Vec<SMatrix<f64, NX, NX>>,
    sxu: Vec<SMatrix<f64, NX, NU>>,
    ruu: Vec<SMatrix<f64, NU, NU>>,
    klq: Vec<SMatrix<f64, NU, NX>>,
    clq: Vec<SVector<f64, NU>>,
    dx: Vec<SVector<f64, NX>>,
    du: Vec<SVector<f64, NU>>,
}

impl<D: Clone + Default, const NX: usize, const NU: usize> Workspace<D, NX, NU> {
    /// Bytes of workspace per stage (the `+ 1` terminal entries are covered by
    /// [`MAX_WORKSPACE_BYTES`]' slack).
    const STAGE_BYTES: usize = 4 * size_of::<SVector<f64, NX>>()
        + 5 * size_of::<SVector<f64, NU>>()
        + 2 * size_of::<D>()
        + 2 * size_of::<SMatrix<f64, NX, NX>>()
        + 2 * size_of::<SMatrix<f64, NX, NU>>()
        + 2 * size_of::<SMatrix<f64, NU, NX>>()
        + size_of::<SMatrix<f64, NU, NU>>();

    /// The workspace of horizon `n`, allocated fallibly: [`InputError::TooLarge`] above the
    /// byte budget (before anything is allocated), [`InputError::OutOfMemory`] when the
    /// allocator refuses.
    fn new(n: usize) -> Result<Self, InputError> {
        let limit = MAX_WORKSPACE_BYTES / Self::STAGE_BYTES.max(1);
        if n > limit {
            return Err(InputError::TooLarge {
                name: "horizon",
                limit,
                got: n,
            });
        }
        let h = "horizon";
        Ok(Self {
            x: try_vec(h, n + 1, SVector::zeros())?,
            u: try_vec(h, n, SVector::zeros())?,
            data: try_vec(h, n, D::default())?,
            xt: try_vec(h, n + 1, SVector::zeros())?,
            ut: try_vec(h, n, SVector::zeros())?,
            datat: try_vec(h, n, D::default())?,
            a: try_vec(h, n, SMatrix::zeros())?,
            b: try_vec(h, n, SMatrix::zeros())?,
            kproj: try_vec(h, n, SMatrix::zeros())?,
            qx: try_vec(h, n + 1, SVector::zeros())?,
            ru: try_vec(h, n, SVector::zeros())?,
            qxx: try_vec(h, n + 1, SMatrix::zeros())?,
            sxu: try_vec(h, n, SMatrix::zeros())?,
            ruu: try_vec(h, n, SMatrix::zeros())?,
            klq: try_vec(h, n, SMatrix::zeros())?,
            clq: try_vec(h, n, SVector::zeros())?,
            dx: try_vec(h, n + 1, SVector::zeros())?,
            du: try_vec(h, n, SVector::zeros())?,
        })
    }

    /// Makes the trial buffers the current iterate.
    fn accept_trial(&mut self) {
        std::mem::swap(&mut self.x, &mut self.xt);
        std::mem::swap(&mut self.u, &mut self.ut);
        std::mem::swap(&mut self.data, &mut self.datat);
    }
}

pub use crate::system::rollout;

/// Makes room for the history of a solve of `max_iterations` steps (one entry per
/// direction: at most `max_iterations + 1`), fallibly.
fn reserve_history(h: &mut Vec<HistoryEntry>, max_iterations: usize) -> Result<(), InputError> {
    let need = max_iterations.saturating_add(1);
    let more = need.saturating_sub(h.len());
    h.try_reserve_exact(more)
        .map_err(|_| InputError::OutOfMemory {
            name: "max_iterations",
            bytes: need.saturating_mul(size_of::<HistoryEntry>()),
        })
}

/// `(dX, dU, λ)` of an Armijo trial, or `None` to project `(x̄, ū)` itself.
type TrialStep<'a, const NX: usize, const NU: usize> =
    Option<(&'a [SVector<f64, NX>], &'a [SVector<f64, NU>], f64)>;

multiversion! {
    fn project / project_fast = project_kernel<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>>(
        system: &S,
        cost: &TrackingCost<NX, NU>,
        x0: &SVector<f64, NX>,
        xb: &[SVector<f64, NX>],
        ub: &[SVector<f64, NU>],
        k: &[SMatrix<f64, NU, NX>],
        dir: TrialStep<'_, NX, NU>,
        xo: &mut [SVector<f64, NX>],
        uo: &mut [SVector<f64, NU>],
        data: &mut [S::StageData],
    ) -> Result<f64, (usize, StepError)>
}

multiversion! {
    fn direction / direction_fast = direction_kernel<const NX: usize, const NU: usize; S: DiscreteSystem<NX, NU>>(
        system: &S,
        cost: &TrackingCost<NX, NU>,
        s: &Settings<NX, NU>,
        ws: &mut Workspace<S::StageData, NX, NU>,
        requested: Method,
        has_gains: &mut bool,
    ) -> Result<(f64, Method), f64>
}

/// Projection of `(x̄ + λdx, ū + λdu)` (or of `(x̄, ū)` without a direction) under the
/// feedback `K` from `x0`, into `(xo, uo, data)`; returns the cost of the result.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn project_kernel<S, const NX: usize, const NU: usize>(
    system: &S,
    cost: &TrackingCost<NX, NU>,
    x0: &SVector<f64, NX>,
    xb: &[SVector<f64, NX>],
    ub: &[SVector<f64, NU>],
    k: &[SMatrix<f64, NU, NX>],
    dir: TrialStep<'_, NX, NU>,
    xo: &mut [SVector<f64, NX>],
    uo: &mut [SVector<f64, NU>],
    data: &mut [S::StageData],
) -> Result<f64, (usize, StepError)>
where
    S: DiscreteSystem<NX, NU>,
{
    let n = ub.len();
    xo[0] = *x0;
    let mut j = 0.0;
    for i in 0..n {
        let (bx, bu) = match dir {
            Some((dx, du, lam)) => (xb[i] + dx[i] * lam, ub[i] + du[i] * lam),
            None => (xb[i], ub[i]),
        };
        let u = bu - k[i] * (xo[i] - bx);
        if !u.iter().all(|v| v.is_finite()) {
            return Err((i, StepError::NonFinite("input")));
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
        uo[i] = u;
        xo[i + 1] = xn;
    }
    Ok(j + cost.terminal(&xo[n]))
}

/// The projection-based trajectory optimizer over a [`DiscreteSystem`].
///
/// Generic over the system `S`, the dimensions and the clock `C` (default [`StdClock`]).
/// One optimizer per thread; it keeps its last solution for warm starts.
pub struct Pronto<S, const NX: usize, const NU: usize, C = StdClock>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
{
    system: S,
    cost: TrackingCost<NX, NU>,
    settings: Settings<NX, NU>,
    clock: C,
    ws: Workspace<S::StageData, NX, NU>,
    history: Vec<HistoryEntry>,
    info: Option<SolveInfo>,
    has_solution: bool,
    has_gains: bool,
}

impl<S, const NX: usize, const NU: usize> Pronto<S, NX, NU, StdClock>
where
    S: DiscreteSystem<NX, NU>,
{
    /// An optimizer on the real clock for the horizon of `cost` (`N = cost.horizon()`).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid.
    pub fn new(
        system: S,
        cost: TrackingCost<NX, NU>,
        settings: Settings<NX, NU>,
    ) -> Result<Self, InputError> {
        Self::with_clock(system, cost, settings, StdClock)
    }
}

impl<S, const NX: usize, const NU: usize, C> Pronto<S, NX, NU, C>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
{
    /// An optimizer with an injected clock (for example a [`FakeClock`]).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid, [`InputError::TooLarge`] when the
    /// workspace of the horizon exceeds [`MAX_WORKSPACE_BYTES`],
    /// [`InputError::OutOfMemory`] when it cannot be allocated.
    pub fn with_clock(
        system: S,
        cost: TrackingCost<NX, NU>,
        settings: Settings<NX, NU>,
        clock: C,
    ) -> Result<Self, InputError> {
        settings.validate()?;
        let n = cost.horizon();
        let ws = Workspace::new(n)?;
        let mut history = Vec::new();
        reserve_history(&mut history, settings.max_iterations)?;
        Ok(Self {
            system,
            ws,
            history,
            cost,
            settings,
            clock,
            info: None,
            has_solution: false,
            has_gains: false,
        })
    }

    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.cost.horizon()
    }
    /// The system.
    pub fn system(&self) -> &S {
        &self.system
    }
    /// The system, mutably (for example to change its parameters between solves).
    pub fn system_mut(&mut self) -> &mut S {
        &mut self.system
    }
    /// The cost (weights and references).
    pub fn cost(&self) -> &TrackingCost<NX, NU> {
        &self.cost
    }
    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }
    /// The settings.
    pub fn settings(&self) -> &Settings<NX, NU> {
        &self.settings
    }

    /// Replaces the settings (allocates only if `max_iterations` grew).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid (the old ones are kept).
    pub fn set_settings(&mut self, settings: Settings<NX, NU>) -> Result<(), InputError> {
        settings.validate()?;
        reserve_history(&mut self.history, settings.max_iterations)?;
        self.settings = settings;
        Ok(())
    }

    /// Copies new references into the cost (`N + 1` states, `N` inputs). No allocation.
    ///
    /// # Errors
    /// [`InputError`] on wrong lengths or non-finite values.
    pub fn set_reference(
        &mut self,
        x_ref: &[SVector<f64, NX>],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError> {
        self.cost.set_reference(x_ref, u_ref)
    }

    /// States of the stored iterate (`N + 1`).
    pub fn x(&self) -> &[SVector<f64, NX>] {
        &self.ws.x
    }
    /// Inputs of the stored iterate (`N`).
    pub fn u(&self) -> &[SVector<f64, NU>] {
        &self.ws.u
    }
    /// Projection gains of the last direction computation (`N`; see the API rule for
    /// `sol.K`). Zeros when [`SolveInfo::has_gains`] is false.
    pub fn gains(&self) -> &[SMatrix<f64, NU, NX>] {
        &self.ws.kproj
    }
    /// Per-direction history of the last solve.
    pub fn history(&self) -> &[HistoryEntry] {
        &self.history
    }
    /// Summary of the last successful solve (`None` before the first, or after an `Err`).
    pub fn info(&self) -> Option<&SolveInfo> {
        self.info.as_ref()
    }
    /// Whether a stored solution exists (for [`InitialGuess::Previous`]).
    pub fn has_solution(&self) -> bool {
        self.has_solution
    }
    /// Forgets the stored solution, so the next warm start fails with
    /// [`ProntoError::NoPreviousSolution`].
    pub fn reset_warm_start(&mut self) {
        self.has_solution = false;
        self.has_gains = false;
    }
    /// Views of the last direction computation.
    pub fn last_direction(&self) -> DirectionView<'_, NX, NU> {
        DirectionView {
            a: &self.ws.a,
            b: &self.ws.b,
            k_proj: &self.ws.kproj,
            q_model: &self.ws.qxx,
            s_model: &self.ws.sxu,
            r_model: &self.ws.ruu,
            dx: &self.ws.dx,
            du: &self.ws.du,
        }
    }

    fn validate_guess(
        &self,
        x0: &SVector<f64, NX>,
        init: &InitialGuess<'_, NX, NU>,
    ) -> Result<(), ProntoError> {
        let n = self.horizon();
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(InputError::NonFinite("x0").into());
        }
        if !self.system.state_in_domain(x0) {
            return Err(InputError::Invalid {
                name: "x0",
                expected: S::DOMAIN,
                got: "a state outside the system's domain".into(),
            }
            .into());
        }
        match *init {
            InitialGuess::Inputs(u) => {
                check_len("U_init", n, u.len())?;
                check_finite("U_init", u)?;
                if let Some(k) = u.iter().position(|u| !self.system.input_in_domain(u)) {
                    return Err(InputError::Invalid {
                        name: "U_init",
                        expected: S::DOMAIN,
                        got: format!("an input outside the system's domain at stage {k}"),
                    }
                    .into());
                }
            }
            InitialGuess::Project { x, u, k } => {
                check_len("X_init", n + 1, x.len())?;
                check_len("U_init", n, u.len())?;
                check_len("K_init", n, k.len())?;
                check_finite("X_init", x)?;
                check_finite("U_init", u)?;
                if !k.iter().all(|m| m.iter().all(|v| v.is_finite())) {
                    return Err(InputError::NonFinite("K_init").into());
                }
            }
            InitialGuess::Previous { .. } => {
                if !self.has_solution {
                    return Err(ProntoError::NoPreviousSolution);
                }
            }
        }
        Ok(())
    }

    /// Builds the projected initial iterate in the trial buffers; returns its cost.
    fn initial_iterate(
        &mut self,
        x0: &SVector<f64, NX>,
        init: InitialGuess<'_, NX, NU>,
    ) -> Result<f64, ProntoError> {
        let n = self.horizon();
        let ws = &mut self.ws;
        let res = match init {
            InitialGuess::Inputs(u) => {
                ws.ut.copy_from_slice(u);
                rollout(&self.system, x0, &ws.ut, &mut ws.xt, &mut ws.datat)
                    .map(|()| self.cost.value(&ws.xt, &ws.ut))
            }
            InitialGuess::Project { x, u, k } => {
                ws.kproj.copy_from_slice(k);
                project(
                    &self.system,
                    &self.cost,
                    x0,
                    x,
                    u,
                    &ws.kproj,
                    None,
                    &mut ws.xt,
                    &mut ws.ut,
                    &mut ws.datat,
                )
            }
            InitialGuess::Previous { shift } => {
                if !self.has_gains {
                    ws.kproj.iter_mut().for_each(|k| *k = SMatrix::zeros());
                }
                let s = shift.min(n);
                if s > 0 {
                    ws.x.copy_within(s.., 0);
                    let last = ws.x[n];
                    ws.x[n + 1 - s..].iter_mut().for_each(|v| *v = last);
                    ws.u.copy_within(s.., 0);
                    let last = ws.u[n - 1];
                    ws.u[n - s..].iter_mut().for_each(|v| *v = last);
                    ws.kproj.copy_within(s.., 0);
                    let last = ws.kproj[n - 1];
                    ws.kproj[n - s..].iter_mut().for_each(|v| *v = last);
                }
                project(
                    &self.system,
                    &self.cost,
                    x0,
                    &ws.x,
                    &ws.u,
                    &ws.kproj,
                    None,
                    &mut ws.xt,
                    &mut ws.ut,
                    &mut ws.datat,
                )
            }
        };
        match res {
            Ok(j) => {
                ws.accept_trial();
                Ok(j)
            }
            Err((stage, source)) => Err(ProntoError::InitialRollout { stage, source }),
        }
    }

    /// Optimizes from `x0` starting at `init` within `budget` (the clock starts on entry).
    /// On `Ok`, [`Pronto::x`], [`Pronto::u`], [`Pronto::gains`] and [`Pronto::history`]
    /// hold the result. Allocates nothing.
    ///
    /// # Errors
    /// [`ProntoError::Input`] on bad arguments, [`ProntoError::NoPreviousSolution`],
    /// [`ProntoError::InitialRollout`] when the initial projection fails (then no solution
    /// is stored).
    pub fn solve(
        &mut self,
        x0: &SVector<f64, NX>,
        init: InitialGuess<'_, NX, NU>,
        budget: Budget,
    ) -> Result<SolveInfo, ProntoError> {
        let t_start = self.clock.now();
        self.history.clear();
        self.info = None;
        self.validate_guess(x0, &init)?;
        let deadline = budget.deadline(t_start);
        let j0 = match self.initial_iterate(x0, init) {
            Ok(j) => j,
            Err(e) => {
                self.has_solution = false;
                self.has_gains = false;
                return Err(e);
            }
        };
        self.has_solution = true;
        // Gains used by the initial projection are not gains of this solve.
        self.has_gains = false;
        let t_roll = self.clock.now();
        let roll = t_roll.saturating_duration_since(t_start);
        let first_dir = roll.mul_f64(self.settings.first_direction_factor);

        let s = &self.settings;
        let mut dir_stats = UnitStats::default();
        let mut trial_stats = UnitStats::default();
        let mut cost = j0;
        let mut iterations = 0usize;
        let mut trials_total = 0usize;
        let mut last_dcost = f64::NAN;
        let stop_before = |now: Instant, pred: Duration| match deadline {
            Some(dl) => now.checked_add(pred).is_none_or(|t| t > dl),
            None => false,
        };
        let status = loop {
            if iterations >= s.max_iterations {
                break SolveStatus::MaxIterations;
            }
            let j_dir = self.history.len();
            let requested = s.method_for(j_dir);
            let now = self.clock.now();
            let pred = dir_stats.predict(s.predictor).unwrap_or(first_dir);
            if stop_before(now, pred) {
                break SolveStatus::TimeLimit;
            }
            let dres = direction(
                &self.system,
                &self.cost,
                s,
                &mut self.ws,
                requested,
                &mut self.has_gains,
            );
            let t_end = self.clock.now();
            dir_stats.push(t_end.saturating_duration_since(now));
            let (dcost, used, ok) = match dres {
                Ok((d, m)) => (d, m, true),
                Err(d) => (d, Method::Steepest, false),
            };
            last_dcost = dcost;
            self.history.push(HistoryEntry {
                cost,
                dcost,
                requested_method: requested,
                method: used,
                armijo_exponent: None,
                cost_after: cost,
                trials: 0,
            });
            if !ok {
                break SolveStatus::LineSearchFailed;
            }
            if dcost.abs() < s.tolerance {
                break SolveStatus::Converged;
            }
            // Armijo with projection.
            let mut accepted: Option<(u32, f64)> = None;
            let mut timed_out = false;
            let mut trials = 0u32;
            for i in 0..s.armijo_max_steps {
                let now = self.clock.now();
                let pred = trial_stats.predict(s.predictor).unwrap_or(roll);
                if stop_before(now, pred) {
                    timed_out = true;
                    break;
                }
                let lam = s.armijo_beta.powf(i as f64);
                let ws = &mut self.ws;
                let res = project(
                    &self.system,
                    &self.cost,
                    x0,
                    &ws.x,
                    &ws.u,
                    &ws.kproj,
                    Some((&ws.dx, &ws.du, lam)),
                    &mut ws.xt,
                    &mut ws.ut,
                    &mut ws.datat,
                );
                trial_stats.push(self.clock.now().saturating_duration_since(now));
                trials += 1;
                if let Ok(jt) = res
                    && jt < cost + s.armijo_alpha * lam * dcost
                {
                    accepted = Some((i as u32, jt));
                    break;
                }
            }
            trials_total += trials as usize;
            let entry = self.history.last_mut().expect("entry pushed above");
            entry.trials = trials;
            match accepted {
                Some((i, jt)) => {
                    self.ws.accept_trial();
                    entry.armijo_exponent = Some(i);
                    entry.cost_after = jt;
                    cost = jt;
                    iterations += 1;
                }
                None if timed_out => break SolveStatus::TimeLimit,
                None => break SolveStatus::LineSearchFailed,
            }
        };
        let info = SolveInfo {
            status,
            iterations,
            directions: self.history.len(),
            cost,
            initial_cost: j0,
            dcost: last_dcost,
            trials: trials_total,
            solve_time: self.clock.now().saturating_duration_since(t_start),
            has_gains: self.has_gains,
        };
        if !self.has_gains {
            self.ws.kproj.iter_mut().for_each(|k| *k = SMatrix::zeros());
        }
        self.info = Some(info);
        Ok(info)
    }
}

/// One descent-direction computation at the stored iterate (MODEL_SPEC §6 steps 1–6).
/// Returns `(dcost, method used)`, or `Err(dcost)` when no method gives a descent direction
/// (or the projection LQR fails, with `dcost = NaN`).
#[inline(always)]
fn direction_kernel<S, const NX: usize, const NU: usize>(
    system: &S,
    cost: &TrackingCost<NX, NU>,
    s: &Settings<NX, NU>,
    ws: &mut Workspace<S::StageData, NX, NU>,
    requested: Method,
    has_gains: &mut bool,
) -> Result<(f64, Method), f64>
where
    S: DiscreteSystem<NX, NU>,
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
            Method::Quasi => {
                ws.qxx[..n].iter_mut().for_each(|m| *m = *cost.q());
                ws.qxx[n] = *cost.qf();
                ws.sxu.iter_mut().for_each(|m| *m = SMatrix::zeros());
                ws.ruu.iter_mut().for_each(|m| *m = *cost.r());
            }
            Method::Newton => {
                let mut z = ws.qx[n];
                ws.qxx[n] = *cost.qf();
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
                    ws.qxx[k] = cost.q() + fxx;
                    ws.sxu[k] = fxu;
                    ws.ruu[k] = cost.r() + fuu;
                    let kp = &ws.kproj[k];
                    let acl = ws.a[k] - ws.b[k] * kp;
                    z = ws.qx[k] - kp.tr_mul(&ws.ru[k]) + acl.tr_mul(&z);
                }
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

/// Export and import of the stored solution (for checkpoints: the Python bindings pickle a
/// controller's warm-start state with these).
impl<S, const NX: usize, const NU: usize, C> Pronto<S, NX, NU, C>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
{
    /// Whether the stored solution has projection gains of its solve (the warm start
    /// projects with them; zero gains otherwise).
    pub fn has_gains(&self) -> bool {
        self.has_gains
    }

    /// Replaces the stored solution: states `x` (`N + 1`), inputs `u` (`N`), gains `k`
    /// (`N`), whether it exists and has gains, the summary and the history of its solve.
    /// The per-stage data is not part of a solution (every solve rebuilds it by its initial
    /// projection), so the next warm-started solve equals the one the exporting optimizer
    /// would have run. Allocates only when `history` is longer than the reserved capacity.
    ///
    /// # Errors
    /// [`InputError`] on wrong lengths or non-finite trajectories (nothing is changed).
    #[allow(clippy::too_many_arguments)]
    pub fn restore_solution(
        &mut self,
        x: &[SVector<f64, NX>],
        u: &[SVector<f64, NU>],
        k: &[SMatrix<f64, NU, NX>],
        has_solution: bool,
        has_gains: bool,
        info: Option<SolveInfo>,
        history: &[HistoryEntry],
    ) -> Result<(), InputError> {
        let n = self.horizon();
        check_len("X", n + 1, x.len())?;
        check_len("U", n, u.len())?;
        check_len("K", n, k.len())?;
        check_finite("X", x)?;
        check_finite("U", u)?;
        if !k.iter().all(|m| m.iter().all(|v| v.is_finite())) {
            return Err(InputError::NonFinite("K"));
        }
        self.history.clear();
        self.history
            .try_reserve(history.len())
            .map_err(|_| InputError::OutOfMemory {
                name: "history",
                bytes: history.len().saturating_mul(size_of::<HistoryEntry>()),
            })?;
        self.history.extend_from_slice(history);
        self.ws.x.copy_from_slice(x);
        self.ws.u.copy_from_slice(u);
        self.ws.kproj.copy_from_slice(k);
        self.has_solution = has_solution;
        self.has_gains = has_gains;
        self.info = info;
        Ok(())
    }
}

//! Receding-horizon control (the paper's Algorithm 1, MODEL_SPEC §7).
//!
//! At period `k` the caller passes the state estimate `x_est` at `t_k`, the reference
//! window for `[t_{k+1}, t_{k+1+N}]` and the input `u_now` applied over `[t_k, t_{k+1}]`.
//! The controller predicts `x_{k+1} = f(x_est, u_now)`, optimizes the window from there and
//! returns `U*[0]`, the input for `[t_{k+1}, t_{k+2}]`. It owns one [`Pronto`] workspace;
//! a step allocates nothing.
//!
//! A step degrades instead of failing: when the reference rollout fails it optimizes from
//! the hold of `u_now`; when the prediction or every initial iterate of the window cannot
//! be solved, it returns a fallback input (the next input of the last optimized plan, or
//! `u_now` held). It reports either through
//! [`RecedingHorizonController::last_fallback`]. Every input it returns lies in the
//! system's domain.

use std::time::Duration;

use nalgebra::{SMatrix, SVector};

use crate::cost::{Objective, TrackingCost};
use crate::error::{InputError, StepError};
use crate::limits::Limits;
use crate::pronto::{
    Budget, Clock, InitialGuess, Pronto, ProntoError, Settings, SolveInfo, SolveStatus, StdClock,
};
use crate::system::DiscreteSystem;

/// Under limits, a warm-started solve starts its barrier continuation at this multiple of
/// the weight the previous period's solve ended at (instead of restarting the whole
/// schedule every period); cold solves run the full schedule.
pub const WARM_BARRIER_MULTIPLE: f64 = 1.0;

/// Configuration of a [`RecedingHorizonController`]. Defaults follow the Python API:
/// horizon 10, budget 0.1 s, warm start on, optimizer tolerance 0.1 and 100 iterations
/// (the other optimizer settings at their [`Settings::default`] values).
#[derive(Debug, Clone, PartialEq)]
pub struct RhcConfig<const NX: usize, const NU: usize> {
    /// Horizon `N` (stages). Must be `≥ 1`.
    pub horizon: usize,
    /// Time budget of one [`RecedingHorizonController::step`] (from its entry, so it covers
    /// the prediction and the initial iterate too); `None` = no limit.
    pub budget: Option<Duration>,
    /// Start each solve from the previous solution shifted by one stage (last input held),
    /// projected from the new predicted state; otherwise from the rollout of the input
    /// reference window (the paper's initial iterate).
    pub warm_start: bool,
    /// After this many consecutive solves that ended in `LineSearchFailed`, the next solve
    /// starts cold. Default 3. Must be `≥ 1`.
    pub cold_start_after_failures: usize,
    /// Optimizer settings.
    pub settings: Settings<NX, NU>,
}

impl<const NX: usize, const NU: usize> Default for RhcConfig<NX, NU> {
    fn default() -> Self {
        Self {
            horizon: 10,
            budget: Some(Duration::from_millis(100)),
            warm_start: true,
            cold_start_after_failures: 3,
            settings: Settings {
                tolerance: 0.1,
                max_iterations: 100,
                ..Settings::default()
            },
        }
    }
}

/// Why a controller step produced no input: only bad arguments (numerical failures
/// degrade to a [`Fallback`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RhcError {
    /// `u_now` was not given on the first call (there is no previous input to default to).
    #[error("u_now: expected an input on the first call (there is no previous input), got None")]
    MissingInput,
    /// Bad arguments (lengths, non-finite values, values outside the system's domain).
    #[error(transparent)]
    Input(#[from] InputError),
}

/// What could not be solved in a step that degraded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FallbackCause {
    /// The prediction `x_{k+1} = f(x_est, u_now)` failed.
    Prediction,
    /// No initial iterate of the window could be rolled out (warm start, reference and
    /// hold).
    Solve,
}

/// How a step degraded: an optimized plan from a fallback initial iterate, or a fallback
/// input instead of an optimized one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fallback {
    /// The initial iterates of the window (the warm start, the reference rollout) could not
    /// be rolled out, so the window was optimized from the rollout of `u_now` held over the
    /// horizon. The returned input is optimized (a solution is available).
    OptimizedFromHold,
    /// The next input of the last optimized plan (it stepped from the predicted state, when
    /// there was one).
    ShiftedPlan(FallbackCause),
    /// `u_now` held: the kinematic configuration stays where it is at `t_{k+1}` (no plan
    /// left, or the plan's input did not step).
    Hold(FallbackCause),
    /// `u_now` held although even it does not step from the predicted state (the plant will
    /// most likely fail too).
    HoldInfeasible,
}

impl Fallback {
    /// `"<cause>:<plan>"`: `"rollout_failed:optimized_from_hold"`,
    /// `"prediction_failed:shifted_plan"`, `"prediction_failed:hold"`,
    /// `"solve_failed:shifted_plan"`, `"solve_failed:hold"`, `"solve_failed:hold_infeasible"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Fallback::OptimizedFromHold => "rollout_failed:optimized_from_hold",
            Fallback::ShiftedPlan(FallbackCause::Prediction) => "prediction_failed:shifted_plan",
            Fallback::Hold(FallbackCause::Prediction) => "prediction_failed:hold",
            Fallback::ShiftedPlan(FallbackCause::Solve) => "solve_failed:shifted_plan",
            Fallback::Hold(FallbackCause::Solve) => "solve_failed:hold",
            Fallback::HoldInfeasible => "solve_failed:hold_infeasible",
        }
    }
}

/// The receding-horizon controller. One per thread.
pub struct RecedingHorizonController<
    S,
    const NX: usize,
    const NU: usize,
    C = StdClock,
    L = TrackingCost<NX, NU>,
> where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    pronto: Pronto<S, NX, NU, C, L>,
    budget: Option<Duration>,
    warm_start: bool,
    cold_after: usize,
    u_prev: Option<SVector<f64, NU>>,
    failures: usize,
    x_pred: SVector<f64, NX>,
    pred_data: S::StageData,
    last_cold: bool,
    steps: usize,
    /// Inputs of the last optimized plan (`N`), for fallbacks; `plan[plan_next]` is the
    /// input for the next period, `plan_next == N` when there is none.
    plan: Vec<SVector<f64, NU>>,
    plan_next: usize,
    /// `u_now` repeated over the horizon: the last initial iterate.
    hold: Vec<SVector<f64, NU>>,
    fallback: Option<Fallback>,
    fallback_error: Option<StepError>,
    /// The barrier weight the last solve ended at (under limits), where the next warm
    /// solve's continuation starts ([`WARM_BARRIER_MULTIPLE`]).
    barrier_weight: Option<f64>,
}

impl<S, const NX: usize, const NU: usize> RecedingHorizonController<S, NX, NU, StdClock>
where
    S: DiscreteSystem<NX, NU>,
{
    /// A controller on the real clock with weights `Q`, `R`, `Q_f` (the Python API passes
    /// `Q_f = Q`).
    ///
    /// # Errors
    /// [`InputError`] on invalid weights or configuration.
    pub fn new(
        system: S,
        q: SMatrix<f64, NX, NX>,
        r: SMatrix<f64, NU, NU>,
        qf: SMatrix<f64, NX, NX>,
        config: RhcConfig<NX, NU>,
    ) -> Result<Self, InputError> {
        Self::with_clock(system, q, r, qf, config, StdClock)
    }
}

impl<S, const NX: usize, const NU: usize, C> RecedingHorizonController<S, NX, NU, C>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
{
    /// A controller with an injected clock.
    ///
    /// # Errors
    /// [`InputError`] on invalid weights or configuration.
    pub fn with_clock(
        system: S,
        q: SMatrix<f64, NX, NX>,
        r: SMatrix<f64, NU, NU>,
        qf: SMatrix<f64, NX, NX>,
        config: RhcConfig<NX, NU>,
        clock: C,
    ) -> Result<Self, InputError> {
        let cost = TrackingCost::new(q, r, qf, config.horizon)?;
        Self::with_cost(system, cost, config, clock)
    }
}

impl<S, const NX: usize, const NU: usize, C, L> RecedingHorizonController<S, NX, NU, C, L>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    /// A controller of the cost `cost` (weights; its horizon must be `config.horizon`), for
    /// example an [`crate::cost::OutputCost`] on the output of an integrator whose state is
    /// not the tracking output. The reference windows of [`Self::step`] are rows of the
    /// cost's state term ([`Objective::Row`]).
    ///
    /// # Errors
    /// [`InputError`] on invalid configuration or a horizon that differs from the cost's.
    pub fn with_cost(
        system: S,
        cost: L,
        config: RhcConfig<NX, NU>,
        clock: C,
    ) -> Result<Self, InputError> {
        if cost.horizon() != config.horizon {
            return Err(InputError::Invalid {
                name: "horizon",
                expected: "the cost's horizon",
                got: format!("{} (the cost has {})", config.horizon, cost.horizon()),
            });
        }
        if config.cold_start_after_failures < 1 {
            return Err(InputError::Invalid {
                name: "cold_start_after_failures",
                expected: ">= 1",
                got: format!("{}", config.cold_start_after_failures),
            });
        }
        let pronto = Pronto::with_clock(system, cost, config.settings, clock)?;
        let n = config.horizon;
        Ok(Self {
            pronto,
            budget: config.budget,
            warm_start: config.warm_start,
            cold_after: config.cold_start_after_failures,
            u_prev: None,
            failures: 0,
            x_pred: SVector::zeros(),
            pred_data: S::StageData::default(),
            last_cold: true,
            steps: 0,
            plan: vec![SVector::zeros(); n],
            plan_next: n,
            hold: vec![SVector::zeros(); n],
            fallback: None,
            fallback_error: None,
            barrier_weight: None,
        })
    }

    /// One control period. `x_ref` has `N + 1` states and `u_ref` `N` inputs (the window
    /// `[t_{k+1}, t_{k+1+N}]`); `u_now` defaults to the input the previous call returned.
    /// Returns `u_next = U*[0]`. The solution stays available through
    /// [`RecedingHorizonController::last_solution`] and [`RecedingHorizonController::optimizer`].
    ///
    /// The initial iterates are tried in turn: the warm start (if on), the reference
    /// rollout, the rollout of `u_now` held ([`Fallback::OptimizedFromHold`]). When the
    /// prediction fails or none of them can be rolled out, the step degrades: it returns
    /// the next input of the last optimized plan if that one steps from the predicted state
    /// (or there is no predicted state), otherwise `u_now` held, and the next step starts
    /// cold. [`RecedingHorizonController::last_fallback`] says what happened (`None` after
    /// a normal step).
    ///
    /// # Errors
    /// [`RhcError::MissingInput`] when `u_now` is `None` on the first call (or after
    /// [`RecedingHorizonController::reset`]); [`RhcError::Input`] on bad lengths,
    /// non-finite values, or `x_est`, `u_now` or `u_ref` outside the system's domain. On
    /// error the controller's previous input is kept.
    pub fn step(
        &mut self,
        x_est: &SVector<f64, NX>,
        x_ref: &[L::Row],
        u_ref: &[SVector<f64, NU>],
        u_now: Option<&SVector<f64, NU>>,
    ) -> Result<SVector<f64, NU>, RhcError> {
        let t_entry = self.pronto.clock().now();
        let u_now = match (u_now, self.u_prev) {
            (Some(u), _) => *u,
            (None, Some(u)) => u,
            (None, None) => return Err(RhcError::MissingInput),
        };
        if !x_est.iter().all(|v| v.is_finite()) {
            return Err(InputError::NonFinite("x_est").into());
        }
        if !u_now.iter().all(|v| v.is_finite()) {
            return Err(InputError::NonFinite("u_now").into());
        }
        let system = self.pronto.system();
        let outside = |name| InputError::Invalid {
            name,
            expected: S::DOMAIN,
            got: "a value outside the system's domain".into(),
        };
        if !system.state_in_domain(x_est) {
            return Err(outside("x_est").into());
        }
        if !system.input_in_domain(&u_now) {
            return Err(outside("u_now").into());
        }
        if !u_ref.iter().all(|u| system.input_in_domain(u)) {
            return Err(outside("u_ref").into());
        }
        self.pronto.set_reference(x_ref, u_ref)?;
        self.fallback = None;
        self.fallback_error = None;
        let predicted = self
            .pronto
            .system()
            .step(x_est, &u_now, &mut self.pred_data)
            .and_then(|x| {
                if x.iter().all(|v| v.is_finite()) {
                    Ok(x)
                } else {
                    Err(StepError::NonFinite("predicted state"))
                }
            });
        let x_pred = match predicted {
            Ok(x) => x,
            Err(e) => return Ok(self.degrade(FallbackCause::Prediction, e, x_est, &u_now)),
        };
        self.x_pred = x_pred;
        let budget = match self.budget {
            Some(d) => Budget::Deadline(t_entry + d),
            None => Budget::Unlimited,
        };
        let cold =
            !self.warm_start || !self.pronto.has_solution() || self.failures >= self.cold_after;
        let solved = if cold {
            self.solve_cold(u_ref, budget)
        } else {
            self.last_cold = false;
            // Under limits the continuation goes on from the previous period's weight
            // (the solve restarts the full schedule once if its line search fails there).
            if self.pronto.limits().is_some() {
                self.pronto
                    .set_warm_barrier(self.barrier_weight.map(|m| m * WARM_BARRIER_MULTIPLE));
            }
            match self
                .pronto
                .solve(&x_pred, InitialGuess::Previous { shift: 1 }, budget)
            {
                // The projected warm start is infeasible: fall back to the reference rollout.
                Err(ProntoError::InitialRollout { .. }) => self.solve_cold(u_ref, budget),
                res => res,
            }
        };
        // The reference rollout failed too (a jump of the reference, a time step too long
        // for it): optimize from the hold, whose rollout only lets the load swing.
        let solved = match solved {
            Err(ProntoError::InitialRollout { source, .. }) => {
                self.fallback_error = Some(source);
                self.pronto.set_warm_barrier(None);
                self.hold.iter_mut().for_each(|u| *u = u_now);
                self.last_cold = true;
                self.failures = 0;
                let res = self
                    .pronto
                    .solve(&x_pred, InitialGuess::Inputs(&self.hold), budget);
                if res.is_ok() {
                    self.fallback = Some(Fallback::OptimizedFromHold);
                }
                res
            }
            res => res,
        };
        let info = match solved {
            Ok(info) => info,
            Err(ProntoError::Input(e)) => return Err(e.into()),
            Err(ProntoError::InitialRollout { source, .. }) => {
                return Ok(self.degrade(FallbackCause::Solve, source, x_est, &u_now));
            }
            // Unreachable (a warm start is only asked for with a stored solution); degrade
            // all the same.
            Err(ProntoError::NoPreviousSolution) => {
                return Ok(self.degrade(FallbackCause::Solve, StepError::NoRoot, x_est, &u_now));
            }
        };
        if info.status == SolveStatus::LineSearchFailed {
            self.failures += 1;
        } else {
            self.failures = 0;
        }
        let mu = self.pronto.barrier_weight();
        self.barrier_weight = (!mu.is_nan()).then_some(mu);
        self.plan.copy_from_slice(self.pronto.u());
        self.plan_next = 1;
        let u_next = self.plan[0];
        self.u_prev = Some(u_next);
        self.steps += 1;
        Ok(u_next)
    }

    /// The fallback input after `cause` failed with `error` (see [`Self::step`]). Candidates
    /// are tried from the predicted state when there is one (`cause == Solve`).
    fn degrade(
        &mut self,
        cause: FallbackCause,
        error: StepError,
        x_est: &SVector<f64, NX>,
        u_now: &SVector<f64, NU>,
    ) -> SVector<f64, NU> {
        let n = self.plan.len();
        let have_pred = cause == FallbackCause::Solve;
        let system = self.pronto.system();
        let x_pred = self.x_pred;
        let mut steps_ok = |u: &SVector<f64, NU>| {
            !have_pred || system.step(&x_pred, u, &mut self.pred_data).is_ok()
        };
        // Under limits a fallback input is saturated into the window of the state it is
        // applied from (the predicted one; the estimate when the prediction failed).
        let x_from = if have_pred { x_pred } else { *x_est };
        let sat = |u: SVector<f64, NU>| match self.pronto.limits() {
            Some(l) => l.saturate(&x_from, &u),
            None => u,
        };
        let u_now = &sat(*u_now);
        let shifted = (self.plan_next < n).then(|| sat(self.plan[self.plan_next]));
        let (u_next, fallback) = match shifted {
            Some(u) if steps_ok(&u) => (u, Fallback::ShiftedPlan(cause)),
            _ if steps_ok(u_now) => (*u_now, Fallback::Hold(cause)),
            _ => (*u_now, Fallback::HoldInfeasible),
        };
        // The plan is indexed by period: a held period uses up its input too.
        self.plan_next = (self.plan_next + 1).min(n);
        // The next solve starts cold (the stored solution, if any, is off by a period).
        self.pronto.reset_warm_start();
        self.barrier_weight = None;
        self.failures = 0;
        self.fallback = Some(fallback);
        self.fallback_error = Some(error);
        self.u_prev = Some(u_next);
        self.steps += 1;
        u_next
    }

    fn solve_cold(
        &mut self,
        u_ref: &[SVector<f64, NU>],
        budget: Budget,
    ) -> Result<SolveInfo, ProntoError> {
        self.last_cold = true;
        self.failures = 0;
        self.pronto.set_warm_barrier(None);
        let x_pred = self.x_pred;
        self.pronto
            .solve(&x_pred, InitialGuess::Inputs(u_ref), budget)
    }

    /// Summary of the last step's solve (`None` before the first step and after a step
    /// that degraded to a [`Fallback`]).
    pub fn last_solution(&self) -> Option<&SolveInfo> {
        match self.fallback {
            None | Some(Fallback::OptimizedFromHold) => self.pronto.info(),
            Some(_) => None,
        }
    }
    /// How the last step degraded, `None` if it returned an optimized input.
    pub fn last_fallback(&self) -> Option<Fallback> {
        self.fallback
    }
    /// The failure that made the last step degrade.
    pub fn last_fallback_error(&self) -> Option<&StepError> {
        self.fallback_error.as_ref()
    }
    /// The optimizer: `x()`, `u()`, `gains()`, `history()` of the last solve.
    pub fn optimizer(&self) -> &Pronto<S, NX, NU, C, L> {
        &self.pronto
    }
    /// The optimizer, mutably (for example to change settings).
    pub fn optimizer_mut(&mut self) -> &mut Pronto<S, NX, NU, C, L> {
        &mut self.pronto
    }
    /// The predicted state `x_{k+1}` the last step optimized from.
    pub fn predicted_state(&self) -> &SVector<f64, NX> {
        &self.x_pred
    }
    /// The input the last step returned (the default `u_now` of the next step).
    pub fn previous_input(&self) -> Option<&SVector<f64, NU>> {
        self.u_prev.as_ref()
    }
    /// Whether the last step's solve started cold (rollout of the input reference).
    pub fn last_start_was_cold(&self) -> bool {
        self.last_cold
    }
    /// Consecutive solves that ended in `LineSearchFailed` (reset by a cold start or a
    /// solve with another status).
    pub fn consecutive_line_search_failures(&self) -> usize {
        self.failures
    }
    /// Steps that returned an input (fallbacks included) since construction or [`RecedingHorizonController::reset`].
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// Horizon `N`.
    pub fn horizon(&self) -> usize {
        self.pronto.horizon()
    }
    /// Time budget per step.
    pub fn budget(&self) -> Option<Duration> {
        self.budget
    }
    /// Sets or clears the limits of every later period. The optimizer keeps them (the warm
    /// start and the cold starts are saturated and re-projected by every solve), and a
    /// fallback input (shifted plan or hold) is saturated into the input limits of the
    /// state it is applied from, so every input the controller returns satisfies them.
    ///
    /// # Errors
    /// As [`Pronto::set_limits`]. The next warm solve runs the full barrier continuation.
    pub fn set_limits(&mut self, limits: Option<Limits<NX, NU>>) -> Result<(), InputError> {
        self.pronto.set_limits(limits)?;
        self.barrier_weight = None;
        Ok(())
    }

    /// Changes the time budget per step.
    pub fn set_budget(&mut self, budget: Option<Duration>) {
        self.budget = budget;
    }
    /// Whether warm starts are on.
    pub fn warm_start(&self) -> bool {
        self.warm_start
    }
    /// Forgets the previous input, the stored solution and the failure count.
    pub fn reset(&mut self) {
        self.u_prev = None;
        self.failures = 0;
        self.steps = 0;
        self.last_cold = true;
        self.plan_next = self.plan.len();
        self.fallback = None;
        self.fallback_error = None;
        self.barrier_weight = None;
        self.pronto.reset_warm_start();
    }
}

/// Everything a controller carries from one step to the next (its warm-start state), for
/// checkpoints: [`RecedingHorizonController::snapshot`] exports it and
/// [`RecedingHorizonController::restore`] imports it into a controller of the same
/// configuration, whose next step then equals the original's bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerState<const NX: usize, const NU: usize> {
    /// States of the stored solution (`N + 1`).
    pub x: Vec<SVector<f64, NX>>,
    /// Inputs of the stored solution (`N`).
    pub u: Vec<SVector<f64, NU>>,
    /// Projection gains of the stored solution (`N`).
    pub k: Vec<SMatrix<f64, NU, NX>>,
    /// Whether a solution is stored (warm starts need one).
    pub has_solution: bool,
    /// Whether `k` holds gains of its solve.
    pub has_gains: bool,
    /// Summary of the last solve.
    pub info: Option<SolveInfo>,
    /// History of the last solve.
    pub history: Vec<crate::pronto::HistoryEntry>,
    /// The input the last step returned (the default `u_now`).
    pub u_prev: Option<SVector<f64, NU>>,
    /// Consecutive solves that ended in `LineSearchFailed`.
    pub failures: usize,
    /// The state the last step optimized from.
    pub x_pred: SVector<f64, NX>,
    /// Whether the last solve started cold.
    pub last_cold: bool,
    /// Steps since construction or reset.
    pub steps: usize,
    /// Inputs of the last optimized plan (`N`), for fallbacks.
    pub plan: Vec<SVector<f64, NU>>,
    /// Index into `plan` of the input for the next period (`N`: none).
    pub plan_next: usize,
    /// How the last step degraded, if it did.
    pub fallback: Option<Fallback>,
    /// The failure that made it degrade.
    pub fallback_error: Option<StepError>,
    /// The barrier weight the last solve ended at (under limits; `None` otherwise), where
    /// the next warm solve's continuation starts.
    pub barrier_weight: Option<f64>,
}

impl Fallback {
    /// The inverse of [`Fallback::as_str`].
    pub fn parse(s: &str) -> Option<Fallback> {
        use FallbackCause::{Prediction, Solve};
        Some(match s {
            "rollout_failed:optimized_from_hold" => Fallback::OptimizedFromHold,
            "prediction_failed:shifted_plan" => Fallback::ShiftedPlan(Prediction),
            "prediction_failed:hold" => Fallback::Hold(Prediction),
            "solve_failed:shifted_plan" => Fallback::ShiftedPlan(Solve),
            "solve_failed:hold" => Fallback::Hold(Solve),
            "solve_failed:hold_infeasible" => Fallback::HoldInfeasible,
            _ => return None,
        })
    }
}

impl<S, const NX: usize, const NU: usize, C, L> RecedingHorizonController<S, NX, NU, C, L>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    /// The warm-start state (allocates its copy of the stored solution).
    pub fn snapshot(&self) -> ControllerState<NX, NU> {
        let p = &self.pronto;
        ControllerState {
            x: p.x().to_vec(),
            u: p.u().to_vec(),
            k: p.gains().to_vec(),
            has_solution: p.has_solution(),
            has_gains: p.has_gains(),
            info: p.info().copied(),
            history: p.history().to_vec(),
            u_prev: self.u_prev,
            failures: self.failures,
            x_pred: self.x_pred,
            last_cold: self.last_cold,
            steps: self.steps,
            plan: self.plan.clone(),
            plan_next: self.plan_next,
            fallback: self.fallback,
            fallback_error: self.fallback_error.clone(),
            barrier_weight: self.barrier_weight,
        }
    }

    /// Imports a warm-start state exported by [`RecedingHorizonController::snapshot`].
    ///
    /// # Errors
    /// [`InputError`] when its lengths do not match this controller's horizon or a value
    /// is not finite (the controller is then unchanged).
    pub fn restore(&mut self, s: &ControllerState<NX, NU>) -> Result<(), InputError> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(s.x_pred.as_slice()) {
            return Err(InputError::NonFinite("x_pred"));
        }
        if let Some(u) = &s.u_prev
            && !finite(u.as_slice())
        {
            return Err(InputError::NonFinite("u_prev"));
        }
        let n = self.plan.len();
        crate::cost::check_len("plan", n, s.plan.len())?;
        crate::cost::check_finite("plan", &s.plan)?;
        if let Some(m) = s.barrier_weight
            && !(m > 0.0 && m.is_finite())
        {
            return Err(InputError::Invalid {
                name: "barrier_weight",
                expected: "finite > 0",
                got: m.to_string(),
            });
        }
        if s.plan_next > n {
            return Err(InputError::Invalid {
                name: "plan_next",
                expected: "<= N",
                got: s.plan_next.to_string(),
            });
        }
        self.pronto.restore_solution(
            &s.x,
            &s.u,
            &s.k,
            s.has_solution,
            s.has_gains,
            s.info,
            &s.history,
        )?;
        self.u_prev = s.u_prev;
        self.failures = s.failures;
        self.x_pred = s.x_pred;
        self.last_cold = s.last_cold;
        self.steps = s.steps;
        self.plan.copy_from_slice(&s.plan);
        self.plan_next = s.plan_next;
        self.fallback = s.fallback;
        self.fallback_error = s.fallback_error.clone();
        self.barrier_weight = s.barrier_weight;
        Ok(())
    }

    /// Whether the controller warm-starts, its cold-start threshold and a copy of its
    /// optimizer settings: with the weights ([`Pronto::cost`]), horizon and budget, the
    /// configuration it was built with.
    pub fn config(&self) -> RhcConfig<NX, NU> {
        RhcConfig {
            horizon: self.horizon(),
            budget: self.budget,
            warm_start: self.warm_start,
            cold_start_after_failures: self.cold_after,
            settings: self.pronto.settings().clone(),
        }
    }
}

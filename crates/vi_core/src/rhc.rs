//! Receding-horizon control (the paper's Algorithm 1, MODEL_SPEC §7).
//!
//! At period `k` the caller passes the state estimate `x_est` at `t_k`, the reference
//! window for `[t_{k+1}, t_{k+1+N}]` and the input `u_now` applied over `[t_k, t_{k+1}]`.
//! The controller predicts `x_{k+1} = f(x_est, u_now)`, optimizes the window from there and
//! returns `U*[0]`, the input for `[t_{k+1}, t_{k+2}]`. It owns one [`Pronto`] workspace;
//! a step allocates nothing.

use std::time::Duration;

use nalgebra::{SMatrix, SVector};

use crate::cost::TrackingCost;
use crate::error::{InputError, StepError};
use crate::pronto::{
    Budget, Clock, InitialGuess, Pronto, ProntoError, Settings, SolveInfo, SolveStatus, StdClock,
};
use crate::system::DiscreteSystem;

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

/// Why a controller step produced no input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RhcError {
    /// `u_now` was not given on the first call (there is no previous input to default to).
    #[error("u_now: expected an input on the first call (there is no previous input), got None")]
    MissingInput,
    /// Bad arguments (lengths, non-finite values).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The prediction step `x_{k+1} = f(x_est, u_now)` failed.
    #[error("prediction step failed: {0}")]
    Predict(StepError),
    /// The optimizer found no feasible trajectory (the initial rollout failed).
    #[error(transparent)]
    Solve(#[from] ProntoError),
}

/// The receding-horizon controller. One per thread.
pub struct RecedingHorizonController<S, const NX: usize, const NU: usize, C = StdClock>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
{
    pronto: Pronto<S, NX, NU, C>,
    budget: Option<Duration>,
    warm_start: bool,
    cold_after: usize,
    u_prev: Option<SVector<f64, NU>>,
    failures: usize,
    x_pred: SVector<f64, NX>,
    pred_data: S::StageData,
    last_cold: bool,
    steps: usize,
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
        if config.cold_start_after_failures < 1 {
            return Err(InputError::Invalid {
                name: "cold_start_after_failures",
                expected: ">= 1",
                got: format!("{}", config.cold_start_after_failures),
            });
        }
        let cost = TrackingCost::new(q, r, qf, config.horizon)?;
        let pronto = Pronto::with_clock(system, cost, config.settings, clock)?;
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
        })
    }

    /// One control period. `x_ref` has `N + 1` states and `u_ref` `N` inputs (the window
    /// `[t_{k+1}, t_{k+1+N}]`); `u_now` defaults to the input the previous call returned.
    /// Returns `u_next = U*[0]`. The solution stays available through
    /// [`RecedingHorizonController::last_solution`] and [`RecedingHorizonController::optimizer`].
    ///
    /// # Errors
    /// [`RhcError::MissingInput`] when `u_now` is `None` on the first call (or after
    /// [`RecedingHorizonController::reset`]); [`RhcError::Input`] on bad lengths or
    /// non-finite values; [`RhcError::Predict`] when the prediction step fails;
    /// [`RhcError::Solve`] when no feasible window trajectory exists. On error the
    /// controller's previous input is kept.
    pub fn step(
        &mut self,
        x_est: &SVector<f64, NX>,
        x_ref: &[SVector<f64, NX>],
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
        self.pronto.set_reference(x_ref, u_ref)?;
        let x_pred = self
            .pronto
            .system()
            .step(x_est, &u_now, &mut self.pred_data)
            .map_err(RhcError::Predict)?;
        if !x_pred.iter().all(|v| v.is_finite()) {
            return Err(RhcError::Predict(StepError::NonFinite("predicted state")));
        }
        self.x_pred = x_pred;
        let budget = match self.budget {
            Some(d) => Budget::Deadline(t_entry + d),
            None => Budget::Unlimited,
        };
        let cold =
            !self.warm_start || !self.pronto.has_solution() || self.failures >= self.cold_after;
        let info = if cold {
            self.solve_cold(u_ref, budget)?
        } else {
            self.last_cold = false;
            match self
                .pronto
                .solve(&x_pred, InitialGuess::Previous { shift: 1 }, budget)
            {
                Ok(info) => info,
                // The projected warm start is infeasible: fall back to the reference rollout.
                Err(ProntoError::InitialRollout { .. }) => self.solve_cold(u_ref, budget)?,
                Err(e) => return Err(e.into()),
            }
        };
        if info.status == SolveStatus::LineSearchFailed {
            self.failures += 1;
        } else {
            self.failures = 0;
        }
        let u_next = self.pronto.u()[0];
        self.u_prev = Some(u_next);
        self.steps += 1;
        Ok(u_next)
    }

    fn solve_cold(
        &mut self,
        u_ref: &[SVector<f64, NU>],
        budget: Budget,
    ) -> Result<SolveInfo, ProntoError> {
        self.last_cold = true;
        self.failures = 0;
        let x_pred = self.x_pred;
        self.pronto
            .solve(&x_pred, InitialGuess::Inputs(u_ref), budget)
    }

    /// Summary of the last successful step's solve.
    pub fn last_solution(&self) -> Option<&SolveInfo> {
        self.pronto.info()
    }
    /// The optimizer: `x()`, `u()`, `gains()`, `history()` of the last solve.
    pub fn optimizer(&self) -> &Pronto<S, NX, NU, C> {
        &self.pronto
    }
    /// The optimizer, mutably (for example to change settings).
    pub fn optimizer_mut(&mut self) -> &mut Pronto<S, NX, NU, C> {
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
    /// Successful steps since construction or [`RecedingHorizonController::reset`].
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
    /// Successful steps since construction or reset.
    pub steps: usize,
}

impl<S, const NX: usize, const NU: usize, C> RecedingHorizonController<S, NX, NU, C>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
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

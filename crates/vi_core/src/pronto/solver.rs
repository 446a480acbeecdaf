//! The optimizer: its state, the solve loop of Algorithm 2 (initial projection, then
//! direction and line search until a status), accessors and checkpoints.

use nalgebra::{SMatrix, SVector};

use super::budget::{Budget, Clock, StdClock, UnitStats};
use super::direction::direction;
use super::linesearch::{Armijo, armijo, stop_before};
use super::projection::{Curve, project_linearized, rollout_linearized};
use super::result::{
    DirectionView, HistoryEntry, InitialGuess, ProntoError, SolveInfo, SolveStatus,
};
use super::settings::{Method, Settings};
use super::workspace::{Workspace, reserve_history};
use crate::cost::{Objective, TrackingCost, check_finite, check_len};
use crate::error::InputError;
use crate::limits::{Barrier, BarrierSchedule, Limits};
use crate::parallel::{StagePool, Stages};
use crate::system::DiscreteSystem;

/// Fraction to the boundary of a step under limits (see [`Barrier::max_step`]).
const TAU: f64 = 0.995;

/// The projection-based trajectory optimizer over a [`DiscreteSystem`].
///
/// Generic over the system `S`, the dimensions, the clock `C` (default [`StdClock`]) and
/// the cost `L` (default [`TrackingCost`] on the state; [`crate::cost::OutputCost`] for a
/// cost on an output of the state). One optimizer per thread; it keeps its last solution
/// for warm starts.
pub struct Pronto<S, const NX: usize, const NU: usize, C = StdClock, L = TrackingCost<NX, NU>>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    system: S,
    cost: L,
    settings: Settings<NX, NU>,
    clock: C,
    ws: Workspace<S::StageData, NX, NU>,
    history: Vec<HistoryEntry>,
    info: Option<SolveInfo>,
    has_solution: bool,
    has_gains: bool,
    limits: Option<Limits<NX, NU>>,
    schedule: BarrierSchedule,
    /// The first barrier weight of the next solve instead of the schedule's (one solve).
    warm_barrier: Option<f64>,
    /// The barrier weight the last solve ended at.
    weight: f64,
    max_violation: f64,
    pool: StagePool,
}

impl<S, const NX: usize, const NU: usize, L> Pronto<S, NX, NU, StdClock, L>
where
    S: DiscreteSystem<NX, NU>,
    L: Objective<NX, NU>,
{
    /// An optimizer on the real clock for the horizon of `cost` (`N = cost.horizon()`).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid.
    pub fn new(system: S, cost: L, settings: Settings<NX, NU>) -> Result<Self, InputError> {
        Self::with_clock(system, cost, settings, StdClock)
    }
}

impl<S, const NX: usize, const NU: usize, C, L> Pronto<S, NX, NU, C, L>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
{
    /// An optimizer with an injected clock (for example a [`FakeClock`](super::FakeClock)).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid, [`InputError::TooLarge`] when the
    /// workspace of the horizon exceeds [`MAX_WORKSPACE_BYTES`](super::MAX_WORKSPACE_BYTES),
    /// [`InputError::OutOfMemory`] when it cannot be allocated.
    pub fn with_clock(
        system: S,
        cost: L,
        settings: Settings<NX, NU>,
        clock: C,
    ) -> Result<Self, InputError> {
        settings.validate()?;
        let n = cost.horizon();
        let ws = Workspace::new(n, settings.threads > 1)?;
        let mut history = Vec::new();
        reserve_history(&mut history, settings.max_iterations)?;
        let pool = StagePool::new(settings.threads)?;
        Ok(Self {
            pool,
            system,
            ws,
            history,
            cost,
            settings,
            clock,
            info: None,
            has_solution: false,
            has_gains: false,
            limits: None,
            schedule: BarrierSchedule::default(),
            warm_barrier: None,
            weight: f64::NAN,
            max_violation: 0.0,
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
    pub fn cost(&self) -> &L {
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

    /// Replaces the settings (allocates only if `max_iterations` grew, and starts new
    /// worker threads if `threads` changed).
    ///
    /// # Errors
    /// [`InputError`] when the settings are invalid (the old ones are kept).
    pub fn set_settings(&mut self, settings: Settings<NX, NU>) -> Result<(), InputError> {
        settings.validate()?;
        let need = self.history_need(settings.max_iterations);
        reserve_history(&mut self.history, need)?;
        if settings.threads != self.pool.threads() {
            self.ws.set_trial_lin(settings.threads > 1)?;
            self.pool = StagePool::new(settings.threads)?;
        }
        self.settings = settings;
        Ok(())
    }

    /// History entries beyond `max_iterations + 1` (one direction per barrier reduction).
    fn history_need(&self, max_iterations: usize) -> usize {
        match self.limits {
            // A warm barrier start may restart the continuation once (with its failed
            // direction): twice the reductions.
            Some(_) => max_iterations.saturating_add(2 * self.schedule.reductions() + 2),
            None => max_iterations,
        }
    }

    /// Sets or clears the limits of every later solve (allocates only to make room for the
    /// continuation's extra history entries).
    ///
    /// With limits, every returned trajectory satisfies the input limits (box and rate)
    /// whatever the status, and the state limits whenever the projected start does (the
    /// barrier keeps every accepted iterate strictly inside); otherwise the state barrier
    /// is dropped for that solve, the inputs stay hard and [`Pronto::max_violation`]
    /// reports the states' violation. [`SolveInfo::cost`] stays the tracking cost.
    ///
    /// # Errors
    /// [`InputError::OutOfMemory`] (the old limits are kept).
    pub fn set_limits(&mut self, limits: Option<Limits<NX, NU>>) -> Result<(), InputError> {
        let old = std::mem::replace(&mut self.limits, limits);
        let need = self.history_need(self.settings.max_iterations);
        if let Err(e) = reserve_history(&mut self.history, need) {
            self.limits = old;
            return Err(e);
        }
        Ok(())
    }

    /// Sets the barrier continuation.
    ///
    /// # Errors
    /// [`InputError`] on a bad schedule (the old one is kept).
    pub fn set_barrier_schedule(&mut self, schedule: BarrierSchedule) -> Result<(), InputError> {
        schedule.validate()?;
        let old = std::mem::replace(&mut self.schedule, schedule);
        let need = self.history_need(self.settings.max_iterations);
        if let Err(e) = reserve_history(&mut self.history, need) {
            self.schedule = old;
            return Err(e);
        }
        Ok(())
    }

    /// The limits.
    pub fn limits(&self) -> Option<&Limits<NX, NU>> {
        self.limits.as_ref()
    }

    /// The barrier continuation.
    pub fn barrier_schedule(&self) -> &BarrierSchedule {
        &self.schedule
    }

    /// Starts the barrier continuation of the next solve (only that one) at the weight
    /// `mu`, clamped into `[final_weight, initial_weight]` of the schedule, instead of at
    /// `initial_weight`: for a warm start near the optimum of a barrier problem of weight
    /// `mu` (the previous solve's [`Pronto::barrier_weight`]), the continuation then goes
    /// on from where it was instead of restarting. `None` (or a NaN) restores the full
    /// schedule. Without limits it has no effect.
    pub fn set_warm_barrier(&mut self, mu: Option<f64>) {
        self.warm_barrier = mu.filter(|m| !m.is_nan());
    }

    /// The barrier weight the last solve ended at (`final_weight` after a converged
    /// solve under limits; NaN before the first solve or without limits).
    pub fn barrier_weight(&self) -> f64 {
        self.weight
    }

    /// Worst limit violation of the stored iterate after the last solve (0.0 without
    /// limits or when every limit holds).
    pub fn max_violation(&self) -> f64 {
        self.max_violation
    }

    /// Copies new references into the cost (`N + 1` rows of the cost's state term: states,
    /// or outputs for an output cost; `N` inputs). No allocation.
    ///
    /// # Errors
    /// [`InputError`] on wrong lengths or non-finite values.
    pub fn set_reference(
        &mut self,
        x_ref: &[L::Row],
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
        if let Some(l) = &self.limits {
            l.check_start(x0)?;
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

    /// Builds the projected initial iterate in the trial buffers; returns its cost and its
    /// barrier (with limits, the inputs are saturated into the strict interior, so the
    /// start is a strictly input-feasible trajectory).
    fn initial_iterate(
        &mut self,
        st: Stages<'_>,
        x0: &SVector<f64, NX>,
        init: InitialGuess<'_, NX, NU>,
        barrier: Option<&Barrier<'_, NX, NU>>,
    ) -> Result<(f64, f64), ProntoError> {
        let n = self.horizon();
        let ws = &mut self.ws;
        // The workers linearize a projected start behind its projection (the direction
        // re-solves the stages first with `resolve_stages`: nothing to gain then).
        let lin = !self.settings.resolve_stages;
        let (res, linearized) = match init {
            InitialGuess::Inputs(u) if barrier.is_some() => {
                // The open-loop guess, saturated: a projection with zero gains.
                ws.kproj.iter_mut().for_each(|k| *k = SMatrix::zeros());
                ws.ut.copy_from_slice(u);
                let (res, _) = project_linearized(
                    st,
                    &self.system,
                    &self.cost,
                    Curve {
                        x0,
                        xb: &ws.x,
                        ub: &ws.ut,
                        k: &ws.kproj,
                        dir: None,
                    },
                    barrier,
                    &mut ws.xt,
                    &mut ws.u,
                    &mut ws.datat,
                    None,
                );
                (res.inspect(|_| ws.ut.copy_from_slice(&ws.u)), false)
            }
            InitialGuess::Inputs(u) => {
                ws.ut.copy_from_slice(u);
                let (res, linearized) = rollout_linearized(
                    st,
                    &self.system,
                    x0,
                    &mut ws.ut,
                    &mut ws.xt,
                    &mut ws.datat,
                    lin.then_some((&mut ws.at[..], &mut ws.bt[..])),
                );
                (
                    res.map(|()| (self.cost.value(&ws.xt, &ws.ut), 0.0)),
                    linearized,
                )
            }
            InitialGuess::Project { x, u, k } => {
                ws.kproj.copy_from_slice(k);
                project_linearized(
                    st,
                    &self.system,
                    &self.cost,
                    Curve {
                        x0,
                        xb: x,
                        ub: u,
                        k: &ws.kproj,
                        dir: None,
                    },
                    barrier,
                    &mut ws.xt,
                    &mut ws.ut,
                    &mut ws.datat,
                    lin.then_some((&mut ws.at[..], &mut ws.bt[..])),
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
                project_linearized(
                    st,
                    &self.system,
                    &self.cost,
                    Curve {
                        x0,
                        xb: &ws.x,
                        ub: &ws.u,
                        k: &ws.kproj,
                        dir: None,
                    },
                    barrier,
                    &mut ws.xt,
                    &mut ws.ut,
                    &mut ws.datat,
                    lin.then_some((&mut ws.at[..], &mut ws.bt[..])),
                )
            }
        };
        ws.trial_linearized = linearized;
        match res {
            Ok(jb) => {
                ws.accept_trial();
                Ok(jb)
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
        // The workers (if any) stay awake for the whole solve.
        let pool = self.pool.clone();
        pool.session(self.cost.horizon(), |st| {
            self.solve_on(st, x0, init, budget)
        })
    }

    fn solve_on(
        &mut self,
        st: Stages<'_>,
        x0: &SVector<f64, NX>,
        init: InitialGuess<'_, NX, NU>,
        budget: Budget,
    ) -> Result<SolveInfo, ProntoError> {
        let t_start = self.clock.now();
        // (The system may have changed since the last solve.)
        self.ws.forget_linearizations();
        self.history.clear();
        self.info = None;
        let warm_barrier = self.warm_barrier.take();
        self.validate_guess(x0, &init)?;
        let deadline = budget.deadline(t_start);
        let limits = self.limits;
        let mut mu = match warm_barrier {
            Some(m) => m.clamp(self.schedule.final_weight, self.schedule.initial_weight),
            None => self.schedule.initial_weight,
        };
        self.weight = f64::NAN;
        let mut states = limits.is_some_and(|l| l.has_state_limits());
        let bar = |mu, states| {
            limits.as_ref().map(|l| Barrier {
                limits: l,
                weight: mu,
                states,
            })
        };
        let init_res = self.initial_iterate(st, x0, init, bar(mu, states).as_ref());
        let (j0, mut bval) = match init_res {
            Ok(jb) => jb,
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
        // A start outside the state limits: the states leave the barrier for this solve.
        if let Some(b) = bar(mu, states)
            && bval == f64::INFINITY
        {
            states = false;
            bval = Barrier { states, ..b }.value(&self.ws.x, &self.ws.u);
        }
        // A warm barrier start whose line search fails restarts the continuation at the
        // schedule's first weight, once, from the (strictly feasible) current iterate.
        let mut warm_restart =
            limits.is_some() && warm_barrier.is_some_and(|_| mu < self.schedule.initial_weight);
        let newton_first = warm_restart;
        let initial_weight = self.schedule.initial_weight;
        let mut restart_once = |mu: &mut f64| {
            let r = std::mem::take(&mut warm_restart);
            if r {
                *mu = initial_weight;
            }
            r
        };
        let mut cost = j0;
        let mut iterations = 0usize;
        let mut trials_total = 0usize;
        let mut last_dcost = f64::NAN;
        let status = loop {
            if iterations >= s.max_iterations {
                break SolveStatus::MaxIterations;
            }
            let j_dir = self.history.len();
            // A warm barrier start is near a barrier optimum: newton from the first
            // direction (a steepest step there is cut to nothing by the barrier).
            let requested = if newton_first {
                s.method
            } else {
                s.method_for(j_dir)
            };
            let now = self.clock.now();
            let pred = dir_stats.predict(s.predictor).unwrap_or(first_dir);
            if stop_before(deadline, now, pred) {
                break SolveStatus::TimeLimit;
            }
            let dres = direction(
                &self.system,
                &self.cost,
                s,
                st,
                &mut self.ws,
                requested,
                bar(mu, states).as_ref(),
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
                if restart_once(&mut mu) {
                    continue;
                }
                break SolveStatus::LineSearchFailed;
            }
            if dcost.abs() < s.tolerance {
                // Continuation: the barrier problem of weight μ is solved; go on with a
                // smaller weight until the last one has converged.
                if limits.is_some() && mu > self.schedule.final_weight {
                    mu = (mu * self.schedule.factor).max(self.schedule.final_weight);
                    continue;
                }
                break SolveStatus::Converged;
            }
            // Under limits the line search starts at the fraction-to-the-boundary step (the
            // stored direction is scaled to it).
            let t = match bar(mu, states) {
                Some(b) => b.max_step(&self.ws.x, &self.ws.u, &self.ws.dx, &self.ws.du, TAU),
                None => 1.0,
            };
            if t < 1.0 {
                self.ws.dx.iter_mut().for_each(|v| *v *= t);
                self.ws.du.iter_mut().for_each(|v| *v *= t);
            }
            let Armijo {
                accepted,
                timed_out,
                trials,
            } = armijo(
                st,
                &self.system,
                &self.cost,
                s,
                &self.clock,
                deadline,
                x0,
                &mut self.ws,
                cost + mu * bval,
                dcost * t,
                bar(mu, states).as_ref(),
                &mut trial_stats,
                roll,
            );
            trials_total += trials as usize;
            let entry = self.history.last_mut().expect("entry pushed above");
            entry.trials = trials;
            match accepted {
                Some((i, jt, bt)) => {
                    self.ws.accept_trial();
                    entry.armijo_exponent = Some(i);
                    entry.cost_after = jt;
                    cost = jt;
                    bval = bt;
                    iterations += 1;
                }
                None if timed_out => break SolveStatus::TimeLimit,
                None if restart_once(&mut mu) => {}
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
        self.max_violation = limits.map_or(0.0, |l| l.max_violation(&self.ws.x, &self.ws.u));
        self.weight = if limits.is_some() { mu } else { f64::NAN };
        self.info = Some(info);
        Ok(info)
    }
}

/// Export and import of the stored solution (for checkpoints: the Python bindings pickle a
/// controller's warm-start state with these).
impl<S, const NX: usize, const NU: usize, C, L> Pronto<S, NX, NU, C, L>
where
    S: DiscreteSystem<NX, NU>,
    C: Clock,
    L: Objective<NX, NU>,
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
        self.ws.forget_linearizations();
        self.ws.kproj.copy_from_slice(k);
        self.has_solution = has_solution;
        self.has_gains = has_gains;
        self.info = info;
        Ok(())
    }
}

//! What a solve returns: its status, summary, history and errors, and the initial guess
//! it starts from.

use std::time::Duration;

use nalgebra::{SMatrix, SVector};

use super::settings::Method;
use crate::error::{InputError, StepError};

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
    /// Whether [`Pronto::gains`](super::Pronto::gains) holds projection gains of this solve (false only when no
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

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
//! system's domain ([`DiscreteSystem::input_in_domain`](crate::system::DiscreteSystem::input_in_domain)): `x0` and the initial inputs are
//! validated, and a projection that leaves the domain fails like a failed step.
//!
//! # Where each step lives
//! | Step of Algorithm 2 | File |
//! |---|---|
//! | projection `P(x̄, ū)` (initial iterate and every trial; with worker threads, linearized behind it) | `projection.rs` |
//! | descent direction: linearization, quadratic model, LQ subproblem, fallback | `direction.rs` |
//! | the newton direction's backward passes, fused and pipelined over two threads | `fused.rs` |
//! | Armijo line search through the projection | `linesearch.rs` |
//! | the loop, statuses, history, warm start | `solver.rs` |
//! | the wall-clock budget and its predictor | `budget.rs` |
//! | buffers | `workspace.rs` |
//! | statuses, summaries, errors, initial guesses | `result.rs` |
//!
//! # Limits
//! With [`Pronto::set_limits`] the same steps solve the barrier problem of
//! [`crate::limits`]: the projection saturates the inputs (input limits hold on every
//! trajectory), the direction adds the barrier's gradient and Hessian to the cost's, the
//! line search rejects trials outside the limits and compares `J + μB`, and the solver
//! lowers `μ` along a [`crate::limits::BarrierSchedule`] each time a weight has converged.
//! [`SolveInfo::cost`] stays the tracking cost; [`Pronto::max_violation`] reports limits
//! that could not be met (a start outside the state limits).

mod budget;
mod direction;
mod fused;
mod linesearch;
mod projection;
mod result;
mod settings;
mod solver;
mod workspace;

pub use budget::{
    Budget, Clock, FakeClock, MAX_BUDGET_SECS, Predictor, StdClock, duration_from_secs,
};
pub use result::{DirectionView, HistoryEntry, InitialGuess, ProntoError, SolveInfo, SolveStatus};
pub use settings::{
    MAX_ARMIJO_STEPS, MAX_FIRST_DIRECTION_FACTOR, MAX_ITERATIONS, Method, Settings,
};
pub use solver::Pronto;
pub use workspace::MAX_WORKSPACE_BYTES;

pub use crate::system::rollout;

//! # vi_core
//!
//! The numerical core of craneopt: real-time trajectory generation and receding-horizon
//! control for mechanical systems built on discrete mechanics.
//!
//! * [`mechanics`]: continuous mechanical systems (Lagrangian, forcing, holonomic
//!   constraints) split into dynamic and kinematic configurations: the planar and the
//!   spatial (3-D) crane (one model, [`mechanics::crane`]), user-defined frames systems
//!   ([`mechanics::frames`]), and the continuous equations of motion of any of them for a
//!   true-plant simulation ([`mechanics::continuous`]).
//! * [`vi`]: the midpoint variational integrator, a causal one-step map
//!   `(q_k, p_k) -> (q_{k+1}, p_{k+1})` solved by Newton's method, with exact first- and
//!   second-order linearizations (implicit-function theorem at the converged root).
//! * [`integrators`]: explicit RK4 and Euler integrators of the crane in minimal
//!   coordinates, with exact derivatives, and the output map to the VI's state layout.
//! * [`system`]: the [`system::DiscreteSystem`] trait `x_{k+1} = f(x_k, u_k)` that LQR,
//!   the projection and the optimizer see.
//! * [`lqr`]: time-varying Riccati recursions, the LQ subproblem and the infinite-horizon DARE.
//! * [`cost`]: the quadratic tracking cost.
//! * [`limits`]: input, rate and state limits and their log barriers.
//! * [`pronto`]: the projection-based trajectory optimizer with a hard wall-clock budget.
//! * [`parallel`]: the optimizer's worker threads for per-stage work, a team that stays
//!   awake while a solve runs (bit-identical for any thread count).
//! * [`rhc`]: the receding-horizon controller (Algorithm 1).
//!
//! The scalar is fixed to `f64`; dimensions are const generics, so the hot loop works on
//! stack-allocated `nalgebra` matrices and allocates nothing.
#![deny(missing_docs)]

pub mod cancel;
pub mod cost;
pub mod error;
pub mod integrators;
pub mod limits;
pub mod lqr;
pub mod mechanics;
pub mod parallel;
pub mod pronto;
pub mod rhc;
pub mod system;
pub mod vi;

pub use error::{InputError, LqrError, StepError};
pub use limits::{KinematicMap, Limits};
pub use mechanics::{
    FrameSystem, FramesMechanics, InvalidModel, InvalidParameter, Mechanics, PlanarCrane,
    SpatialCrane,
};
pub use system::DiscreteSystem;
pub use vi::{CraneVI, MidpointStageData, MidpointVI, SpatialCraneVI};

//! Variational integrators.
//!
//! * [`midpoint`]: the midpoint variational integrator [`MidpointVI`] (and the crane aliases
//!   [`CraneVI`], [`SpatialCraneVI`]) as a [`crate::DiscreteSystem`]: the step and its
//!   per-stage data.
//! * [`settings`]: its constructors, tolerances and time step.
//! * `del` (private): the DEL equations and their linear algebra.
//! * `newton` (private): Newton's method on them.
//! * [`linearize`]: the exact first and second derivatives of the step.

mod del;
pub mod linearize;
pub mod midpoint;
mod newton;
pub mod settings;

pub use midpoint::{CraneVI, MidpointStageData, MidpointVI, SpatialCraneVI};
pub use settings::{DEFAULT_CONSTRAINT_TOLERANCE, DEFAULT_MAX_ITERATIONS, DEFAULT_TOLERANCE};

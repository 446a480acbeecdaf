//! Variational integrators.
//!
//! * [`midpoint`]: the midpoint variational integrator [`MidpointVI`] (and the crane aliases
//!   [`CraneVI`], [`SpatialCraneVI`]) as a [`crate::DiscreteSystem`].
//! * [`linearize`]: its exact first and second derivatives.

pub mod linearize;
pub mod midpoint;

pub use midpoint::{
    CraneVI, DEFAULT_CONSTRAINT_TOLERANCE, DEFAULT_MAX_ITERATIONS, DEFAULT_TOLERANCE,
    MidpointStageData, MidpointVI, SpatialCraneVI,
};

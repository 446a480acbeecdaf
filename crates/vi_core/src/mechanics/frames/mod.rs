//! User-defined mechanical systems built from a tree of frames, with trep's conventions.
//!
//! * [`spec`]: the plain-data description ([`FramesSpec`]: configurations, frames,
//!   gravity, damping, distance constraints, force inputs) and its validated form
//!   [`FrameSystem`] (trep's configuration order, names, sizes, frame positions, energy).
//! * `tree` (private): frame poses and velocities, written once for any scalar, so the
//!   derivatives come from automatic differentiation of the same code.
//! * [`mechanics`]: [`FramesMechanics`], the [`crate::Mechanics`] implementation in a
//!   compiled [`SizeClass`] with inert padding, the [`Embedding`] of the user's layouts
//!   into the padded ones, and the integrator aliases [`FramesVISmall`],
//!   [`FramesVIMedium`], [`FramesVILarge`].
//!
//! Frames: `tx, ty, tz` translate along the parent's axis by a configuration or a fixed
//! number, `rx, ry, rz` rotate about it. A frame may carry a point mass and a diagonal
//! inertia about its own axes: `T = ½ m |ṗ|² + ½ ω_bᵀ diag(I) ω_b`. Gravity
//! `V = −Σ m g·p`, damping `F_i = −c_i q̇_i` on dynamic configurations, force inputs
//! `F_config = u`, distance constraints `h = |p_a − p_b|² − L²` with `L` fixed or a
//! kinematic configuration (which must stay `> 0`: the kinematic domain).

pub mod mechanics;
pub mod spec;
mod tree;

pub use mechanics::{
    ClassSizes, Embedding, FramesMechanics, FramesMechanicsLarge, FramesMechanicsMedium,
    FramesMechanicsSmall, FramesVILarge, FramesVIMedium, FramesVISmall, SizeClass,
};
pub use spec::{
    ConfigSpec, DistanceLength, DistanceSpec, ForceSpec, FrameKind, FrameSpec, FrameSystem,
    FrameValue, FramesSpec, MAX_FRAMES,
};

/// A frames system that was rejected; the message names the offending frame,
/// configuration, distance or force.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid frames system: {message}")]
pub struct InvalidModel {
    /// What is wrong, naming the offending part.
    pub message: String,
}

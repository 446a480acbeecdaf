//! The discrete-system view `x_{k+1} = f(x_k, u_k)` used by LQR, the projection and the
//! optimizer.

use nalgebra::{SMatrix, SVector};

use crate::error::StepError;

/// A discrete-time system `x_{k+1} = f(x_k, u_k)` with exact first and second derivatives.
///
/// The system itself is immutable (`&self`); whatever a step computes that its derivatives
/// need (for the midpoint VI: the converged root and multipliers) is kept in a per-stage
/// [`DiscreteSystem::StageData`] that the caller owns. This is the model/data split: a
/// trajectory of `N` stages keeps `N` data values, allocated once, and derivatives along a
/// rollout reuse the roots the rollout found instead of re-solving.
pub trait DiscreteSystem<const NX: usize, const NU: usize> {
    /// Per-stage cache written by [`DiscreteSystem::step`] and read by the derivatives.
    type StageData: Clone + Default + Send;

    /// Computes `x_next = f(x, u)` and fills `data` for later derivative calls.
    fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError>;

    /// First derivatives `A = ∂f/∂x` and `B = ∂f/∂u` at `(x, u)`, where `data` was filled
    /// by `step(x, u, data)`.
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
    );

    /// Second derivatives of the scalar `z · f(x, u)`: `fxx = ∂²(z·f)/∂x²`,
    /// `fxu = ∂²(z·f)/∂x∂u`, `fuu = ∂²(z·f)/∂u²`, where `data` was filled by
    /// `step(x, u, data)`.
    #[allow(clippy::too_many_arguments)]
    fn second_order(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NU>,
        fuu: &mut SMatrix<f64, NU, NU>,
    );
}

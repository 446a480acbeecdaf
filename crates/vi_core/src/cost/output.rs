//! Costs on a nonlinear output of the state (acados' `NONLINEAR_LS`).
//!
//! For a map `y = y(x)` ([`OutputMap`], `NX → NY`) with Jacobian `C = ∂y/∂x` and the
//! tracking weights of [`TrackingCost`] on the output,
//!
//! `J(X, U) = Σ_{k<N} ½|y(x_k) − ȳ_k|²_Q + ½|u_k − ū_k|²_R + ½|y(x_N) − ȳ_N|²_{Q_f}`,
//!
//! with derivatives, for `e = y(x) − ȳ`:
//!
//! * `l_x = Cᵀ Q e`, `l_u = R (u − ū)`;
//! * exact `l_xx = Cᵀ Q C + Σ_i (Q e)_i ∇²y_i` (the second term is
//!   [`OutputMap::output_hessian_contracted`] with weights `Q e`), `l_xu = 0`, `l_uu = R`;
//! * Gauss–Newton `l_xx ≈ Cᵀ Q C` (positive semidefinite), the quasi-Newton model.
//!
//! The references `ȳ` are rows of the output (`NY`), so integrators with different states
//! optimize the same cost with the same `Q`, `R` and reference rows. With the identity
//! output ([`IdentityOutput`]) every quantity equals [`TrackingCost`]'s bit for bit.

use nalgebra::{SMatrix, SVector};

use super::{CostHessian, Objective, StageHessian, TrackingCost};
use crate::error::InputError;
pub use crate::integrators::OutputMap;

/// The identity output `y(x) = x` (a cost on the system's own state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct IdentityOutput;

impl<const N: usize> OutputMap<N, N> for IdentityOutput {
    #[inline(always)]
    fn output(&self, x: &SVector<f64, N>) -> SVector<f64, N> {
        *x
    }
    #[inline(always)]
    fn output_jacobian(&self, _x: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        SMatrix::identity()
    }
    #[inline(always)]
    fn output_hessian_contracted(
        &self,
        _x: &SVector<f64, N>,
        _w: &SVector<f64, N>,
    ) -> SMatrix<f64, N, N> {
        SMatrix::zeros()
    }
}

/// A [`TrackingCost`] on the output `y(x)` of the state (see the module documentation).
/// Allocates only in [`OutputCost::new`] (the references).
#[derive(Debug, Clone)]
pub struct OutputCost<Y, const NX: usize, const NY: usize, const NU: usize> {
    map: Y,
    tracking: TrackingCost<NY, NU>,
}

impl<Y, const NX: usize, const NY: usize, const NU: usize> OutputCost<Y, NX, NY, NU>
where
    Y: OutputMap<NX, NY>,
{
    /// The cost `tracking` (weights and references on the output) on the output `map`.
    pub fn new(map: Y, tracking: TrackingCost<NY, NU>) -> Self {
        Self { map, tracking }
    }

    /// A cost for horizon `n` with output weights `Q`, `Q_f` (`NY × NY`), input weight `R`
    /// and zero references.
    ///
    /// # Errors
    /// As [`TrackingCost::new`].
    pub fn with_weights(
        map: Y,
        q: SMatrix<f64, NY, NY>,
        r: SMatrix<f64, NU, NU>,
        qf: SMatrix<f64, NY, NY>,
        n: usize,
    ) -> Result<Self, InputError> {
        Ok(Self::new(map, TrackingCost::new(q, r, qf, n)?))
    }

    /// The output map.
    pub fn map(&self) -> &Y {
        &self.map
    }

    /// The tracking cost on the output (weights `Q`, `R`, `Q_f`, references `ȳ`, `ū`).
    pub fn tracking(&self) -> &TrackingCost<NY, NU> {
        &self.tracking
    }

    /// Copies new references (`N + 1` output rows, `N` inputs). No allocation.
    ///
    /// # Errors
    /// As [`TrackingCost::set_reference`].
    pub fn set_reference(
        &mut self,
        y_ref: &[SVector<f64, NY>],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError> {
        self.tracking.set_reference(y_ref, u_ref)
    }

    /// `Cᵀ M C + [exact] Σ_i (M e)_i ∇²y_i` at `x` for weight `M` and output error `e`.
    #[inline(always)]
    fn state_hessian(
        &self,
        x: &SVector<f64, NX>,
        m: &SMatrix<f64, NY, NY>,
        e: &SVector<f64, NY>,
        model: CostHessian,
    ) -> SMatrix<f64, NX, NX> {
        let c = self.map.output_jacobian(x);
        let gn = c.tr_mul(&(m * c));
        match model {
            CostHessian::GaussNewton => gn,
            CostHessian::Exact => gn + self.map.output_hessian_contracted(x, &(m * e)),
        }
    }
}

impl<Y, const NX: usize, const NY: usize, const NU: usize> Objective<NX, NU>
    for OutputCost<Y, NX, NY, NU>
where
    Y: OutputMap<NX, NY> + Sync,
{
    type Row = SVector<f64, NY>;

    #[inline(always)]
    fn horizon(&self) -> usize {
        self.tracking.horizon()
    }

    fn set_reference(
        &mut self,
        x_ref: &[SVector<f64, NY>],
        u_ref: &[SVector<f64, NU>],
    ) -> Result<(), InputError> {
        self.tracking.set_reference(x_ref, u_ref)
    }

    #[inline(always)]
    fn stage(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.tracking.stage(k, &self.map.output(x), u)
    }

    #[inline(always)]
    fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        self.tracking.terminal(&self.map.output(x))
    }

    #[inline(always)]
    fn stage_gradient(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NU>) {
        let (ly, lu) = self.tracking.stage_gradient(k, &self.map.output(x), u);
        (self.map.output_jacobian(x).tr_mul(&ly), lu)
    }

    #[inline(always)]
    fn terminal_gradient(&self, x: &SVector<f64, NX>) -> SVector<f64, NX> {
        let ly = self.tracking.terminal_gradient(&self.map.output(x));
        self.map.output_jacobian(x).tr_mul(&ly)
    }

    #[inline(always)]
    fn stage_hessian(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        model: CostHessian,
    ) -> StageHessian<NX, NU> {
        let y = self.map.output(x);
        // The tracking cost's blocks on the output: `l_yy = Q`, `l_yu = 0`, `l_uu = R`; so
        // `l_xu = Cᵀ l_yu = 0` and `l_uu` is the tracking cost's.
        let (lyy, _, luu) = self.tracking.stage_hessian(k, &y, u, model);
        let e = self.tracking.state_error(k, &y);
        (
            self.state_hessian(x, &lyy, &e, model),
            SMatrix::zeros(),
            luu,
        )
    }

    #[inline(always)]
    fn terminal_hessian(&self, x: &SVector<f64, NX>, model: CostHessian) -> SMatrix<f64, NX, NX> {
        let y = self.map.output(x);
        let n = self.horizon();
        let myy = self.tracking.terminal_hessian(&y, model);
        self.state_hessian(x, &myy, &self.tracking.state_error(n, &y), model)
    }
}

//! The midpoint variational integrator as a discrete system.
//!
//! For a [`Mechanics`] with configurations `q = (q_d, q_k)` the step `k → k+1` solves the
//! forced, constrained discrete Euler–Lagrange (DEL) equations of the midpoint discrete
//! Lagrangian `L_d(q1, q2) = Δt L((q1 + q2)/2, (q2 − q1)/Δt)` for the unknowns
//! `s = (q_d(k+1), λ_k)`:
//!
//! ```text
//! F_d = p(k) + D1 L_d(q(k), q(k+1))_d + Δt F(q_mid, q̇_mid) − ∂h/∂q_d(q(k))ᵀ λ = 0
//! F_c = h(q(k+1)) = 0,           q(k+1) = (q_d(k+1), ρ)
//! ```
//!
//! and then sets `p(k+1) = D2 L_d(q(k), q(k+1))_d` (all forcing goes into the left force).
//! Newton's method with the exact Jacobian starts from `q_d(k+1) = q_d(k)`, `λ = 0` and
//! stops, checked before each update, when `‖F_d‖₂ < tolerance` and
//! `max_c |h_c(q(k+1))| < constraint_tolerance`.
//!
//! The discrete-system view has state `x = [q (NQ); p (ND); v (NK)]` (`NX = NQ + ND + NK`),
//! with `v` the kinematic velocities, and input `u = ρ = q_k(k+1)` (`NK`):
//! `f(x, u) = [q_d(k+1); ρ; p(k+1); (ρ − q_k(k))/Δt]`.
//!
//! Where each part lives: the settings in [`super::settings`], the DEL residual and its
//! linear algebra in `del.rs`, Newton's loop in `newton.rs`, the step and the
//! [`crate::DiscreteSystem`] impl here, the derivatives in [`super::linearize`].

use nalgebra::{SMatrix, SVector};

use super::del::all_finite;
use super::newton::NewtonRoot;
use crate::error::StepError;
use crate::mechanics::{Mechanics, PlanarCrane, SpatialCrane};
use crate::system::StepGuess;

/// The midpoint variational integrator for a mechanical system `M`.
///
/// Const parameters: `NQ` configurations of which `ND` dynamic and `NK` kinematic, `NC`
/// constraints, `NS = ND + NC` DEL unknowns and `NX = NQ + ND + NK` states. The relations
/// are checked at compile time when the integrator is constructed. The input dimension is
/// `NK`. Use an alias such as [`CraneVI`] to name a concrete integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MidpointVI<
    M,
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NX: usize,
> {
    pub(crate) mechanics: M,
    pub(crate) dt: f64,
    pub(crate) inv_dt: f64,
    pub(crate) tolerance: f64,
    pub(crate) constraint_tolerance: f64,
    pub(crate) max_iterations: usize,
    /// `K⁻¹` factored once, when the mechanics declares `K` constant
    /// ([`Mechanics::CONSTANT_DYNAMIC_HESSIAN`]) and it is invertible.
    pub(crate) constant_k_inverse: Option<SMatrix<f64, ND, ND>>,
}

/// The midpoint VI of the planar crane: state `[xm, ym, xr, r, pxm, pym, vxr, vr]`,
/// input `[xr(k+1), r(k+1)]`.
pub type CraneVI = MidpointVI<PlanarCrane, 4, 2, 2, 1, 3, 8>;

/// The midpoint VI of the spatial crane: state
/// `[xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]`, input
/// `[xr(k+1), yr(k+1), r(k+1)]`.
pub type SpatialCraneVI = MidpointVI<SpatialCrane, 6, 3, 3, 1, 4, 12>;

/// The per-stage data of a midpoint VI step: the converged root, which the derivatives
/// start from. Only a successful step writes it (the fields are private, so no caller can
/// forge a root that the derivatives would trust); read it through the accessors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MidpointStageData<const NQ: usize, const NC: usize> {
    /// The converged configuration `q(k+1)` (all configurations, dynamic first).
    pub(super) q2: SVector<f64, NQ>,
    /// The constraint multipliers `λ_k` of the step.
    pub(super) lambda: SVector<f64, NC>,
    /// Newton updates taken.
    pub(super) iterations: usize,
    /// `‖(F_d, h)‖₂²` of the DEL residual at the returned root (squared: the square root
    /// is taken only when asked for, by [`MidpointStageData::residual_norm`]).
    pub(super) residual_norm2: f64,
    /// `true` once a step has succeeded and filled this value.
    pub(super) valid: bool,
}

impl<const NQ: usize, const NC: usize> MidpointStageData<NQ, NC> {
    /// `‖(F_d, h)‖₂` of the DEL residual at the returned root.
    #[inline]
    pub fn residual_norm(&self) -> f64 {
        self.residual_norm2.sqrt()
    }

    /// The converged configuration `q(k+1)` (all configurations, dynamic first).
    #[inline]
    pub fn q2(&self) -> &SVector<f64, NQ> {
        &self.q2
    }

    /// The constraint multipliers `λ_k` of the step.
    #[inline]
    pub fn lambda(&self) -> &SVector<f64, NC> {
        &self.lambda
    }

    /// The Newton updates the step took.
    #[inline]
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// `true` once a step has succeeded and filled this value (a failed step clears it).
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.valid
    }
}

impl<const NQ: usize, const NC: usize> Default for MidpointStageData<NQ, NC> {
    fn default() -> Self {
        Self {
            q2: SVector::zeros(),
            lambda: SVector::zeros(),
            iterations: 0,
            residual_norm2: 0.0,
            valid: false,
        }
    }
}

impl<
    M,
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NX: usize,
> MidpointVI<M, NQ, ND, NK, NC, NS, NX>
where
    M: Mechanics<NQ, ND, NK, NC>,
{
    /// One step from an explicit Newton initial guess `(qd2_guess, lambda_guess)`.
    /// [`crate::DiscreteSystem::step`] is this with `qd2_guess = q_d(k)`, `lambda_guess = 0`;
    /// trep's `DSystem.step` warm-starts `λ` from the previous step.
    ///
    /// Only the Newton iterates' Jacobians are factored; the derivative calls factor the
    /// one at the root ([`Self::del_jacobian_inverse`]), so a step that is not linearized
    /// (a line-search rollout, a simulation) does not pay for it.
    ///
    /// # Errors
    /// [`StepError::NonFinite`] for a non-finite state (`q(k)`, `p(k)`; the kinematic
    /// velocities in `x` are not read) or input, or a non-finite residual (which is also
    /// what a non-finite guess gives), [`StepError::SingularJacobian`] if a
    /// Newton iterate's DEL Jacobian cannot be factored,
    /// [`StepError::NewtonDidNotConverge`] after `max_iterations` updates. `data` is left
    /// with `valid = false` on failure.
    pub fn step_from_guess(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        qd2_guess: &SVector<f64, ND>,
        lambda_guess: &SVector<f64, NC>,
        data: &mut MidpointStageData<NQ, NC>,
    ) -> Result<SVector<f64, NX>, StepError> {
        let () = Self::DIMENSIONS_OK;
        let start = (*qd2_guess, *lambda_guess);
        // A constant K is factored once; each case gets a Newton loop of its own (a
        // separate instance, not a branch inside a shared one, which would cost the
        // constant case the general case's registers).
        if let Some(kinv) = self.constant_newton_block_inverse() {
            return self.step_impl::<true>(x, u, start, &kinv, data);
        }
        self.step_impl::<false>(x, u, start, &SMatrix::zeros(), data)
    }

    /// [`Self::step_from_guess`]; with `CONSTANT_K`, `kinv` is the constant `K⁻¹`.
    #[inline(always)]
    fn step_impl<const CONSTANT_K: bool>(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        start: (SVector<f64, ND>, SVector<f64, NC>),
        kinv: &SMatrix<f64, ND, ND>,
        data: &mut MidpointStageData<NQ, NC>,
    ) -> Result<SVector<f64, NX>, StepError> {
        data.valid = false;
        // Every entry of q(k), p(k) and u enters the residual, so non-finite arguments are
        // caught by its check in `newton` and named there, off the hot path.
        let (q1, _) = Self::split_state(x);
        let dh1 = self.mechanics.constraint_jacobian(&q1);
        let g1 = dh1.fixed_view::<NC, ND>(0, 0).into_owned();
        let y = kinv * g1.transpose();
        let NewtonRoot {
            q2,
            lambda,
            iterations,
            residual_norm2,
            grad,
        } = self.newton(x, u, &dh1, start, |q2, fd, h| {
            if CONSTANT_K {
                // K⁻¹ and K⁻¹G1ᵀ are the same for every iterate.
                Self::schur_solve(kinv, &y, &self.constraint_block(q2), fd, h)
            } else {
                self.solve_del(&q1, q2, &g1, fd, h)
            }
        })?;
        // Discrete Legendre transform p(k+1) = D2 L_d, from the last residual's gradient.
        let d2 = grad.q * (0.5 * self.dt) + grad.v;
        let mut out = SVector::<f64, NX>::zeros();
        out.fixed_rows_mut::<NQ>(0).copy_from(&q2);
        out.fixed_rows_mut::<ND>(NQ)
            .copy_from(&d2.fixed_rows::<ND>(0));
        let vk = (u - q1.fixed_rows::<NK>(ND)) * self.inv_dt;
        out.fixed_rows_mut::<NK>(NQ + ND).copy_from(&vk);
        if !all_finite(out.as_slice()) {
            return Err(StepError::NonFinite("next state"));
        }
        data.q2 = q2;
        data.lambda = lambda;
        data.iterations = iterations;
        data.residual_norm2 = residual_norm2;
        data.valid = true;
        Ok(out)
    }

    /// Simulates `x_{k+1} = f(x_k, u_k)` for all inputs ([`crate::system::rollout`]: each
    /// step continues from the previous one's multipliers). Returns `N + 1` states.
    ///
    /// # Errors
    /// The first [`StepError`] met.
    pub fn rollout(
        &self,
        x0: &SVector<f64, NX>,
        inputs: &[SVector<f64, NK>],
    ) -> Result<Vec<SVector<f64, NX>>, StepError> {
        let mut xs = vec![*x0; inputs.len() + 1];
        let mut data = vec![MidpointStageData::default(); inputs.len()];
        crate::system::rollout(self, x0, inputs, &mut xs, &mut data).map_err(|(_, e)| e)?;
        Ok(xs)
    }
}

impl<
    M,
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NS: usize,
    const NX: usize,
> crate::DiscreteSystem<NX, NK> for MidpointVI<M, NQ, ND, NK, NC, NS, NX>
where
    M: Mechanics<NQ, ND, NK, NC>,
{
    type StageData = MidpointStageData<NQ, NC>;

    const DOMAIN: &'static str = M::KINEMATIC_DOMAIN;

    /// The inputs are the kinematic configurations at the next step.
    #[inline(always)]
    fn input_in_domain(&self, u: &SVector<f64, NK>) -> bool {
        self.mechanics.kinematic_in_domain(u)
    }

    /// The kinematic configurations in `q(k)`.
    #[inline(always)]
    fn state_in_domain(&self, x: &SVector<f64, NX>) -> bool {
        self.mechanics
            .kinematic_in_domain(&x.fixed_rows::<NK>(ND).into_owned())
    }

    #[inline]
    fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError> {
        self.step_guessed(x, u, StepGuess::Cold, data)
    }

    /// Newton starts from `q_d(k+1) = q_d(k)` with `λ = 0` ([`StepGuess::Cold`]) or with
    /// the previous stage's `λ` ([`StepGuess::Continue`]), or from the hinted next
    /// configuration with `λ = 0` ([`StepGuess::Near`]): trep's `DSystem.set`, `step` and
    /// linearization hints.
    #[inline]
    fn step_guessed(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        guess: StepGuess<'_, NX, Self::StageData>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError> {
        let (qd, lambda) = match guess {
            StepGuess::Near(xn) => (xn.fixed_rows::<ND>(0).into_owned(), SVector::zeros()),
            StepGuess::Continue(prev) if prev.valid => {
                (x.fixed_rows::<ND>(0).into_owned(), prev.lambda)
            }
            _ => (x.fixed_rows::<ND>(0).into_owned(), SVector::zeros()),
        };
        self.step_from_guess(x, u, &qd, &lambda, data)
    }

    #[inline]
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        data: &Self::StageData,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NK>,
    ) -> Result<(), StepError> {
        self.linearize_impl(x, u, data, a, b)
    }

    #[inline]
    fn second_order(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        data: &Self::StageData,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NK>,
        fuu: &mut SMatrix<f64, NK, NK>,
    ) -> Result<(), StepError> {
        self.second_order_impl(x, u, data, z, fxx, fxu, fuu)
    }
}

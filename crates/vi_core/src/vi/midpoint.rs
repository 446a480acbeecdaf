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

use nalgebra::{SMatrix, SVector};

use crate::error::StepError;
use crate::mechanics::{
    InvalidParameter, Mechanics, PhaseGradient, PhaseHessian, PlanarCrane, SpatialCrane,
};
use crate::system::StepGuess;

/// Default Newton tolerance on `‖F_d‖₂`.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;
/// Default constraint tolerance on `|h(q(k+1))|`.
pub const DEFAULT_CONSTRAINT_TOLERANCE: f64 = 1e-10;
/// Default maximum number of Newton updates per step.
pub const DEFAULT_MAX_ITERATIONS: usize = 50;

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
/// start from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MidpointStageData<const NQ: usize, const NC: usize> {
    /// The converged configuration `q(k+1)` (all configurations, dynamic first).
    pub q2: SVector<f64, NQ>,
    /// The constraint multipliers `λ_k` of the step.
    pub lambda: SVector<f64, NC>,
    /// Newton updates taken.
    pub iterations: usize,
    /// `‖(F_d, h)‖₂²` of the DEL residual at the returned root (squared: the square root
    /// is taken only when asked for, by [`MidpointStageData::residual_norm`]).
    residual_norm2: f64,
    /// `true` once a step has succeeded and filled this value.
    pub valid: bool,
}

impl<const NQ: usize, const NC: usize> MidpointStageData<NQ, NC> {
    /// `‖(F_d, h)‖₂` of the DEL residual at the returned root.
    #[inline]
    pub fn residual_norm(&self) -> f64 {
        self.residual_norm2.sqrt()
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

/// `true` if every value is finite (branch-free, so it vectorizes).
#[inline(always)]
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// What Newton's method returns: the root, its multipliers, the updates taken, the squared
/// residual norm and the gradient of `L` at the root's midpoint.
struct NewtonRoot<const NQ: usize, const NC: usize> {
    q2: SVector<f64, NQ>,
    lambda: SVector<f64, NC>,
    iterations: usize,
    residual_norm2: f64,
    grad: PhaseGradient<NQ>,
}

/// Blocks `dt · T_aᵀ H T_b` of a phase Hessian mapped to the endpoint configurations
/// `(q1, q2)` by `q_mid = (q1 + q2)/2`, `q̇_mid = (q2 − q1)/dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EndpointBlocks<const NQ: usize> {
    pub(crate) b11: SMatrix<f64, NQ, NQ>,
    pub(crate) b12: SMatrix<f64, NQ, NQ>,
    pub(crate) b22: SMatrix<f64, NQ, NQ>,
}

/// Maps a phase Hessian `H` over `(q_mid, q̇_mid)` to `scale · T_aᵀ H T_b`.
#[inline]
pub(crate) fn endpoint_blocks<const NQ: usize>(
    h: &PhaseHessian<NQ>,
    dt: f64,
    scale: f64,
) -> EndpointBlocks<NQ> {
    let qq = h.qq * (0.25 * scale);
    let sym = (h.qv + h.qv.transpose()) * (0.5 * scale / dt);
    let skew = (h.qv - h.qv.transpose()) * (0.5 * scale / dt);
    let vv = h.vv * (scale / (dt * dt));
    EndpointBlocks {
        b11: qq - sym + vv,
        b12: qq + skew - vv,
        b22: qq + sym + vv,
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
    const DIMENSIONS_OK: () = {
        assert!(NQ == ND + NK, "MidpointVI: NQ must equal ND + NK");
        assert!(NS == ND + NC, "MidpointVI: NS must equal ND + NC");
        assert!(NX == NQ + ND + NK, "MidpointVI: NX must equal NQ + ND + NK");
    };

    /// A midpoint VI with time step `dt` and the default tolerances
    /// ([`DEFAULT_TOLERANCE`], [`DEFAULT_CONSTRAINT_TOLERANCE`]) and
    /// [`DEFAULT_MAX_ITERATIONS`].
    ///
    /// # Errors
    /// [`InvalidParameter`] (`dt`) unless `dt > 0` and finite.
    pub fn new(mechanics: M, dt: f64) -> Result<Self, InvalidParameter> {
        let () = Self::DIMENSIONS_OK;
        let () = M::DIMENSIONS_OK;
        InvalidParameter::check(dt.is_finite() && dt > 0.0, "dt", "a finite value > 0", dt)?;
        Ok(Self {
            mechanics,
            dt,
            inv_dt: 1.0 / dt,
            tolerance: DEFAULT_TOLERANCE,
            constraint_tolerance: DEFAULT_CONSTRAINT_TOLERANCE,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            constant_k_inverse: None,
        }
        .with_constant_blocks())
    }

    /// Factors `K` once if it is constant (it depends on `Δt`).
    fn with_constant_blocks(mut self) -> Self {
        self.constant_k_inverse = if M::CONSTANT_DYNAMIC_HESSIAN {
            let zero = SVector::zeros();
            Self::invert_small(&self.newton_block(&zero, &zero))
        } else {
            None
        };
        self
    }

    /// A midpoint VI with all settings given (the binding-friendly constructor).
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first invalid setting: `dt`, `tolerance`,
    /// `constraint_tolerance` (each finite and `> 0`) or `max_iterations` (`≥ 1`).
    pub fn with_options(
        mechanics: M,
        dt: f64,
        tolerance: f64,
        constraint_tolerance: f64,
        max_iterations: usize,
    ) -> Result<Self, InvalidParameter> {
        Self::new(mechanics, dt)?
            .with_tolerance(tolerance)?
            .with_constraint_tolerance(constraint_tolerance)?
            .with_max_iterations(max_iterations)
    }

    /// Sets the Newton tolerance on `‖F_d‖₂`.
    ///
    /// # Errors
    /// [`InvalidParameter`] (`tolerance`) unless it is `> 0` and finite.
    pub fn with_tolerance(mut self, tolerance: f64) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(
            tolerance.is_finite() && tolerance > 0.0,
            "tolerance",
            "a finite value > 0",
            tolerance,
        )?;
        self.tolerance = tolerance;
        Ok(self)
    }

    /// Sets the constraint tolerance on `max_c |h_c(q(k+1))|`.
    ///
    /// # Errors
    /// [`InvalidParameter`] (`constraint_tolerance`) unless it is `> 0` and finite.
    pub fn with_constraint_tolerance(mut self, tol: f64) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(
            tol.is_finite() && tol > 0.0,
            "constraint_tolerance",
            "a finite value > 0",
            tol,
        )?;
        self.constraint_tolerance = tol;
        Ok(self)
    }

    /// Sets the maximum number of Newton updates per step.
    ///
    /// # Errors
    /// [`InvalidParameter`] (`max_iterations`) unless it is `≥ 1`.
    pub fn with_max_iterations(mut self, max_iterations: usize) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(
            max_iterations >= 1,
            "max_iterations",
            "an integer >= 1",
            max_iterations as f64,
        )?;
        self.max_iterations = max_iterations;
        Ok(self)
    }

    /// The same integrator with another time step.
    ///
    /// # Errors
    /// [`InvalidParameter`] (`dt`) unless `dt > 0` and finite.
    pub fn with_dt(mut self, dt: f64) -> Result<Self, InvalidParameter> {
        InvalidParameter::check(dt.is_finite() && dt > 0.0, "dt", "a finite value > 0", dt)?;
        self.dt = dt;
        self.inv_dt = 1.0 / dt;
        Ok(self.with_constant_blocks())
    }

    /// The mechanical system.
    #[inline]
    pub fn mechanics(&self) -> &M {
        &self.mechanics
    }

    /// The time step `Δt`.
    #[inline]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The Newton tolerance on `‖F_d‖₂`.
    #[inline]
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The constraint tolerance on `|h|`.
    #[inline]
    pub fn constraint_tolerance(&self) -> f64 {
        self.constraint_tolerance
    }

    /// The maximum number of Newton updates per step.
    #[inline]
    pub fn max_iterations(&self) -> usize {
        self.max_iterations
    }

    /// Splits a state into `(q, p)` (the kinematic velocities are not used by the map).
    #[inline(always)]
    pub(crate) fn split_state(x: &SVector<f64, NX>) -> (SVector<f64, NQ>, SVector<f64, ND>) {
        (
            x.fixed_rows::<NQ>(0).into_owned(),
            x.fixed_rows::<ND>(NQ).into_owned(),
        )
    }

    /// `q(k+1) = (q_d(k+1), ρ)`.
    #[inline(always)]
    pub(crate) fn join_q(qd: &SVector<f64, ND>, rho: &SVector<f64, NK>) -> SVector<f64, NQ> {
        let mut q = SVector::<f64, NQ>::zeros();
        q.fixed_rows_mut::<ND>(0).copy_from(qd);
        q.fixed_rows_mut::<NK>(ND).copy_from(rho);
        q
    }

    /// Midpoint `(q_mid, q̇_mid)`.
    #[inline(always)]
    pub(crate) fn midpoint(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
    ) -> (SVector<f64, NQ>, SVector<f64, NQ>) {
        ((q1 + q2) * 0.5, (q2 - q1) * self.inv_dt)
    }

    /// The dynamic part `F_d` of the DEL residual, the constraint `h(q2)`, and the gradient
    /// of `L` at the midpoint (from which the step's `p(k+1)` follows at the root).
    #[inline(always)]
    fn residual_parts(
        &self,
        q1: &SVector<f64, NQ>,
        p1: &SVector<f64, ND>,
        q2: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
        dh1: &SMatrix<f64, NC, NQ>,
    ) -> (SVector<f64, ND>, SVector<f64, NC>, PhaseGradient<NQ>) {
        let dt = self.dt;
        let (qm, vm) = self.midpoint(q1, q2);
        let g = self.mechanics.lagrangian_gradient(&qm, &vm);
        let force = self.mechanics.force(&qm, &vm);
        let ct = dh1.transpose() * lambda;
        // F_d = p1 + D1 L_d + Δt F − G1ᵀλ, summed as two halves: the velocity-dependent
        // terms, which carry Newton's critical path, join last.
        let slow = p1 + g.q.fixed_rows::<ND>(0) * (0.5 * dt) - ct.fixed_rows::<ND>(0);
        let fast = force * dt - g.v.fixed_rows::<ND>(0);
        let fd = slow + fast;
        (fd, self.mechanics.constraint(q2), g)
    }

    /// Inverts a small square matrix (closed form up to `4 × 4`, LU beyond); `None` if its
    /// determinant is zero. Non-finite results inside Newton show up as a non-finite
    /// residual at the next iterate; the stored inverse at the root is checked.
    #[inline(always)]
    fn invert_small<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
        let mut inv = *m;
        if inv.try_inverse_mut() {
            Some(inv)
        } else {
            None
        }
    }

    /// `K = ∂F_d/∂q_d(k+1)` (`ND × ND`) at `(q1, q2)`, the dynamic block of the DEL
    /// Jacobian `J = [[K, −G1ᵀ], [G2, 0]]` (`G1 = ∂h/∂q_d(q1)`, fixed over a step, and
    /// `G2 = ∂h/∂q_d(q2)`).
    #[inline(always)]
    fn newton_block(&self, q1: &SVector<f64, NQ>, q2: &SVector<f64, NQ>) -> SMatrix<f64, ND, ND> {
        let dt = self.dt;
        let (qm, vm) = self.midpoint(q1, q2);
        let hl = self.mechanics.lagrangian_hessian_dynamic(&qm, &vm);
        let df = self.mechanics.force_jacobian_dynamic(&qm, &vm);
        // ∂(D1 L_d)/∂q_d2 + ∂(Δt F)/∂q_d2.
        hl.qq * (0.25 * dt) + (hl.qv - hl.qv.transpose()) * 0.5 - hl.vv * self.inv_dt
            + df.q * (0.5 * dt)
            + df.v
    }

    /// `G = ∂h/∂q_d(q)` (`NC × ND`).
    #[inline(always)]
    fn constraint_block(&self, q: &SVector<f64, NQ>) -> SMatrix<f64, NC, ND> {
        self.mechanics
            .constraint_jacobian(q)
            .fixed_view::<NC, ND>(0, 0)
            .into_owned()
    }

    /// The constant `K⁻¹` factored at construction, if the mechanics declares `K` constant
    /// and it is invertible (the `const` test lets the other case compile away).
    #[inline(always)]
    fn constant_newton_block_inverse(&self) -> Option<SMatrix<f64, ND, ND>> {
        if M::CONSTANT_DYNAMIC_HESSIAN {
            self.constant_k_inverse
        } else {
            None
        }
    }

    /// Assembles `J = [[K, −G1ᵀ], [G2, 0]]`.
    #[inline]
    fn assemble(
        k: &SMatrix<f64, ND, ND>,
        g1: &SMatrix<f64, NC, ND>,
        g2: &SMatrix<f64, NC, ND>,
    ) -> SMatrix<f64, NS, NS> {
        let mut j = SMatrix::<f64, NS, NS>::zeros();
        j.fixed_view_mut::<ND, ND>(0, 0).copy_from(k);
        j.fixed_view_mut::<ND, NC>(0, ND)
            .copy_from(&(-g1.transpose()));
        j.fixed_view_mut::<NC, ND>(ND, 0).copy_from(g2);
        j
    }

    /// Solves `J δ = r` given `K⁻¹`, `Y = K⁻¹ G1ᵀ` and `G2` (Schur complement
    /// `S = G2 Y`); `None` if `S`, hence `J`, is singular.
    #[inline(always)]
    fn schur_solve(
        kinv: &SMatrix<f64, ND, ND>,
        y: &SMatrix<f64, ND, NC>,
        g2: &SMatrix<f64, NC, ND>,
        r1: &SVector<f64, ND>,
        r2: &SVector<f64, NC>,
    ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)> {
        let sinv = Self::invert_small(&(g2 * y))?;
        let yr = kinv * r1;
        let dl = sinv * (r2 - g2 * yr);
        Some((yr + y * dl, dl))
    }

    /// Solves `J δ = r` at `(q1, q2)` by block elimination on `K` (Schur complement
    /// `S = G2 K⁻¹ G1ᵀ`, so `det J = det K · det S`); falls back to inverting the assembled
    /// `J` if `K` is singular. `None` if `J` is singular.
    #[inline(always)]
    fn solve_del(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
        g1: &SMatrix<f64, NC, ND>,
        r1: &SVector<f64, ND>,
        r2: &SVector<f64, NC>,
    ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)> {
        let g2 = self.constraint_block(q2);
        let k = self.newton_block(q1, q2);
        if let Some(kinv) = Self::invert_small(&k) {
            Self::schur_solve(&kinv, &(kinv * g1.transpose()), &g2, r1, r2)
        } else {
            let jinv = Self::invert_small(&Self::assemble(&k, g1, &g2))?;
            let mut r = SVector::<f64, NS>::zeros();
            r.fixed_rows_mut::<ND>(0).copy_from(r1);
            r.fixed_rows_mut::<NC>(ND).copy_from(r2);
            let d = jinv * r;
            Some((
                d.fixed_rows::<ND>(0).into_owned(),
                d.fixed_rows::<NC>(ND).into_owned(),
            ))
        }
    }

    /// `J⁻¹` at `(q1, q2)` (see [`Self::solve_del`]); `None` if `J` is singular.
    #[inline(always)]
    fn inverse_del(
        &self,
        q1: &SVector<f64, NQ>,
        q2: &SVector<f64, NQ>,
        g1: &SMatrix<f64, NC, ND>,
    ) -> Option<SMatrix<f64, NS, NS>> {
        let g2 = self.constraint_block(q2);
        let kinv = match self.constant_newton_block_inverse() {
            Some(kinv) => kinv,
            None => {
                let k = self.newton_block(q1, q2);
                let Some(kinv) = Self::invert_small(&k) else {
                    return Self::invert_small(&Self::assemble(&k, g1, &g2));
                };
                kinv
            }
        };
        let y = kinv * g1.transpose();
        let sinv = Self::invert_small(&(g2 * y))?;
        let sg = sinv * g2 * kinv;
        let mut j = SMatrix::<f64, NS, NS>::zeros();
        j.fixed_view_mut::<ND, ND>(0, 0).copy_from(&(kinv - y * sg));
        j.fixed_view_mut::<ND, NC>(0, ND).copy_from(&(y * sinv));
        j.fixed_view_mut::<NC, ND>(ND, 0).copy_from(&(-sg));
        j.fixed_view_mut::<NC, NC>(ND, ND).copy_from(&sinv);
        Some(j)
    }

    /// The DEL Jacobian `∂(F_d, F_c)/∂(q_d(k+1), λ)` of the step from `x` with input `u` at
    /// a trial root `qd2` (rows `(F_d, h)`, columns `(q_d(k+1), λ)`; it does not depend on
    /// `λ`).
    pub fn del_jacobian(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        qd2: &SVector<f64, ND>,
    ) -> SMatrix<f64, NS, NS> {
        let (q1, _) = Self::split_state(x);
        let q2 = Self::join_q(qd2, u);
        Self::assemble(
            &self.newton_block(&q1, &q2),
            &self.constraint_block(&q1),
            &self.constraint_block(&q2),
        )
    }

    /// The DEL residual `(F_d, h(q(k+1)))` (length `NS`) of the step from state `x` with
    /// input `u` at a trial root `(qd2, lambda)`, like trep's `calc_f`.
    pub fn del_residual(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        qd2: &SVector<f64, ND>,
        lambda: &SVector<f64, NC>,
    ) -> SVector<f64, NS> {
        let (q1, p1) = Self::split_state(x);
        let q2 = Self::join_q(qd2, u);
        let dh1 = self.mechanics.constraint_jacobian(&q1);
        let (fd, h, _) = self.residual_parts(&q1, &p1, &q2, lambda, &dh1);
        let mut r = SVector::<f64, NS>::zeros();
        r.fixed_rows_mut::<ND>(0).copy_from(&fd);
        r.fixed_rows_mut::<NC>(ND).copy_from(&h);
        r
    }

    /// Newton's method on the DEL equations from `start = (q_d(k+1), λ)`, with `solve`
    /// giving the update `(δq_d, δλ)` from `J δ = (F_d, h)` at an iterate `q(k+1)`. The
    /// stopping rule is checked before each update (see the module docs).
    #[inline(always)]
    fn newton(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NK>,
        dh1: &SMatrix<f64, NC, NQ>,
        start: (SVector<f64, ND>, SVector<f64, NC>),
        solve: impl Fn(
            &SVector<f64, NQ>,
            &SVector<f64, ND>,
            &SVector<f64, NC>,
        ) -> Option<(SVector<f64, ND>, SVector<f64, NC>)>,
    ) -> Result<NewtonRoot<NQ, NC>, StepError> {
        let (q1, p1) = Self::split_state(x);
        let (mut qd2, mut lambda) = start;
        let mut iterations = 0usize;
        let tol2 = self.tolerance * self.tolerance;
        loop {
            let q2 = Self::join_q(&qd2, u);
            let (fd, h, grad) = self.residual_parts(&q1, &p1, &q2, &lambda, dh1);
            let fd_norm2 = fd.norm_squared();
            let residual_norm2 = fd_norm2 + h.norm_squared();
            if !residual_norm2.is_finite() {
                return Err(StepError::NonFinite(if !all_finite(x.as_slice()) {
                    "state"
                } else if !all_finite(u.as_slice()) {
                    "input"
                } else {
                    "DEL residual"
                }));
            }
            // ‖F_d‖₂ < tol, compared on squares (sqrt is monotone).
            if fd_norm2 < tol2 && h.amax() < self.constraint_tolerance {
                return Ok(NewtonRoot {
                    q2,
                    lambda,
                    iterations,
                    residual_norm2,
                    grad,
                });
            }
            if iterations >= self.max_iterations {
                return Err(StepError::NewtonDidNotConverge {
                    iterations,
                    residual: residual_norm2.sqrt(),
                });
            }
            let Some((dq, dl)) = solve(&q2, &fd, &h) else {
                return Err(StepError::SingularJacobian {
                    residual: residual_norm2.sqrt(),
                });
            };
            qd2 -= dq;
            lambda -= dl;
            iterations += 1;
        }
    }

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

    /// The inverse of the DEL Jacobian `∂(F_d, F_c)/∂(q_d(k+1), λ)` at the root of the step
    /// from `x` stored in `data` (rows and columns ordered `(q_d(k+1), λ)`), as the
    /// implicit-function theorem needs it.
    ///
    /// # Errors
    /// [`StepError::NoRoot`] if `data` holds no converged step,
    /// [`StepError::SingularJacobian`] if the Jacobian is singular at the root.
    pub fn del_jacobian_inverse(
        &self,
        x: &SVector<f64, NX>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<SMatrix<f64, NS, NS>, StepError> {
        self.root_jacobian_inverse(&Self::split_state(x).0, data)
    }

    /// [`Self::del_jacobian_inverse`] from `q(k)`, inlined into the derivatives.
    #[inline(always)]
    pub(crate) fn root_jacobian_inverse(
        &self,
        q1: &SVector<f64, NQ>,
        data: &MidpointStageData<NQ, NC>,
    ) -> Result<SMatrix<f64, NS, NS>, StepError> {
        if !data.valid {
            return Err(StepError::NoRoot);
        }
        self.inverse_del(q1, &data.q2, &self.constraint_block(q1))
            .filter(|m| all_finite(m.as_slice()))
            .ok_or(StepError::SingularJacobian {
                residual: data.residual_norm(),
            })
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

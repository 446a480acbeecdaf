//! The continuous dynamics of any [`Mechanics`]: what a true-plant simulation integrates
//! between the discrete system's periods (the variational integrator discretizes the same
//! Lagrangian, force and constraints).
//!
//! The kinematic configurations move with constant velocity `v_k` over a period (the
//! inputs are their values at the period ends, interpolated linearly), so `q̈_k = 0`, and
//! the dynamic ones follow the constrained Euler–Lagrange equations
//!
//! ```text
//! M_dd q̈_d = ∂L/∂q_d − (∂²L/∂q̇_d ∂q) q̇ + F + F_u + J_dᵀ λ,    J_d q̈_d = −q̇ᵀ ∂²h q̇ − 2α J q̇ − α² h
//! ```
//!
//! with `M = ∂²L/∂q̇²`, `J = ∂h/∂q` and Baumgarte stabilization `α ≥ 0` of the constraint's
//! drift (`α = 0`: the exact index-1 equations). Where `v_k` jumps (a period end), the
//! prescribed motion applies an impulse: the dynamic momenta `p_d = ∂L/∂q̇_d` change by a
//! constraint impulse `J_dᵀ Λ` only, and the velocities land on `J q̇ = 0`
//! ([`ContinuousDynamics::velocity_jump`]). Every solve is a Cholesky factorization of `M_dd` and of the
//! constraint's Schur complement `J_d M_dd⁻¹ J_dᵀ`, both fixed-size: nothing allocates.
//!
//! Assumes `L` quadratic in `q̇` (mechanical systems: `M` independent of `q̇`).

use nalgebra::{SMatrix, SVector};

use super::Mechanics;

/// Why a continuous-dynamics solve failed: the mass matrix of the dynamic configurations
/// is not positive definite, the constraints' Jacobian is not of full rank at `q` (a
/// singular configuration, dependent constraints), or a value is not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularDynamics {
    /// What failed, as a phrase ("the mass matrix is not positive definite").
    pub what: &'static str,
}

impl std::fmt::Display for SingularDynamics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the continuous dynamics are singular here: {}",
            self.what
        )
    }
}

impl std::error::Error for SingularDynamics {}

const MASS: SingularDynamics = SingularDynamics {
    what: "the mass matrix is not positive definite",
};
const CONSTRAINTS: SingularDynamics = SingularDynamics {
    what: "the constraints' Jacobian is not of full rank",
};
const NOT_FINITE: SingularDynamics = SingularDynamics {
    what: "a value is not finite",
};

/// `x` with `M_dd x = f + J_dᵀ λ` and `J_d x = b` for some `λ`, from the full mass matrix
/// `m` (`NQ × NQ`) and constraint Jacobian `j` (`NC × NQ`): a Cholesky factorization of
/// `M_dd` and of the Schur complement `J_d M_dd⁻¹ J_dᵀ`.
fn solve_constrained<const NQ: usize, const ND: usize, const NC: usize>(
    m: &SMatrix<f64, NQ, NQ>,
    j: &SMatrix<f64, NC, NQ>,
    f: &SVector<f64, ND>,
    b: &SVector<f64, NC>,
) -> Result<SVector<f64, ND>, SingularDynamics> {
    let mdd = m
        .fixed_view::<ND, ND>(0, 0)
        .into_owned()
        .cholesky()
        .ok_or(MASS)?;
    let jd = j.fixed_view::<NC, ND>(0, 0).into_owned();
    let mut x = mdd.solve(f);
    if NC > 0 {
        let minv_jt = mdd.solve(&jd.transpose());
        let schur = (jd * minv_jt).cholesky().ok_or(CONSTRAINTS)?;
        x += minv_jt * schur.solve(&(b - jd * x));
    }
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(NOT_FINITE)
    }
}

/// The dynamic part (rows `0..ND`) of `v`.
fn dynamic_part<const NQ: usize, const ND: usize>(v: &SVector<f64, NQ>) -> SVector<f64, ND> {
    v.fixed_rows::<ND>(0).into_owned()
}

/// The continuous dynamics of a [`Mechanics`], for every implementation (a blanket
/// implementation: `mech.accelerations(q, v, uf, alpha)`).
pub trait ContinuousDynamics<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NF: usize,
>: Mechanics<NQ, ND, NK, NC, NF>
{
    /// The dynamic configurations' accelerations `q̈_d` at `(q, q̇)` with force inputs `u_f`
    /// and Baumgarte rate `alpha` (1/s, ≥ 0; see the module documentation). `q̈_k = 0`.
    ///
    /// # Errors
    /// [`SingularDynamics`] if the mass matrix or the constraint's Schur complement is not
    /// positive definite, or the result is not finite.
    fn accelerations(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        uf: &SVector<f64, NF>,
        alpha: f64,
    ) -> Result<SVector<f64, ND>, SingularDynamics> {
        let g = self.lagrangian_gradient(q, v);
        let h = self.lagrangian_hessian(q, v);
        // d/dt ∂L/∂q̇_d = M_dd q̈_d + Σ_j ∂²L/∂q̇_d∂q_j q̇_j (q̈_k = 0); qv[(j, i)] = ∂²L/∂q_j∂q̇_i.
        let f = dynamic_part(&(g.q - h.qv.transpose() * v))
            + self.force(q, v)
            + self.input_force(q, v, uf);
        let j = self.constraint_jacobian(q);
        let curvature = self.constraint_hessian_dir(q, v) * v;
        let b = -curvature - (j * v) * (2.0 * alpha) - self.constraint(q) * (alpha * alpha);
        solve_constrained(&h.vv, &j, &f, &b)
    }

    /// The dynamic velocities just after the kinematic velocities change to `vk_new` at `q`
    /// (`v` holds the velocities before): the momenta `p_d` change by a constraint impulse
    /// only and the velocities satisfy `J q̇ = 0`. With `vk_new` equal to `v`'s kinematic part
    /// this projects `v` onto the constraints' tangent space in the kinetic metric.
    ///
    /// # Errors
    /// As [`ContinuousDynamics::accelerations`].
    fn velocity_jump(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        vk_new: &SVector<f64, NK>,
    ) -> Result<SVector<f64, ND>, SingularDynamics> {
        let m = self.lagrangian_hessian(q, v).vv;
        let mut dvk = SVector::<f64, NQ>::zeros();
        dvk.fixed_rows_mut::<NK>(ND)
            .copy_from(&(vk_new - v.fixed_rows::<NK>(ND)));
        // M_dd Δv_d = −M_dk Δv_k + J_dᵀ Λ and J_d (v_d + Δv_d) + J_k v_k,new = 0.
        let j = self.constraint_jacobian(q);
        let dv = solve_constrained(&m, &j, &dynamic_part(&-(m * dvk)), &-(j * (v + dvk)))?;
        Ok(dynamic_part(v) + dv)
    }

    /// The dynamic velocities `q̇_d` of the momenta `p_d = ∂L/∂q̇_d` at `q` with kinematic
    /// velocities `vk` (`p_d = M_dd q̇_d + M_dk q̇_k + ∂L/∂q̇_d(q, 0)`).
    ///
    /// # Errors
    /// As [`ContinuousDynamics::accelerations`].
    fn velocity_of_momentum(
        &self,
        q: &SVector<f64, NQ>,
        p: &SVector<f64, ND>,
        vk: &SVector<f64, NK>,
    ) -> Result<SVector<f64, ND>, SingularDynamics> {
        let mut v = SVector::<f64, NQ>::zeros();
        v.fixed_rows_mut::<NK>(ND).copy_from(vk);
        // ∂L/∂q̇_d is affine in q̇: its value at q̇_d = 0, plus M_dd q̇_d.
        let p0 = self.lagrangian_gradient(q, &v).v;
        let m = self.lagrangian_hessian(q, &v).vv;
        let none = SMatrix::<f64, 0, NQ>::zeros();
        solve_constrained(&m, &none, &(p - dynamic_part(&p0)), &SVector::zeros())
    }

    /// `q` moved onto the constraints `h(q) = 0` along the dynamic configurations (Gauss–Newton
    /// steps of least norm in the kinetic metric at `q`, until `|h| ≤ tol` or `max_steps`).
    /// Returns the configuration and the final `max |h|`.
    ///
    /// # Errors
    /// As [`ContinuousDynamics::accelerations`].
    fn project_configuration(
        &self,
        q: &SVector<f64, NQ>,
        tol: f64,
        max_steps: usize,
    ) -> Result<(SVector<f64, NQ>, f64), SingularDynamics> {
        let mut q = *q;
        if NC == 0 {
            return Ok((q, 0.0));
        }
        let m = self.lagrangian_hessian(&q, &SVector::zeros()).vv;
        let mut res = self.constraint(&q).amax();
        for _ in 0..max_steps {
            if res <= tol || res.is_nan() {
                break;
            }
            let j = self.constraint_jacobian(&q);
            let step =
                solve_constrained(&m, &j, &SVector::<f64, ND>::zeros(), &-self.constraint(&q))?;
            let mut qd = q.fixed_rows_mut::<ND>(0);
            qd += step;
            res = self.constraint(&q).amax();
        }
        if res.is_finite() && q.iter().all(|v| v.is_finite()) {
            Ok((q, res))
        } else {
            Err(NOT_FINITE)
        }
    }
}

impl<M, const NQ: usize, const ND: usize, const NK: usize, const NC: usize, const NF: usize>
    ContinuousDynamics<NQ, ND, NK, NC, NF> for M
where
    M: Mechanics<NQ, ND, NK, NC, NF>,
{
}

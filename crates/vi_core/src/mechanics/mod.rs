//! Continuous mechanical systems for the variational integrator.
//!
//! A [`Mechanics`] value describes a continuous Lagrangian system with
//!
//! * `NQ = ND + NK` configurations `q`, ordered dynamic first (`ND` of them, whose motion
//!   the equations of motion determine) and kinematic last (`NK` of them, prescribed from
//!   outside: in the discrete system they are inputs);
//! * a Lagrangian `L(q, q̇)` over all configurations;
//! * a generalized force `F(q, q̇) ∈ R^ND` acting on the dynamic configurations only
//!   (damping and the like), plus the force `F_u(q, q̇, u_f)` of `NF` force inputs `u_f`
//!   (an actuated joint, a force-driven cart; none by default);
//! * `NC` holonomic constraints `h(q) = 0`.
//!
//! The trait returns every derivative the midpoint variational integrator needs for exact
//! first and second derivatives of its one-step map: first and second derivatives of `L`,
//! third derivatives of `L` contracted with one vector, first derivatives of `F` and its
//! second derivatives contracted with a covector, `h`, `∂h`, and contractions of `∂²h` and
//! `∂³h` with a multiplier. Everything is fixed-size and on the stack.
//!
//! Dimensions are const generics. Stable Rust cannot write `SVector<f64, {ND + NK}>`, so the
//! trait takes `NQ`, `ND`, `NK`, `NC` (and `NF`, default 0) separately; implementations and users check
//! `NQ == ND + NK` with a compile-time assertion (see [`Mechanics::DIMENSIONS_OK`]).

pub mod continuous;
pub mod crane;
pub mod frames;

pub use crane::{CraneParameters, PlanarCrane, SpatialCrane};
pub use frames::{FrameSystem, FramesMechanics, InvalidModel};

use nalgebra::{SMatrix, SVector};

/// A symmetric Hessian-like object over the phase variables `y = (q, q̇)`, stored by blocks.
///
/// The full `2NQ × 2NQ` matrix is `[[qq, qv], [qvᵀ, vv]]`, with `qv[(i, j)]` the mixed
/// derivative with respect to `q_i` and `q̇_j`. `qq` and `vv` are symmetric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseHessian<const NQ: usize> {
    /// Block `∂²/∂q∂q`.
    pub qq: SMatrix<f64, NQ, NQ>,
    /// Block `∂²/∂q∂q̇` (row index: `q`, column index: `q̇`).
    pub qv: SMatrix<f64, NQ, NQ>,
    /// Block `∂²/∂q̇∂q̇`.
    pub vv: SMatrix<f64, NQ, NQ>,
}

impl<const NQ: usize> PhaseHessian<NQ> {
    /// All blocks zero.
    #[inline]
    pub fn zeros() -> Self {
        Self {
            qq: SMatrix::zeros(),
            qv: SMatrix::zeros(),
            vv: SMatrix::zeros(),
        }
    }
}

impl<const NQ: usize> Default for PhaseHessian<NQ> {
    fn default() -> Self {
        Self::zeros()
    }
}

/// The gradient of a scalar function of the phase variables `y = (q, q̇)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseGradient<const NQ: usize> {
    /// `∂/∂q`.
    pub q: SVector<f64, NQ>,
    /// `∂/∂q̇`.
    pub v: SVector<f64, NQ>,
}

/// The Jacobian of a vector function `F(q, q̇) ∈ R^ND` of the phase variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseJacobian<const ND: usize, const NQ: usize> {
    /// `∂F/∂q` (`ND × NQ`).
    pub q: SMatrix<f64, ND, NQ>,
    /// `∂F/∂q̇` (`ND × NQ`).
    pub v: SMatrix<f64, ND, NQ>,
}

/// The Jacobian of the force-input force `F_u(q, q̇, u_f) ∈ R^ND`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputForceJacobian<const ND: usize, const NQ: usize, const NF: usize> {
    /// `∂F_u/∂q` (`ND × NQ`).
    pub q: SMatrix<f64, ND, NQ>,
    /// `∂F_u/∂q̇` (`ND × NQ`).
    pub v: SMatrix<f64, ND, NQ>,
    /// `∂F_u/∂u_f` (`ND × NF`).
    pub u: SMatrix<f64, ND, NF>,
}

impl<const ND: usize, const NQ: usize, const NF: usize> InputForceJacobian<ND, NQ, NF> {
    /// All blocks zero.
    #[inline]
    pub fn zeros() -> Self {
        Self {
            q: SMatrix::zeros(),
            v: SMatrix::zeros(),
            u: SMatrix::zeros(),
        }
    }
}

/// The Hessian of `w · F_u(q, q̇, u_f)` over `(q, q̇, u_f)`, by blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputForceHessian<const NQ: usize, const NF: usize> {
    /// The `(q, q̇)` blocks.
    pub phase: PhaseHessian<NQ>,
    /// `∂²/∂q∂u_f` (`NQ × NF`).
    pub qu: SMatrix<f64, NQ, NF>,
    /// `∂²/∂q̇∂u_f` (`NQ × NF`).
    pub vu: SMatrix<f64, NQ, NF>,
    /// `∂²/∂u_f²` (`NF × NF`).
    pub uu: SMatrix<f64, NF, NF>,
}

impl<const NQ: usize, const NF: usize> InputForceHessian<NQ, NF> {
    /// All blocks zero.
    #[inline]
    pub fn zeros() -> Self {
        Self {
            phase: PhaseHessian::zeros(),
            qu: SMatrix::zeros(),
            vu: SMatrix::zeros(),
            uu: SMatrix::zeros(),
        }
    }
}

/// A physical parameter (or integrator setting) that was rejected by a constructor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid parameter `{name}`: expected {expected}, got {value}")]
pub struct InvalidParameter {
    /// The name of the parameter, as spelled in the constructor.
    pub name: &'static str,
    /// What the parameter must satisfy.
    pub expected: &'static str,
    /// The rejected value (for integer settings, converted to `f64`).
    pub value: f64,
}

impl InvalidParameter {
    /// Returns `Ok(())` when `ok` holds, otherwise the error for `name`.
    #[inline]
    pub fn check(
        ok: bool,
        name: &'static str,
        expected: &'static str,
        value: f64,
    ) -> Result<(), Self> {
        if ok {
            Ok(())
        } else {
            Err(Self {
                name,
                expected,
                value,
            })
        }
    }
}

/// A continuous mechanical system with `ND` dynamic and `NK` kinematic configurations
/// (`NQ = ND + NK` in all, dynamic first), a Lagrangian, a generalized force on the dynamic
/// configurations, `NF` force inputs (default none) and `NC` holonomic constraints.
///
/// All derivatives are with respect to the full configuration `q ∈ R^NQ` and velocity
/// `q̇ ∈ R^NQ` (written `v` in argument names). Implementations must be exact (analytic);
/// the integrator's linearizations are only as exact as these.
///
/// The generalized force on the dynamic configurations is `F(q, q̇) + F_u(q, q̇, u_f)`:
/// [`Mechanics::force`] without inputs and [`Mechanics::input_force`] from the force
/// inputs `u_f ∈ R^NF`. A system with `NF > 0` implements the three `input_force*` methods;
/// their defaults are for `NF = 0` only (using them with `NF > 0` is a compile-time error).
pub trait Mechanics<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NF: usize = 0,
>: Sync
{
    /// Compile-time dimension check; evaluate it (`let () = M::DIMENSIONS_OK;`) in generic
    /// code that relies on `NQ == ND + NK`.
    const DIMENSIONS_OK: () = assert!(
        NQ == ND + NK,
        "Mechanics: NQ must equal ND + NK (dynamic + kinematic configurations)"
    );

    /// `true` if the dynamic–dynamic blocks of the Lagrangian's Hessian
    /// ([`Mechanics::lagrangian_hessian_dynamic`]) and the dynamic columns of the force
    /// Jacobians ([`Mechanics::force_jacobian_dynamic`], and those of
    /// [`Mechanics::input_force_jacobian`]) are the same at every `(q, q̇, u_f)`:
    /// a constant mass matrix on the dynamic configurations, no velocity–configuration
    /// coupling among them, and linear damping, as for point masses in Cartesian
    /// coordinates. The midpoint VI then factors its Newton matrix's dynamic block once per
    /// time step instead of at every Newton iterate. Declaring it for a system where it
    /// does not hold gives wrong Newton steps; debug builds check it at every step's root.
    const CONSTANT_DYNAMIC_HESSIAN: bool = false;

    /// `true` if the kinematic configurations enter the dynamics only through the
    /// constraints (and at most linearly through `L`): the Lagrangian's Hessian
    /// ([`Mechanics::lagrangian_hessian`]) and the force Jacobian
    /// ([`Mechanics::force_jacobian`]) vanish in every row and column of a kinematic
    /// configuration or velocity, so that [`Mechanics::lagrangian_hessian_dynamic`] and
    /// [`Mechanics::force_jacobian_dynamic`] hold all their nonzero entries. So for point
    /// masses hung on strings from prescribed, massless robots. The midpoint VI's
    /// derivatives then assemble only the `ND × ND` blocks of these (systems without force
    /// inputs; with `NF > 0` the general path is taken). Declaring it for a system where it
    /// does not hold gives wrong derivatives; debug builds check it at every linearization.
    const KINEMATICS_ONLY_IN_CONSTRAINTS: bool = false;

    /// `true` if every third derivative the second-order terms need is zero:
    /// [`Mechanics::lagrangian_third`] (`L` at most quadratic in `(q, q̇)`),
    /// [`Mechanics::force_hessian`] (`F` affine in `(q, q̇)`) and
    /// [`Mechanics::constraint_third`] (`h` at most quadratic in `q`). The midpoint VI's
    /// second-order terms then skip them (systems without force inputs; with `NF > 0` the
    /// general path is taken). Declaring it for a system where it does not hold gives wrong
    /// second derivatives; debug builds check it at every evaluation.
    const ZERO_THIRD_DERIVATIVES: bool = false;

    /// Where the model holds, as a condition on the kinematic configurations (the crane:
    /// `r > 0`), for error messages.
    const KINEMATIC_DOMAIN: &'static str = "any kinematic configuration";

    /// Whether the kinematic configurations `qk ∈ R^NK` lie in the model's domain (the
    /// crane: a positive string length). The discrete system's inputs are kinematic
    /// configurations, so this is the domain of its inputs, and of its states through their
    /// kinematic part. It is checked once per stage of every rollout, so it must be cheap.
    /// The default allows everything.
    #[inline(always)]
    fn kinematic_in_domain(&self, qk: &SVector<f64, NK>) -> bool {
        let _ = qk;
        true
    }

    /// The Lagrangian `L(q, q̇)`.
    fn lagrangian(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> f64;

    /// The gradient `(∂L/∂q, ∂L/∂q̇)`.
    fn lagrangian_gradient(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> PhaseGradient<NQ>;

    /// The Hessian of `L` over `(q, q̇)`.
    fn lagrangian_hessian(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> PhaseHessian<NQ>;

    /// The dynamic–dynamic part of [`Mechanics::lagrangian_hessian`]: the three blocks
    /// restricted to rows and columns `0..ND`. The Newton iteration needs only these. The
    /// default extracts them from the full Hessian; override it when that is cheaper.
    #[inline]
    fn lagrangian_hessian_dynamic(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
    ) -> PhaseHessian<ND> {
        let h = self.lagrangian_hessian(q, v);
        PhaseHessian {
            qq: h.qq.fixed_view::<ND, ND>(0, 0).into_owned(),
            qv: h.qv.fixed_view::<ND, ND>(0, 0).into_owned(),
            vv: h.vv.fixed_view::<ND, ND>(0, 0).into_owned(),
        }
    }

    /// The third derivative of `L` contracted with one phase vector `c = (cq, cv)`:
    /// the matrix `Σ_a c_a ∂³L/∂y_a ∂y_b ∂y_c` over `y = (q, q̇)`.
    fn lagrangian_third(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        cq: &SVector<f64, NQ>,
        cv: &SVector<f64, NQ>,
    ) -> PhaseHessian<NQ>;

    /// The generalized force `F(q, q̇)` on the dynamic configurations.
    fn force(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> SVector<f64, ND>;

    /// The Jacobian of the generalized force.
    fn force_jacobian(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> PhaseJacobian<ND, NQ>;

    /// The columns `0..ND` of [`Mechanics::force_jacobian`] (derivatives with respect to the
    /// dynamic configurations and velocities), as needed by the Newton iteration. The
    /// default extracts them from the full Jacobian.
    #[inline]
    fn force_jacobian_dynamic(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
    ) -> PhaseJacobian<ND, ND> {
        let j = self.force_jacobian(q, v);
        PhaseJacobian {
            q: j.q.fixed_view::<ND, ND>(0, 0).into_owned(),
            v: j.v.fixed_view::<ND, ND>(0, 0).into_owned(),
        }
    }

    /// The second derivative of the force contracted with a covector `w ∈ R^ND`:
    /// the Hessian of `w · F(q, q̇)` over `(q, q̇)`.
    fn force_hessian(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        w: &SVector<f64, ND>,
    ) -> PhaseHessian<NQ>;

    /// The force `F_u(q, q̇, u_f)` of the force inputs on the dynamic configurations, added
    /// to [`Mechanics::force`]. The default (no force inputs) is for `NF = 0` only.
    #[inline(always)]
    fn input_force(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        uf: &SVector<f64, NF>,
    ) -> SVector<f64, ND> {
        const {
            assert!(
                NF == 0,
                "Mechanics with force inputs must implement input_force"
            )
        };
        let _ = (q, v, uf);
        SVector::zeros()
    }

    /// The Jacobian of [`Mechanics::input_force`] over `(q, q̇, u_f)`. The default is for
    /// `NF = 0` only.
    #[inline(always)]
    fn input_force_jacobian(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        uf: &SVector<f64, NF>,
    ) -> InputForceJacobian<ND, NQ, NF> {
        const {
            assert!(
                NF == 0,
                "Mechanics with force inputs must implement input_force_jacobian"
            )
        };
        let _ = (q, v, uf);
        InputForceJacobian::zeros()
    }

    /// The Hessian of `w · F_u(q, q̇, u_f)` over `(q, q̇, u_f)` for a covector
    /// `w ∈ R^ND`. The default is for `NF = 0` only.
    #[inline(always)]
    fn input_force_hessian(
        &self,
        q: &SVector<f64, NQ>,
        v: &SVector<f64, NQ>,
        uf: &SVector<f64, NF>,
        w: &SVector<f64, ND>,
    ) -> InputForceHessian<NQ, NF> {
        const {
            assert!(
                NF == 0,
                "Mechanics with force inputs must implement input_force_hessian"
            )
        };
        let _ = (q, v, uf, w);
        InputForceHessian::zeros()
    }

    /// The constraint values `h(q)`.
    fn constraint(&self, q: &SVector<f64, NQ>) -> SVector<f64, NC>;

    /// The constraint Jacobian `∂h/∂q` (`NC × NQ`).
    fn constraint_jacobian(&self, q: &SVector<f64, NQ>) -> SMatrix<f64, NC, NQ>;

    /// The constraint Hessian contracted with a multiplier: `Σ_c λ_c ∂²h_c/∂q²`.
    fn constraint_hessian(
        &self,
        q: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
    ) -> SMatrix<f64, NQ, NQ>;

    /// The constraint Hessian contracted with a multiplier, times a matrix:
    /// `(Σ_c λ_c ∂²h_c/∂q²) X` for `X` (`NQ × K`). The default multiplies
    /// [`Mechanics::constraint_hessian`] out; override it when the Hessian is sparse (the
    /// second-order terms apply it to the `NQ × NQ` total derivative of `q(k+1)`).
    #[inline(always)]
    fn constraint_hessian_mul<const K: usize>(
        &self,
        q: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
        x: &SMatrix<f64, NQ, K>,
    ) -> SMatrix<f64, NQ, K> {
        self.constraint_hessian(q, lambda) * x
    }

    /// The constraint Hessians applied to a direction `w ∈ R^NQ`: row `c` is
    /// `(∂²h_c/∂q²) w`. The default builds it from [`Mechanics::constraint_hessian`] with
    /// unit multipliers; override it when a cheaper form exists.
    #[inline]
    fn constraint_hessian_dir(
        &self,
        q: &SVector<f64, NQ>,
        w: &SVector<f64, NQ>,
    ) -> SMatrix<f64, NC, NQ> {
        let mut out = SMatrix::<f64, NC, NQ>::zeros();
        for c in 0..NC {
            let mut e = SVector::<f64, NC>::zeros();
            e[c] = 1.0;
            let hc = self.constraint_hessian(q, &e);
            out.set_row(c, &(hc * w).transpose());
        }
        out
    }

    /// The third derivative of the constraints contracted with a multiplier and a
    /// direction: `Σ_c λ_c Σ_i w_i ∂³h_c/∂q_i ∂q_j ∂q_k` (`NQ × NQ`, symmetric).
    fn constraint_third(
        &self,
        q: &SVector<f64, NQ>,
        lambda: &SVector<f64, NC>,
        w: &SVector<f64, NQ>,
    ) -> SMatrix<f64, NQ, NQ>;

    /// The energy `E = q̇ · ∂L/∂q̇ − L` (used for diagnostics and tests).
    #[inline]
    fn energy(&self, q: &SVector<f64, NQ>, v: &SVector<f64, NQ>) -> f64 {
        v.dot(&self.lagrangian_gradient(q, v).v) - self.lagrangian(q, v)
    }
}

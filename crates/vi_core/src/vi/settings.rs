//! The integrator's settings: the constructors, the Newton tolerances and the time step.

use nalgebra::SVector;

use super::midpoint::MidpointVI;
use crate::mechanics::{InvalidParameter, Mechanics};

/// Default Newton tolerance on `‖F_d‖₂`.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;
/// Default constraint tolerance on `|h(q(k+1))|`.
pub const DEFAULT_CONSTRAINT_TOLERANCE: f64 = 1e-10;
/// Default maximum number of Newton updates per step.
pub const DEFAULT_MAX_ITERATIONS: usize = 50;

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
    pub(super) const DIMENSIONS_OK: () = {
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
    pub(super) fn with_constant_blocks(mut self) -> Self {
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
}

//! Optimizer settings, the quadratic-model method and its schedule.

use std::fmt;

use nalgebra::SMatrix;

use super::budget::Predictor;
use crate::cost::{check_pd, check_psd};
use crate::error::InputError;

/// The quadratic model of one descent-direction computation (MODEL_SPEC §6.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// `Q_k = I`, `S_k = 0`, `R_k = I`, `Q_N = I`.
    Steepest,
    /// The cost Hessians: `Q_k = Q`, `S_k = 0`, `R_k = R`, `Q_N = Q_f`.
    Quasi,
    /// Cost Hessians plus the second-order terms of the dynamics contracted with the
    /// adjoint `z`: `Q_k = Q + z·f_xx`, `S_k = z·f_xu`, `R_k = R + z·f_uu`, `Q_N = Q_f`.
    Newton,
}

impl Method {
    /// The method tried when this one gives a non-descent direction
    /// (`newton → quasi → steepest`); `None` for steepest.
    pub fn fallback(self) -> Option<Method> {
        match self {
            Method::Newton => Some(Method::Quasi),
            Method::Quasi => Some(Method::Steepest),
            Method::Steepest => None,
        }
    }

    /// Lower-case name as in the Python API: `"steepest"`, `"quasi"`, `"newton"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Steepest => "steepest",
            Method::Quasi => "quasi",
            Method::Newton => "newton",
        }
    }

    /// Parses `"steepest"`, `"quasi"` or `"newton"`.
    pub fn parse(s: &str) -> Option<Method> {
        match s {
            "steepest" => Some(Method::Steepest),
            "quasi" => Some(Method::Quasi),
            "newton" => Some(Method::Newton),
            _ => None,
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The largest `max_iterations` (its history is reserved up front: about 50 MB at the cap).
pub const MAX_ITERATIONS: usize = 1_000_000;
/// The largest `armijo_max_steps` (`β^i` underflows long before it for any useful `β`).
pub const MAX_ARMIJO_STEPS: usize = 1_000;
/// The largest `first_direction_factor` (keeps the predicted duration representable).
pub const MAX_FIRST_DIRECTION_FACTOR: f64 = 1e6;

/// Settings of [`Pronto`](super::Pronto). Build with [`Settings::default`] and change
/// fields; [`Settings::validate`] is run by the optimizer's constructor and setter.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings<const NX: usize, const NU: usize> {
    /// Stop (Converged) when `|DJ·(dX, dU)| < tolerance`. Default `1e-6`. Must be `> 0`.
    pub tolerance: f64,
    /// Maximum number of accepted steps (`sol.iterations`). Default `50`. Must be in `1..=`[`MAX_ITERATIONS`].
    /// After this many accepted steps the solve stops with `MaxIterations` without a
    /// further direction computation (trep's cap on `step` calls gives the same iterate).
    pub max_iterations: usize,
    /// Method of the first `first_method_iterations` direction computations. Default steepest.
    pub first_method: Method,
    /// How many direction computations use `first_method`. Default `1`.
    pub first_method_iterations: usize,
    /// Method of every later direction computation. Default newton.
    pub method: Method,
    /// State weight of the projection LQR, also its terminal weight `P_N`. Default `I`.
    /// Must be symmetric positive semidefinite.
    pub projection_q: SMatrix<f64, NX, NX>,
    /// Input weight of the projection LQR. Default `I`. Must be symmetric positive definite.
    pub projection_r: SMatrix<f64, NU, NU>,
    /// Armijo sufficient-decrease constant α ∈ (0, 1). Default `1e-5`.
    pub armijo_alpha: f64,
    /// Armijo step factor β ∈ (0, 1): trial steps are `β^i`. Default `0.7`.
    pub armijo_beta: f64,
    /// Armijo trials per iteration, `i = 0..armijo_max_steps−1`. Default `30`. Must be in
    /// `1..=`[`MAX_ARMIJO_STEPS`].
    pub armijo_max_steps: usize,
    /// Predictor of the next unit's duration. Default [`Predictor::Max`].
    pub predictor: Predictor,
    /// Before any direction unit was measured in a solve, its duration is predicted as
    /// `first_direction_factor ×` the duration of the initial projection. Default `10.0`
    /// (a newton direction of the crane VI costs about 10 rollouts). Must be in
    /// `[0, `[`MAX_FIRST_DIRECTION_FACTOR`]`]`. (Trials are predicted as one initial projection.)
    pub first_direction_factor: f64,
    /// Re-solve every stage's step from its known next state before linearizing it
    /// ([`StepGuess::Near`](crate::system::StepGuess::Near)), as the reference
    /// implementation (trep) does. The re-solve moves each root only within the step's
    /// Newton tolerance, so the optimizer's iterates agree with and without it to that
    /// tolerance; with it they match the reference's to round-off. Default `false` (it
    /// costs one extra step per stage and direction, about 7 % of an iteration); the
    /// reference tests turn it on.
    pub resolve_stages: bool,
    /// Threads of a solve ([`crate::parallel`]): the calling thread and `threads − 1`
    /// workers that share the per-stage work (re-solves, linearizations, second-order
    /// terms, the newton direction's pipelined backward passes). The workers keep their
    /// cores busy (spinning) while a solve runs and park between solves. Any count gives
    /// bit-identical results; horizons below [`crate::parallel::PARALLEL_MIN_STAGES`] stay
    /// on the calling thread. Default `1`. Must be in `1..=`[`crate::parallel::MAX_THREADS`].
    pub threads: usize,
}

impl<const NX: usize, const NU: usize> Default for Settings<NX, NU> {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iterations: 50,
            first_method: Method::Steepest,
            first_method_iterations: 1,
            method: Method::Newton,
            projection_q: SMatrix::identity(),
            projection_r: SMatrix::identity(),
            armijo_alpha: 1e-5,
            armijo_beta: 0.7,
            armijo_max_steps: 30,
            predictor: Predictor::Max,
            first_direction_factor: 10.0,
            resolve_stages: false,
            threads: 1,
        }
    }
}

impl<const NX: usize, const NU: usize> Settings<NX, NU> {
    /// The method of direction computation number `j` (0-based).
    pub fn method_for(&self, j: usize) -> Method {
        if j < self.first_method_iterations {
            self.first_method
        } else {
            self.method
        }
    }

    /// Checks every field's range.
    ///
    /// # Errors
    /// [`InputError::Invalid`] naming the first offending field.
    pub fn validate(&self) -> Result<(), InputError> {
        fn bad(name: &'static str, expected: &'static str, got: String) -> InputError {
            InputError::Invalid {
                name,
                expected,
                got,
            }
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(bad(
                "tolerance",
                "a finite value > 0",
                format!("{}", self.tolerance),
            ));
        }
        if !(1..=MAX_ITERATIONS).contains(&self.max_iterations) {
            return Err(bad(
                "max_iterations",
                ">= 1 and <= 1000000",
                format!("{}", self.max_iterations),
            ));
        }
        if !(1..=MAX_ARMIJO_STEPS).contains(&self.armijo_max_steps) {
            return Err(bad(
                "armijo_max_steps",
                ">= 1 and <= 1000",
                format!("{}", self.armijo_max_steps),
            ));
        }
        if !(self.armijo_beta > 0.0 && self.armijo_beta < 1.0) {
            return Err(bad(
                "armijo_beta",
                "0 < beta < 1",
                format!("{}", self.armijo_beta),
            ));
        }
        if !(self.armijo_alpha > 0.0 && self.armijo_alpha < 1.0) {
            return Err(bad(
                "armijo_alpha",
                "0 < alpha < 1",
                format!("{}", self.armijo_alpha),
            ));
        }
        if !(self.first_direction_factor >= 0.0
            && self.first_direction_factor <= MAX_FIRST_DIRECTION_FACTOR)
        {
            return Err(bad(
                "first_direction_factor",
                "a value in [0, 1e6]",
                format!("{}", self.first_direction_factor),
            ));
        }
        crate::parallel::check_threads(self.threads)?;
        check_psd("projection_Q", &self.projection_q)?;
        check_pd("projection_R", &self.projection_r)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        let s = Settings::<2, 1>::default();
        s.validate().unwrap();
        assert_eq!(s.method_for(0), Method::Steepest);
        assert_eq!(s.method_for(1), Method::Newton);
        let cases: [(&str, Settings<2, 1>); 11] = [
            (
                "threads",
                Settings {
                    threads: 0,
                    ..s.clone()
                },
            ),
            (
                "threads",
                Settings {
                    threads: crate::parallel::MAX_THREADS + 1,
                    ..s.clone()
                },
            ),
            (
                "max_iterations",
                Settings {
                    max_iterations: MAX_ITERATIONS + 1,
                    ..s.clone()
                },
            ),
            (
                "armijo_max_steps",
                Settings {
                    armijo_max_steps: usize::MAX,
                    ..s.clone()
                },
            ),
            (
                "first_direction_factor",
                Settings {
                    first_direction_factor: 1e300,
                    ..s.clone()
                },
            ),
            (
                "tolerance",
                Settings {
                    tolerance: 0.0,
                    ..s.clone()
                },
            ),
            (
                "max_iterations",
                Settings {
                    max_iterations: 0,
                    ..s.clone()
                },
            ),
            (
                "armijo_beta",
                Settings {
                    armijo_beta: 1.0,
                    ..s.clone()
                },
            ),
            (
                "armijo_alpha",
                Settings {
                    armijo_alpha: 0.0,
                    ..s.clone()
                },
            ),
            (
                "armijo_max_steps",
                Settings {
                    armijo_max_steps: 0,
                    ..s.clone()
                },
            ),
            (
                "projection_R",
                Settings {
                    projection_r: SMatrix::zeros(),
                    ..s.clone()
                },
            ),
        ];
        for (name, bad) in cases {
            match bad.validate() {
                Err(InputError::Invalid { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
        }
        assert_eq!(Method::parse("quasi"), Some(Method::Quasi));
        assert_eq!(Method::Newton.fallback(), Some(Method::Quasi));
        assert_eq!(Method::Steepest.fallback(), None);
    }
}

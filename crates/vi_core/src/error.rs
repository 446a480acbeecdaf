//! Error types of the core.

/// Why one step of a discrete system failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// Newton's method on the discrete Euler-Lagrange equations used up its iterations.
    #[error(
        "DEL Newton solve failed to converge after {iterations} iterations (residual {residual:e})"
    )]
    NewtonDidNotConverge {
        /// Newton updates taken.
        iterations: usize,
        /// Norm of the final DEL residual.
        residual: f64,
    },
    /// The Jacobian of the DEL residual is singular at the current iterate.
    #[error("singular derivative of the DEL equations (residual {residual:e})")]
    SingularJacobian {
        /// Norm of the DEL residual when the singular Jacobian was met.
        residual: f64,
    },
    /// Derivatives were asked of stage data that holds no converged root (its step failed
    /// or was never taken).
    #[error("no converged step in the stage data (the step failed or was not taken)")]
    NoRoot,
    /// A state, input or intermediate value is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// The caller asked the computation to stop (for example Ctrl-C in the Python
    /// bindings, which wrap the system to report it from inside long loops).
    #[error("interrupted")]
    Interrupted,
    /// A state or input outside the domain the system declares
    /// ([`crate::DiscreteSystem::input_in_domain`]; the crane: a string length `r ≤ 0`).
    #[error("{0} outside the system's domain")]
    OutOfDomain(&'static str),
}

/// Why a Riccati recursion (time-varying LQR, the LQ subproblem or the DARE) failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// `Γ = R + BᵀPB` is not positive definite (Cholesky failed) at this stage.
    #[error("LQR: R + B'PB is not positive definite at stage {stage}")]
    NotPositiveDefinite {
        /// Stage index `k` of the recursion (counted from 0).
        stage: usize,
    },
    /// `Γ = R_k + BᵀPB` of the LQ subproblem is singular (LU failed) at this stage.
    #[error("LQ subproblem: R + B'PB is singular at stage {stage}")]
    Singular {
        /// Stage index `k` of the recursion (counted from 0).
        stage: usize,
    },
    /// The DARE iteration did not settle within its iteration cap.
    #[error(
        "DARE: Riccati iteration did not converge after {iterations} iterations (last change {residual:e})"
    )]
    DareNotConverged {
        /// Iterations taken.
        iterations: usize,
        /// Max-norm of the last change of P relative to max(1, ‖P‖).
        residual: f64,
    },
    /// Slices of inconsistent lengths were passed.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A non-finite value was met.
    #[error("LQR: non-finite value in {0}")]
    NonFinite(&'static str),
    /// The caller's cancellation hook asked the recursion to stop ([`crate::cancel`]).
    #[error("LQR: interrupted")]
    Interrupted,
}

/// An argument or setting that is out of its documented range, of the wrong length, or not
/// finite. Raised before any computation starts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// A value outside its documented range.
    #[error("{name}: expected {expected}, got {got}")]
    Invalid {
        /// The argument or setting.
        name: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// What was given.
        got: String,
    },
    /// A slice of the wrong length.
    #[error("{name}: expected length {expected}, got {got}")]
    Dimension {
        /// The argument.
        name: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A NaN or infinite entry.
    #[error("{0}: expected finite values, got NaN or infinity")]
    NonFinite(&'static str),
    /// A size above its documented limit (rejected before anything is allocated).
    #[error("{name}: expected at most {limit}, got {got}")]
    TooLarge {
        /// The argument or setting.
        name: &'static str,
        /// The largest value allowed.
        limit: usize,
        /// What was given.
        got: usize,
    },
    /// A size within its limit whose storage could not be allocated.
    #[error("{name}: could not allocate {bytes} bytes")]
    OutOfMemory {
        /// The argument whose size asked for the storage.
        name: &'static str,
        /// Bytes requested.
        bytes: usize,
    },
}

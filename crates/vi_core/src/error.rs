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
    /// A state, input or intermediate value is NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
}

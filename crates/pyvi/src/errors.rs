//! The Python exception hierarchy and the conversion of core errors into it.
//!
//! `vi_core`'s error types and `PyErr` are both foreign to this crate, so `From` cannot be
//! implemented between them (orphan rule); conversions are plain functions instead.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _core,
    CraneoptError,
    PyException,
    "Base class of the errors craneopt raises for numerical failures."
);
create_exception!(
    _core,
    ConvergenceError,
    CraneoptError,
    "Newton's method on the discrete Euler-Lagrange equations did not converge."
);
create_exception!(
    _core,
    LqrError,
    CraneoptError,
    "A Riccati recursion met a matrix that is not positive definite, or the DARE did not converge."
);

/// A `ValueError` for argument `name`.
pub fn value_error(name: &str, msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{name}: {msg}"))
}

/// A core LQR failure as `LqrError`.
pub fn lqr_error(e: vi_core::error::LqrError) -> PyErr {
    LqrError::new_err(e.to_string())
}

/// A core integrator failure as `ConvergenceError`. Arguments are validated before the
/// core runs, so a non-finite value met inside a step is a numerical failure too.
pub fn step_error(e: vi_core::StepError) -> PyErr {
    ConvergenceError::new_err(e.to_string())
}

/// An invalid model or integrator parameter as `ValueError` naming it.
pub fn invalid_parameter(e: vi_core::InvalidParameter) -> PyErr {
    value_error(e.name, format!("must be {}, got {}", e.expected, e.value))
}

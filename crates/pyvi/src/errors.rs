//! The Python exception hierarchy and the conversion of core errors into it.
//!
//! `vi_core`'s error types and `PyErr` are both foreign to this crate, so `From` cannot be
//! implemented between them (orphan rule); conversions are plain functions instead.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyMemoryError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    craneopt._core,
    CraneoptError,
    PyException,
    "Base class of the errors craneopt raises for numerical failures."
);
create_exception!(
    craneopt._core,
    ConvergenceError,
    CraneoptError,
    "Newton's method on the discrete Euler-Lagrange equations did not converge."
);
create_exception!(
    craneopt._core,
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

/// A core input error: `ValueError` naming the argument, `MemoryError` when its storage
/// could not be allocated.
pub fn input_error(e: vi_core::InputError) -> PyErr {
    match e {
        vi_core::InputError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A computation whose inputs were valid but whose result overflowed: `what` (for example
/// "second_order") produced a non-finite `output`.
pub fn non_finite_output(what: &str, output: &str) -> PyErr {
    ConvergenceError::new_err(format!(
        "{what}: the result {output} is not finite (the inputs are too large for float64)"
    ))
}

/// Runs a binding's body; a Rust panic (a bug: arguments are validated before the core
/// runs) becomes `CraneoptError` instead of pyo3's `PanicException`, which derives from
/// `BaseException` and so escapes `except Exception`.
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(CraneoptError::new_err(format!(
                "internal error (please report it): {msg}"
            )))
        }
    }
}

/// An optimizer failure: bad input, or the initial rollout failed (`ConvergenceError`).
pub fn pronto_error(e: vi_core::pronto::ProntoError) -> PyErr {
    use vi_core::pronto::ProntoError;
    match e {
        ProntoError::Input(e) => input_error(e),
        ProntoError::InitialRollout { .. } => ConvergenceError::new_err(e.to_string()),
        ProntoError::NoPreviousSolution => PyValueError::new_err(e.to_string()),
    }
}

/// A controller failure (a step itself degrades instead of failing; these are bad input).
pub fn rhc_error(e: vi_core::rhc::RhcError) -> PyErr {
    use vi_core::rhc::RhcError;
    match e {
        RhcError::MissingInput => PyValueError::new_err(e.to_string()),
        RhcError::Input(e) => input_error(e),
    }
}

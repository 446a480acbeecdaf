//! `tv_lqr` and `dare` at the sizes of every built-in system.
//!
//! The core's Riccati recursions are const-generic (fixed-size, allocation-free); the
//! bindings dispatch on the state dimension nx of `A` over the built-in systems' sizes
//! (`with_lqr_size!`): nx = 8 (PlanarCrane, nu = 2) and nx = 12 (SpatialCrane, nu = 3).
//! The numbers are the core's at those sizes, bit for bit; other sizes are a `ValueError`
//! naming `A`.

use nalgebra::SMatrix;
use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use vi_core::cost::MAX_HORIZON;
use vi_core::lqr;

use crate::convert::{
    Arg, all_finite, count, last_dim, matrices, matrices_out, matrix, matrix_out, pd_weight,
    psd_weight, real, try_filled,
};
use crate::errors::{guard, lqr_error, value_error};
use crate::interrupt;

/// The largest `max_iterations` of `dare`.
pub const MAX_DARE_ITERATIONS: usize = 1_000_000;

/// Calls `$f::<NX, NU>($args)` at the built-in sizes whose state dimension is `$nx`
/// (`None`: an array without dimensions, whose shape error the first size reports).
macro_rules! with_lqr_size {
    ($nx:expr, $f:ident($($arg:expr),*)) => {
        match $nx {
            None | Some(8) => $f::<8, 2>($($arg),*),
            Some(12) => $f::<12, 3>($($arg),*),
            Some(n) => Err(value_error(
                "A",
                format!(
                    "state dimension {n} is not that of a built-in system: expected 8 \
                     (PlanarCrane, nu = 2) or 12 (SpatialCrane, nu = 3)"
                ),
            )),
        }
    };
}

/// `LqrError` for a result that overflowed.
fn lqr_overflow(what: &str) -> PyErr {
    crate::errors::LqrError::new_err(format!(
        "{what}: the result (K, P) is not finite (the inputs are too large for float64)"
    ))
}

/// Time-varying discrete LQR by the backward Riccati recursion.
///
/// Args:
///     A: (N, nx, nx) state Jacobians.
///     B: (N, nx, nu) input Jacobians.
///     Q: (nx, nx) symmetric PSD stage state weight.
///     R: (nu, nu) symmetric PD input weight.
///     Qf: (nx, nx) symmetric PSD terminal weight.
///
/// Returns:
///     (K, P): gains (N, nu, nx) for the feedback u = u_bar - K (x - x_bar), and the
///     cost-to-go matrices (N+1, nx, nx) with P[N] = Qf.
///
/// (nx, nu) is that of a built-in system: (8, 2) (PlanarCrane) or (12, 3) (SpatialCrane).
///
/// N is at most 1_000_000. Raises LqrError when R + B'PB is not positive definite or the
/// result overflows float64; Ctrl-C stops it (KeyboardInterrupt).
#[pyfunction]
#[pyo3(name = "tv_lqr", signature = (A, B, Q, R, Qf))]
#[allow(non_snake_case)]
pub fn py_tv_lqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    Qf: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
    guard(|| with_lqr_size!(last_dim("A", A)?, tv_lqr(py, A, B, Q, R, Qf)))
}

#[allow(non_snake_case)]
fn tv_lqr<'py, const NX: usize, const NU: usize>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    Qf: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
    let a = matrices::<NX, NX>("A", A, None)?;
    if a.len() > MAX_HORIZON {
        return Err(value_error(
            "A",
            format!("expected a horizon N <= {MAX_HORIZON}, got {}", a.len()),
        ));
    }
    let b = matrices::<NX, NU>("B", B, None)?;
    if b.len() != a.len() {
        return Err(value_error(
            "B",
            format!(
                "expected shape ({}, {NX}, {NU}) to match A's horizon, got horizon {}",
                a.len(),
                b.len()
            ),
        ));
    }
    let q = psd_weight::<NX>("Q", Q)?;
    let r = pd_weight::<NU>("R", R)?;
    let qf = psd_weight::<NX>("Qf", Qf)?;
    let n = a.len();
    let mut k = try_filled("A", n, SMatrix::<f64, NU, NX>::zeros())?;
    let mut p = try_filled("A", n + 1, SMatrix::<f64, NX, NX>::zeros())?;
    // The recursion polls for Ctrl-C (vi_core::cancel) every 256 stages.
    interrupt::run(py, || lqr::tv_lqr(&a, &b, &q, &r, &qf, &mut k, &mut p))?.map_err(lqr_error)?;
    if !all_finite(k.iter().flat_map(|m| m.iter())) || !all_finite(p.iter().flat_map(|m| m.iter()))
    {
        return Err(lqr_overflow("tv_lqr"));
    }
    Ok((matrices_out(py, &k), matrices_out(py, &p)))
}

/// Infinite-horizon discrete LQR: the stabilizing solution of the DARE by Riccati iteration.
///
/// Args:
///     A: (nx, nx), B: (nx, nu), Q: (nx, nx) symmetric PSD, R: (nu, nu) symmetric PD, with
///         (nx, nu) that of a built-in system: (8, 2) or (12, 3).
///     tolerance: relative change of P at which the iteration has converged.
///     max_iterations: iteration cap (1 to 1_000_000); reaching it raises LqrError.
///
/// Returns:
///     (K, P): the stationary gain (nu, nx) and cost-to-go (nx, nx).
///
/// Ctrl-C stops the iteration (KeyboardInterrupt).
#[pyfunction]
// The defaults are vi_core's DARE_DEFAULT_TOLERANCE and DARE_DEFAULT_MAX_ITERATIONS, written
// as literals so that the Python signature shows them.
#[pyo3(
    name = "dare",
    signature = (A, B, Q, R, tolerance = Arg::of(1e-12), max_iterations = Arg::of(100_000)),
    text_signature = "(A, B, Q, R, tolerance=1e-12, max_iterations=100000)"
)]
#[allow(non_snake_case)]
pub fn py_dare<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    tolerance: Arg<f64>,
    max_iterations: Arg<i128>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    guard(|| {
        with_lqr_size!(
            last_dim("A", A)?,
            dare(py, A, B, Q, R, tolerance, max_iterations)
        )
    })
}

#[allow(non_snake_case)]
fn dare<'py, const NX: usize, const NU: usize>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    tolerance: Arg<f64>,
    max_iterations: Arg<i128>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    let tolerance = real("tolerance", tolerance)?;
    let max_iterations = count("max_iterations", max_iterations, 1, MAX_DARE_ITERATIONS)?;
    let a = matrix::<NX, NX>("A", A)?;
    let b = matrix::<NX, NU>("B", B)?;
    let q = psd_weight::<NX>("Q", Q)?;
    let r = pd_weight::<NU>("R", R)?;
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(value_error(
            "tolerance",
            format!("must be > 0, got {tolerance}"),
        ));
    }
    let sol = interrupt::run(py, || lqr::dare(&a, &b, &q, &r, tolerance, max_iterations))?
        .map_err(lqr_error)?;
    if !all_finite(sol.k.iter()) || !all_finite(sol.p.iter()) {
        return Err(lqr_overflow("dare"));
    }
    Ok((matrix_out(py, &sol.k), matrix_out(py, &sol.p)))
}

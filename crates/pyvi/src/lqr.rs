//! `tv_lqr` and `dare` for the crane's dimensions (nx = 8, nu = 2).

use nalgebra::SMatrix;
use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use vi_core::lqr;

use crate::convert::{matrices, matrices_out, matrix, matrix_out, pd_weight, psd_weight};
use crate::errors::{lqr_error, value_error};
use crate::{NU, NX};

/// Time-varying discrete LQR by the backward Riccati recursion.
///
/// Args:
///     A: (N, 8, 8) state Jacobians.
///     B: (N, 8, 2) input Jacobians.
///     Q: (8, 8) symmetric PSD stage state weight.
///     R: (2, 2) symmetric PD input weight.
///     Qf: (8, 8) symmetric PSD terminal weight.
///
/// Returns:
///     (K, P): gains (N, 2, 8) for the feedback u = u_bar - K (x - x_bar), and the
///     cost-to-go matrices (N+1, 8, 8) with P[N] = Qf.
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
    let a = matrices::<NX, NX>("A", A, None)?;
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
    let mut k = vec![SMatrix::<f64, NU, NX>::zeros(); n];
    let mut p = vec![SMatrix::<f64, NX, NX>::zeros(); n + 1];
    py.detach(|| lqr::tv_lqr(&a, &b, &q, &r, &qf, &mut k, &mut p))
        .map_err(lqr_error)?;
    Ok((matrices_out(py, &k), matrices_out(py, &p)))
}

/// Infinite-horizon discrete LQR: the stabilizing solution of the DARE by Riccati iteration.
///
/// Args:
///     A: (8, 8), B: (8, 2), Q: (8, 8) symmetric PSD, R: (2, 2) symmetric PD.
///     tolerance: relative change of P at which the iteration has converged.
///     max_iterations: iteration cap; reaching it raises LqrError.
///
/// Returns:
///     (K, P): the stationary gain (2, 8) and cost-to-go (8, 8).
#[pyfunction]
// The defaults are vi_core's DARE_DEFAULT_TOLERANCE and DARE_DEFAULT_MAX_ITERATIONS, written
// as literals so that the Python signature shows them.
#[pyo3(name = "dare", signature = (A, B, Q, R, tolerance = 1e-12, max_iterations = 100_000))]
#[allow(non_snake_case)]
pub fn py_dare<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    tolerance: f64,
    max_iterations: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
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
    if max_iterations < 1 {
        return Err(value_error("max_iterations", "must be >= 1, got 0"));
    }
    let sol = py
        .detach(|| lqr::dare(&a, &b, &q, &r, tolerance, max_iterations))
        .map_err(lqr_error)?;
    Ok((matrix_out(py, &sol.k), matrix_out(py, &sol.p)))
}

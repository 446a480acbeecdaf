//! numpy <-> nalgebra conversions with validation.
//!
//! Every array argument is read through `PyArrayLike` (lists and any float-convertible
//! dtype are accepted; C- or Fortran-ordered arrays are both read by logical index), its
//! shape is checked exactly and its values finite, and it is copied into Rust-owned
//! fixed-size storage before the GIL is released.

use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{Array2, Array3, ArrayViewD};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

use crate::errors::value_error;

fn shape_str(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = s.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// Reads `obj` as a float64 array of exactly `shape` (`None` entries are free) with finite
/// values, and hands the view to `f`.
fn with_array<T>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
    f: impl FnOnce(ArrayViewD<'_, f64>) -> T,
) -> PyResult<T> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected an array of floats, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    let view = arr.as_array();
    let ok = view.ndim() == shape.len()
        && view
            .shape()
            .iter()
            .zip(shape)
            .all(|(&d, s)| s.is_none_or(|s| s == d));
    if !ok {
        let expected: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("N".to_string(), |d| d.to_string()))
            .collect();
        let expected = if expected.len() == 1 {
            format!("({},)", expected[0])
        } else {
            format!("({})", expected.join(", "))
        };
        return Err(value_error(
            name,
            format!("expected shape {expected}, got {}", shape_str(view.shape())),
        ));
    }
    if let Some((i, v)) = view.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(value_error(
            name,
            format!("all values must be finite, got {v} at flat index {i}"),
        ));
    }
    Ok(f(view))
}

/// Reads a vector of exactly `N` finite values.
pub fn vector<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    with_array(name, obj, &[Some(N)], |v| {
        SVector::from_iterator(v.iter().copied())
    })
}

/// Reads an `R x C` matrix.
pub fn matrix<const R: usize, const C: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<SMatrix<f64, R, C>> {
    with_array(name, obj, &[Some(R), Some(C)], |v| {
        SMatrix::from_fn(|i, j| v[[i, j]])
    })
}

/// Reads a `(T, N)` array as `T` vectors; `len` fixes `T` when given.
pub fn vectors<const N: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: Option<usize>,
) -> PyResult<Vec<SVector<f64, N>>> {
    with_array(name, obj, &[len, Some(N)], |v| {
        (0..v.shape()[0])
            .map(|t| SVector::from_fn(|i, _| v[[t, i]]))
            .collect()
    })
}

/// Reads a `(T, R, C)` array as `T` matrices; `len` fixes `T` when given.
pub fn matrices<const R: usize, const C: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: Option<usize>,
) -> PyResult<Vec<SMatrix<f64, R, C>>> {
    with_array(name, obj, &[len, Some(R), Some(C)], |v| {
        (0..v.shape()[0])
            .map(|t| SMatrix::from_fn(|i, j| v[[t, i, j]]))
            .collect()
    })
}

/// A vector as a new `(N,)` numpy array.
pub fn vector_out<'py, const N: usize>(
    py: Python<'py>,
    v: &SVector<f64, N>,
) -> Bound<'py, PyArray1<f64>> {
    v.as_slice().to_vec().into_pyarray(py)
}

/// A matrix as a new `(R, C)` numpy array.
pub fn matrix_out<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// Vectors as a new `(T, N)` numpy array.
pub fn vectors_out<'py, const N: usize>(
    py: Python<'py>,
    vs: &[SVector<f64, N>],
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((vs.len(), N), |(t, i)| vs[t][i]).into_pyarray(py)
}

/// Matrices as a new `(T, R, C)` numpy array.
pub fn matrices_out<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    ms: &[SMatrix<f64, R, C>],
) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_fn((ms.len(), R, C), |(t, i, j)| ms[t][(i, j)]).into_pyarray(py)
}

/// Checks that `m` is symmetric to 1e-12 relative to its largest entry.
fn check_symmetric<const N: usize>(name: &str, m: &SMatrix<f64, N, N>) -> PyResult<()> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-12 * scale {
        return Err(value_error(
            name,
            format!("must be symmetric, got max |M - M^T| = {asym:e}"),
        ));
    }
    Ok(())
}

/// The smallest eigenvalue of a symmetric matrix (validation only, so a dynamic matrix).
fn min_eigenvalue<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    nalgebra::DMatrix::from_column_slice(N, N, m.as_slice())
        .symmetric_eigenvalues()
        .min()
}

/// Reads a symmetric positive semidefinite weight matrix.
pub fn psd_weight<const N: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<SMatrix<f64, N, N>> {
    let m = matrix::<N, N>(name, obj)?;
    check_symmetric(name, &m)?;
    let min_eig = min_eigenvalue(&m);
    let scale = m.amax().max(f64::MIN_POSITIVE);
    if min_eig < -1e-12 * scale {
        return Err(value_error(
            name,
            format!("must be positive semidefinite, got smallest eigenvalue {min_eig:e}"),
        ));
    }
    Ok(m)
}

/// Reads a symmetric positive definite weight matrix.
pub fn pd_weight<const N: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<SMatrix<f64, N, N>> {
    let m = matrix::<N, N>(name, obj)?;
    check_symmetric(name, &m)?;
    let min_eig = min_eigenvalue(&m);
    if min_eig <= 0.0 || m.cholesky().is_none() {
        return Err(value_error(
            name,
            format!("must be positive definite, got smallest eigenvalue {min_eig:e}"),
        ));
    }
    Ok(m)
}

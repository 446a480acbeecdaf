//! numpy <-> nalgebra conversions with validation, in one place.
//!
//! Array arguments: numpy arrays of a real dtype (kind `f`, `i` or `u`) and sequences that
//! numpy turns into one are read as float64 (C- or Fortran-ordered arrays are both read by
//! logical index); bool, complex, object and string dtypes and masked arrays are refused
//! with `TypeError` naming the argument (before any conversion, so no imaginary part or
//! mask is dropped silently). The shape is checked exactly, the values finite, and the
//! data copied into Rust-owned storage (fallibly: `MemoryError`, never an abort) before the
//! GIL is released.
//!
//! Scalar arguments are read through [`Arg`], which never fails on its own: the body asks
//! for the value with the argument's name, so a wrong type is a `TypeError` that names it
//! (pyo3 only attaches the name as a note).

use nalgebra::{DMatrix, SMatrix, SVector};
use numpy::ndarray::{Array2, Array3, ArrayViewD};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDescrMethods,
    PyArrayLikeDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyFloat, PyInt, PyType};

use crate::errors::value_error;
use vi_core::cost::{Definiteness, WeightDefect, weight_defect};

/// The most stages (rows) an array argument may have: 10 million (a rollout of that many
/// steps returns 640 MB of states). Longer arrays are refused before anything is copied.
pub const MAX_ARRAY_STAGES: usize = 10_000_000;

/// A shape as the tuple numpy prints: `(3,)`, `(2, 3)`.
pub fn shape_str(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = s.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// A scalar argument as extracted: its value, or why it has the wrong type.
pub struct Arg<T>(Result<T, String>);

impl<T> Arg<T> {
    /// A default value.
    pub const fn of(v: T) -> Self {
        Self(Ok(v))
    }
    /// The value, or a `TypeError` naming the argument.
    pub fn get(self, name: &str) -> PyResult<T> {
        self.0
            .map_err(|m| PyTypeError::new_err(format!("{name}: {m}")))
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

/// The dtype kind of a numpy scalar (`np.float32(1)`, `np.int8(1)`, ...), if `obj` is one.
fn numpy_scalar_kind(obj: &Bound<'_, PyAny>) -> Option<u8> {
    let module = obj.get_type().module().ok()?;
    if module.to_str().ok()? != "numpy" || obj.is_instance_of::<PyUntypedArray>() {
        return None;
    }
    let kind = obj.getattr("dtype").ok()?.getattr("kind").ok()?;
    kind.extract::<String>().ok()?.bytes().next()
}

/// A real number: a Python `float` or `int` or a numpy real scalar; never a `bool`, a
/// complex number, a string or an array. An `int` too large for a float reads as ±inf (so
/// range checks refuse it by name).
impl<'py> FromPyObject<'_, 'py> for Arg<f64> {
    type Error = PyErr;
    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        let not_real = || {
            Arg(Err(format!(
                "must be a real number, not {}",
                type_name(&obj)
            )))
        };
        if obj.is_instance_of::<PyBool>() {
            return Ok(not_real());
        }
        if obj.is_instance_of::<PyFloat>() {
            return Ok(Arg(Ok(obj.extract::<f64>()?)));
        }
        if obj.is_instance_of::<PyInt>() {
            return Ok(Arg(Ok(obj.extract::<f64>().unwrap_or_else(|_| {
                if obj.lt(0).unwrap_or(false) {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                }
            }))));
        }
        match numpy_scalar_kind(&obj) {
            Some(b'f' | b'i' | b'u') => Ok(Arg(Ok(obj.call_method0("__float__")?.extract()?))),
            _ => Ok(not_real()),
        }
    }
}

/// An integer: a Python `int` (not `bool`) or a numpy integer scalar. Values beyond the
/// `i128` range saturate (range checks refuse them by name).
impl<'py> FromPyObject<'_, 'py> for Arg<i128> {
    type Error = PyErr;
    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        let int = if obj.is_instance_of::<PyBool>() {
            None
        } else if obj.is_instance_of::<PyInt>() {
            Some(obj.clone())
        } else if matches!(numpy_scalar_kind(&obj), Some(b'i' | b'u')) {
            Some(obj.call_method0("__index__")?)
        } else {
            None
        };
        Ok(Arg(match int {
            Some(i) => Ok(i.extract::<i128>().unwrap_or_else(|_| {
                if i.lt(0).unwrap_or(false) {
                    i128::MIN
                } else {
                    i128::MAX
                }
            })),
            None => Err(format!("must be an integer, not {}", type_name(&obj))),
        }))
    }
}

/// A `bool` (Python or numpy); integers are refused.
impl<'py> FromPyObject<'_, 'py> for Arg<bool> {
    type Error = PyErr;
    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        Ok(Arg(if obj.is_instance_of::<PyBool>() {
            Ok(obj.extract::<bool>()?)
        } else if numpy_scalar_kind(&obj) == Some(b'b') {
            Ok(obj.is_truthy()?)
        } else {
            Err(format!("must be a bool, not {}", type_name(&obj)))
        }))
    }
}

/// A pair of strings.
impl<'py> FromPyObject<'_, 'py> for Arg<(String, String)> {
    type Error = PyErr;
    fn extract(obj: Borrowed<'_, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        Ok(Arg(obj.extract::<(String, String)>().map_err(|_| {
            format!(
                "must be a tuple of two method names, not {}",
                type_name(&obj)
            )
        })))
    }
}

/// An integer argument in `lo..=hi` (`ValueError` naming it otherwise).
pub fn count(name: &str, arg: Arg<i128>, lo: usize, hi: usize) -> PyResult<usize> {
    let v = arg.get(name)?;
    let got = if v == i128::MAX || v == i128::MIN {
        "an integer beyond the 128-bit range".to_string()
    } else {
        v.to_string()
    };
    usize::try_from(v)
        .ok()
        .filter(|n| (lo..=hi).contains(n))
        .ok_or_else(|| value_error(name, format!("must be >= {lo} and <= {hi}, got {got}")))
}

/// A real argument (any value, range checked by the caller).
pub fn real(name: &str, arg: Arg<f64>) -> PyResult<f64> {
    arg.get(name)
}

fn is_masked(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    static MASKED: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    let ty = MASKED.import(obj.py(), "numpy.ma", "MaskedArray")?;
    obj.is_instance(ty)
}

/// `obj` as a numpy array of a real dtype (itself when it is one), or a `TypeError` /
/// `ValueError` naming `name`.
fn real_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyUntypedArray>> {
    if is_masked(obj)? {
        return Err(PyTypeError::new_err(format!(
            "{name}: masked arrays are not accepted (the mask would be ignored); \
             pass a plain array, e.g. arr.filled(value)"
        )));
    }
    let arr = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
            let asarray = ASARRAY.import(obj.py(), "numpy", "asarray")?;
            let converted = asarray.call1((obj,)).map_err(|e| {
                let py = obj.py();
                if e.is_instance_of::<PyMemoryError>(py) {
                    e
                } else if e.is_instance_of::<PyValueError>(py) {
                    value_error(name, format!("cannot be read as an array: {e}"))
                } else {
                    PyTypeError::new_err(format!(
                        "{name}: expected an array of real numbers, got {}",
                        type_name(obj)
                    ))
                }
            })?;
            converted.cast_into::<PyUntypedArray>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "{name}: expected an array of real numbers, got {}",
                    type_name(obj)
                ))
            })?
        }
    };
    let kind = arr.dtype().kind();
    if !matches!(kind, b'f' | b'i' | b'u') {
        let what = match kind {
            b'b' => "bool",
            b'c' => "complex",
            b'O' => "object",
            b'U' | b'S' => "string",
            _ => "non-numeric",
        };
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers, got dtype {} ({what})",
            arr.dtype()
        )));
    }
    Ok(arr)
}

/// `n` elements from `f`, allocated fallibly.
pub fn try_collect<T>(name: &str, n: usize, f: impl FnMut(usize) -> T) -> PyResult<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        PyMemoryError::new_err(format!(
            "{name}: could not allocate {} bytes",
            n.saturating_mul(size_of::<T>())
        ))
    })?;
    v.extend((0..n).map(f));
    Ok(v)
}

/// A vector of `n` copies of `value`, allocated fallibly.
pub fn try_filled<T: Clone>(name: &str, n: usize, value: T) -> PyResult<Vec<T>> {
    try_collect(name, n, |_| value.clone())
}

/// Reads `obj` as a float64 array of exactly `shape` (`None` entries are free) with finite
/// values, and hands the view to `f`.
pub fn with_array<T>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
    f: impl FnOnce(ArrayViewD<'_, f64>) -> PyResult<T>,
) -> PyResult<T> {
    with_array_of(name, obj, shape, false, f)
}

/// [`with_array`], accepting `±inf` entries when `allow_inf` (NaN never).
fn with_array_of<T>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
    allow_inf: bool,
    f: impl FnOnce(ArrayViewD<'_, f64>) -> PyResult<T>,
) -> PyResult<T> {
    let arr = real_array(name, obj)?;
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = arr.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected an array of real numbers, got {}",
            type_name(obj)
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
    if view.ndim() > 1 && view.shape()[0] > MAX_ARRAY_STAGES {
        return Err(value_error(
            name,
            format!(
                "expected at most {MAX_ARRAY_STAGES} rows, got {}",
                view.shape()[0]
            ),
        ));
    }
    if allow_inf {
        if let Some(i) = view.iter().position(|v| v.is_nan()) {
            return Err(value_error(
                name,
                format!("values must not be NaN (use inf for unbounded), got NaN at index {i}"),
            ));
        }
    } else if let Some((i, v)) = view.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(value_error(
            name,
            format!("all values must be finite, got {v} at flat index {i}"),
        ));
    }
    f(view)
}

/// Reads a vector of exactly `N` finite values.
pub fn vector<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    with_array(name, obj, &[Some(N)], |v| {
        Ok(SVector::from_iterator(v.iter().copied()))
    })
}

/// Reads a 1-D array of any length whose entries are real or `±inf` (not NaN).
pub fn bounds_vector(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    with_array_of(name, obj, &[None], true, |v| {
        try_collect(name, v.len(), |i| v[[i]])
    })
}

/// Reads an `R x C` matrix.
pub fn matrix<const R: usize, const C: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<SMatrix<f64, R, C>> {
    matrix_block(name, obj, (R, C))
}

/// Reads a `(rows, cols)` array as a compiled `R x C` matrix holding it in its top-left
/// block, zero elsewhere (`rows <= R`, `cols <= C`).
pub fn matrix_block<const R: usize, const C: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    (rows, cols): (usize, usize),
) -> PyResult<SMatrix<f64, R, C>> {
    debug_assert!(rows <= R && cols <= C);
    with_array(name, obj, &[Some(rows), Some(cols)], |v| {
        Ok(SMatrix::from_fn(|i, j| {
            if i < rows && j < cols { v[[i, j]] } else { 0.0 }
        }))
    })
}

/// Reads a `(T, N)` array as `T` vectors; `len` fixes `T` when given.
pub fn vectors<const N: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: Option<usize>,
) -> PyResult<Vec<SVector<f64, N>>> {
    with_array(name, obj, &[len, Some(N)], |v| {
        try_collect(name, v.shape()[0], |t| SVector::from_fn(|i, _| v[[t, i]]))
    })
}

/// Reads a `(T, rows, cols)` array as `T` compiled `R x C` matrices holding it in their
/// top-left block, zero elsewhere (`rows <= R`, `cols <= C`); `len` fixes `T` when given.
pub fn matrices<const R: usize, const C: usize>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: Option<usize>,
    (rows, cols): (usize, usize),
) -> PyResult<Vec<SMatrix<f64, R, C>>> {
    debug_assert!(rows <= R && cols <= C);
    with_array(name, obj, &[len, Some(rows), Some(cols)], |v| {
        try_collect(name, v.shape()[0], |t| {
            SMatrix::from_fn(|i, j| {
                if i < rows && j < cols {
                    v[[t, i, j]]
                } else {
                    0.0
                }
            })
        })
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

/// The top-left `(rows, cols)` blocks of compiled matrices as a new `(T, rows, cols)` numpy
/// array (`rows <= R`, `cols <= C`).
pub fn matrices_out<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    ms: &[SMatrix<f64, R, C>],
    (rows, cols): (usize, usize),
) -> Bound<'py, PyArray3<f64>> {
    debug_assert!(rows <= R && cols <= C);
    Array3::from_shape_fn((ms.len(), rows, cols), |(t, i, j)| ms[t][(i, j)]).into_pyarray(py)
}

/// The smallest eigenvalue of a symmetric matrix (for the error message only).
fn min_eigenvalue(m: &DMatrix<f64>) -> f64 {
    (0.5 * (m + m.transpose())).symmetric_eigenvalues().min()
}

/// The core's weight check ([`vi_core::cost::weight_defect`]) as a `ValueError` naming `name`.
fn check_weight(name: &str, m: &DMatrix<f64>, kind: Definiteness) -> PyResult<()> {
    let message = match weight_defect(m, kind) {
        None => return Ok(()),
        Some(WeightDefect::NonFinite) => "must be finite".to_owned(),
        Some(WeightDefect::Asymmetric(asym)) => {
            format!("must be symmetric, got max |M - M^T| = {asym:e}")
        }
        Some(WeightDefect::NotDefinite) => {
            let what = match kind {
                Definiteness::Semidefinite => "positive semidefinite",
                Definiteness::Definite => "positive definite",
            };
            format!(
                "must be {what}, got smallest eigenvalue {:e}",
                min_eigenvalue(m)
            )
        }
    };
    Err(value_error(name, message))
}

/// Checks that the square matrix `m` (argument `name`) is symmetric positive semidefinite.
pub fn check_semidefinite(name: &str, m: &DMatrix<f64>) -> PyResult<()> {
    check_weight(name, m, Definiteness::Semidefinite)
}

/// Checks that the square matrix `m` (argument `name`) is symmetric positive definite.
pub fn check_definite(name: &str, m: &DMatrix<f64>) -> PyResult<()> {
    check_weight(name, m, Definiteness::Definite)
}

/// Whether every entry is finite.
pub fn all_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

/// The shape of array argument `obj` (after the same dtype checks as every array argument):
/// the bindings that take any size read the sizes from it.
pub fn shape(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    Ok(real_array(name, obj)?.shape().to_vec())
}

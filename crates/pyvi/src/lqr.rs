//! `tv_lqr` and `dare` for any system size: 1 <= nx <= 30 states, 1 <= nu <= 8 inputs.
//!
//! The core's Riccati recursions are const-generic (fixed-size, allocation-free), so the
//! bindings run a problem in the smallest compiled *size class* `(NX, NU)` that holds it
//! (`with_lqr_class!`). The built-in systems' sizes, (8, 2)
//! (PlanarCrane) and (12, 3) (SpatialCrane), are classes of their own: their arrays are
//! the compiled matrices, and the numbers are the core's at those sizes bit for bit.
//!
//! A smaller problem is embedded in its class with inert padding after the user's
//! components: padded states have zero dynamics (their rows and columns of `A`, their rows
//! of `B` are 0) and zero weight in `Q`, `Qf`; padded inputs have zero columns of `B` and
//! identity `R` (the padding of [`crate::embed`]'s weights). Then every padded entry of the
//! recursion is a zero that the core's products add after the user's terms (`x + 0 = x`),
//! the Cholesky factor of `R + B'PB` is block diagonal with the padding's block the
//! identity, and the padded gains and cost-to-go blocks are exactly 0: the user's blocks
//! are those of the unpadded problem to the last bit (tests/test_lqr_any_size.py checks it
//! between classes), and they are gathered back at the user's sizes.

use nalgebra::SMatrix;
use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use vi_core::cost::MAX_HORIZON;
use vi_core::lqr;

use crate::convert::{
    Arg, all_finite, count, matrices, matrices_out, matrix_block, real, shape, shape_str,
    try_filled,
};
use crate::embed::{Embedding, Slots, Weight};
use crate::errors::{guard, lqr_error, value_error};
use crate::interrupt;

/// The largest `max_iterations` of `dare`.
pub const MAX_DARE_ITERATIONS: usize = 1_000_000;

/// The largest state dimension nx of `tv_lqr` and `dare`.
pub const MAX_NX: usize = 30;
/// The largest input dimension nu of `tv_lqr` and `dare`.
pub const MAX_NU: usize = 8;

/// Calls `$f::<NX, NU>($args)` in the first compiled size class `(NX, NU)` that holds
/// `$dims` (checked to be at most (`MAX_NX`, `MAX_NU`) before). The classes, smallest
/// first: (8, 2) and (12, 3), the built-in systems' sizes; (12, 4), (20, 6) and (30, 8),
/// those of the frames size classes (small, medium, large).
macro_rules! with_lqr_class {
    ($dims:expr, $f:ident($($arg:expr),*)) => {
        match $dims {
            (..=8, ..=2) => $f::<8, 2>($($arg),*),
            (..=12, ..=3) => $f::<12, 3>($($arg),*),
            (..=12, ..=4) => $f::<12, 4>($($arg),*),
            (..=20, ..=6) => $f::<20, 6>($($arg),*),
            _ => $f::<30, 8>($($arg),*),
        }
    };
}

/// Slot `i` is user component `i`: the user's components lead, the padding follows.
const PREFIX: [usize; MAX_NX] = {
    let mut s = [0; MAX_NX];
    let mut i = 0;
    while i < MAX_NX {
        s[i] = i;
        i += 1;
    }
    s
};

/// The first `n` of the `N` compiled slots (the identity when `n == N`).
fn prefix<const N: usize>(n: usize) -> Slots<'static> {
    if n == N {
        Slots::IDENTITY
    } else {
        Slots::padded(&PREFIX[..n])
    }
}

/// The stage weights `Q` (PSD, padding 0) and `R` (PD, padding identity) at the user's
/// sizes `(nx, nu)`, embedded in the class `(NX, NU)`.
#[allow(non_snake_case)]
fn weights<const NX: usize, const NU: usize>(
    Q: &Bound<'_, PyAny>,
    R: &Bound<'_, PyAny>,
    (nx, nu): (usize, usize),
) -> PyResult<(SMatrix<f64, NX, NX>, SMatrix<f64, NU, NU>)> {
    let q = Embedding::weight::<NX>("Q", Q, prefix::<NX>(nx), Weight::Semidefinite)?;
    let r = Embedding::weight::<NU>("R", R, prefix::<NU>(nu), Weight::Definite)?;
    Ok((q, r))
}

/// `(nx, nu)` of an LQR problem, read from the last dimensions of `A` and `B` (whose
/// shapes `a_shape`, `b_shape` are written into the error messages), checked to be in
/// 1..=`MAX_NX`, 1..=`MAX_NU`; the full shapes are checked when the arrays are read.
fn lqr_dims(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    a_shape: &str,
    b_shape: &str,
) -> PyResult<(usize, usize)> {
    let dim = |name: &str, obj: &Bound<'_, PyAny>, expected: &str, what: &str, max: usize| {
        let s = shape(name, obj)?;
        match s.last() {
            Some(&n) if (1..=max).contains(&n) => Ok(n),
            _ => Err(value_error(
                name,
                format!(
                    "expected shape {expected} with 1 <= {what} <= {max}, got {}",
                    shape_str(&s)
                ),
            )),
        }
    };
    let nx = dim("A", a, a_shape, "nx", MAX_NX)?;
    let nu = dim("B", b, b_shape, "nu", MAX_NU)?;
    Ok((nx, nu))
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
/// Any size 1 <= nx <= 30, 1 <= nu <= 8 (a larger one is a ValueError naming A or B).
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
    guard(|| {
        let dims = lqr_dims(A, B, "(N, nx, nx)", "(N, nx, nu)")?;
        with_lqr_class!(dims, tv_lqr(py, dims, A, B, Q, R, Qf))
    })
}

#[allow(non_snake_case)]
fn tv_lqr<'py, const NX: usize, const NU: usize>(
    py: Python<'py>,
    (nx, nu): (usize, usize),
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    Qf: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
    let a = matrices::<NX, NX>("A", A, None, (nx, nx))?;
    if a.len() > MAX_HORIZON {
        return Err(value_error(
            "A",
            format!("expected a horizon N <= {MAX_HORIZON}, got {}", a.len()),
        ));
    }
    let b = matrices::<NX, NU>("B", B, Some(a.len()), (nx, nu))?;
    let (q, r) = weights::<NX, NU>(Q, R, (nx, nu))?;
    let qf = Embedding::weight::<NX>("Qf", Qf, prefix::<NX>(nx), Weight::Semidefinite)?;
    let n = a.len();
    let mut k = try_filled("A", n, SMatrix::<f64, NU, NX>::zeros())?;
    let mut p = try_filled("A", n + 1, SMatrix::<f64, NX, NX>::zeros())?;
    // The recursion polls for Ctrl-C (vi_core::cancel) every 256 stages.
    interrupt::run(py, || lqr::tv_lqr(&a, &b, &q, &r, &qf, &mut k, &mut p))?.map_err(lqr_error)?;
    if !all_finite(k.iter().flat_map(|m| m.iter())) || !all_finite(p.iter().flat_map(|m| m.iter()))
    {
        return Err(lqr_overflow("tv_lqr"));
    }
    Ok((
        matrices_out(py, &k, (nu, nx)),
        matrices_out(py, &p, (nx, nx)),
    ))
}

/// Infinite-horizon discrete LQR: the stabilizing solution of the DARE by Riccati iteration.
///
/// Args:
///     A: (nx, nx), B: (nx, nu), Q: (nx, nx) symmetric PSD, R: (nu, nu) symmetric PD, of
///         any size 1 <= nx <= 30, 1 <= nu <= 8 (a larger one is a ValueError naming A or B).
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
        let dims = lqr_dims(A, B, "(nx, nx)", "(nx, nu)")?;
        with_lqr_class!(dims, dare(py, dims, A, B, Q, R, tolerance, max_iterations))
    })
}

#[allow(non_snake_case, clippy::too_many_arguments)]
fn dare<'py, const NX: usize, const NU: usize>(
    py: Python<'py>,
    (nx, nu): (usize, usize),
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    tolerance: Arg<f64>,
    max_iterations: Arg<i128>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    let tolerance = real("tolerance", tolerance)?;
    let max_iterations = count("max_iterations", max_iterations, 1, MAX_DARE_ITERATIONS)?;
    let a = matrix_block::<NX, NX>("A", A, (nx, nx))?;
    let b = matrix_block::<NX, NU>("B", B, (nx, nu))?;
    let (q, r) = weights::<NX, NU>(Q, R, (nx, nu))?;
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
    let (x, u) = (prefix::<NX>(nx), prefix::<NU>(nu));
    Ok((
        Embedding::matrix_out(py, &sol.k, u, x),
        Embedding::matrix_out(py, &sol.p, x, x),
    ))
}

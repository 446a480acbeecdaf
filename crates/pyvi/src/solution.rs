//! `Solution`, `Status` and `IterationRecord`: the optimizer's results, for any system.
//!
//! A `Solution` stores its trajectory in flat, dynamically sized storage (`nx`, `nu`
//! recorded, the user's sizes: padding of a compiled size class is dropped on the way
//! out, see [`crate::embed`]): one Python class serves every system, and the copy out of
//! the optimizer's fixed-size workspace costs the same as before.

use std::time::Duration;

use nalgebra::SMatrix;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use vi_core::DiscreteSystem;
use vi_core::pronto::{HistoryEntry, Method, Pronto, SolveInfo, SolveStatus};

use crate::convert::all_finite;
use crate::embed::Embedding;
use crate::errors::{guard, non_finite_output, value_error};

/// How an optimization ended. Every status comes with a dynamically feasible trajectory.
/// Immutable; pickles and copies.
#[pyclass(name = "Status", module = "craneopt._core", eq, eq_int, frozen)]
#[derive(Clone, Copy, PartialEq, Eq)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
pub enum PyStatus {
    /// |DJ . descent direction| < tolerance.
    CONVERGED,
    /// The iteration cap was reached.
    MAX_ITERATIONS,
    /// The next unit of work would have exceeded the wall-clock budget.
    TIME_LIMIT,
    /// No descent direction, or no Armijo trial gave sufficient decrease.
    LINE_SEARCH_FAILED,
}

#[pymethods]
impl PyStatus {
    /// The status name, e.g. "CONVERGED".
    #[getter]
    fn name(&self) -> &'static str {
        SolveStatus::from(*self).as_str()
    }
    fn __str__(&self) -> &'static str {
        self.name()
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let py = slf.py();
            let getattr = py.import("builtins")?.getattr("getattr")?;
            (getattr, (slf.as_any().get_type(), slf.get().name())).into_pyobject(py)
        })
    }
}

/// The status named `name` (the inverse of `SolveStatus::as_str`, the one name table).
fn status_from_name(name: &str) -> PyResult<SolveStatus> {
    [
        PyStatus::CONVERGED,
        PyStatus::MAX_ITERATIONS,
        PyStatus::TIME_LIMIT,
        PyStatus::LINE_SEARCH_FAILED,
    ]
    .into_iter()
    .map(SolveStatus::from)
    .find(|s| s.as_str() == name)
    .ok_or_else(|| value_error("state", format!("unknown status '{name}'")))
}

pub fn method_from_name(name: &str) -> PyResult<Method> {
    Method::parse(name).ok_or_else(|| value_error("state", format!("unknown method '{name}'")))
}

/// A pickled IterationRecord.
pub type HistoryState = (f64, f64, String, String, Option<u32>, f64, u32);

pub fn history_state(h: &HistoryEntry) -> HistoryState {
    (
        h.cost,
        h.dcost,
        h.requested_method.as_str().to_string(),
        h.method.as_str().to_string(),
        h.armijo_exponent,
        h.cost_after,
        h.trials,
    )
}

pub fn history_from_state(s: HistoryState) -> PyResult<HistoryEntry> {
    Ok(HistoryEntry {
        cost: s.0,
        dcost: s.1,
        requested_method: method_from_name(&s.2)?,
        method: method_from_name(&s.3)?,
        armijo_exponent: s.4,
        cost_after: s.5,
        trials: s.6,
    })
}

/// A pickled SolveInfo (the solve time as whole seconds and nanoseconds, exactly).
pub type InfoState = (String, usize, usize, f64, f64, f64, usize, (u64, u32), bool);

pub fn info_state(i: &SolveInfo) -> InfoState {
    (
        i.status.as_str().to_string(),
        i.iterations,
        i.directions,
        i.cost,
        i.initial_cost,
        i.dcost,
        i.trials,
        (i.solve_time.as_secs(), i.solve_time.subsec_nanos()),
        i.has_gains,
    )
}

pub fn info_from_state(s: InfoState) -> PyResult<SolveInfo> {
    if s.7.1 >= 1_000_000_000 {
        return Err(value_error("state", "solve time nanoseconds out of range"));
    }
    Ok(SolveInfo {
        status: status_from_name(&s.0)?,
        iterations: s.1,
        directions: s.2,
        cost: s.3,
        initial_cost: s.4,
        dcost: s.5,
        trials: s.6,
        solve_time: Duration::new(s.7.0, s.7.1),
        has_gains: s.8,
    })
}

/// Matrices (or vectors) as one flat list of their column-major entries.
pub fn flat<const R: usize, const C: usize>(ms: &[SMatrix<f64, R, C>]) -> Vec<f64> {
    // Sized up front: the controller copies its plan out on every step.
    let mut v = Vec::with_capacity(ms.len() * R * C);
    for m in ms {
        v.extend_from_slice(m.as_slice());
    }
    v
}

/// The inverse of [`flat`].
pub fn unflat<const R: usize, const C: usize>(
    name: &str,
    v: &[f64],
) -> PyResult<Vec<SMatrix<f64, R, C>>> {
    if !v.len().is_multiple_of(R * C) {
        return Err(value_error(name, "pickled state has a wrong length"));
    }
    Ok(v.chunks_exact(R * C)
        .map(SMatrix::from_column_slice)
        .collect())
}

impl From<SolveStatus> for PyStatus {
    fn from(s: SolveStatus) -> Self {
        match s {
            SolveStatus::Converged => PyStatus::CONVERGED,
            SolveStatus::MaxIterations => PyStatus::MAX_ITERATIONS,
            SolveStatus::TimeLimit => PyStatus::TIME_LIMIT,
            SolveStatus::LineSearchFailed => PyStatus::LINE_SEARCH_FAILED,
        }
    }
}

impl From<PyStatus> for SolveStatus {
    fn from(s: PyStatus) -> Self {
        match s {
            PyStatus::CONVERGED => SolveStatus::Converged,
            PyStatus::MAX_ITERATIONS => SolveStatus::MaxIterations,
            PyStatus::TIME_LIMIT => SolveStatus::TimeLimit,
            PyStatus::LINE_SEARCH_FAILED => SolveStatus::LineSearchFailed,
        }
    }
}

/// One descent-direction computation of an optimization. Immutable; pickles and copies.
#[pyclass(name = "IterationRecord", module = "craneopt._core", frozen)]
#[derive(Clone)]
pub struct PyIterationRecord(pub HistoryEntry);

#[pymethods]
impl PyIterationRecord {
    /// Cost of the iterate at which the direction was computed (before the step).
    #[getter]
    fn cost(&self) -> f64 {
        self.0.cost
    }
    /// Directional derivative DJ . (dX, dU) at that iterate.
    #[getter]
    fn dcost(&self) -> f64 {
        self.0.dcost
    }
    /// Method that produced the direction ("steepest", "quasi" or "newton"), after fallbacks.
    #[getter]
    fn method(&self) -> &'static str {
        self.0.method.as_str()
    }
    /// Method the schedule asked for.
    #[getter]
    fn requested_method(&self) -> &'static str {
        self.0.requested_method.as_str()
    }
    /// Accepted Armijo exponent m (step beta**m), or None when no step was taken.
    #[getter]
    fn armijo_exponent(&self) -> Option<u32> {
        self.0.armijo_exponent
    }
    /// Cost after the step (equal to `cost` when no step was taken).
    #[getter]
    fn cost_after(&self) -> f64 {
        self.0.cost_after
    }
    /// Armijo trial projections run in this iteration.
    #[getter]
    fn trials(&self) -> u32 {
        self.0.trials
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let state = history_state(&slf.get().0);
            (slf.as_any().get_type().getattr("_from_state")?, (state,)).into_pyobject(slf.py())
        })
    }
    /// Rebuilds an IterationRecord from `__reduce__`'s state (for pickle).
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: HistoryState) -> PyResult<Self> {
        guard(|| Ok(Self(history_from_state(state)?)))
    }
    fn __repr__(&self) -> String {
        format!(
            "IterationRecord(cost={:e}, dcost={:e}, method='{}', armijo_exponent={})",
            self.0.cost,
            self.0.dcost,
            self.0.method.as_str(),
            self.0
                .armijo_exponent
                .map_or("None".to_string(), |m| m.to_string())
        )
    }
}

/// The result of an optimization: always a dynamically feasible trajectory (the rollout of
/// its own inputs), with its projection gains, status and per-iteration history.
/// Immutable (its arrays are returned as copies), so safe to share between threads;
/// pickles and copies.
#[pyclass(name = "Solution", module = "craneopt._core", frozen)]
pub struct PySolution {
    nx: usize,
    nu: usize,
    /// N+1 states of `nx` entries each.
    x: Vec<f64>,
    /// N inputs of `nu` entries each.
    u: Vec<f64>,
    /// N gains `nu x nx`, each column-major.
    k: Vec<f64>,
    info: SolveInfo,
    history: Vec<HistoryEntry>,
    /// Worst violation of the limits by the trajectory (0 without limits).
    max_violation: f64,
}

impl PySolution {
    /// The result of the optimizer `p`, its arrays the user's (gathered through `e`, the
    /// embedding of `p`'s system).
    pub fn from_pronto<S, C, L, const NX: usize, const NU: usize>(
        p: &Pronto<S, NX, NU, C, L>,
        info: SolveInfo,
        e: Embedding<'_>,
    ) -> Self
    where
        S: DiscreteSystem<NX, NU>,
        C: vi_core::pronto::Clock,
        L: vi_core::cost::Objective<NX, NU>,
    {
        let (nx, nu) = e.dims::<NX, NU>();
        Self {
            nx,
            nu,
            x: e.x.flat(p.x()),
            u: e.u.flat(p.u()),
            k: e.flat_gains(p.gains()),
            info,
            history: p.history().to_vec(),
            max_violation: p.max_violation(),
        }
    }

    /// `ConvergenceError` naming `what` when the trajectory or its cost overflowed.
    pub fn check_finite(&self, what: &str) -> PyResult<()> {
        let ok = all_finite(&self.x)
            && all_finite(&self.u)
            && all_finite(&self.k)
            && self.info.cost.is_finite()
            && self.info.initial_cost.is_finite();
        if ok {
            Ok(())
        } else {
            Err(non_finite_output(what, "trajectory or cost"))
        }
    }

    /// `rows` flat rows of `cols` entries as a `(rows, cols)` array.
    fn rows_out<'py>(py: Python<'py>, v: &[f64], cols: usize) -> Bound<'py, PyArray2<f64>> {
        Array2::from_shape_fn((v.len() / cols, cols), |(t, i)| v[t * cols + i]).into_pyarray(py)
    }
}

/// A pickled Solution: (nx, nu), X, U, K flattened, the summary and the history.
type SolutionState = (
    (usize, usize),
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    InfoState,
    Vec<HistoryState>,
);

#[pymethods]
impl PySolution {
    /// States (N+1, nx).
    #[getter(X)]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        Self::rows_out(py, &self.x, self.nx)
    }
    /// Inputs (N, nu).
    #[getter(U)]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        Self::rows_out(py, &self.u, self.nu)
    }
    /// Projection gains (N, nu, nx) of the last direction computation: the local feedback
    /// u = U[k] - K[k] (x - X[k]). Zeros when no direction was computed (has_gains False).
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        let (nx, nu) = (self.nx, self.nu);
        let n = self.k.len() / (nx * nu);
        Array3::from_shape_fn((n, nu, nx), |(t, i, j)| self.k[t * nx * nu + j * nu + i])
            .into_pyarray(py)
    }
    /// State dimension nx.
    #[getter]
    fn nx(&self) -> usize {
        self.nx
    }
    /// Input dimension nu.
    #[getter]
    fn nu(&self) -> usize {
        self.nu
    }
    /// Whether K holds projection gains of this solve.
    #[getter]
    fn has_gains(&self) -> bool {
        self.info.has_gains
    }
    /// Cost J of the returned trajectory.
    #[getter]
    fn cost(&self) -> f64 {
        self.info.cost
    }
    /// Cost of the projected initial iterate.
    #[getter]
    fn initial_cost(&self) -> f64 {
        self.info.initial_cost
    }
    /// Directional derivative of the last direction computation (NaN if none).
    #[getter]
    fn dcost(&self) -> f64 {
        self.info.dcost
    }
    /// Accepted steps.
    #[getter]
    fn iterations(&self) -> usize {
        self.info.iterations
    }
    /// status == Status.CONVERGED.
    #[getter]
    fn converged(&self) -> bool {
        self.info.converged()
    }
    /// Wall time of the whole solve (s).
    #[getter]
    fn solve_time_s(&self) -> f64 {
        self.info.solve_time.as_secs_f64()
    }
    /// How the solve ended.
    #[getter]
    fn status(&self) -> PyStatus {
        self.info.status.into()
    }
    /// Worst violation of the limits (input or state bound, or rate) by X, U: >= 0, 0.0
    /// when every limit holds (and without limits).
    #[getter]
    fn max_violation(&self) -> f64 {
        self.max_violation
    }
    /// One record per descent-direction computation, in order.
    #[getter]
    fn history(&self) -> Vec<PyIterationRecord> {
        self.history
            .iter()
            .copied()
            .map(PyIterationRecord)
            .collect()
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let s = slf.get();
            let state: SolutionState = (
                (s.nx, s.nu),
                s.x.clone(),
                s.u.clone(),
                s.k.clone(),
                info_state(&s.info),
                s.history.iter().map(history_state).collect(),
            );
            let args = (state, s.max_violation);
            (slf.as_any().get_type().getattr("_from_state")?, args).into_pyobject(slf.py())
        })
    }
    /// Rebuilds a Solution from `__reduce__`'s state (for pickle; `max_violation` apart, so
    /// that pickles from before limits load).
    #[classmethod]
    #[pyo3(signature = (state, max_violation = 0.0))]
    fn _from_state(
        _cls: &Bound<'_, PyType>,
        state: SolutionState,
        max_violation: f64,
    ) -> PyResult<Self> {
        guard(|| {
            let ((nx, nu), x, u, k) = (state.0, state.1, state.2, state.3);
            let ok = nx >= 1
                && nu >= 1
                && x.len() % nx == 0
                && u.len() % nu == 0
                && x.len() / nx == u.len() / nu + 1
                && k.len() == (u.len() / nu) * nu * nx;
            if !ok {
                return Err(value_error("state", "inconsistent trajectory lengths"));
            }
            if max_violation.is_nan() || max_violation < 0.0 {
                return Err(value_error("max_violation", "must be >= 0"));
            }
            Ok(Self {
                nx,
                nu,
                x,
                u,
                k,
                info: info_from_state(state.4)?,
                history: state
                    .5
                    .into_iter()
                    .map(history_from_state)
                    .collect::<PyResult<_>>()?,
                max_violation,
            })
        })
    }
    fn __repr__(&self) -> String {
        format!(
            "Solution(status={}, cost={:e}, iterations={}, N={}, solve_time_s={:.3e})",
            self.info.status.as_str(),
            self.info.cost,
            self.info.iterations,
            self.u.len() / self.nu,
            self.info.solve_time.as_secs_f64()
        )
    }
}

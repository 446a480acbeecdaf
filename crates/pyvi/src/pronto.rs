//! `optimize`, `Solution`, `Status` and `RecedingHorizonController`.

use std::sync::{Mutex, MutexGuard, TryLockError};
use std::time::Duration;

use nalgebra::{SMatrix, SVector};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};
use vi_core::cost::{MAX_HORIZON, TrackingCost};
use vi_core::pronto::{
    Budget, HistoryEntry, InitialGuess, MAX_ARMIJO_STEPS, MAX_ITERATIONS, Method, Predictor,
    Pronto, ProntoError, Settings, SolveInfo, SolveStatus, duration_from_secs,
};
use vi_core::rhc::{ControllerState, Fallback, RecedingHorizonController, RhcConfig, RhcError};
use vi_core::{CraneVI, DiscreteSystem};

use crate::convert::{
    Arg, all_finite, count, matrices_out, pd_weight, psd_weight, real, vector, vector_out, vectors,
    vectors_out,
};
use crate::errors::{ConvergenceError, guard, input_error, non_finite_output, value_error};
use crate::interrupt::{self, Watched};
use crate::vi::{PyMidpointVI, check_input, check_state};
use crate::{NU, NX};

/// The system the optimizer runs on: the crane VI, polling for Ctrl-C.
type Sys = Watched<CraneVI>;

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

fn status_from_name(name: &str) -> PyResult<SolveStatus> {
    Ok(match name {
        "CONVERGED" => SolveStatus::Converged,
        "MAX_ITERATIONS" => SolveStatus::MaxIterations,
        "TIME_LIMIT" => SolveStatus::TimeLimit,
        "LINE_SEARCH_FAILED" => SolveStatus::LineSearchFailed,
        _ => return Err(value_error("state", format!("unknown status '{name}'"))),
    })
}

fn method_from_name(name: &str) -> PyResult<Method> {
    Method::parse(name).ok_or_else(|| value_error("state", format!("unknown method '{name}'")))
}

/// A pickled IterationRecord.
type HistoryState = (f64, f64, String, String, Option<u32>, f64, u32);

fn history_state(h: &HistoryEntry) -> HistoryState {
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

fn history_from_state(s: HistoryState) -> PyResult<HistoryEntry> {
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
type InfoState = (String, usize, usize, f64, f64, f64, usize, (u64, u32), bool);

fn info_state(i: &SolveInfo) -> InfoState {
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

fn info_from_state(s: InfoState) -> PyResult<SolveInfo> {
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
fn flat<const R: usize, const C: usize>(ms: &[SMatrix<f64, R, C>]) -> Vec<f64> {
    ms.iter()
        .flat_map(|m| m.as_slice().iter().copied())
        .collect()
}

/// The inverse of [`flat`].
fn unflat<const R: usize, const C: usize>(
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
pub struct PyIterationRecord(HistoryEntry);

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
    x: Vec<SVector<f64, NX>>,
    u: Vec<SVector<f64, NU>>,
    k: Vec<SMatrix<f64, NU, NX>>,
    info: SolveInfo,
    history: Vec<HistoryEntry>,
}

impl PySolution {
    fn from_pronto<S: DiscreteSystem<NX, NU>, C: vi_core::pronto::Clock>(
        p: &Pronto<S, NX, NU, C>,
        info: SolveInfo,
    ) -> Self {
        Self {
            x: p.x().to_vec(),
            u: p.u().to_vec(),
            k: p.gains().to_vec(),
            info,
            history: p.history().to_vec(),
        }
    }

    /// `ConvergenceError` naming `what` when the trajectory or its cost overflowed.
    fn check_finite(&self, what: &str) -> PyResult<()> {
        let ok = all_finite(self.x.iter().flat_map(|v| v.iter()))
            && all_finite(self.u.iter().flat_map(|v| v.iter()))
            && all_finite(self.k.iter().flat_map(|m| m.iter()))
            && self.info.cost.is_finite()
            && self.info.initial_cost.is_finite();
        if ok {
            Ok(())
        } else {
            Err(non_finite_output(what, "trajectory or cost"))
        }
    }
}

/// A pickled Solution: X, U, K flattened, the summary and the history.
type SolutionState = (Vec<f64>, Vec<f64>, Vec<f64>, InfoState, Vec<HistoryState>);

#[pymethods]
impl PySolution {
    /// States (N+1, 8).
    #[getter(X)]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_out(py, &self.x)
    }
    /// Inputs (N, 2).
    #[getter(U)]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vectors_out(py, &self.u)
    }
    /// Projection gains (N, 2, 8) of the last direction computation: the local feedback
    /// u = U[k] - K[k] (x - X[k]). Zeros when no direction was computed (has_gains False).
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        matrices_out(py, &self.k)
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
                flat(&s.x),
                flat(&s.u),
                flat(&s.k),
                info_state(&s.info),
                s.history.iter().map(history_state).collect(),
            );
            (slf.as_any().get_type().getattr("_from_state")?, (state,)).into_pyobject(slf.py())
        })
    }
    /// Rebuilds a Solution from `__reduce__`'s state (for pickle).
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: SolutionState) -> PyResult<Self> {
        guard(|| {
            let x = unflat::<NX, 1>("X", &state.0)?;
            let u = unflat::<NU, 1>("U", &state.1)?;
            let k = unflat::<NU, NX>("K", &state.2)?;
            if x.len() != u.len() + 1 || k.len() != u.len() {
                return Err(value_error("state", "inconsistent trajectory lengths"));
            }
            Ok(Self {
                x,
                u,
                k,
                info: info_from_state(state.3)?,
                history: state
                    .4
                    .into_iter()
                    .map(history_from_state)
                    .collect::<PyResult<_>>()?,
            })
        })
    }
    fn __repr__(&self) -> String {
        format!(
            "Solution(status={}, cost={:e}, iterations={}, N={}, solve_time_s={:.3e})",
            self.info.status.as_str(),
            self.info.cost,
            self.info.iterations,
            self.u.len(),
            self.info.solve_time.as_secs_f64()
        )
    }
}

fn pronto_error(e: ProntoError) -> PyErr {
    match e {
        ProntoError::Input(e) => input_error(e),
        ProntoError::InitialRollout { .. } => ConvergenceError::new_err(e.to_string()),
        ProntoError::NoPreviousSolution => PyValueError::new_err(e.to_string()),
    }
}

fn rhc_error(e: RhcError) -> PyErr {
    match e {
        RhcError::MissingInput => PyValueError::new_err(e.to_string()),
        RhcError::Input(e) => input_error(e),
    }
}

/// Reads `budget_s`: None, or seconds in [1e-9, 1e9] (at least one nanosecond of the
/// clock; at most 1e9 s so that deadline arithmetic cannot overflow).
fn parse_budget(budget_s: Option<Arg<f64>>) -> PyResult<Option<Duration>> {
    let Some(s) = budget_s else {
        return Ok(None);
    };
    let s = real("budget_s", s)?;
    match duration_from_secs(s) {
        Some(d) if !d.is_zero() => Ok(Some(d)),
        _ => Err(value_error(
            "budget_s",
            format!("must be None or a number of seconds >= 1e-9 and <= 1e9, got {s}"),
        )),
    }
}

fn parse_methods(methods: Arg<(String, String)>) -> PyResult<(Method, Method)> {
    let methods = methods.get("methods")?;
    let parse = |s: &str| {
        Method::parse(s).ok_or_else(|| {
            value_error(
                "methods",
                format!("each method must be 'steepest', 'quasi' or 'newton', got '{s}'"),
            )
        })
    };
    Ok((parse(&methods.0)?, parse(&methods.1)?))
}

/// The default `methods`.
fn default_methods() -> Arg<(String, String)> {
    Arg::of(("steepest".to_string(), "newton".to_string()))
}

/// The optimizer settings shared by `optimize` and `RecedingHorizonController`.
#[allow(clippy::too_many_arguments)]
fn settings(
    tolerance: Arg<f64>,
    max_iterations: Arg<i128>,
    methods: Arg<(String, String)>,
    projection_q: Option<&Bound<'_, PyAny>>,
    projection_r: Option<&Bound<'_, PyAny>>,
    armijo_alpha: Arg<f64>,
    armijo_beta: Arg<f64>,
    armijo_max_steps: Arg<i128>,
) -> PyResult<Settings<NX, NU>> {
    let tolerance = real("tolerance", tolerance)?;
    let max_iterations = count("max_iterations", max_iterations, 1, MAX_ITERATIONS)?;
    let (first, later) = parse_methods(methods)?;
    let armijo_alpha = real("armijo_alpha", armijo_alpha)?;
    let armijo_beta = real("armijo_beta", armijo_beta)?;
    let armijo_max_steps = count("armijo_max_steps", armijo_max_steps, 1, MAX_ARMIJO_STEPS)?;
    let s = Settings {
        tolerance,
        max_iterations,
        first_method: first,
        first_method_iterations: 1,
        method: later,
        projection_q: match projection_q {
            Some(m) => psd_weight::<NX>("projection_Q", m)?,
            None => SMatrix::identity(),
        },
        projection_r: match projection_r {
            Some(m) => pd_weight::<NU>("projection_R", m)?,
            None => SMatrix::identity(),
        },
        armijo_alpha,
        armijo_beta,
        armijo_max_steps,
        ..Settings::default()
    };
    s.validate().map_err(input_error)?;
    Ok(s)
}

/// Reads a reference window: X_ref (N+1, 8) and U_ref (N, 2), 1 <= N <= 1_000_000.
#[allow(clippy::type_complexity)]
fn reference_window(
    x_ref: &Bound<'_, PyAny>,
    u_ref: &Bound<'_, PyAny>,
    n: Option<usize>,
    names: (&str, &str),
) -> PyResult<(Vec<SVector<f64, NX>>, Vec<SVector<f64, NU>>)> {
    let us = vectors::<NU>(names.1, u_ref, n)?;
    if us.is_empty() {
        return Err(value_error(
            names.1,
            "expected a horizon N >= 1, got 0 inputs",
        ));
    }
    if us.len() > MAX_HORIZON {
        return Err(value_error(
            names.1,
            format!("expected a horizon N <= {MAX_HORIZON}, got {}", us.len()),
        ));
    }
    let xs = vectors::<NX>(names.0, x_ref, Some(us.len() + 1))?;
    Ok((xs, us))
}

fn check_inputs(name: &str, us: &[SVector<f64, NU>]) -> PyResult<()> {
    for (k, u) in us.iter().enumerate() {
        check_input(&format!("{name}[{k}]"), u)?;
    }
    Ok(())
}

/// `vi` as a MidpointVI, or a `TypeError` naming it.
fn midpoint_vi<'a, 'py>(vi: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyMidpointVI>> {
    vi.cast::<PyMidpointVI>().map_err(|_| {
        PyTypeError::new_err(format!(
            "vi: must be a MidpointVI, not {}",
            vi.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })
}

/// Projection-based trajectory optimization (discrete PRONTO) of the tracking cost
///
///     J = sum_k 1/2 |x_k - X_ref[k]|^2_Q + 1/2 |u_k - U_ref[k]|^2_R + 1/2 |x_N - X_ref[N]|^2_Qf
///
/// over the trajectories of `vi` from x0. Every iterate is the rollout of its inputs under
/// LQR feedback about the previous iterate, so the result is always dynamically feasible;
/// with `budget_s` the solve stops before the predicted next unit of work would exceed the
/// budget and returns the best trajectory so far (status TIME_LIMIT).
///
/// Args:
///     vi: the integrator (the discrete system).
///     x0: (8,) initial state (kept fixed).
///     X_ref: (N+1, 8) state reference. U_ref: (N, 2) input reference; 1 <= N <= 1_000_000.
///     Q, R: stage weights (8, 8) PSD and (2, 2) PD. Qf: terminal weight, default Q.
///     U_init: (N, 2) inputs of the initial iterate (its rollout from x0), default U_ref.
///     budget_s: hard wall-clock budget (s, 1e-9 to 1e9), or None.
///     max_iterations: cap on accepted steps (1 to 1_000_000). tolerance: stop when
///         |dcost| < tolerance.
///     methods: (first iteration, later iterations), each "steepest", "quasi" or "newton".
///     projection_Q, projection_R: weights of the projection LQR (default identity).
///     armijo_alpha, armijo_beta, armijo_max_steps: the Armijo line search (1 to 1000 steps).
///
/// Raises:
///     TypeError/ValueError on bad arguments (naming them); MemoryError when the workspace
///     cannot be allocated; ConvergenceError when the initial rollout fails or the result
///     overflows float64; KeyboardInterrupt on Ctrl-C (noticed within about 0.1 s).
#[pyfunction]
#[pyo3(signature = (
    vi, x0, X_ref, U_ref, Q, R, Qf = None, U_init = None, budget_s = None,
    max_iterations = Arg::of(50), tolerance = Arg::of(1e-6), methods = default_methods(),
    projection_Q = None, projection_R = None, armijo_alpha = Arg::of(1e-5),
    armijo_beta = Arg::of(0.7), armijo_max_steps = Arg::of(30),
), text_signature = "(vi, x0, X_ref, U_ref, Q, R, Qf=None, U_init=None, budget_s=None, max_iterations=50, tolerance=1e-06, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30)")]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn optimize(
    py: Python<'_>,
    vi: &Bound<'_, PyAny>,
    x0: &Bound<'_, PyAny>,
    X_ref: &Bound<'_, PyAny>,
    U_ref: &Bound<'_, PyAny>,
    Q: &Bound<'_, PyAny>,
    R: &Bound<'_, PyAny>,
    Qf: Option<&Bound<'_, PyAny>>,
    U_init: Option<&Bound<'_, PyAny>>,
    budget_s: Option<Arg<f64>>,
    max_iterations: Arg<i128>,
    tolerance: Arg<f64>,
    methods: Arg<(String, String)>,
    projection_Q: Option<&Bound<'_, PyAny>>,
    projection_R: Option<&Bound<'_, PyAny>>,
    armijo_alpha: Arg<f64>,
    armijo_beta: Arg<f64>,
    armijo_max_steps: Arg<i128>,
) -> PyResult<PySolution> {
    guard(|| {
        let vi = midpoint_vi(vi)?;
        let x0 = vector::<NX>("x0", x0)?;
        check_state("x0", &x0)?;
        let (x_ref, u_ref) = reference_window(X_ref, U_ref, None, ("X_ref", "U_ref"))?;
        let n = u_ref.len();
        let q = psd_weight::<NX>("Q", Q)?;
        let r = pd_weight::<NU>("R", R)?;
        let qf = match Qf {
            Some(m) => psd_weight::<NX>("Qf", m)?,
            None => q,
        };
        let u_init = match U_init {
            Some(u) => vectors::<NU>("U_init", u, Some(n))?,
            None => u_ref.clone(),
        };
        check_inputs(if U_init.is_some() { "U_init" } else { "U_ref" }, &u_init)?;
        let budget = parse_budget(budget_s)?.map_or(Budget::Unlimited, Budget::Time);
        let settings = settings(
            tolerance,
            max_iterations,
            methods,
            projection_Q,
            projection_R,
            armijo_alpha,
            armijo_beta,
            armijo_max_steps,
        )?;
        let system = Watched(vi.get().inner);
        let mut cost = TrackingCost::new(q, r, qf, n).map_err(input_error)?;
        cost.set_reference(&x_ref, &u_ref).map_err(input_error)?;
        let sol = interrupt::run(py, || {
            let mut p = Pronto::new(system, cost, settings)?;
            let info = p.solve(&x0, InitialGuess::Inputs(&u_init), budget)?;
            Ok(PySolution::from_pronto(&p, info))
        })?
        .map_err(pronto_error)?;
        sol.check_finite("optimize")?;
        Ok(sol)
    })
}

/// The mutable part of a controller, behind its lock.
struct Ctrl {
    inner: RecedingHorizonController<Sys, NX, NU>,
    last: Option<Py<PySolution>>,
    vi: Py<PyMidpointVI>,
}

/// The receding-horizon controller of the paper's Algorithm 1.
///
/// Once per control period k, `step(x_est, X_ref_window, U_ref_window, u_now)` takes the
/// state estimate at t_k and the reference window for [t_{k+1}, t_{k+1+N}]
/// (X_ref_window (N+1, 8), U_ref_window (N, 2)), predicts x_{k+1} = f(x_est, u_now),
/// optimizes the window from there within `budget_s`, and returns U*[0] (2,), the input to
/// apply over [t_{k+1}, t_{k+2}]. `u_now` (the input applied over [t_k, t_{k+1}]) defaults
/// to the previous return value and is required on the first call.
///
/// With `warm_start`, each solve starts from the previous solution shifted by one step
/// (last input held); otherwise from the rollout of U_ref_window. After 3 consecutive
/// solves that end in LINE_SEARCH_FAILED the next solve starts cold.
///
/// The defaults (no budget, tolerance 1e-6, 100 iterations, warm start) are those of
/// `craneopt.simulate_rhc` (`craneopt.simulate.RHC_DEFAULTS`, where the choice is explained):
/// converged solves track best, and warm-started they take a fraction of a period.
///
/// A step does not raise on a numerical failure: when the prediction or every initial
/// iterate of the window cannot be solved, it returns a fallback input inside the domain
/// (r > 0): the next input of the last optimized plan, or u_now held. `last_fallback` says
/// which, and `last_solution` is None for that step.
///
/// Limits: 1 <= horizon_steps <= 1_000_000, budget_s None or in [1e-9, 1e9] s,
/// 1 <= max_iterations <= 1_000_000, 1 <= armijo_max_steps <= 1000.
///
/// Thread safety: a controller has state and serves one thread at a time. A call made
/// while another thread's call on the same controller is running raises RuntimeError
/// ("in use by another thread") instead of waiting; give each thread its own controller
/// or serialize the calls with a lock. Ctrl-C during `step` raises KeyboardInterrupt
/// within about 0.1 s and resets the controller (the next call needs u_now).
///
/// Pickles and copies with its warm-start state: a restored controller's next step equals
/// the original's bit for bit (with budget_s None; a time budget depends on the clock).
#[pyclass(name = "RecedingHorizonController", module = "craneopt._core", frozen)]
pub struct PyRecedingHorizonController {
    state: Mutex<Ctrl>,
}

impl PyRecedingHorizonController {
    fn lock(&self) -> PyResult<MutexGuard<'_, Ctrl>> {
        match self.state.try_lock() {
            Ok(g) => Ok(g),
            // A panic inside a step was turned into CraneoptError; the state is still whole.
            Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(
                "RecedingHorizonController is in use by another thread (a call on it is \
                 running): a controller serves one thread at a time; give each thread its \
                 own controller or serialize the calls with a lock",
            )),
        }
    }

    fn from_parts(
        vi: Py<PyMidpointVI>,
        system: CraneVI,
        q: SMatrix<f64, NX, NX>,
        r: SMatrix<f64, NU, NU>,
        qf: SMatrix<f64, NX, NX>,
        config: RhcConfig<NX, NU>,
    ) -> PyResult<Self> {
        let inner = RecedingHorizonController::new(Watched(system), q, r, qf, config)
            .map_err(input_error)?;
        Ok(Self {
            state: Mutex::new(Ctrl {
                inner,
                last: None,
                vi,
            }),
        })
    }
}

fn predictor_code(p: Predictor) -> u8 {
    match p {
        Predictor::Zero => 0,
        Predictor::Last => 1,
        Predictor::Max => 2,
        Predictor::Average => 3,
    }
}

fn predictor_from_code(c: u8) -> PyResult<Predictor> {
    Ok(match c {
        0 => Predictor::Zero,
        1 => Predictor::Last,
        2 => Predictor::Max,
        3 => Predictor::Average,
        _ => return Err(value_error("state", format!("unknown predictor {c}"))),
    })
}

fn settings_state<'py>(py: Python<'py>, s: &Settings<NX, NU>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tolerance", s.tolerance)?;
    d.set_item("max_iterations", s.max_iterations)?;
    d.set_item("first_method", s.first_method.as_str())?;
    d.set_item("first_method_iterations", s.first_method_iterations)?;
    d.set_item("method", s.method.as_str())?;
    d.set_item("projection_q", s.projection_q.as_slice().to_vec())?;
    d.set_item("projection_r", s.projection_r.as_slice().to_vec())?;
    d.set_item("armijo_alpha", s.armijo_alpha)?;
    d.set_item("armijo_beta", s.armijo_beta)?;
    d.set_item("armijo_max_steps", s.armijo_max_steps)?;
    d.set_item("predictor", predictor_code(s.predictor))?;
    d.set_item("first_direction_factor", s.first_direction_factor)?;
    Ok(d)
}

/// `d[key]` extracted, or a `ValueError` naming the key.
fn item<T>(d: &Bound<'_, PyDict>, key: &str) -> PyResult<T>
where
    for<'a, 'py> T: FromPyObject<'a, 'py>,
{
    d.get_item(key)?
        .ok_or_else(|| value_error("state", format!("missing '{key}'")))?
        .extract::<T>()
        .map_err(|_| value_error("state", format!("bad '{key}'")))
}

fn matrix_item<const R: usize, const C: usize>(
    d: &Bound<'_, PyDict>,
    key: &str,
) -> PyResult<SMatrix<f64, R, C>> {
    let v: Vec<f64> = item(d, key)?;
    let mut m = unflat::<R, C>(key, &v)?;
    match (m.len(), m.pop()) {
        (1, Some(m)) => Ok(m),
        _ => Err(value_error("state", format!("bad '{key}'"))),
    }
}

fn settings_from_state(d: &Bound<'_, PyDict>) -> PyResult<Settings<NX, NU>> {
    let s = Settings {
        tolerance: item(d, "tolerance")?,
        max_iterations: item(d, "max_iterations")?,
        first_method: method_from_name(&item::<String>(d, "first_method")?)?,
        first_method_iterations: item(d, "first_method_iterations")?,
        method: method_from_name(&item::<String>(d, "method")?)?,
        projection_q: matrix_item::<NX, NX>(d, "projection_q")?,
        projection_r: matrix_item::<NU, NU>(d, "projection_r")?,
        armijo_alpha: item(d, "armijo_alpha")?,
        armijo_beta: item(d, "armijo_beta")?,
        armijo_max_steps: item(d, "armijo_max_steps")?,
        predictor: predictor_from_code(item(d, "predictor")?)?,
        first_direction_factor: item(d, "first_direction_factor")?,
    };
    s.validate().map_err(input_error)?;
    Ok(s)
}

fn controller_state<'py>(
    py: Python<'py>,
    s: &ControllerState<NX, NU>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("x", flat(&s.x))?;
    d.set_item("u", flat(&s.u))?;
    d.set_item("k", flat(&s.k))?;
    d.set_item("has_solution", s.has_solution)?;
    d.set_item("has_gains", s.has_gains)?;
    d.set_item("info", s.info.as_ref().map(info_state))?;
    let history: Vec<HistoryState> = s.history.iter().map(history_state).collect();
    d.set_item("history", history)?;
    d.set_item("u_prev", s.u_prev.map(|u| u.as_slice().to_vec()))?;
    d.set_item("failures", s.failures)?;
    d.set_item("x_pred", s.x_pred.as_slice().to_vec())?;
    d.set_item("last_cold", s.last_cold)?;
    d.set_item("steps", s.steps)?;
    d.set_item("plan", flat(&s.plan))?;
    d.set_item("plan_next", s.plan_next)?;
    d.set_item("fallback", s.fallback.map(|f| f.as_str()))?;
    // The failure behind a fallback is a diagnostic of the core (not exposed to Python):
    // it is not pickled.
    Ok(d)
}

fn controller_state_from(d: &Bound<'_, PyDict>) -> PyResult<ControllerState<NX, NU>> {
    let info: Option<InfoState> = item(d, "info")?;
    let history: Vec<HistoryState> = item(d, "history")?;
    let u_prev: Option<Vec<f64>> = item(d, "u_prev")?;
    let x_pred: Vec<f64> = item(d, "x_pred")?;
    Ok(ControllerState {
        x: unflat::<NX, 1>("x", &item::<Vec<f64>>(d, "x")?)?,
        u: unflat::<NU, 1>("u", &item::<Vec<f64>>(d, "u")?)?,
        k: unflat::<NU, NX>("k", &item::<Vec<f64>>(d, "k")?)?,
        has_solution: item(d, "has_solution")?,
        has_gains: item(d, "has_gains")?,
        info: info.map(info_from_state).transpose()?,
        history: history
            .into_iter()
            .map(history_from_state)
            .collect::<PyResult<_>>()?,
        u_prev: match u_prev {
            Some(u) if u.len() == NU => Some(SVector::from_column_slice(&u)),
            Some(_) => return Err(value_error("state", "bad 'u_prev'")),
            None => None,
        },
        failures: item(d, "failures")?,
        x_pred: if x_pred.len() == NX {
            SVector::from_column_slice(&x_pred)
        } else {
            return Err(value_error("state", "bad 'x_pred'"));
        },
        last_cold: item(d, "last_cold")?,
        steps: item(d, "steps")?,
        plan: unflat::<NU, 1>("plan", &item::<Vec<f64>>(d, "plan")?)?,
        plan_next: item(d, "plan_next")?,
        fallback: match item::<Option<String>>(d, "fallback")? {
            Some(f) => Some(
                Fallback::parse(&f)
                    .ok_or_else(|| value_error("state", format!("unknown fallback '{f}'")))?,
            ),
            None => None,
        },
        fallback_error: None,
    })
}

#[pymethods]
impl PyRecedingHorizonController {
    #[new]
    #[pyo3(signature = (
        vi, Q, R, horizon_steps = Arg::of(10), budget_s = None,
        tolerance = Arg::of(1e-6), max_iterations = Arg::of(100), warm_start = Arg::of(true), *,
        Qf = None, methods = default_methods(), projection_Q = None, projection_R = None,
        armijo_alpha = Arg::of(1e-5), armijo_beta = Arg::of(0.7), armijo_max_steps = Arg::of(30),
    ), text_signature = "(vi, Q, R, horizon_steps=10, budget_s=None, tolerance=1e-06, max_iterations=100, warm_start=True, *, Qf=None, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30)")]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        vi: &Bound<'_, PyAny>,
        Q: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
        horizon_steps: Arg<i128>,
        budget_s: Option<Arg<f64>>,
        tolerance: Arg<f64>,
        max_iterations: Arg<i128>,
        warm_start: Arg<bool>,
        Qf: Option<&Bound<'_, PyAny>>,
        methods: Arg<(String, String)>,
        projection_Q: Option<&Bound<'_, PyAny>>,
        projection_R: Option<&Bound<'_, PyAny>>,
        armijo_alpha: Arg<f64>,
        armijo_beta: Arg<f64>,
        armijo_max_steps: Arg<i128>,
    ) -> PyResult<Self> {
        guard(|| {
            let vi = midpoint_vi(vi)?;
            let q = psd_weight::<NX>("Q", Q)?;
            let r = pd_weight::<NU>("R", R)?;
            let qf = match Qf {
                Some(m) => psd_weight::<NX>("Qf", m)?,
                None => q,
            };
            let horizon = count("horizon_steps", horizon_steps, 1, MAX_HORIZON)?;
            let config = RhcConfig {
                horizon,
                budget: parse_budget(budget_s)?,
                warm_start: warm_start.get("warm_start")?,
                settings: settings(
                    tolerance,
                    max_iterations,
                    methods,
                    projection_Q,
                    projection_R,
                    armijo_alpha,
                    armijo_beta,
                    armijo_max_steps,
                )?,
                ..RhcConfig::default()
            };
            Self::from_parts(vi.clone().unbind(), vi.get().inner, q, r, qf, config)
        })
    }

    /// One control period: returns u_next (2,) = U*[0].
    #[pyo3(signature = (x_est, X_ref_window, U_ref_window, u_now = None))]
    #[allow(non_snake_case)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        x_est: &Bound<'py, PyAny>,
        X_ref_window: &Bound<'py, PyAny>,
        U_ref_window: &Bound<'py, PyAny>,
        u_now: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let mut g = self.lock()?;
            let n = g.inner.horizon();
            let x_est = vector::<NX>("x_est", x_est)?;
            check_state("x_est", &x_est)?;
            let (xs, us) = reference_window(
                X_ref_window,
                U_ref_window,
                Some(n),
                ("X_ref_window", "U_ref_window"),
            )?;
            check_inputs("U_ref_window", &us)?;
            let u_now = match u_now {
                Some(u) => {
                    let u = vector::<NU>("u_now", u)?;
                    check_input("u_now", &u)?;
                    Some(u)
                }
                None => None,
            };
            g.last = None;
            let inner = &mut g.inner;
            let res = interrupt::run(py, || inner.step(&x_est, &xs, &us, u_now.as_ref()));
            let u_next = match res {
                Ok(r) => r.map_err(rhc_error)?,
                Err(interrupted) => {
                    // The step was cut short: its partial solve is no warm start.
                    g.inner.reset();
                    return Err(interrupted);
                }
            };
            // A step that degraded to a fallback has no solution of its own.
            let sol = g
                .inner
                .last_solution()
                .copied()
                .map(|info| PySolution::from_pronto(g.inner.optimizer(), info));
            let finite = match &sol {
                Some(sol) => sol.check_finite("RecedingHorizonController.step"),
                None => Ok(()),
            }
            .and_then(|()| {
                if all_finite(u_next.iter()) {
                    Ok(())
                } else {
                    Err(non_finite_output(
                        "RecedingHorizonController.step",
                        "u_next",
                    ))
                }
            });
            if let Err(e) = finite {
                g.inner.reset();
                return Err(e);
            }
            g.last = sol.map(|sol| Py::new(py, sol)).transpose()?;
            Ok(vector_out(py, &u_next))
        })
    }

    /// The Solution of the last `step` call (None before the first, and after a step that
    /// returned a fallback input instead of an optimized one; see `last_fallback`).
    #[getter]
    fn last_solution(&self, py: Python<'_>) -> PyResult<Option<Py<PySolution>>> {
        Ok(self.lock()?.last.as_ref().map(|s| s.clone_ref(py)))
    }
    /// How the last `step` degraded instead of optimizing, or None: "<cause>:<plan>" with
    /// cause "prediction_failed" or "solve_failed" and plan "shifted_plan" (the next input
    /// of the last optimized plan), "hold" (u_now held) or "hold_infeasible".
    #[getter]
    fn last_fallback(&self) -> PyResult<Option<&'static str>> {
        Ok(self.lock()?.inner.last_fallback().map(|f| f.as_str()))
    }
    /// The state x_{k+1} predicted by the last `step` (8,).
    #[getter]
    fn predicted_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(vector_out(py, self.lock()?.inner.predicted_state()))
    }
    /// Whether the last solve started cold (from the rollout of U_ref_window).
    #[getter]
    fn last_start_was_cold(&self) -> PyResult<bool> {
        Ok(self.lock()?.inner.last_start_was_cold())
    }
    /// Horizon N (steps).
    #[getter]
    fn horizon_steps(&self) -> PyResult<usize> {
        Ok(self.lock()?.inner.horizon())
    }
    /// Wall-clock budget of one step (s), or None. Set to None or seconds in [1e-9, 1e9].
    #[getter]
    fn get_budget_s(&self) -> PyResult<Option<f64>> {
        Ok(self.lock()?.inner.budget().map(|d| d.as_secs_f64()))
    }
    #[setter]
    fn set_budget_s(&self, budget_s: Option<Arg<f64>>) -> PyResult<()> {
        guard(|| {
            let budget = parse_budget(budget_s)?;
            self.lock()?.inner.set_budget(budget);
            Ok(())
        })
    }
    /// Forgets the previous input and solution: the next call needs u_now and starts cold.
    fn reset(&self) -> PyResult<()> {
        let mut g = self.lock()?;
        g.inner.reset();
        g.last = None;
        Ok(())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let py = slf.py();
            let g = slf.get().lock()?;
            let d = PyDict::new(py);
            let config = g.inner.config();
            let cost = g.inner.optimizer().cost();
            d.set_item("vi", g.vi.clone_ref(py))?;
            d.set_item("q", cost.q().as_slice().to_vec())?;
            d.set_item("r", cost.r().as_slice().to_vec())?;
            d.set_item("qf", cost.qf().as_slice().to_vec())?;
            d.set_item("horizon", config.horizon)?;
            d.set_item(
                "budget",
                config.budget.map(|b| (b.as_secs(), b.subsec_nanos())),
            )?;
            d.set_item("warm_start", config.warm_start)?;
            d.set_item(
                "cold_start_after_failures",
                config.cold_start_after_failures,
            )?;
            d.set_item("settings", settings_state(py, &config.settings)?)?;
            d.set_item("state", controller_state(py, &g.inner.snapshot())?)?;
            d.set_item("last", g.last.as_ref().map(|s| s.clone_ref(py)))?;
            (slf.as_any().get_type().getattr("_from_state")?, (d,)).into_pyobject(py)
        })
    }

    /// Rebuilds a controller, warm-start state included, from `__reduce__`'s state.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyDict>) -> PyResult<Self> {
        guard(|| {
            let d = state;
            let vi: Bound<'_, PyMidpointVI> = d
                .get_item("vi")?
                .ok_or_else(|| value_error("state", "missing 'vi'"))?
                .cast_into::<PyMidpointVI>()
                .map_err(|_| value_error("state", "bad 'vi'"))?;
            let budget: Option<(u64, u32)> = item(d, "budget")?;
            let budget = match budget {
                Some((s, n)) if n < 1_000_000_000 => Some(Duration::new(s, n)),
                Some(_) => return Err(value_error("state", "bad 'budget'")),
                None => None,
            };
            let settings_d: Bound<'_, PyDict> = d
                .get_item("settings")?
                .ok_or_else(|| value_error("state", "missing 'settings'"))?
                .cast_into::<PyDict>()
                .map_err(|_| value_error("state", "bad 'settings'"))?;
            let config = RhcConfig {
                horizon: item(d, "horizon")?,
                budget,
                warm_start: item(d, "warm_start")?,
                cold_start_after_failures: item(d, "cold_start_after_failures")?,
                settings: settings_from_state(&settings_d)?,
            };
            let system = vi.get().inner;
            let c = Self::from_parts(
                vi.unbind(),
                system,
                matrix_item::<NX, NX>(d, "q")?,
                matrix_item::<NU, NU>(d, "r")?,
                matrix_item::<NX, NX>(d, "qf")?,
                config,
            )?;
            let cs: Bound<'_, PyDict> = d
                .get_item("state")?
                .ok_or_else(|| value_error("state", "missing 'state'"))?
                .cast_into::<PyDict>()
                .map_err(|_| value_error("state", "bad 'state'"))?;
            let cs = controller_state_from(&cs)?;
            let last: Option<Py<PySolution>> = item(d, "last")?;
            {
                let mut g = c.lock()?;
                g.inner.restore(&cs).map_err(input_error)?;
                g.last = last;
            }
            Ok(c)
        })
    }
}

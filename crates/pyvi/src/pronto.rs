//! `optimize`, `Solution`, `Status` and `RecedingHorizonController`.

use std::time::Duration;

use nalgebra::{SMatrix, SVector};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use vi_core::cost::TrackingCost;
use vi_core::pronto::{
    Budget, HistoryEntry, InitialGuess, Method, Pronto, ProntoError, Settings, SolveInfo,
    SolveStatus,
};
use vi_core::rhc::{RecedingHorizonController, RhcConfig, RhcError};
use vi_core::{CraneVI, InputError};

use crate::convert::{
    matrices_out, pd_weight, psd_weight, vector, vector_out, vectors, vectors_out,
};
use crate::errors::{ConvergenceError, value_error};
use crate::vi::{PyMidpointVI, check_input, check_state};
use crate::{NU, NX};

/// How an optimization ended. Every status comes with a dynamically feasible trajectory.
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

/// One descent-direction computation of an optimization.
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
#[pyclass(name = "Solution", module = "craneopt._core", frozen)]
pub struct PySolution {
    x: Vec<SVector<f64, NX>>,
    u: Vec<SVector<f64, NU>>,
    k: Vec<SMatrix<f64, NU, NX>>,
    info: SolveInfo,
    history: Vec<HistoryEntry>,
}

impl PySolution {
    fn from_pronto<C: vi_core::pronto::Clock>(
        p: &Pronto<CraneVI, NX, NU, C>,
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
}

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

fn input_error(e: InputError) -> PyErr {
    PyValueError::new_err(e.to_string())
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

fn parse_budget(budget_s: Option<f64>) -> PyResult<Option<Duration>> {
    match budget_s {
        None => Ok(None),
        Some(s) if s.is_finite() && s > 0.0 => Ok(Some(Duration::from_secs_f64(s))),
        Some(s) => Err(value_error(
            "budget_s",
            format!("must be None or a finite number of seconds > 0, got {s}"),
        )),
    }
}

fn parse_methods(methods: (String, String)) -> PyResult<(Method, Method)> {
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

/// The optimizer settings shared by `optimize` and `RecedingHorizonController`.
#[allow(clippy::too_many_arguments)]
fn settings(
    tolerance: f64,
    max_iterations: usize,
    methods: (String, String),
    projection_q: Option<&Bound<'_, PyAny>>,
    projection_r: Option<&Bound<'_, PyAny>>,
    armijo_alpha: f64,
    armijo_beta: f64,
    armijo_max_steps: usize,
) -> PyResult<Settings<NX, NU>> {
    let (first, later) = parse_methods(methods)?;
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

/// Reads a reference window: X_ref (N+1, 8) and U_ref (N, 2).
#[allow(clippy::type_complexity)]
fn reference_window(
    x_ref: &Bound<'_, PyAny>,
    u_ref: &Bound<'_, PyAny>,
    n: Option<usize>,
) -> PyResult<(Vec<SVector<f64, NX>>, Vec<SVector<f64, NU>>)> {
    let us = vectors::<NU>("U_ref", u_ref, n)?;
    if us.is_empty() {
        return Err(value_error(
            "U_ref",
            "expected a horizon N >= 1, got 0 inputs",
        ));
    }
    let xs = vectors::<NX>("X_ref", x_ref, Some(us.len() + 1))?;
    Ok((xs, us))
}

fn check_inputs(name: &str, us: &[SVector<f64, NU>]) -> PyResult<()> {
    for (k, u) in us.iter().enumerate() {
        check_input(&format!("{name}[{k}]"), u)?;
    }
    Ok(())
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
///     X_ref: (N+1, 8) state reference. U_ref: (N, 2) input reference.
///     Q, R: stage weights (8, 8) PSD and (2, 2) PD. Qf: terminal weight, default Q.
///     U_init: (N, 2) inputs of the initial iterate (its rollout from x0), default U_ref.
///     budget_s: hard wall-clock budget (s), or None.
///     max_iterations: cap on accepted steps. tolerance: stop when |dcost| < tolerance.
///     methods: (first iteration, later iterations), each "steepest", "quasi" or "newton".
///     projection_Q, projection_R: weights of the projection LQR (default identity).
///     armijo_alpha, armijo_beta, armijo_max_steps: the Armijo line search.
///
/// Raises:
///     ValueError on bad arguments; ConvergenceError when the initial rollout fails.
#[pyfunction]
#[pyo3(signature = (
    vi, x0, X_ref, U_ref, Q, R, Qf = None, U_init = None, budget_s = None,
    max_iterations = 50, tolerance = 1e-6, methods = ("steepest".to_string(), "newton".to_string()),
    projection_Q = None, projection_R = None, armijo_alpha = 1e-5, armijo_beta = 0.7,
    armijo_max_steps = 30,
), text_signature = "(vi, x0, X_ref, U_ref, Q, R, Qf=None, U_init=None, budget_s=None, max_iterations=50, tolerance=1e-06, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30)")]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn optimize(
    py: Python<'_>,
    vi: PyRef<'_, PyMidpointVI>,
    x0: &Bound<'_, PyAny>,
    X_ref: &Bound<'_, PyAny>,
    U_ref: &Bound<'_, PyAny>,
    Q: &Bound<'_, PyAny>,
    R: &Bound<'_, PyAny>,
    Qf: Option<&Bound<'_, PyAny>>,
    U_init: Option<&Bound<'_, PyAny>>,
    budget_s: Option<f64>,
    max_iterations: usize,
    tolerance: f64,
    methods: (String, String),
    projection_Q: Option<&Bound<'_, PyAny>>,
    projection_R: Option<&Bound<'_, PyAny>>,
    armijo_alpha: f64,
    armijo_beta: f64,
    armijo_max_steps: usize,
) -> PyResult<PySolution> {
    let x0 = vector::<NX>("x0", x0)?;
    check_state("x0", &x0)?;
    let (x_ref, u_ref) = reference_window(X_ref, U_ref, None)?;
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
    let system = vi.inner;
    let mut cost = TrackingCost::new(q, r, qf, n).map_err(input_error)?;
    cost.set_reference(&x_ref, &u_ref).map_err(input_error)?;
    py.detach(|| {
        let mut p = Pronto::new(system, cost, settings)?;
        let info = p.solve(&x0, InitialGuess::Inputs(&u_init), budget)?;
        Ok(PySolution::from_pronto(&p, info))
    })
    .map_err(pronto_error)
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
/// solves that end in LINE_SEARCH_FAILED the next solve starts cold. One controller per
/// thread.
///
/// The defaults (no budget, tolerance 1e-6, 100 iterations, warm start) are those of
/// `craneopt.simulate_rhc` (`craneopt.simulate.RHC_DEFAULTS`, where the choice is explained):
/// converged solves track best, and warm-started they take a fraction of a period.
///
/// A step does not raise on a numerical failure: when the prediction or every initial
/// iterate of the window cannot be solved, it returns a fallback input inside the domain
/// (r > 0): the next input of the last optimized plan, or u_now held. `last_fallback` says
/// which, and `last_solution` is None for that step.
#[pyclass(name = "RecedingHorizonController", module = "craneopt._core")]
pub struct PyRecedingHorizonController {
    inner: RecedingHorizonController<CraneVI, NX, NU>,
    last: Option<Py<PySolution>>,
}

#[pymethods]
impl PyRecedingHorizonController {
    #[new]
    #[pyo3(signature = (
        vi, Q, R, horizon_steps = 10, budget_s = None, tolerance = 1e-6,
        max_iterations = 100, warm_start = true, *, Qf = None,
        methods = ("steepest".to_string(), "newton".to_string()), projection_Q = None,
        projection_R = None, armijo_alpha = 1e-5, armijo_beta = 0.7, armijo_max_steps = 30,
    ), text_signature = "(vi, Q, R, horizon_steps=10, budget_s=None, tolerance=1e-06, max_iterations=100, warm_start=True, *, Qf=None, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30)")]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        vi: PyRef<'_, PyMidpointVI>,
        Q: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
        horizon_steps: usize,
        budget_s: Option<f64>,
        tolerance: f64,
        max_iterations: usize,
        warm_start: bool,
        Qf: Option<&Bound<'_, PyAny>>,
        methods: (String, String),
        projection_Q: Option<&Bound<'_, PyAny>>,
        projection_R: Option<&Bound<'_, PyAny>>,
        armijo_alpha: f64,
        armijo_beta: f64,
        armijo_max_steps: usize,
    ) -> PyResult<Self> {
        let q = psd_weight::<NX>("Q", Q)?;
        let r = pd_weight::<NU>("R", R)?;
        let qf = match Qf {
            Some(m) => psd_weight::<NX>("Qf", m)?,
            None => q,
        };
        if horizon_steps < 1 {
            return Err(value_error("horizon_steps", "must be >= 1, got 0"));
        }
        let config = RhcConfig {
            horizon: horizon_steps,
            budget: parse_budget(budget_s)?,
            warm_start,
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
        let inner =
            RecedingHorizonController::new(vi.inner, q, r, qf, config).map_err(input_error)?;
        Ok(Self { inner, last: None })
    }

    /// One control period: returns u_next (2,) = U*[0].
    #[pyo3(signature = (x_est, X_ref_window, U_ref_window, u_now = None))]
    #[allow(non_snake_case)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x_est: &Bound<'py, PyAny>,
        X_ref_window: &Bound<'py, PyAny>,
        U_ref_window: &Bound<'py, PyAny>,
        u_now: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.inner.horizon();
        let x_est = vector::<NX>("x_est", x_est)?;
        check_state("x_est", &x_est)?;
        let us = vectors::<NU>("U_ref_window", U_ref_window, Some(n))?;
        let xs = vectors::<NX>("X_ref_window", X_ref_window, Some(n + 1))?;
        let u_now = match u_now {
            Some(u) => {
                let u = vector::<NU>("u_now", u)?;
                check_input("u_now", &u)?;
                Some(u)
            }
            None => None,
        };
        self.last = None;
        let inner = &mut self.inner;
        let u_next = py
            .detach(|| inner.step(&x_est, &xs, &us, u_now.as_ref()))
            .map_err(rhc_error)?;
        // A step that degraded to a fallback has no solution of its own.
        if let Some(info) = self.inner.last_solution().copied() {
            self.last = Some(Py::new(
                py,
                PySolution::from_pronto(self.inner.optimizer(), info),
            )?);
        }
        Ok(vector_out(py, &u_next))
    }

    /// The Solution of the last `step` call (None before the first, and after a step that
    /// returned a fallback input instead of an optimized one; see `last_fallback`).
    #[getter]
    fn last_solution(&self, py: Python<'_>) -> Option<Py<PySolution>> {
        self.last.as_ref().map(|s| s.clone_ref(py))
    }
    /// How the last `step` degraded instead of optimizing, or None: "<cause>:<plan>" with
    /// cause "prediction_failed" or "solve_failed" and plan "shifted_plan" (the next input
    /// of the last optimized plan), "hold" (u_now held) or "hold_infeasible".
    #[getter]
    fn last_fallback(&self) -> Option<&'static str> {
        self.inner.last_fallback().map(|f| f.as_str())
    }
    /// The state x_{k+1} predicted by the last `step` (8,).
    #[getter]
    fn predicted_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_out(py, self.inner.predicted_state())
    }
    /// Whether the last solve started cold (from the rollout of U_ref_window).
    #[getter]
    fn last_start_was_cold(&self) -> bool {
        self.inner.last_start_was_cold()
    }
    /// Horizon N (steps).
    #[getter]
    fn horizon_steps(&self) -> usize {
        self.inner.horizon()
    }
    /// Wall-clock budget of one step (s), or None.
    #[getter]
    fn get_budget_s(&self) -> Option<f64> {
        self.inner.budget().map(|d| d.as_secs_f64())
    }
    #[setter]
    fn set_budget_s(&mut self, budget_s: Option<f64>) -> PyResult<()> {
        self.inner.set_budget(parse_budget(budget_s)?);
        Ok(())
    }
    /// Forgets the previous input and solution: the next call needs u_now and starts cold.
    fn reset(&mut self) {
        self.inner.reset();
        self.last = None;
    }
}

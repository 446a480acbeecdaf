//! `RecedingHorizonController` for any system: one Python class over an enum of the core
//! controllers at each built-in system's sizes ([`AnyRhc`]), behind a lock.

use std::sync::{Mutex, MutexGuard, TryLockError};
use std::time::Duration;

use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};
use vi_core::cost::MAX_HORIZON;
use vi_core::cost::OutputCost;
use vi_core::integrators::{ExplicitEuler, Rk4};
use vi_core::mechanics::frames::{FramesVILarge, FramesVIMedium, FramesVISmall};
use vi_core::pronto::StdClock;
use vi_core::rhc::{ControllerState, Fallback, RecedingHorizonController, RhcConfig};
use vi_core::{CraneVI, SpatialCrane, SpatialCraneVI};

use crate::convert::{Arg, all_finite, count};
use crate::errors::{guard, input_error, non_finite_output, rhc_error, value_error};
use crate::explicit::integrator;
use crate::interrupt::{self, Watched};
use crate::limits::PyLimits;
use crate::settings::{
    SettingsArgs, default_methods, item, parse_budget, settings_from_state, settings_state,
};
use crate::solution::{
    HistoryState, InfoState, PySolution, flat, history_from_state, history_state, info_from_state,
    info_state, unflat,
};
use crate::systems::Model;
use crate::with_vi;

/// The core controller of one of the built-in systems (its integrator polling for Ctrl-C).
// One per Python controller, inside its lock: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub enum AnyRhc {
    /// `PlanarCrane`.
    Planar(RecedingHorizonController<Watched<CraneVI>, 8, 2>),
    /// `SpatialCrane`.
    Spatial(RecedingHorizonController<Watched<SpatialCraneVI>, 12, 3>),
    /// `RK4(PlanarCrane)`: the cost on the crane's tracking output.
    PlanarRk4(RecedingHorizonController<Watched<Rk4>, 6, 2, StdClock, OutputCost<Rk4, 6, 8, 2>>),
    /// `ExplicitEuler(PlanarCrane)`.
    PlanarEuler(
        RecedingHorizonController<
            Watched<ExplicitEuler>,
            6,
            2,
            StdClock,
            OutputCost<ExplicitEuler, 6, 8, 2>,
        >,
    ),
    /// `RK4(SpatialCrane)`.
    SpatialRk4(
        RecedingHorizonController<
            Watched<Rk4<SpatialCrane>>,
            10,
            3,
            StdClock,
            OutputCost<Rk4<SpatialCrane>, 10, 12, 3>,
        >,
    ),
    /// `ExplicitEuler(SpatialCrane)`.
    SpatialEuler(
        RecedingHorizonController<
            Watched<ExplicitEuler<SpatialCrane>>,
            10,
            3,
            StdClock,
            OutputCost<ExplicitEuler<SpatialCrane>, 10, 12, 3>,
        >,
    ),
    /// A `FramesSystem` in the small size class.
    FramesSmall(RecedingHorizonController<Watched<FramesVISmall>, 12, 4>),
    /// A `FramesSystem` in the medium size class.
    FramesMedium(RecedingHorizonController<Watched<FramesVIMedium>, 20, 6>),
    /// A `FramesSystem` in the large size class.
    FramesLarge(RecedingHorizonController<Watched<FramesVILarge>, 30, 8>),
}

/// Evaluates `$body` with `$c` bound to the controller inside an [`AnyRhc`] (compiled
/// once per system, like [`crate::with_vi`]).
macro_rules! with_rhc {
    ($c:expr, |$v:ident| $body:expr) => {
        match $c {
            AnyRhc::Planar($v) => $body,
            AnyRhc::Spatial($v) => $body,
            AnyRhc::PlanarRk4($v) => $body,
            AnyRhc::PlanarEuler($v) => $body,
            AnyRhc::SpatialRk4($v) => $body,
            AnyRhc::SpatialEuler($v) => $body,
            AnyRhc::FramesSmall($v) => $body,
            AnyRhc::FramesMedium($v) => $body,
            AnyRhc::FramesLarge($v) => $body,
        }
    };
}

/// The mutable part of a controller, behind its lock.
struct Ctrl {
    inner: AnyRhc,
    last: Option<Py<PySolution>>,
    /// The integrator object (a MidpointVI, RK4 or ExplicitEuler).
    vi: Py<PyAny>,
    limits: Option<Py<PyLimits>>,
}

/// The weights and the configuration of a new controller, as passed.
struct NewArgs<'a, 'py> {
    q: &'a Bound<'py, PyAny>,
    r: &'a Bound<'py, PyAny>,
    qf: Option<&'a Bound<'py, PyAny>>,
    horizon_steps: Arg<i128>,
    budget_s: Option<Arg<f64>>,
    warm_start: Arg<bool>,
    settings: SettingsArgs<'a, 'py>,
    limits: Option<&'a PyLimits>,
}

/// A new core controller at the sizes of the system `S`.
fn build<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    a: NewArgs<'_, '_>,
) -> PyResult<AnyRhc> {
    let e = vi.embedding();
    let horizon = count("horizon_steps", a.horizon_steps, 1, MAX_HORIZON)?;
    let config = RhcConfig {
        horizon,
        budget: parse_budget(a.budget_s)?,
        warm_start: a.warm_start.get("warm_start")?,
        settings: a.settings.read::<NX, NU>(e)?,
        ..RhcConfig::default()
    };
    let limits = a.limits.map(|l| l.to_core(vi)).transpose()?;
    let cost = vi.read_cost(a.q, a.r, a.qf, horizon)?;
    let mut c = RecedingHorizonController::with_cost(Watched(vi.clone()), cost, config, StdClock)
        .map_err(input_error)?;
    c.set_limits(limits).map_err(input_error)?;
    Ok(S::wrap_rhc(c))
}

/// One control period of the core controller `c` (see `RecedingHorizonController.step`).
#[allow(non_snake_case)]
fn step<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    c: &mut RecedingHorizonController<Watched<S>, NX, NU, StdClock, S::Cost>,
    last: &mut Option<Py<PySolution>>,
    x_est: &Bound<'py, PyAny>,
    X_ref_window: &Bound<'py, PyAny>,
    U_ref_window: &Bound<'py, PyAny>,
    u_now: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let n = c.horizon();
    // The system is shared (cheaply cloned) so that its embedding outlives the borrow of
    // the controller's optimizer.
    let vi = c.optimizer().system().0.clone();
    let e = vi.embedding();
    let x_est = e.x.read::<NX>("x_est", x_est)?;
    vi.check_state("x_est", &x_est)?;
    let (xs, us) = vi.read_reference(
        X_ref_window,
        U_ref_window,
        Some(n),
        ("X_ref_window", "U_ref_window"),
    )?;
    vi.check_inputs("U_ref_window", &us)?;
    let u_now = match u_now {
        Some(u) => {
            let u = e.u.read::<NU>("u_now", u)?;
            vi.check_input("u_now", &u)?;
            Some(u)
        }
        None => None,
    };
    *last = None;
    let res = interrupt::run(py, || c.step(&x_est, &xs, &us, u_now.as_ref()));
    let u_next = match res {
        Ok(r) => r.map_err(rhc_error)?,
        Err(interrupted) => {
            // The step was cut short: its partial solve is no warm start.
            c.reset();
            return Err(interrupted);
        }
    };
    // A step that degraded to a fallback has no solution of its own.
    let sol = c
        .last_solution()
        .copied()
        .map(|info| PySolution::from_pronto(c.optimizer(), info, e));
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
        c.reset();
        return Err(e);
    }
    *last = sol.map(|sol| Py::new(py, sol)).transpose()?;
    Ok(e.u.out(py, &u_next))
}

/// Writes the weights, the configuration and the warm-start state of `c` into `d`.
fn reduce_into<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'_>,
    c: &RecedingHorizonController<Watched<S>, NX, NU, StdClock, S::Cost>,
    d: &Bound<'_, PyDict>,
) -> PyResult<()> {
    let config = c.config();
    let [q, r, qf] = S::cost_weights(c.optimizer().cost());
    d.set_item("q", q)?;
    d.set_item("r", r)?;
    d.set_item("qf", qf)?;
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
    d.set_item("state", controller_state(py, &c.snapshot())?)?;
    Ok(())
}

/// `d[key]` as a dict, or a `ValueError`.
fn dict_item<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyDict>> {
    d.get_item(key)?
        .ok_or_else(|| value_error("state", format!("missing '{key}'")))?
        .cast_into::<PyDict>()
        .map_err(|_| value_error("state", format!("bad '{key}'")))
}

/// The controller of `reduce_into`'s state `d`, at the sizes of the system `S`.
fn restore<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    d: &Bound<'_, PyDict>,
    limits: Option<&PyLimits>,
) -> PyResult<AnyRhc> {
    let budget: Option<(u64, u32)> = item(d, "budget")?;
    let budget = match budget {
        Some((s, n)) if n < 1_000_000_000 => Some(Duration::new(s, n)),
        Some(_) => return Err(value_error("state", "bad 'budget'")),
        None => None,
    };
    let config = RhcConfig {
        horizon: item(d, "horizon")?,
        budget,
        warm_start: item(d, "warm_start")?,
        cold_start_after_failures: item(d, "cold_start_after_failures")?,
        settings: settings_from_state::<NX, NU>(&dict_item(d, "settings")?)?,
    };
    let cost = vi.cost_from_state(d, config.horizon)?;
    let mut c = RecedingHorizonController::with_cost(Watched(vi.clone()), cost, config, StdClock)
        .map_err(input_error)?;
    // Limits before the state: setting them resets nothing the state restores.
    let limits = limits.map(|l| l.to_core(vi)).transpose()?;
    c.set_limits(limits).map_err(input_error)?;
    let cs = controller_state_from::<NX, NU>(&dict_item(d, "state")?)?;
    c.restore(&cs).map_err(input_error)?;
    Ok(S::wrap_rhc(c))
}

fn controller_state<'py, const NX: usize, const NU: usize>(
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
    d.set_item("barrier_weight", s.barrier_weight)?;
    // The failure behind a fallback is a diagnostic of the core (not exposed to Python):
    // it is not pickled.
    Ok(d)
}

fn controller_state_from<const NX: usize, const NU: usize>(
    d: &Bound<'_, PyDict>,
) -> PyResult<ControllerState<NX, NU>> {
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
        // Absent from states pickled before the warm barrier: the full schedule.
        barrier_weight: match d.get_item("barrier_weight")? {
            Some(v) => v
                .extract::<Option<f64>>()
                .map_err(|_| value_error("state", "bad 'barrier_weight'"))?,
            None => None,
        },
    })
}

/// The receding-horizon controller of the paper's Algorithm 1.
///
/// Once per control period k, `step(x_est, X_ref_window, U_ref_window, u_now)` takes the
/// state estimate at t_k and the reference window for [t_{k+1}, t_{k+1+N}]
/// (X_ref_window (N+1, nx), U_ref_window (N, nu), nx and nu those of `vi`'s system),
/// predicts x_{k+1} = f(x_est, u_now), optimizes the window from there within `budget_s`,
/// and returns U*[0] (nu,), the input to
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
/// `limits` (keyword, a `craneopt.Limits` of the system's sizes, or None): every input the
/// controller returns (optimized or fallback) is inside the input limits; the solves hold
/// the state limits whenever the start allows (`last_solution.max_violation`). Pickled with
/// the controller.
///
/// `threads` (keyword, 1 to 64, default 1): threads of each solve (the calling thread and
/// threads - 1 workers, which keep their cores busy while a solve runs and park between
/// periods); any count gives bit-identical inputs, and horizons below 200 stages run on the
/// calling thread. `resolve_stages` (keyword, default False): re-solve every stage before
/// linearizing it, as the reference implementation does (see `optimize`). Both are pickled
/// with the controller and readable as properties.
///
/// Limits: 1 <= horizon_steps <= 1_000_000, budget_s None or in [1e-9, 1e9] s,
/// 1 <= max_iterations <= 1_000_000, 1 <= armijo_max_steps <= 1000, 1 <= threads <= 64.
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
        vi: Py<PyAny>,
        inner: AnyRhc,
        last: Option<Py<PySolution>>,
        limits: Option<Py<PyLimits>>,
    ) -> Self {
        Self {
            state: Mutex::new(Ctrl {
                inner,
                last,
                vi,
                limits,
            }),
        }
    }
}

#[pymethods]
impl PyRecedingHorizonController {
    #[new]
    #[pyo3(signature = (
        vi, Q, R, horizon_steps = Arg::of(10), budget_s = None,
        tolerance = Arg::of(1e-6), max_iterations = Arg::of(100), warm_start = Arg::of(true), *,
        Qf = None, methods = default_methods(), projection_Q = None, projection_R = None,
        armijo_alpha = Arg::of(1e-5), armijo_beta = Arg::of(0.7), armijo_max_steps = Arg::of(30),
        limits = None, threads = Arg::of(1), resolve_stages = Arg::of(false),
    ), text_signature = "(vi, Q, R, horizon_steps=10, budget_s=None, tolerance=1e-06, max_iterations=100, warm_start=True, *, Qf=None, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30, limits=None, threads=1, resolve_stages=False)")]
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
        limits: Option<Bound<'_, PyLimits>>,
        threads: Arg<i128>,
        resolve_stages: Arg<bool>,
    ) -> PyResult<Self> {
        guard(|| {
            let any = integrator(vi)?;
            let args = NewArgs {
                q: Q,
                r: R,
                qf: Qf,
                horizon_steps,
                budget_s,
                warm_start,
                settings: SettingsArgs {
                    tolerance,
                    max_iterations,
                    methods,
                    projection_q: projection_Q,
                    projection_r: projection_R,
                    armijo_alpha,
                    armijo_beta,
                    armijo_max_steps,
                    threads,
                    resolve_stages,
                },
                limits: limits.as_ref().map(|l| l.get()),
            };
            let inner = with_vi!(&any, |v| build(v, args))?;
            Ok(Self::from_parts(
                vi.clone().unbind(),
                inner,
                None,
                limits.map(Bound::unbind),
            ))
        })
    }

    /// One control period: returns u_next (nu,) = U*[0].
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
            let Ctrl { inner, last, .. } = &mut *g;
            with_rhc!(inner, |c| step(
                py,
                c,
                last,
                x_est,
                X_ref_window,
                U_ref_window,
                u_now
            ))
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
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c
            .last_fallback()
            .map(|f| f.as_str())))
    }
    /// The state x_{k+1} predicted by the last `step` (nx,).
    #[getter]
    fn predicted_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c
            .optimizer()
            .system()
            .0
            .embedding()
            .x
            .out(py, c.predicted_state())))
    }
    /// Whether the last solve started cold (from the rollout of U_ref_window).
    #[getter]
    fn last_start_was_cold(&self) -> PyResult<bool> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c.last_start_was_cold()))
    }
    /// Worker threads of each solve (1 to 64; see the class docs).
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c.optimizer().settings().threads))
    }
    /// Whether each solve re-solves the stages before linearizing (see the class docs).
    #[getter]
    fn resolve_stages(&self) -> PyResult<bool> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c
            .optimizer()
            .settings()
            .resolve_stages))
    }
    /// Horizon N (steps).
    #[getter]
    fn horizon_steps(&self) -> PyResult<usize> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c.horizon()))
    }
    /// Wall-clock budget of one step (s), or None. Set to None or seconds in [1e-9, 1e9].
    #[getter]
    fn get_budget_s(&self) -> PyResult<Option<f64>> {
        let g = self.lock()?;
        Ok(with_rhc!(&g.inner, |c| c.budget().map(|d| d.as_secs_f64())))
    }
    #[setter]
    fn set_budget_s(&self, budget_s: Option<Arg<f64>>) -> PyResult<()> {
        guard(|| {
            let budget = parse_budget(budget_s)?;
            let mut g = self.lock()?;
            with_rhc!(&mut g.inner, |c| c.set_budget(budget));
            Ok(())
        })
    }
    /// The controller's `Limits`, or None.
    #[getter]
    fn limits(&self, py: Python<'_>) -> PyResult<Option<Py<PyLimits>>> {
        Ok(self.lock()?.limits.as_ref().map(|l| l.clone_ref(py)))
    }
    /// Forgets the previous input and solution: the next call needs u_now and starts cold.
    fn reset(&self) -> PyResult<()> {
        let mut g = self.lock()?;
        with_rhc!(&mut g.inner, |c| c.reset());
        g.last = None;
        Ok(())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let py = slf.py();
            let g = slf.get().lock()?;
            let d = PyDict::new(py);
            d.set_item("vi", g.vi.clone_ref(py))?;
            with_rhc!(&g.inner, |c| reduce_into(py, c, &d))?;
            d.set_item("last", g.last.as_ref().map(|s| s.clone_ref(py)))?;
            d.set_item("limits", g.limits.as_ref().map(|l| l.clone_ref(py)))?;
            (slf.as_any().get_type().getattr("_from_state")?, (d,)).into_pyobject(py)
        })
    }

    /// Rebuilds a controller, warm-start state included, from `__reduce__`'s state.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyDict>) -> PyResult<Self> {
        guard(|| {
            let d = state;
            let vi = d
                .get_item("vi")?
                .ok_or_else(|| value_error("state", "missing 'vi'"))?;
            let any = integrator(&vi).map_err(|_| value_error("state", "bad 'vi'"))?;
            // States pickled before limits existed have no 'limits'.
            let limits: Option<Bound<'_, PyLimits>> = match d.get_item("limits")? {
                Some(l) if !l.is_none() => Some(
                    l.cast_into::<PyLimits>()
                        .map_err(|_| value_error("state", "bad 'limits'"))?,
                ),
                _ => None,
            };
            let inner = with_vi!(&any, |v| restore(v, d, limits.as_ref().map(|l| l.get())))?;
            let last: Option<Py<PySolution>> = item(d, "last")?;
            Ok(Self::from_parts(
                vi.unbind(),
                inner,
                last,
                limits.map(Bound::unbind),
            ))
        })
    }
}

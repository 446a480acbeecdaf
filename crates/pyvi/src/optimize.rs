//! `optimize`: one PRONTO solve on any system's integrator.

use pyo3::prelude::*;
use vi_core::cost::Objective;
use vi_core::pronto::{Budget, InitialGuess, Pronto};

use crate::convert::Arg;
use crate::errors::{guard, input_error, pronto_error};
use crate::explicit::integrator;
use crate::interrupt::{self, Watched};
use crate::limits::PyLimits;
use crate::settings::{SettingsArgs, default_methods, parse_budget};
use crate::solution::PySolution;
use crate::systems::Model;
use crate::with_vi;

/// The array arguments of `optimize`.
struct Problem<'a, 'py> {
    x0: &'a Bound<'py, PyAny>,
    x_ref: &'a Bound<'py, PyAny>,
    u_ref: &'a Bound<'py, PyAny>,
    q: &'a Bound<'py, PyAny>,
    r: &'a Bound<'py, PyAny>,
    qf: Option<&'a Bound<'py, PyAny>>,
    u_init: Option<&'a Bound<'py, PyAny>>,
}

/// `optimize` at the sizes of the system `S`.
fn solve<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'_>,
    vi: &S,
    p: Problem<'_, '_>,
    budget_s: Option<Arg<f64>>,
    settings: SettingsArgs<'_, '_>,
    limits: Option<&PyLimits>,
) -> PyResult<PySolution> {
    let e = vi.embedding();
    let x0 = e.x.read::<NX>("x0", p.x0)?;
    vi.check_state("x0", &x0)?;
    let (x_ref, u_ref) = vi.read_reference(p.x_ref, p.u_ref, None, ("X_ref", "U_ref"))?;
    let n = u_ref.len();
    let mut cost = vi.read_cost(p.q, p.r, p.qf, n)?;
    let u_init = match p.u_init {
        Some(u) => e.u.read_rows::<NU>("U_init", u, Some(n))?,
        None => u_ref.clone(),
    };
    vi.check_inputs(
        if p.u_init.is_some() {
            "U_init"
        } else {
            "U_ref"
        },
        &u_init,
    )?;
    let budget = parse_budget(budget_s)?.map_or(Budget::Unlimited, Budget::Time);
    let settings = settings.read::<NX, NU>(e)?;
    let limits = limits.map(|l| l.to_core(vi)).transpose()?;
    let system = Watched(vi.clone());
    cost.set_reference(&x_ref, &u_ref).map_err(input_error)?;
    let sol = interrupt::run(py, || {
        let mut p = Pronto::new(system, cost, settings)?;
        p.set_limits(limits)?;
        let info = p.solve(&x0, InitialGuess::Inputs(&u_init), budget)?;
        Ok(PySolution::from_pronto(&p, info, e))
    })?
    .map_err(pronto_error)?;
    sol.check_finite("optimize")?;
    Ok(sol)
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
///     x0: (nx,) initial state (kept fixed); nx, nu are the system's (`vi.nx`, `vi.nu`).
///     X_ref: (N+1, nx) state reference. U_ref: (N, nu) input reference; 1 <= N <= 1_000_000.
///     Q, R: stage weights (nx, nx) PSD and (nu, nu) PD. Qf: terminal weight, default Q.
///     U_init: (N, nu) inputs of the initial iterate (its rollout from x0), default U_ref.
///     budget_s: hard wall-clock budget (s, 1e-9 to 1e9), or None.
///     max_iterations: cap on accepted steps (1 to 1_000_000). tolerance: stop when
///         |dcost| < tolerance.
///     methods: (first iteration, later iterations), each "steepest", "quasi" or "newton".
///     projection_Q, projection_R: weights of the projection LQR (default identity).
///     armijo_alpha, armijo_beta, armijo_max_steps: the Armijo line search (1 to 1000 steps).
///     limits: a `Limits` (input limits hard on every returned U, state limits held
///         whenever the start allows; `Solution.max_violation` reports the worst), or None.
///     threads: threads of the solve, 1 to 64: the calling thread and threads - 1 workers
///         that share the per-stage work (linearizations, second-order terms, and the
///         newton direction's backward passes pipelined over two threads). The workers
///         keep their cores busy while the solve runs. Any count gives bit-identical
///         results; horizons below 200 stages run on the calling thread whatever
///         `threads` is.
///     resolve_stages: re-solve every stage's step from its known next state before
///         linearizing it, as the reference implementation (trep) does: the results then
///         match trep's to round-off. Off by default: the roots then differ from the
///         re-solved ones only within the integrator's Newton tolerance (and an iteration
///         is cheaper by one step per stage).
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
    armijo_beta = Arg::of(0.7), armijo_max_steps = Arg::of(30), limits = None,
    threads = Arg::of(1), resolve_stages = Arg::of(false),
), text_signature = "(vi, x0, X_ref, U_ref, Q, R, Qf=None, U_init=None, budget_s=None, max_iterations=50, tolerance=1e-06, methods=('steepest', 'newton'), projection_Q=None, projection_R=None, armijo_alpha=1e-05, armijo_beta=0.7, armijo_max_steps=30, limits=None, threads=1, resolve_stages=False)")]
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
    limits: Option<PyRef<'_, PyLimits>>,
    threads: Arg<i128>,
    resolve_stages: Arg<bool>,
) -> PyResult<PySolution> {
    guard(|| {
        let vi = integrator(vi)?;
        let problem = Problem {
            x0,
            x_ref: X_ref,
            u_ref: U_ref,
            q: Q,
            r: R,
            qf: Qf,
            u_init: U_init,
        };
        let settings = SettingsArgs {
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
        };
        with_vi!(&vi, |v| solve(
            py,
            v,
            problem,
            budget_s,
            settings,
            limits.as_deref()
        ))
    })
}

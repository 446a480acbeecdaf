//! `MidpointVI` (the discrete system x' = f(x, u) of any built-in system) and `StepInfo`.

use nalgebra::{SMatrix, SVector};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use vi_core::SpatialCrane;
use vi_core::integrators::{ExplicitEuler, Rk4};
use vi_core::mechanics::frames::{FramesVILarge, FramesVIMedium, FramesVISmall};
use vi_core::{CraneVI, SpatialCraneVI};

use crate::convert::{Arg, all_finite, count, real, try_filled};
use crate::embed::Embedding;
use crate::errors::{guard, invalid_parameter, non_finite_output, step_error};
use crate::frames::frames_system;
use crate::interrupt::{self, Watched};
use crate::systems::{Model, PyPlanarCrane, PySpatialCrane, names};

/// The largest `max_iterations` of a `MidpointVI` (Newton updates per step).
pub const MAX_NEWTON_ITERATIONS: usize = 10_000;

/// The integrator of a system: a built-in one, or a frames system in its size class.
// One per Python integrator: the variants' sizes (a frames class holds its padded K^-1)
// do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone)]
pub enum AnyVI {
    /// `PlanarCrane`.
    Planar(CraneVI),
    /// `SpatialCrane`.
    Spatial(SpatialCraneVI),
    /// `RK4(PlanarCrane)` (an explicit integrator, see [`crate::explicit`]).
    PlanarRk4(Rk4),
    /// `ExplicitEuler(PlanarCrane)`.
    PlanarEuler(ExplicitEuler),
    /// `RK4(SpatialCrane)`.
    SpatialRk4(Rk4<SpatialCrane>),
    /// `ExplicitEuler(SpatialCrane)`.
    SpatialEuler(ExplicitEuler<SpatialCrane>),
    /// A `FramesSystem` in the small size class.
    FramesSmall(FramesVISmall),
    /// A `FramesSystem` in the medium size class.
    FramesMedium(FramesVIMedium),
    /// A `FramesSystem` in the large size class.
    FramesLarge(FramesVILarge),
}

/// Evaluates `$body` with `$v` bound to the integrator inside an [`AnyVI`]: the body is
/// compiled once per system, so generic code sees the system's own fixed sizes.
#[macro_export]
macro_rules! with_vi {
    ($vi:expr, |$v:ident| $body:expr) => {
        match $vi {
            $crate::integrators::AnyVI::Planar($v) => $body,
            $crate::integrators::AnyVI::Spatial($v) => $body,
            $crate::integrators::AnyVI::PlanarRk4($v) => $body,
            $crate::integrators::AnyVI::PlanarEuler($v) => $body,
            $crate::integrators::AnyVI::SpatialRk4($v) => $body,
            $crate::integrators::AnyVI::SpatialEuler($v) => $body,
            $crate::integrators::AnyVI::FramesSmall($v) => $body,
            $crate::integrators::AnyVI::FramesMedium($v) => $body,
            $crate::integrators::AnyVI::FramesLarge($v) => $body,
        }
    };
}

impl AnyVI {
    pub(crate) fn dt(&self) -> f64 {
        with_vi!(self, |v| v.dt())
    }
    // A MidpointVI holds a midpoint VI; the explicit integrators have no Newton solve.
    fn tolerance(&self) -> f64 {
        match self {
            AnyVI::Planar(v) => v.tolerance(),
            AnyVI::Spatial(v) => v.tolerance(),
            AnyVI::FramesSmall(v) => v.tolerance(),
            AnyVI::FramesMedium(v) => v.tolerance(),
            AnyVI::FramesLarge(v) => v.tolerance(),
            AnyVI::PlanarRk4(_)
            | AnyVI::PlanarEuler(_)
            | AnyVI::SpatialRk4(_)
            | AnyVI::SpatialEuler(_) => f64::NAN,
        }
    }
    fn max_iterations(&self) -> usize {
        match self {
            AnyVI::Planar(v) => v.max_iterations(),
            AnyVI::Spatial(v) => v.max_iterations(),
            AnyVI::FramesSmall(v) => v.max_iterations(),
            AnyVI::FramesMedium(v) => v.max_iterations(),
            AnyVI::FramesLarge(v) => v.max_iterations(),
            AnyVI::PlanarRk4(_)
            | AnyVI::PlanarEuler(_)
            | AnyVI::SpatialRk4(_)
            | AnyVI::SpatialEuler(_) => 0,
        }
    }
}

/// What one DEL Newton solve found: the constraint multipliers, the Newton updates taken
/// and the final residual norm. Immutable; pickles and copies.
#[pyclass(name = "StepInfo", module = "craneopt._core", frozen)]
pub struct PyStepInfo {
    multipliers: Vec<f64>,
    #[pyo3(get)]
    iterations: usize,
    #[pyo3(get)]
    residual: f64,
}

#[pymethods]
impl PyStepInfo {
    /// Constraint multipliers λ_k of the step, shape (nc,) (one per constraint).
    #[getter]
    fn multipliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.multipliers.clone().into_pyarray(py)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let s = slf.get();
            let state = (s.multipliers.clone(), s.iterations, s.residual);
            (slf.as_any().get_type().getattr("_from_state")?, (state,)).into_pyobject(slf.py())
        })
    }
    /// Rebuilds a StepInfo from `__reduce__`'s state (for pickle).
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: (Vec<f64>, usize, f64)) -> Self {
        Self {
            multipliers: state.0,
            iterations: state.1,
            residual: state.2,
        }
    }
    fn __repr__(&self) -> String {
        let m: Vec<String> = self.multipliers.iter().map(|v| format!("{v:e}")).collect();
        format!(
            "StepInfo(multipliers=[{}], iterations={}, residual={:e})",
            m.join(", "),
            self.iterations,
            self.residual
        )
    }
}

/// A Python integrator class `$py` (Python name `$name`) over an [`AnyVI`], with the
/// surface every integrator shares written once: pickling (`__reduce__` calls the class's
/// inherent `reduce_args`), `system`, `dt`, the sizes and names, `step`, `linearize`,
/// `second_order` and `rollout`; `$extra` are the class's own methods (its constructor
/// among them). The struct has the fields `inner` (the integrator) and `system` (the
/// Python system object).
#[macro_export]
macro_rules! integrator_class {
    ($(#[$doc:meta])* $py:ident, $name:literal, { $($extra:tt)* }) => {
        $(#[$doc])*
        #[pyclass(name = $name, module = "craneopt._core", frozen)]
        pub struct $py {
            /// The core integrator.
            pub inner: $crate::integrators::AnyVI,
            system: Py<PyAny>,
        }

        #[pymethods]
        impl $py {
            fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
                $crate::errors::guard(|| {
                    let args = slf.get().reduce_args(slf.py())?;
                    (slf.as_any().get_type(), args).into_pyobject(slf.py())
                })
            }
            /// The mechanical system integrated.
            #[getter]
            fn system(&self, py: Python<'_>) -> Py<PyAny> {
                self.system.clone_ref(py)
            }
            /// The period (s) of a step.
            #[getter]
            fn dt(&self) -> f64 {
                self.inner.dt()
            }
            /// State dimension.
            #[getter]
            fn nx(&self) -> usize {
                $crate::with_vi!(&self.inner, |v| $crate::integrators::dims(v).0)
            }
            /// Input dimension.
            #[getter]
            fn nu(&self) -> usize {
                $crate::with_vi!(&self.inner, |v| $crate::integrators::dims(v).1)
            }
            /// Configuration dimension.
            #[getter]
            fn nq(&self) -> usize {
                $crate::with_vi!(&self.inner, |v| $crate::integrators::dims(v).2)
            }
            /// Names of the state components, in order.
            #[getter]
            fn state_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                $crate::with_vi!(&self.inner, |v| $crate::integrators::state_names(py, v))
            }
            /// Names of the input components, in order.
            #[getter]
            fn input_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                $crate::with_vi!(&self.inner, |v| $crate::integrators::input_names(py, v))
            }
            /// One step x_{k+1} = f(x_k, u_k): x (nx,), u (nu,) -> (nx,).
            fn step<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
                $crate::errors::guard(|| {
                    $crate::with_vi!(&self.inner, |v| $crate::integrators::step(py, v, x, u))
                })
            }
            /// Exact first derivatives of the step: (A (nx, nx), B (nx, nu)) = (df/dx, df/du).
            fn linearize<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<$crate::integrators::Pair<'py>> {
                $crate::errors::guard(|| {
                    $crate::with_vi!(&self.inner, |v| $crate::integrators::linearize(py, v, x, u))
                })
            }
            /// Exact Hessians of the scalar z . f(x, u): (fxx (nx, nx), fxu (nx, nu), fuu (nu, nu)).
            fn second_order<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
                z: &Bound<'py, PyAny>,
            ) -> PyResult<$crate::integrators::Triple<'py>> {
                $crate::errors::guard(|| {
                    $crate::with_vi!(&self.inner, |v| {
                        $crate::integrators::second_order(py, v, x, u, z)
                    })
                })
            }
            /// Simulates the inputs U (N, nu) from x0 (nx,): returns the states (N+1, nx).
            /// N is at most 10_000_000. Ctrl-C stops it (KeyboardInterrupt).
            #[allow(non_snake_case)]
            fn rollout<'py>(
                &self,
                py: Python<'py>,
                x0: &Bound<'py, PyAny>,
                U: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
                $crate::errors::guard(|| {
                    $crate::with_vi!(&self.inner, |v| $crate::integrators::rollout(py, v, x0, U))
                })
            }
            $($extra)*
        }
    };
}

/// Reads the state `x` and the input `u` (the user's arrays) and checks their domains.
fn read_xu<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
    x: &Bound<'_, PyAny>,
    u: &Bound<'_, PyAny>,
) -> PyResult<(SVector<f64, NX>, SVector<f64, NU>)> {
    let e = vi.embedding();
    let x = e.x.read::<NX>("x", x)?;
    vi.check_state("x", &x)?;
    let u = e.u.read::<NU>("u", u)?;
    vi.check_input("u", &u)?;
    Ok((x, u))
}

fn solve<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'_>,
    vi: &S,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> PyResult<(SVector<f64, NX>, S::StageData)> {
    let (xn, data) = py
        .detach(|| {
            let mut data = S::StageData::default();
            vi.step(x, u, &mut data).map(|xn| (xn, data))
        })
        .map_err(step_error)?;
    if !all_finite(xn.iter()) {
        return Err(non_finite_output("step", "x_next"));
    }
    Ok((xn, data))
}

pub(crate) fn step<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (x, u) = read_xu(vi, x, u)?;
    let (xn, _) = solve(py, vi, &x, &u)?;
    Ok(vi.embedding().x.out(py, &xn))
}

fn step_info<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, PyStepInfo)> {
    let (x, u) = read_xu(vi, x, u)?;
    let (xn, data) = solve(py, vi, &x, &u)?;
    let (iterations, residual) = S::newton_summary(&data);
    let info = PyStepInfo {
        multipliers: vi.multipliers(&data),
        iterations,
        residual,
    };
    Ok((vi.embedding().x.out(py, &xn), info))
}

pub(crate) type Pair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

pub(crate) fn linearize<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
) -> PyResult<Pair<'py>> {
    let (x, u) = read_xu(vi, x, u)?;
    let (a, b) = py
        .detach(|| {
            let mut data = S::StageData::default();
            vi.step(&x, &u, &mut data)?;
            let mut a = SMatrix::<f64, NX, NX>::zeros();
            let mut b = SMatrix::<f64, NX, NU>::zeros();
            vi.linearize(&x, &u, &data, &mut a, &mut b)?;
            Ok((a, b))
        })
        .map_err(step_error)?;
    if !all_finite(a.iter()) || !all_finite(b.iter()) {
        return Err(non_finite_output("linearize", "(A, B)"));
    }
    let e = vi.embedding();
    Ok((
        Embedding::matrix_out(py, &a, e.x, e.x),
        Embedding::matrix_out(py, &b, e.x, e.u),
    ))
}

pub(crate) type Triple<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

pub(crate) fn second_order<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    z: &Bound<'py, PyAny>,
) -> PyResult<Triple<'py>> {
    let (x, u) = read_xu(vi, x, u)?;
    // Padding entries of z are 0, so z . f is the user's z . f.
    let e = vi.embedding();
    let z = e.x.read::<NX>("z", z)?;
    let (fxx, fxu, fuu) = py
        .detach(|| {
            let mut data = S::StageData::default();
            vi.step(&x, &u, &mut data)?;
            let mut fxx = SMatrix::<f64, NX, NX>::zeros();
            let mut fxu = SMatrix::<f64, NX, NU>::zeros();
            let mut fuu = SMatrix::<f64, NU, NU>::zeros();
            vi.second_order(&x, &u, &data, &z, &mut fxx, &mut fxu, &mut fuu)?;
            Ok((fxx, fxu, fuu))
        })
        .map_err(step_error)?;
    if !all_finite(fxx.iter().chain(fxu.iter()).chain(fuu.iter())) {
        return Err(non_finite_output("second_order", "(fxx, fxu, fuu)"));
    }
    Ok((
        Embedding::matrix_out(py, &fxx, e.x, e.x),
        Embedding::matrix_out(py, &fxu, e.x, e.u),
        Embedding::matrix_out(py, &fuu, e.u, e.u),
    ))
}

#[allow(non_snake_case)]
pub(crate) fn rollout<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x0: &Bound<'py, PyAny>,
    U: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let e = vi.embedding();
    let x0 = e.x.read::<NX>("x0", x0)?;
    vi.check_state("x0", &x0)?;
    let us = e.u.read_rows::<NU>("U", U, None)?;
    vi.check_inputs("U", &us)?;
    let mut xs = try_filled("U", us.len() + 1, x0)?;
    let mut data = try_filled("U", us.len(), S::StageData::default())?;
    let watched = Watched(vi.clone());
    interrupt::run(py, || {
        vi_core::system::rollout(&watched, &x0, &us, &mut xs, &mut data)
    })?
    .map_err(|(_, e)| step_error(e))?;
    Ok(e.x.rows_out(py, &xs))
}

fn del_residual<'py, S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    q_next: &Bound<'py, PyAny>,
    multipliers: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (x, u) = read_xu(vi, x, u)?;
    let r = vi.del_residual(&x, &u, q_next, multipliers)?;
    if !all_finite(r.iter()) {
        return Err(non_finite_output("del_residual", "residual"));
    }
    Ok(r.into_pyarray(py))
}

/// The integrator of `system` (a built-in system, a `FramesSystem` or an object with
/// `__craneopt_system__()`), or a `TypeError` naming it.
fn build(system: &Bound<'_, PyAny>, dt: f64) -> PyResult<AnyVI> {
    if let Ok(c) = system.cast::<PyPlanarCrane>() {
        return CraneVI::new(c.get().inner, dt)
            .map(AnyVI::Planar)
            .map_err(invalid_parameter);
    }
    if let Ok(c) = system.cast::<PySpatialCrane>() {
        return SpatialCraneVI::new(c.get().inner, dt)
            .map(AnyVI::Spatial)
            .map_err(invalid_parameter);
    }
    if let Some(f) = frames_system(system)? {
        return f.get().vi(dt);
    }
    Err(PyTypeError::new_err(format!(
        "system: must be a PlanarCrane, a SpatialCrane, a FramesSystem or an object with \
         __craneopt_system__() (a craneopt.frames.System), not {}",
        system
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

integrator_class!(
/// The midpoint variational integrator of a system, as the discrete system x' = f(x, u).
///
/// `system` is a built-in system (PlanarCrane, SpatialCrane), a FramesSystem, or any
/// object whose `__craneopt_system__()` returns a FramesSystem (a `craneopt.frames.System`;
/// `system` then returns that object, and pickling pickles it); the sizes follow it
/// (`nx`, `nu`, `state_names`, `input_names`). For the PlanarCrane: state
/// x = [xm, ym, xr, r, pxm, pym, vxr, vr] (configurations in m, discrete momenta of the
/// mass in kg m/s, kinematic velocities in m/s) and input u = [xr, r] at the next step (m);
/// for the SpatialCrane x = [xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr] and
/// u = [xr, yr, r]; for a frames system x = [q, p (dynamic), v (kinematic)] and
/// u = [force inputs, kinematic configurations at the next step]. Each step solves the
/// discrete Euler-Lagrange equations by Newton's method to `tolerance` (on the residual
/// norm, and on |h| for the constraints)
/// within `max_iterations` updates (at most 10000), or raises ConvergenceError. A result
/// that overflows float64 (absurdly large inputs) raises ConvergenceError too.
///
/// Immutable, so safe to share between threads (each call has its own scratch); pickles
/// and copies. `rollout` stops on Ctrl-C (KeyboardInterrupt) within about 0.1 s.
PyMidpointVI, "MidpointVI", {
    #[new]
    #[pyo3(
        signature = (system, dt, tolerance = Arg::of(1e-10), max_iterations = Arg::of(50)),
        text_signature = "(system, dt, tolerance=1e-10, max_iterations=50)"
    )]
    fn new(
        system: &Bound<'_, PyAny>,
        dt: Arg<f64>,
        tolerance: Arg<f64>,
        max_iterations: Arg<i128>,
    ) -> PyResult<Self> {
        guard(|| {
            let dt = real("dt", dt)?;
            let tolerance = real("tolerance", tolerance)?;
            let max_iterations = count("max_iterations", max_iterations, 1, MAX_NEWTON_ITERATIONS)?;
            let vi = build(system, dt)?;
            macro_rules! newton {
                ($v:expr) => {
                    $v.with_tolerance(tolerance)
                        .and_then(|v| v.with_constraint_tolerance(tolerance))
                        .and_then(|v| v.with_max_iterations(max_iterations))
                        .map(Model::wrap_vi)
                };
            }
            let inner = match vi {
                AnyVI::Planar(v) => newton!(v),
                AnyVI::Spatial(v) => newton!(v),
                AnyVI::FramesSmall(v) => newton!(v),
                AnyVI::FramesMedium(v) => newton!(v),
                AnyVI::FramesLarge(v) => newton!(v),
                // `build` makes midpoint VIs only.
                v @ (AnyVI::PlanarRk4(_)
                | AnyVI::PlanarEuler(_)
                | AnyVI::SpatialRk4(_)
                | AnyVI::SpatialEuler(_)) => Ok(v),
            }
            .map_err(invalid_parameter)?;
            Ok(Self {
                inner,
                system: system.clone().unbind(),
            })
        })
    }


    /// Newton tolerance on the DEL residual and on |h|.
    #[getter]
    fn tolerance(&self) -> f64 {
        self.inner.tolerance()
    }
    /// Maximum number of Newton updates per step.
    #[getter]
    fn max_iterations(&self) -> usize {
        self.inner.max_iterations()
    }


    /// One step and what its Newton solve found: (x_next (nx,), StepInfo).
    fn step_info<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, PyStepInfo)> {
        guard(|| with_vi!(&self.inner, |v| step_info(py, v, x, u)))
    }




    /// The DEL residual [F_d, h(q_next)] (nd + nc,) of the step from x (nx,) with input u
    /// (nu,), at a candidate dynamic configuration q_next (nd,) and multipliers (nc,).
    fn del_residual<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        q_next: &Bound<'py, PyAny>,
        multipliers: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            with_vi!(&self.inner, |v| del_residual(
                py,
                v,
                x,
                u,
                q_next,
                multipliers
            ))
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "MidpointVI({}, dt={}, tolerance={:e}, max_iterations={})",
            self.system.bind(py).repr()?,
            self.inner.dt(),
            self.inner.tolerance(),
            self.inner.max_iterations()
        ))
    }
});

impl PyMidpointVI {
    /// The constructor's arguments, for `__reduce__`.
    fn reduce_args<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let args = (
            self.system.clone_ref(py),
            self.inner.dt(),
            self.inner.tolerance(),
            self.inner.max_iterations(),
        );
        args.into_pyobject(py)
    }
}

/// `(nx, nu, nq)` of a model (the user's sizes).
pub(crate) fn dims<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    vi: &S,
) -> (usize, usize, usize) {
    let (nx, nu) = vi.embedding().dims::<NX, NU>();
    (nx, nu, vi.nq())
}

pub(crate) fn state_names<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'_>,
    vi: &S,
) -> PyResult<Py<PyTuple>> {
    names(py, &vi.state_names())
}

pub(crate) fn input_names<S: Model<NX, NU>, const NX: usize, const NU: usize>(
    py: Python<'_>,
    vi: &S,
) -> PyResult<Py<PyTuple>> {
    names(py, &vi.input_names())
}

//! `RK4` and `ExplicitEuler`: the explicit integrators of the planar crane in minimal
//! coordinates (`vi_core::integrators`) as discrete systems of the generic bindings.
//!
//! Their state is `x = [theta, omega, xr, r, vxr, vr]` (6) and their cost is the tracking
//! cost on the crane's output `y(x) = [xm, ym, xr, r, pxm, pym, vxr, vr]`
//! ([`OutputCost`]): `optimize` and `RecedingHorizonController` read `Q`, `Qf` as (8, 8)
//! weights and the reference rows as (N+1, 8) outputs, the same arrays as for the
//! `MidpointVI` of the crane. Limits apply to the integrator's own state (6,).

use nalgebra::SVector;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use vi_core::cost::OutputCost;
use vi_core::integrators::{
    ExplicitEuler, OutputMap, PLANAR_OUTPUT_NAMES, PLANAR_STATE_NAMES, Rk4,
};
use vi_core::pronto::StdClock;
use vi_core::rhc::RecedingHorizonController;
use vi_core::{KinematicMap, PlanarCrane};

use crate::controller::AnyRhc;
use crate::convert::{Arg, count, matrix_out, real, vector, vector_out};
use crate::embed::{Embedding, Slots, Weight};
use crate::errors::{guard, input_error, invalid_parameter};
use crate::integrators::{self as vi_bind, AnyVI, PyMidpointVI};
use crate::interrupt::Watched;
use crate::settings::reference_window;
use crate::systems::{Model, PyPlanarCrane, names, tracking_cost_from_state, tracking_weights};

/// The largest `substeps` of an explicit integrator.
pub const MAX_SUBSTEPS: usize = 10_000;

/// The integrator behind `vi` (a `MidpointVI`, `RK4` or `ExplicitEuler`), or a `TypeError`
/// naming `vi`.
pub fn integrator(vi: &Bound<'_, PyAny>) -> PyResult<AnyVI> {
    if let Ok(v) = vi.cast::<PyMidpointVI>() {
        return Ok(v.get().inner.clone());
    }
    if let Ok(v) = vi.cast::<PyRK4>() {
        return Ok(AnyVI::PlanarRk4(v.get().inner));
    }
    if let Ok(v) = vi.cast::<PyExplicitEuler>() {
        return Ok(AnyVI::PlanarEuler(v.get().inner));
    }
    Err(PyTypeError::new_err(format!(
        "vi: must be a MidpointVI, RK4 or ExplicitEuler, not {}",
        vi.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

/// The [`Model`] of an explicit planar integrator (`$variant` of [`AnyVI`] and [`AnyRhc`]).
macro_rules! explicit_model {
    ($ty:ty, $variant:ident) => {
        impl Model<6, 2> for $ty {
            fn nq(&self) -> usize {
                3
            }
            fn state_names(&self) -> Vec<String> {
                PLANAR_STATE_NAMES.iter().map(|s| s.to_string()).collect()
            }
            fn input_names(&self) -> Vec<String> {
                ["xr", "r"].iter().map(|s| s.to_string()).collect()
            }
            fn state_domain_message(&self, x: &SVector<f64, 6>) -> String {
                format!("string length r = x[3] must be > 0, got {}", x[3])
            }
            fn input_domain_message(&self, u: &SVector<f64, 2>) -> String {
                format!("string length r = u[1] must be > 0, got {}", u[1])
            }
            /// No constraint: no multipliers.
            fn multipliers(&self, _data: &()) -> Vec<f64> {
                Vec::new()
            }
            /// No Newton solve.
            fn newton_summary(_data: &()) -> (usize, f64) {
                (0, 0.0)
            }
            fn del_residual(
                &self,
                _x: &SVector<f64, 6>,
                _u: &SVector<f64, 2>,
                _q_next: &Bound<'_, PyAny>,
                _multipliers: &Bound<'_, PyAny>,
            ) -> PyResult<Vec<f64>> {
                Err(PyTypeError::new_err(
                    "del_residual: an explicit integrator has no discrete Euler-Lagrange equations",
                ))
            }
            fn kinematics(&self) -> KinematicMap<2> {
                KinematicMap {
                    dt: self.dt(),
                    index: [2, 3],
                }
            }

            type Cost = OutputCost<$ty, 6, 8, 2>;
            fn read_cost(
                &self,
                q: &Bound<'_, PyAny>,
                r: &Bound<'_, PyAny>,
                qf: Option<&Bound<'_, PyAny>>,
                n: usize,
            ) -> PyResult<Self::Cost> {
                let id = Slots::IDENTITY;
                let q = Embedding::weight::<8>("Q", q, id, Weight::Semidefinite)?;
                let r = Embedding::weight::<2>("R", r, id, Weight::Definite)?;
                let qf = match qf {
                    Some(m) => Embedding::weight::<8>("Qf", m, id, Weight::Semidefinite)?,
                    None => q,
                };
                OutputCost::with_weights(*self, q, r, qf, n).map_err(input_error)
            }
            fn read_reference(
                &self,
                x_ref: &Bound<'_, PyAny>,
                u_ref: &Bound<'_, PyAny>,
                n: Option<usize>,
                names: (&str, &str),
            ) -> PyResult<(Vec<SVector<f64, 8>>, Vec<SVector<f64, 2>>)> {
                reference_window::<8, 2>(Embedding::IDENTITY, x_ref, u_ref, n, names)
            }
            fn cost_weights(cost: &Self::Cost) -> [Vec<f64>; 3] {
                tracking_weights(cost.tracking())
            }
            fn cost_from_state(&self, d: &Bound<'_, PyDict>, n: usize) -> PyResult<Self::Cost> {
                Ok(OutputCost::new(
                    *self,
                    tracking_cost_from_state::<8, 2>(d, n)?,
                ))
            }
            fn wrap_rhc(
                c: RecedingHorizonController<Watched<Self>, 6, 2, StdClock, Self::Cost>,
            ) -> AnyRhc {
                AnyRhc::$variant(c)
            }
            fn wrap_vi(self) -> AnyVI {
                AnyVI::$variant(self)
            }
        }
    };
}

explicit_model!(Rk4, PlanarRk4);
explicit_model!(ExplicitEuler, PlanarEuler);

/// The planar crane of `system`, or a `TypeError` naming it.
fn planar_crane(system: &Bound<'_, PyAny>) -> PyResult<PlanarCrane> {
    system
        .cast::<PyPlanarCrane>()
        .map(|c| c.get().inner)
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "system: must be a PlanarCrane, not {}",
                system
                    .get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })
}

/// A state `x` (6,) read and checked (argument `name`).
fn state<S: Model<6, 2>>(vi: &S, name: &str, x: &Bound<'_, PyAny>) -> PyResult<SVector<f64, 6>> {
    let x = vector::<6>(name, x)?;
    vi.check_state(name, &x)?;
    Ok(x)
}

/// An explicit integrator's Python class.
macro_rules! explicit_class {
    ($(#[$doc:meta])* $py:ident, $name:literal, $ty:ty) => {
        $(#[$doc])*
        #[pyclass(name = $name, module = "craneopt._core", frozen)]
        pub struct $py {
            /// The core integrator.
            pub inner: $ty,
            system: Py<PyAny>,
        }

        #[pymethods]
        impl $py {
            #[new]
            #[pyo3(
                signature = (system, dt, substeps = Arg::of(1)),
                text_signature = "(system, dt, substeps=1)"
            )]
            fn new(system: &Bound<'_, PyAny>, dt: Arg<f64>, substeps: Arg<i128>) -> PyResult<Self> {
                guard(|| {
                    let crane = planar_crane(system)?;
                    let dt = real("dt", dt)?;
                    let substeps = count("substeps", substeps, 1, MAX_SUBSTEPS)?;
                    let inner = <$ty>::new(crane, dt, substeps).map_err(invalid_parameter)?;
                    Ok(Self {
                        inner,
                        system: system.clone().unbind(),
                    })
                })
            }

            fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
                guard(|| {
                    let s = slf.get();
                    let args = (s.system.clone_ref(slf.py()), s.inner.dt(), s.inner.substeps());
                    (slf.as_any().get_type(), args).into_pyobject(slf.py())
                })
            }

            /// The mechanical system integrated (a PlanarCrane).
            #[getter]
            fn system(&self, py: Python<'_>) -> Py<PyAny> {
                self.system.clone_ref(py)
            }
            /// The period (s): one step covers dt, split into `substeps` scheme steps.
            #[getter]
            fn dt(&self) -> f64 {
                self.inner.dt()
            }
            /// Scheme steps per period.
            #[getter]
            fn substeps(&self) -> usize {
                self.inner.substeps()
            }
            /// State dimension (6).
            #[getter]
            fn nx(&self) -> usize {
                6
            }
            /// Input dimension (2).
            #[getter]
            fn nu(&self) -> usize {
                2
            }
            /// Configuration dimension (3: theta, xr, r).
            #[getter]
            fn nq(&self) -> usize {
                3
            }
            /// Output dimension (8): the crane's tracking output.
            #[getter]
            fn ny(&self) -> usize {
                8
            }
            /// Names of the state components: theta, omega, xr, r, vxr, vr.
            #[getter]
            fn state_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &PLANAR_STATE_NAMES)
            }
            /// Names of the input components: xr, r.
            #[getter]
            fn input_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &["xr", "r"])
            }
            /// Names of the output components: xm, ym, xr, r, pxm, pym, vxr, vr.
            #[getter]
            fn output_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &PLANAR_OUTPUT_NAMES)
            }

            /// x_next (6,) = f(x, u): one period from state x (6,) with input u (2,).
            fn step<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                guard(|| vi_bind::step(py, &self.inner, x, u))
            }
            /// (A (6, 6), B (6, 2)): the exact Jacobians of step at (x, u).
            fn linearize<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
                guard(|| vi_bind::linearize(py, &self.inner, x, u))
            }
            /// (fxx (6, 6), fxu (6, 2), fuu (2, 2)): the exact Hessians of z . step(x, u)
            /// for z (6,).
            fn second_order<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
                z: &Bound<'py, PyAny>,
            ) -> PyResult<(
                Bound<'py, PyArray2<f64>>,
                Bound<'py, PyArray2<f64>>,
                Bound<'py, PyArray2<f64>>,
            )> {
                guard(|| vi_bind::second_order(py, &self.inner, x, u, z))
            }
            /// X (N+1, 6): the rollout of the inputs U (N, 2) from x0 (6,).
            #[allow(non_snake_case)]
            fn rollout<'py>(
                &self,
                py: Python<'py>,
                x0: &Bound<'py, PyAny>,
                U: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                guard(|| vi_bind::rollout(py, &self.inner, x0, U))
            }
            /// y (8,) = [xm, ym, xr, r, pxm, pym, vxr, vr]: the crane's tracking output of
            /// state x (6,) (mass position in m, its momentum m (dxm/dt, dym/dt) in kg m/s
            /// at t_k-, the kinematic configuration and velocities).
            fn output<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                guard(|| {
                    let x = state(&self.inner, "x", x)?;
                    Ok(vector_out(py, &self.inner.output(&x)))
                })
            }
            /// dy/dx (8, 6): the Jacobian of `output` at x (6,).
            fn output_jacobian<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                guard(|| {
                    let x = state(&self.inner, "x", x)?;
                    Ok(matrix_out(py, &self.inner.output_jacobian(&x)))
                })
            }
            /// The minimal state x (6,) of a crane state y (8,) in the tracking layout (a
            /// MidpointVI state, or the continuous plant's with its momentum m v):
            /// theta = atan2(xm - xr, h0 - ym), omega from the mass velocity normal to the
            /// string, the kinematic components copied. The inverse of `output` on its
            /// image; the string length is y[3] (must be > 0).
            fn state_from_output<'py>(
                &self,
                py: Python<'py>,
                y: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                guard(|| {
                    let y = vector::<8>("y", y)?;
                    if y[3] <= 0.0 {
                        return Err(crate::errors::value_error(
                            "y",
                            format!("string length r = y[3] must be > 0, got {}", y[3]),
                        ));
                    }
                    Ok(vector_out(py, &self.inner.state_from_output(&y)))
                })
            }

            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                Ok(format!(
                    "{}({}, dt={}, substeps={})",
                    $name,
                    self.system.bind(py).repr()?,
                    self.inner.dt(),
                    self.inner.substeps()
                ))
            }
        }
    };
}

explicit_class!(
    /// The classical fourth-order Runge-Kutta integrator of the PlanarCrane in minimal
    /// coordinates, as the discrete system x' = f(x, u).
    ///
    /// State x = [theta, omega, xr, r, vxr, vr] (6): the string angle from the downward
    /// vertical (rad) and its rate (rad/s), both left limits at t_k, the robot position and
    /// string length (m), and the kinematic velocities of the period just ended (m/s).
    /// Input u = [xr, r] at the next step (m), linear in time over a period, as for the
    /// MidpointVI. A step applies the jump of omega at t_k (the mass velocity normal to the
    /// string is continuous) and then `substeps` RK4 steps of the continuous equation of
    /// motion; `linearize` and `second_order` are exact. `optimize`,
    /// `RecedingHorizonController` and the simulation use the tracking cost on `output(x)`
    /// (8,), with the same Q, R (8, 8), (2, 2) and reference rows (N+1, 8) as the
    /// MidpointVI; `Limits` apply to this state (6,).
    ///
    /// Immutable; pickles and copies.
    PyRK4, "RK4", Rk4
);

explicit_class!(
    /// The forward Euler integrator of the PlanarCrane in minimal coordinates, as the
    /// discrete system x' = f(x, u): the same state, input, output and cost as RK4, with
    /// `substeps` forward Euler steps per period (first order).
    ///
    /// Immutable; pickles and copies.
    PyExplicitEuler, "ExplicitEuler", ExplicitEuler
);

//! `RK4` and `ExplicitEuler`: the explicit integrators of the cranes in minimal coordinates
//! (`vi_core::integrators`) as discrete systems of the generic bindings.
//!
//! Planar crane: state `x = [theta, omega, xr, r, vxr, vr]` (6), input `[xr, r]`, output
//! `y(x) = [xm, ym, xr, r, pxm, pym, vxr, vr]` (8). Spatial crane: state
//! `x = [a, b, wa, wb, xr, yr, r, vxr, vyr, vr]` (10), input `[xr, yr, r]`, output
//! `[xm, ym, zm, xr, yr, r, pxm, pym, pzm, vxr, vyr, vr]` (12). The cost is the tracking
//! cost on the output ([`OutputCost`]): `optimize` and `RecedingHorizonController` read
//! `Q`, `Qf` as (ny, ny) weights and the reference rows as (N+1, ny) outputs, the same
//! arrays as for the crane's `MidpointVI`. Limits apply to the integrator's own state.
//!
//! The Python surface every integrator class shares (pickling, `system`, `dt`, the sizes
//! and names, `step`, `linearize`, `second_order`, `rollout`) is written once, in
//! [`crate::integrator_class!`].

use nalgebra::SVector;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use vi_core::cost::OutputCost;
use vi_core::integrators::{
    ExplicitEuler, ExplicitRk, ExplicitScheme, OutputMap, PLANAR_OUTPUT_NAMES, PLANAR_STATE_NAMES,
    Rk4, SPATIAL_OUTPUT_NAMES, SPATIAL_STATE_NAMES,
};
use vi_core::pronto::StdClock;
use vi_core::rhc::RecedingHorizonController;
use vi_core::{KinematicMap, PlanarCrane, SpatialCrane};

use crate::controller::AnyRhc;
use crate::convert::{Arg, count, matrix_out, real, vector, vector_out};
use crate::embed::{Embedding, Slots, Weight};
use crate::errors::{CraneoptError, guard, input_error, invalid_parameter, value_error};
use crate::integrators::{AnyVI, PyMidpointVI};
use crate::interrupt::Watched;
use crate::settings::reference_window;
use crate::systems::{
    Model, PyPlanarCrane, PySpatialCrane, names, tracking_cost_from_state, tracking_weights,
};

/// The largest `substeps` of an explicit integrator.
pub const MAX_SUBSTEPS: usize = 10_000;

/// The integrator behind `vi` (a `MidpointVI`, `RK4` or `ExplicitEuler`), or a `TypeError`
/// naming `vi`.
pub fn integrator(vi: &Bound<'_, PyAny>) -> PyResult<AnyVI> {
    if let Ok(v) = vi.cast::<PyMidpointVI>() {
        return Ok(v.get().inner.clone());
    }
    if let Ok(v) = vi.cast::<PyRK4>() {
        return Ok(v.get().inner.clone());
    }
    if let Ok(v) = vi.cast::<PyExplicitEuler>() {
        return Ok(v.get().inner.clone());
    }
    Err(PyTypeError::new_err(format!(
        "vi: must be a MidpointVI, RK4 or ExplicitEuler, not {}",
        type_name(vi)
    )))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default()
}

/// What the bindings need of an explicit crane integrator beyond [`Model`]: its sizes,
/// names and the inverse of its output.
pub trait MinimalModel<const NX: usize, const NU: usize, const NY: usize>:
    Model<NX, NU> + OutputMap<NX, NY>
{
    /// The output names.
    const OUTPUT_NAMES: &'static [&'static str];
    /// The input names.
    const INPUT_NAMES: &'static [&'static str];
    /// The number of dynamic coordinates (the string angles).
    const ND: usize;
    /// The index of the string length `r` in the output.
    const OUTPUT_R: usize;
    /// The minimal state of a crane state in the output's layout.
    fn minimal_state(&self, y: &SVector<f64, NY>) -> SVector<f64, NX>;
    /// The scheme steps per period.
    fn substep_count(&self) -> usize;
    /// The indices of the configurations `[angles, kinematic]` in the state.
    fn configuration_indices() -> Vec<usize> {
        let nk = Self::INPUT_NAMES.len();
        (0..Self::ND)
            .chain(2 * Self::ND..2 * Self::ND + nk)
            .collect()
    }
}

/// The [`Model`] and [`MinimalModel`] of an explicit integrator `$ty` of a crane
/// (`$variant` of [`AnyVI`] and [`AnyRhc`]).
macro_rules! explicit_model {
    ($ty:ty, $variant:ident, $nx:literal, $nu:literal, $ny:literal, $nd:literal,
     $states:expr, $outputs:expr, $inputs:expr) => {
        impl Model<$nx, $nu> for $ty {
            fn nq(&self) -> usize {
                $nd + $nu
            }
            fn state_names(&self) -> Vec<String> {
                $states.iter().map(|s| s.to_string()).collect()
            }
            fn input_names(&self) -> Vec<String> {
                $inputs.iter().map(|s| s.to_string()).collect()
            }
            fn state_domain_message(&self, x: &SVector<f64, $nx>) -> String {
                let r = 2 * $nd + $nu - 1;
                if $nd == 2 && (x[1].is_nan() || x[1].abs() >= std::f64::consts::FRAC_PI_2) {
                    format!(
                        "string angle b = x[1] must satisfy |b| < pi/2 (the chart's domain), got {}",
                        x[1]
                    )
                } else {
                    format!("string length r = x[{r}] must be > 0, got {}", x[r])
                }
            }
            fn input_domain_message(&self, u: &SVector<f64, $nu>) -> String {
                format!(
                    "string length r = u[{}] must be > 0, got {}",
                    $nu - 1,
                    u[$nu - 1]
                )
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
                _x: &SVector<f64, $nx>,
                _u: &SVector<f64, $nu>,
                _q_next: &Bound<'_, PyAny>,
                _multipliers: &Bound<'_, PyAny>,
            ) -> PyResult<Vec<f64>> {
                Err(PyTypeError::new_err(
                    "del_residual: an explicit integrator has no discrete Euler-Lagrange equations",
                ))
            }
            fn kinematics(&self) -> KinematicMap<$nu> {
                KinematicMap {
                    dt: self.dt(),
                    index: std::array::from_fn(|i| 2 * $nd + i),
                }
            }

            type Cost = OutputCost<$ty, $nx, $ny, $nu>;
            fn read_cost(
                &self,
                q: &Bound<'_, PyAny>,
                r: &Bound<'_, PyAny>,
                qf: Option<&Bound<'_, PyAny>>,
                n: usize,
            ) -> PyResult<Self::Cost> {
                let id = Slots::IDENTITY;
                let q = Embedding::weight::<$ny>("Q", q, id, Weight::Semidefinite)?;
                let r = Embedding::weight::<$nu>("R", r, id, Weight::Definite)?;
                let qf = match qf {
                    Some(m) => Embedding::weight::<$ny>("Qf", m, id, Weight::Semidefinite)?,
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
            ) -> PyResult<(Vec<SVector<f64, $ny>>, Vec<SVector<f64, $nu>>)> {
                reference_window::<$ny, $nu>(Embedding::IDENTITY, x_ref, u_ref, n, names)
            }
            fn cost_weights(cost: &Self::Cost) -> [Vec<f64>; 3] {
                tracking_weights(cost.tracking())
            }
            fn cost_from_state(&self, d: &Bound<'_, PyDict>, n: usize) -> PyResult<Self::Cost> {
                Ok(OutputCost::new(
                    *self,
                    tracking_cost_from_state::<$ny, $nu>(d, n)?,
                ))
            }
            fn wrap_rhc(
                c: RecedingHorizonController<Watched<Self>, $nx, $nu, StdClock, Self::Cost>,
            ) -> AnyRhc {
                AnyRhc::$variant(c)
            }
            fn wrap_vi(self) -> AnyVI {
                AnyVI::$variant(self)
            }
        }

        impl MinimalModel<$nx, $nu, $ny> for $ty {
            const OUTPUT_NAMES: &'static [&'static str] = &$outputs;
            const INPUT_NAMES: &'static [&'static str] = &$inputs;
            const ND: usize = $nd;
            const OUTPUT_R: usize = $ny / 2 - 1;
            fn minimal_state(&self, y: &SVector<f64, $ny>) -> SVector<f64, $nx> {
                self.state_from_output(y)
            }
            fn substep_count(&self) -> usize {
                self.substeps()
            }
        }
    };
}

explicit_model!(
    Rk4,
    PlanarRk4,
    6,
    2,
    8,
    1,
    PLANAR_STATE_NAMES,
    PLANAR_OUTPUT_NAMES,
    ["xr", "r"]
);
explicit_model!(
    ExplicitEuler,
    PlanarEuler,
    6,
    2,
    8,
    1,
    PLANAR_STATE_NAMES,
    PLANAR_OUTPUT_NAMES,
    ["xr", "r"]
);
explicit_model!(
    Rk4<SpatialCrane>,
    SpatialRk4,
    10,
    3,
    12,
    2,
    SPATIAL_STATE_NAMES,
    SPATIAL_OUTPUT_NAMES,
    ["xr", "yr", "r"]
);
explicit_model!(
    ExplicitEuler<SpatialCrane>,
    SpatialEuler,
    10,
    3,
    12,
    2,
    SPATIAL_STATE_NAMES,
    SPATIAL_OUTPUT_NAMES,
    ["xr", "yr", "r"]
);

/// The explicit integrator `S` of `system` (a PlanarCrane or a SpatialCrane), or a
/// `TypeError` naming `system` (the other systems have no minimal-coordinate model).
fn build<S: ExplicitScheme>(system: &Bound<'_, PyAny>, dt: f64, substeps: usize) -> PyResult<AnyVI>
where
    ExplicitRk<S, PlanarCrane>: Model<6, 2>,
    ExplicitRk<S, SpatialCrane>: Model<10, 3>,
{
    if let Ok(c) = system.cast::<PyPlanarCrane>() {
        return ExplicitRk::<S, PlanarCrane>::new(c.get().inner, dt, substeps)
            .map(Model::wrap_vi)
            .map_err(invalid_parameter);
    }
    if let Ok(c) = system.cast::<PySpatialCrane>() {
        return ExplicitRk::<S, SpatialCrane>::new(c.get().inner, dt, substeps)
            .map(Model::wrap_vi)
            .map_err(invalid_parameter);
    }
    Err(PyTypeError::new_err(format!(
        "system: the explicit integrators have a minimal-coordinate model of the built-in \
         cranes only (PlanarCrane, SpatialCrane), not of a {} (use MidpointVI)",
        type_name(system)
    )))
}

/// Evaluates `$body` with `$v` bound to the explicit integrator inside an [`AnyVI`]
/// (compiled once per crane and scheme); `CraneoptError` for a midpoint VI, which an
/// explicit class never holds.
macro_rules! with_explicit {
    ($vi:expr, |$v:ident| $body:expr) => {
        match $vi {
            AnyVI::PlanarRk4($v) => $body,
            AnyVI::PlanarEuler($v) => $body,
            AnyVI::SpatialRk4($v) => $body,
            AnyVI::SpatialEuler($v) => $body,
            _ => Err(CraneoptError::new_err(
                "internal error (please report it): an explicit integrator holds a midpoint VI",
            )),
        }
    };
}

fn output<'py, S: MinimalModel<NX, NU, NY>, const NX: usize, const NU: usize, const NY: usize>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = vector::<NX>("x", x)?;
    vi.check_state("x", &x)?;
    Ok(vector_out(py, &vi.output(&x)))
}

fn output_jacobian<
    'py,
    S: MinimalModel<NX, NU, NY>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
>(
    py: Python<'py>,
    vi: &S,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let x = vector::<NX>("x", x)?;
    vi.check_state("x", &x)?;
    Ok(matrix_out(py, &vi.output_jacobian(&x)))
}

fn state_from_output<
    'py,
    S: MinimalModel<NX, NU, NY>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
>(
    py: Python<'py>,
    vi: &S,
    y: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let y = vector::<NY>("y", y)?;
    let r = S::OUTPUT_R;
    if y[r].is_nan() || y[r] <= 0.0 {
        return Err(value_error(
            "y",
            format!("string length r = y[{r}] must be > 0, got {}", y[r]),
        ));
    }
    Ok(vector_out(py, &vi.minimal_state(&y)))
}

fn output_names<S: MinimalModel<NX, NU, NY>, const NX: usize, const NU: usize, const NY: usize>(
    py: Python<'_>,
    _vi: &S,
) -> PyResult<Py<PyTuple>> {
    names(py, S::OUTPUT_NAMES)
}

fn info<S: MinimalModel<NX, NU, NY>, const NX: usize, const NU: usize, const NY: usize>(
    vi: &S,
) -> PyResult<(usize, usize, usize, Vec<usize>)> {
    Ok((vi.substep_count(), NY, S::ND, S::configuration_indices()))
}

/// An explicit integrator's Python class over the scheme `$scheme`.
macro_rules! explicit_class {
    ($(#[$doc:meta])* $py:ident, $name:literal, $scheme:ty) => {
        $crate::integrator_class!(
            $(#[$doc])*
            $py, $name, {
                #[new]
                #[pyo3(
                    signature = (system, dt, substeps = Arg::of(1)),
                    text_signature = "(system, dt, substeps=1)"
                )]
                fn new(
                    system: &Bound<'_, PyAny>,
                    dt: Arg<f64>,
                    substeps: Arg<i128>,
                ) -> PyResult<Self> {
                    guard(|| {
                        let dt = real("dt", dt)?;
                        let substeps = count("substeps", substeps, 1, MAX_SUBSTEPS)?;
                        let inner = build::<$scheme>(system, dt, substeps)?;
                        Ok(Self {
                            inner,
                            system: system.clone().unbind(),
                        })
                    })
                }
                /// Scheme steps per period.
                #[getter]
                fn substeps(&self) -> PyResult<usize> {
                    with_explicit!(&self.inner, |v| info(v).map(|i| i.0))
                }
                /// Output dimension: the crane's tracking output (8 planar, 12 spatial).
                #[getter]
                fn ny(&self) -> PyResult<usize> {
                    with_explicit!(&self.inner, |v| info(v).map(|i| i.1))
                }
                /// Number of dynamic coordinates: the string angles (1 planar, 2 spatial).
                #[getter]
                fn nd(&self) -> PyResult<usize> {
                    with_explicit!(&self.inner, |v| info(v).map(|i| i.2))
                }
                /// Indices of the configurations (the angles, then the kinematic
                /// configurations) in the state: (0, 2, 3) planar, (0, 1, 4, 5, 6) spatial.
                #[getter]
                fn configuration_indices(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                    let idx = with_explicit!(&self.inner, |v| info(v).map(|i| i.3))?;
                    Ok(PyTuple::new(py, idx)?.unbind())
                }
                /// Names of the output components (the crane's MidpointVI state).
                #[getter]
                fn output_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
                    with_explicit!(&self.inner, |v| output_names(py, v))
                }
                /// y (ny,): the crane's tracking output of state x (nx,): the mass
                /// position (m), its momentum m dp/dt (kg m/s) at t_k-, the kinematic
                /// configuration and velocities (the MidpointVI's state layout).
                fn output<'py>(
                    &self,
                    py: Python<'py>,
                    x: &Bound<'py, PyAny>,
                ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                    guard(|| with_explicit!(&self.inner, |v| output(py, v, x)))
                }
                /// dy/dx (ny, nx): the Jacobian of `output` at x (nx,).
                fn output_jacobian<'py>(
                    &self,
                    py: Python<'py>,
                    x: &Bound<'py, PyAny>,
                ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                    guard(|| with_explicit!(&self.inner, |v| output_jacobian(py, v, x)))
                }
                /// The minimal state x (nx,) of a crane state y (ny,) in the output's
                /// layout (a MidpointVI state, or the continuous plant's with its momentum
                /// m v): the angles of the string direction from the mass position, their
                /// rates from the mass velocity normal to the string, the kinematic
                /// components copied. The inverse of `output` on its image; the string
                /// length is the kinematic r of y (must be > 0).
                fn state_from_output<'py>(
                    &self,
                    py: Python<'py>,
                    y: &Bound<'py, PyAny>,
                ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                    guard(|| with_explicit!(&self.inner, |v| state_from_output(py, v, y)))
                }
                fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                    Ok(format!(
                        "{}({}, dt={}, substeps={})",
                        $name,
                        self.system.bind(py).repr()?,
                        self.dt(),
                        self.substeps()?
                    ))
                }
            }
        );

        impl $py {
            /// The constructor's arguments, for `__reduce__`.
            fn reduce_args<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
                let args = (self.system.clone_ref(py), self.dt(), self.substeps()?);
                args.into_pyobject(py)
            }
        }
    };
}

explicit_class!(
    /// The classical fourth-order Runge-Kutta integrator of a crane (PlanarCrane or
    /// SpatialCrane) in minimal coordinates, as the discrete system x' = f(x, u).
    ///
    /// PlanarCrane: state x = [theta, omega, xr, r, vxr, vr] (6), the string angle from
    /// the downward vertical (rad) and its rate (rad/s), both left limits at t_k, the robot
    /// position and string length (m), and the kinematic velocities of the period just
    /// ended (m/s); input u = [xr, r]. SpatialCrane: state
    /// x = [a, b, wa, wb, xr, yr, r, vxr, vyr, vr] (10), the string direction
    /// (sin a cos b, sin b, -cos a cos b) (z up) and its rates; input u = [xr, yr, r]
    /// (|b| < pi/2). The input is the kinematic configuration at the next step (m), linear
    /// in time over a period, as for the MidpointVI. A step applies the jump of the rates
    /// at t_k (the mass velocity normal to the string is continuous) and then `substeps`
    /// RK4 steps of the continuous equations of motion; `linearize` and `second_order` are
    /// exact. `optimize`, `RecedingHorizonController` and the simulation use the tracking
    /// cost on `output(x)` (ny,), with the same Q (ny, ny), R (nu, nu) and reference rows
    /// (N+1, ny) as the crane's MidpointVI; `Limits` apply to this state (nx,).
    ///
    /// Immutable; pickles and copies.
    PyRK4, "RK4", vi_core::integrators::Rk4Scheme
);

explicit_class!(
    /// The forward Euler integrator of a crane (PlanarCrane or SpatialCrane) in minimal
    /// coordinates, as the discrete system x' = f(x, u): the same state, input, output and
    /// cost as RK4, with `substeps` forward Euler steps per period (first order).
    ///
    /// Immutable; pickles and copies.
    PyExplicitEuler, "ExplicitEuler", vi_core::integrators::EulerScheme
);

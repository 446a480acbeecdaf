//! `PlanarCrane` and its `MidpointVI` (the discrete system x' = f(x, u)).

use nalgebra::{SMatrix, SVector};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use vi_core::{CraneVI, DiscreteSystem, MidpointStageData, PlanarCrane};

use crate::convert::{
    Arg, all_finite, count, matrix_out, real, try_filled, vector, vector_out, vectors, vectors_out,
};
use crate::errors::{guard, invalid_parameter, non_finite_output, step_error, value_error};
use crate::interrupt::{self, Watched};
use crate::{NU, NX};

/// The largest `max_iterations` of a `MidpointVI` (Newton updates per step).
pub const MAX_NEWTON_ITERATIONS: usize = 10_000;

/// State names of the planar crane (configurations, then momenta / kinematic velocities).
pub const PLANAR_STATE_NAMES: [&str; NX] = ["xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"];
/// Input names of the planar crane.
pub const PLANAR_INPUT_NAMES: [&str; NU] = ["xr", "r"];

/// Per-stage data of the crane VI.
pub type CraneStageData = <CraneVI as DiscreteSystem<NX, NU>>::StageData;

/// A point mass on a string hung from a robot that moves along a horizontal rail.
///
/// Configurations q = (xm, ym, xr, r): the mass position (m, dynamic), the robot position
/// and the string length (m, kinematic: set directly by the inputs). The robot rail is at
/// height `robot_height` (m); gravity (m/s^2) pulls along -y; `damping` (N s/m) is a
/// viscous force on the mass velocity.
///
/// Immutable, so safe to share between threads; pickles and copies.
#[pyclass(name = "PlanarCrane", module = "craneopt._core", frozen)]
#[derive(Clone)]
pub struct PyPlanarCrane {
    pub inner: PlanarCrane,
}

#[pymethods]
impl PyPlanarCrane {
    #[new]
    #[pyo3(
        signature = (mass = Arg::of(0.1244), gravity = Arg::of(9.81), damping = Arg::of(0.05), robot_height = Arg::of(1.0)),
        text_signature = "(mass=0.1244, gravity=9.81, damping=0.05, robot_height=1.0)"
    )]
    fn new(
        mass: Arg<f64>,
        gravity: Arg<f64>,
        damping: Arg<f64>,
        robot_height: Arg<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let inner = PlanarCrane::new(
                real("mass", mass)?,
                real("gravity", gravity)?,
                real("damping", damping)?,
                real("robot_height", robot_height)?,
            )
            .map_err(invalid_parameter)?;
            Ok(Self { inner })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let c = &slf.get().inner;
            let args = (c.mass(), c.gravity(), c.damping(), c.robot_height());
            (slf.as_any().get_type(), args).into_pyobject(slf.py())
        })
    }

    /// Mass of the suspended load (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }
    /// Gravitational acceleration (m/s^2), acting along -y.
    #[getter]
    fn gravity(&self) -> f64 {
        self.inner.gravity()
    }
    /// Viscous damping coefficient on the mass velocity (N s/m).
    #[getter]
    fn damping(&self) -> f64 {
        self.inner.damping()
    }
    /// Height of the robot's rail (m).
    #[getter]
    fn robot_height(&self) -> f64 {
        self.inner.robot_height()
    }
    /// State dimension (8).
    #[classattr]
    fn nx() -> usize {
        NX
    }
    /// Input dimension (2).
    #[classattr]
    fn nu() -> usize {
        NU
    }
    /// Configuration dimension (4).
    #[classattr]
    fn nq() -> usize {
        PLANAR_STATE_NAMES.len() / 2
    }
    /// Names of the state components, in order.
    #[classattr]
    fn state_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        Ok(PyTuple::new(py, PLANAR_STATE_NAMES)?.unbind())
    }
    /// Names of the input components, in order.
    #[classattr]
    fn input_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        Ok(PyTuple::new(py, PLANAR_INPUT_NAMES)?.unbind())
    }

    fn __repr__(&self) -> String {
        format!(
            "PlanarCrane(mass={}, gravity={}, damping={}, robot_height={})",
            self.inner.mass(),
            self.inner.gravity(),
            self.inner.damping(),
            self.inner.robot_height()
        )
    }
}

/// What one DEL Newton solve found: the constraint multipliers, the Newton updates taken
/// and the final residual norm. Immutable; pickles and copies.
#[pyclass(name = "StepInfo", module = "craneopt._core", frozen)]
pub struct PyStepInfo {
    multipliers: SVector<f64, 1>,
    #[pyo3(get)]
    iterations: usize,
    #[pyo3(get)]
    residual: f64,
}

#[pymethods]
impl PyStepInfo {
    /// Constraint multipliers λ_k of the step, shape (1,).
    #[getter]
    fn multipliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_out(py, &self.multipliers)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let s = slf.get();
            let state = (s.multipliers[0], s.iterations, s.residual);
            (slf.as_any().get_type().getattr("_from_state")?, (state,)).into_pyobject(slf.py())
        })
    }
    /// Rebuilds a StepInfo from `__reduce__`'s state (for pickle).
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: (f64, usize, f64)) -> Self {
        Self {
            multipliers: SVector::<f64, 1>::new(state.0),
            iterations: state.1,
            residual: state.2,
        }
    }
    fn __repr__(&self) -> String {
        format!(
            "StepInfo(multipliers=[{:e}], iterations={}, residual={:e})",
            self.multipliers[0], self.iterations, self.residual
        )
    }
}

/// The midpoint variational integrator of a crane, as the discrete system x' = f(x, u).
///
/// State x = [xm, ym, xr, r, pxm, pym, vxr, vr] (configurations in m, discrete momenta of
/// the mass in kg m/s, kinematic velocities in m/s); input u = [xr, r] at the next step (m).
/// Each step solves the discrete Euler-Lagrange equations by Newton's method to `tolerance`
/// (on the residual norm, and on |h| for the string constraint) within `max_iterations`
/// updates (at most 10000), or raises ConvergenceError. A result that overflows float64
/// (absurdly large inputs) raises ConvergenceError too.
///
/// Immutable, so safe to share between threads (each call has its own scratch); pickles
/// and copies. `rollout` stops on Ctrl-C (KeyboardInterrupt) within about 0.1 s.
#[pyclass(name = "MidpointVI", module = "craneopt._core", frozen)]
pub struct PyMidpointVI {
    pub inner: CraneVI,
    system: Py<PyPlanarCrane>,
}

/// Checks that the string length in state component 3 / input component 1 is positive.
pub fn check_state(name: &str, x: &SVector<f64, NX>) -> PyResult<()> {
    if x[3] <= 0.0 {
        return Err(value_error(
            name,
            format!("string length r = x[3] must be > 0, got {}", x[3]),
        ));
    }
    Ok(())
}

/// Checks that the string length of an input is positive.
pub fn check_input(name: &str, u: &SVector<f64, NU>) -> PyResult<()> {
    if u[1] <= 0.0 {
        return Err(value_error(
            name,
            format!("string length r = u[1] must be > 0, got {}", u[1]),
        ));
    }
    Ok(())
}

impl PyMidpointVI {
    fn read_xu(
        x: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
    ) -> PyResult<(SVector<f64, NX>, SVector<f64, NU>)> {
        let x = vector::<NX>("x", x)?;
        check_state("x", &x)?;
        let u = vector::<NU>("u", u)?;
        check_input("u", &u)?;
        Ok((x, u))
    }

    fn solve(
        &self,
        py: Python<'_>,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> PyResult<(SVector<f64, NX>, CraneStageData)> {
        let vi = self.inner;
        let (xn, data) = py
            .detach(|| {
                let mut data = MidpointStageData::default();
                vi.step(x, u, &mut data).map(|xn| (xn, data))
            })
            .map_err(step_error)?;
        if !all_finite(xn.iter()) {
            return Err(non_finite_output("step", "x_next"));
        }
        Ok((xn, data))
    }
}

#[pymethods]
impl PyMidpointVI {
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
            let system = system.cast::<PyPlanarCrane>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "system: must be a PlanarCrane, not {}",
                    system
                        .get_type()
                        .name()
                        .map(|n| n.to_string())
                        .unwrap_or_default()
                ))
            })?;
            let crane = system.get().inner;
            let dt = real("dt", dt)?;
            let tolerance = real("tolerance", tolerance)?;
            let max_iterations = count("max_iterations", max_iterations, 1, MAX_NEWTON_ITERATIONS)?;
            let inner = CraneVI::new(crane, dt)
                .and_then(|vi| vi.with_tolerance(tolerance))
                .and_then(|vi| vi.with_constraint_tolerance(tolerance))
                .and_then(|vi| vi.with_max_iterations(max_iterations))
                .map_err(invalid_parameter)?;
            Ok(Self {
                inner,
                system: system.clone().unbind(),
            })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let s = slf.get();
            let args = (
                s.system.clone_ref(slf.py()),
                s.inner.dt(),
                s.inner.tolerance(),
                s.inner.max_iterations(),
            );
            (slf.as_any().get_type(), args).into_pyobject(slf.py())
        })
    }

    /// The mechanical system integrated.
    #[getter]
    fn system(&self, py: Python<'_>) -> Py<PyPlanarCrane> {
        self.system.clone_ref(py)
    }
    /// Time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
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
    /// State dimension of the system.
    #[getter]
    fn nx(&self) -> usize {
        NX
    }
    /// Input dimension of the system.
    #[getter]
    fn nu(&self) -> usize {
        NU
    }
    /// Configuration dimension of the system.
    #[getter]
    fn nq(&self) -> usize {
        PyPlanarCrane::nq()
    }
    /// Names of the state components, in order (the system's).
    #[getter]
    fn state_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        PyPlanarCrane::state_names(py)
    }
    /// Names of the input components, in order (the system's).
    #[getter]
    fn input_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        PyPlanarCrane::input_names(py)
    }

    /// One step x_{k+1} = f(x_k, u_k): x (8,), u (2,) -> (8,).
    fn step<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let (x, u) = Self::read_xu(x, u)?;
            let (xn, _) = self.solve(py, &x, &u)?;
            Ok(vector_out(py, &xn))
        })
    }

    /// One step and what its Newton solve found: (x_next (8,), StepInfo).
    fn step_info<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, PyStepInfo)> {
        guard(|| {
            let (x, u) = Self::read_xu(x, u)?;
            let (xn, data) = self.solve(py, &x, &u)?;
            let info = PyStepInfo {
                multipliers: *data.lambda(),
                iterations: data.iterations(),
                residual: data.residual_norm(),
            };
            Ok((vector_out(py, &xn), info))
        })
    }

    /// Exact first derivatives of the step: (A (8, 8), B (8, 2)) = (df/dx, df/du).
    fn linearize<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
        guard(|| {
            let (x, u) = Self::read_xu(x, u)?;
            let vi = self.inner;
            let (a, b) = py
                .detach(|| {
                    let mut data = MidpointStageData::default();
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
            Ok((matrix_out(py, &a), matrix_out(py, &b)))
        })
    }

    /// Exact Hessians of the scalar z . f(x, u): (fxx (8, 8), fxu (8, 2), fuu (2, 2)).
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
        guard(|| {
            let (x, u) = Self::read_xu(x, u)?;
            let z = vector::<NX>("z", z)?;
            let vi = self.inner;
            let (fxx, fxu, fuu) = py
                .detach(|| {
                    let mut data = MidpointStageData::default();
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
                matrix_out(py, &fxx),
                matrix_out(py, &fxu),
                matrix_out(py, &fuu),
            ))
        })
    }

    /// Simulates the inputs U (N, 2) from x0 (8,): returns the states (N+1, 8).
    /// N is at most 10_000_000. Ctrl-C stops it (KeyboardInterrupt).
    #[allow(non_snake_case)]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        U: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let x0 = vector::<NX>("x0", x0)?;
            check_state("x0", &x0)?;
            let us = vectors::<NU>("U", U, None)?;
            for (k, u) in us.iter().enumerate() {
                check_input(&format!("U[{k}]"), u)?;
            }
            let mut xs = try_filled("U", us.len() + 1, x0)?;
            let mut data = try_filled("U", us.len(), CraneStageData::default())?;
            let vi = Watched(self.inner);
            interrupt::run(py, || {
                vi_core::system::rollout(&vi, &x0, &us, &mut xs, &mut data)
            })?
            .map_err(|(_, e)| step_error(e))?;
            Ok(vectors_out(py, &xs))
        })
    }

    /// The DEL residual [F_xm, F_ym, h(q_next)] (3,) of the step from x (8,) with input u
    /// (2,), at a candidate mass position q_next (2,) and multiplier (1,).
    fn del_residual<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        q_next: &Bound<'py, PyAny>,
        multipliers: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let (x, u) = Self::read_xu(x, u)?;
            let qd2 = vector::<2>("q_next", q_next)?;
            let lambda = vector::<1>("multipliers", multipliers)?;
            let r = self.inner.del_residual(&x, &u, &qd2, &lambda);
            if !all_finite(r.iter()) {
                return Err(non_finite_output("del_residual", "residual"));
            }
            Ok(vector_out(py, &r))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "MidpointVI({}, dt={}, tolerance={:e}, max_iterations={})",
            self.system.get().__repr__(),
            self.inner.dt(),
            self.inner.tolerance(),
            self.inner.max_iterations()
        )
    }
}

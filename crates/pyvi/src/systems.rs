//! The built-in systems: their Python classes (`PlanarCrane`, `SpatialCrane`) and
//! [`Model`], what the generic bindings need to know of each system's integrator.
//!
//! Python classes cannot be generic, so every binding is written once as a generic function
//! over a [`Model`] and dispatched over the built-in systems by [`crate::with_vi`] (an enum
//! of the integrators, [`crate::integrators::AnyVI`]). Adding a system is one [`crane_class!`] (or a
//! hand-written class), one [`Model`] impl and one enum variant in each of `AnyVI` and
//! `AnyRhc`; the compiler points at every `match` that needs the new arm.

use nalgebra::SVector;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use vi_core::rhc::RecedingHorizonController;
use vi_core::{CraneVI, DiscreteSystem, KinematicMap, PlanarCrane, SpatialCrane, SpatialCraneVI};

use crate::controller::AnyRhc;
use crate::convert::{Arg, real, vector};
use crate::errors::{guard, invalid_parameter, value_error};
use crate::integrators::AnyVI;
use crate::interrupt::Watched;

/// A built-in system's discrete dynamics (its midpoint VI) as the bindings see it: state
/// dimension `NX`, input dimension `NU`, the component names and the domain checks.
pub trait Model<const NX: usize, const NU: usize>:
    DiscreteSystem<NX, NU> + Copy + Send + Sync + 'static
{
    /// Configuration dimension.
    const NQ: usize;
    /// State component names (configurations, then momenta and kinematic velocities).
    const STATE_NAMES: [&'static str; NX];
    /// Input component names.
    const INPUT_NAMES: [&'static str; NU];
    /// The state component holding the string length (the crane's domain is r > 0).
    const R_STATE: usize;
    /// The input component holding the string length.
    const R_INPUT: usize;

    /// The constraint multipliers of a step's root.
    fn multipliers(data: &Self::StageData) -> Vec<f64>;
    /// Newton updates and the residual norm of a step's root.
    fn newton_summary(data: &Self::StageData) -> (usize, f64);
    /// The DEL residual at a trial root read from Python (`q_next`, `multipliers`).
    fn del_residual(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        q_next: &Bound<'_, PyAny>,
        multipliers: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<f64>>;
    /// The controller enum's variant of this system.
    fn wrap_rhc(c: RecedingHorizonController<Watched<Self>, NX, NU>) -> AnyRhc;
    /// The integrator enum's variant of this system.
    fn wrap_vi(self) -> AnyVI;
    /// Where the kinematic inputs sit in the state, and the period (for rate limits).
    fn kinematics(&self) -> KinematicMap<NU>;

    /// Checks that the string length of state `x` (argument `name`) is positive.
    fn check_state(name: &str, x: &SVector<f64, NX>) -> PyResult<()> {
        let i = Self::R_STATE;
        if x[i] <= 0.0 {
            return Err(value_error(
                name,
                format!("string length r = x[{i}] must be > 0, got {}", x[i]),
            ));
        }
        Ok(())
    }

    /// Checks that the string length of input `u` (argument `name`) is positive.
    fn check_input(name: &str, u: &SVector<f64, NU>) -> PyResult<()> {
        let i = Self::R_INPUT;
        if u[i] <= 0.0 {
            return Err(value_error(
                name,
                format!("string length r = u[{i}] must be > 0, got {}", u[i]),
            ));
        }
        Ok(())
    }

    /// Checks every input of a sequence, naming `name[k]` (formatted only for the first
    /// bad input: rollouts check every stage).
    fn check_inputs(name: &str, us: &[SVector<f64, NU>]) -> PyResult<()> {
        match us.iter().position(|u| u[Self::R_INPUT] <= 0.0) {
            Some(k) => Self::check_input(&format!("{name}[{k}]"), &us[k]),
            None => Ok(()),
        }
    }
}

/// The [`Model`] of a midpoint VI alias: `$nd` dynamic configurations, `$nc` constraints.
macro_rules! midpoint_model {
    ($vi:ty, $variant:ident, nx = $nx:literal, nu = $nu:literal, nq = $nq:literal,
     nd = $nd:literal, nc = $nc:literal, states = $states:expr, inputs = $inputs:expr,
     r_state = $rs:literal, r_input = $ri:literal) => {
        impl Model<$nx, $nu> for $vi {
            const NQ: usize = $nq;
            const STATE_NAMES: [&'static str; $nx] = $states;
            const INPUT_NAMES: [&'static str; $nu] = $inputs;
            const R_STATE: usize = $rs;
            const R_INPUT: usize = $ri;

            fn kinematics(&self) -> KinematicMap<$nu> {
                KinematicMap::of_midpoint(self)
            }
            fn multipliers(data: &Self::StageData) -> Vec<f64> {
                data.lambda().as_slice().to_vec()
            }
            fn newton_summary(data: &Self::StageData) -> (usize, f64) {
                (data.iterations(), data.residual_norm())
            }
            fn del_residual(
                &self,
                x: &SVector<f64, $nx>,
                u: &SVector<f64, $nu>,
                q_next: &Bound<'_, PyAny>,
                multipliers: &Bound<'_, PyAny>,
            ) -> PyResult<Vec<f64>> {
                let qd2 = vector::<$nd>("q_next", q_next)?;
                let lambda = vector::<$nc>("multipliers", multipliers)?;
                Ok(<$vi>::del_residual(self, x, u, &qd2, &lambda)
                    .as_slice()
                    .to_vec())
            }
            fn wrap_rhc(c: RecedingHorizonController<Watched<Self>, $nx, $nu>) -> AnyRhc {
                AnyRhc::$variant(c)
            }
            fn wrap_vi(self) -> AnyVI {
                AnyVI::$variant(self)
            }
        }
    };
}

midpoint_model!(
    CraneVI,
    Planar,
    nx = 8,
    nu = 2,
    nq = 4,
    nd = 2,
    nc = 1,
    states = ["xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"],
    inputs = ["xr", "r"],
    r_state = 3,
    r_input = 1
);

midpoint_model!(
    SpatialCraneVI,
    Spatial,
    nx = 12,
    nu = 3,
    nq = 6,
    nd = 3,
    nc = 1,
    states = [
        "xm", "ym", "zm", "xr", "yr", "r", "pxm", "pym", "pzm", "vxr", "vyr", "vr"
    ],
    inputs = ["xr", "yr", "r"],
    r_state = 5,
    r_input = 2
);

/// The names as a Python tuple of str.
pub fn names(py: Python<'_>, names: &[&str]) -> PyResult<Py<PyTuple>> {
    Ok(PyTuple::new(py, names)?.unbind())
}

/// A crane's Python class: the four model parameters (validated by the core), pickling,
/// and the dimensions and names of its integrator `$vi`.
macro_rules! crane_class {
    ($(#[$doc:meta])* $py:ident, $name:literal, $core:ty, $vi:ty, nx = $nx:literal, nu = $nu:literal) => {
        $(#[$doc])*
        ///
        /// Immutable, so safe to share between threads; pickles and copies.
        #[pyclass(name = $name, module = "craneopt._core", frozen)]
        #[derive(Clone)]
        pub struct $py {
            pub inner: $core,
        }

        #[pymethods]
        impl $py {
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
                    let inner = <$core>::new(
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
            /// Gravitational acceleration (m/s^2), acting along the vertical axis (down).
            #[getter]
            fn gravity(&self) -> f64 {
                self.inner.gravity()
            }
            /// Viscous damping coefficient on the mass velocity (N s/m).
            #[getter]
            fn damping(&self) -> f64 {
                self.inner.damping()
            }
            /// Height of the robot's rail or plane (m).
            #[getter]
            fn robot_height(&self) -> f64 {
                self.inner.robot_height()
            }
            /// State dimension.
            #[classattr]
            fn nx() -> usize {
                $nx
            }
            /// Input dimension.
            #[classattr]
            fn nu() -> usize {
                $nu
            }
            /// Configuration dimension.
            #[classattr]
            fn nq() -> usize {
                <$vi as Model<$nx, $nu>>::NQ
            }
            /// Names of the state components, in order.
            #[classattr]
            fn state_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &<$vi as Model<$nx, $nu>>::STATE_NAMES)
            }
            /// Names of the input components, in order.
            #[classattr]
            fn input_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &<$vi as Model<$nx, $nu>>::INPUT_NAMES)
            }

            fn __repr__(&self) -> String {
                format!(
                    "{}(mass={}, gravity={}, damping={}, robot_height={})",
                    $name,
                    self.inner.mass(),
                    self.inner.gravity(),
                    self.inner.damping(),
                    self.inner.robot_height()
                )
            }
        }
    };
}

crane_class!(
    /// A point mass on a string hung from a robot that moves along a horizontal rail.
    ///
    /// Configurations q = (xm, ym, xr, r): the mass position (m, dynamic), the robot position
    /// and the string length (m, kinematic: set directly by the inputs). The robot rail is at
    /// height `robot_height` (m); gravity (m/s^2) pulls along -y; `damping` (N s/m) is a
    /// viscous force on the mass velocity.
    PyPlanarCrane, "PlanarCrane", PlanarCrane, CraneVI, nx = 8, nu = 2
);

crane_class!(
    /// A point mass on a string hung from a robot that moves in a horizontal plane (3-D).
    ///
    /// Configurations q = (xm, ym, zm, xr, yr, r): the mass position (m, dynamic, z up), the
    /// robot position in its plane at height `robot_height` (m) and the string length (m,
    /// kinematic: set directly by the inputs u = (xr, yr, r)). Gravity (m/s^2) pulls along
    /// -z; `damping` (N s/m) is a viscous force on the mass velocity. Restricted to the
    /// plane y = 0 it is PlanarCrane with (xm, zm) in the roles of (xm, ym).
    PySpatialCrane, "SpatialCrane", SpatialCrane, SpatialCraneVI, nx = 12, nu = 3
);

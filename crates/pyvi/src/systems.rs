//! The built-in systems: their Python classes (`PlanarCrane`, `SpatialCrane`) and
//! [`Model`], what the generic bindings need to know of each system's integrator (frames
//! systems implement it in `crate::frames`).
//!
//! Python classes cannot be generic, so every binding is written once as a generic function
//! over a [`Model`] and dispatched over the systems by [`crate::with_vi`] (an enum of the
//! integrators, [`crate::integrators::AnyVI`]). A model's sizes and names are runtime
//! values and its arrays go through its [`crate::embed::Embedding`], so one compiled size
//! can host systems of smaller user sizes. Adding a system is one [`crane_class!`] (or a
//! hand-written class), one [`Model`] impl and one enum variant in each of `AnyVI` and
//! `AnyRhc`; the compiler points at every `match` that needs the new arm.

use nalgebra::SVector;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use vi_core::rhc::RecedingHorizonController;
use vi_core::{CraneVI, DiscreteSystem, KinematicMap, PlanarCrane, SpatialCrane, SpatialCraneVI};

use crate::controller::AnyRhc;
use crate::convert::{Arg, real, vector};
use crate::embed::Embedding;
use crate::errors::{guard, invalid_parameter, value_error};
use crate::integrators::AnyVI;
use crate::interrupt::Watched;

/// A system's discrete dynamics (its midpoint VI) as the bindings see it: compiled state
/// dimension `NX`, input dimension `NU`, how the user's arrays sit in those
/// ([`Model::embedding`]), the component names and the domain checks.
///
/// Sizes and names are runtime values: a built-in system's are its compiled ones, a frames
/// system's are the user's (it runs in a padded size class, see [`crate::embed`]).
pub trait Model<const NX: usize, const NU: usize>:
    DiscreteSystem<NX, NU> + Clone + Send + Sync + 'static
{
    /// Configuration dimension (the user's).
    fn nq(&self) -> usize;
    /// State component names (configurations, then momenta and kinematic velocities).
    fn state_names(&self) -> Vec<String>;
    /// Input component names.
    fn input_names(&self) -> Vec<String>;
    /// How the user's states and inputs sit in the compiled vectors: the identity for the
    /// built-in systems (the default).
    #[inline(always)]
    fn embedding(&self) -> Embedding<'_> {
        Embedding::IDENTITY
    }

    /// The constraint multipliers of a step's root (nc,).
    fn multipliers(&self, data: &Self::StageData) -> Vec<f64>;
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
    /// How many (user) inputs lead the input vector as force inputs, which have no
    /// kinematic configuration and so no rate limit (default none).
    fn force_inputs(&self) -> usize {
        0
    }

    /// Why a state outside the domain ([`DiscreteSystem::state_in_domain`]) is refused:
    /// the message after the argument name.
    fn state_domain_message(&self, x: &SVector<f64, NX>) -> String {
        let _ = x;
        format!("must lie in the system's domain ({})", Self::DOMAIN)
    }
    /// Why an input outside the domain ([`DiscreteSystem::input_in_domain`]) is refused.
    fn input_domain_message(&self, u: &SVector<f64, NU>) -> String {
        let _ = u;
        format!("must lie in the system's domain ({})", Self::DOMAIN)
    }

    /// Checks that state `x` (argument `name`) lies in the system's domain.
    fn check_state(&self, name: &str, x: &SVector<f64, NX>) -> PyResult<()> {
        if self.state_in_domain(x) {
            Ok(())
        } else {
            Err(value_error(name, self.state_domain_message(x)))
        }
    }

    /// Checks that input `u` (argument `name`) lies in the system's domain.
    fn check_input(&self, name: &str, u: &SVector<f64, NU>) -> PyResult<()> {
        if self.input_in_domain(u) {
            Ok(())
        } else {
            Err(value_error(name, self.input_domain_message(u)))
        }
    }

    /// Checks every input of a sequence, naming `name[k]` (formatted only for the first
    /// bad input: rollouts check every stage).
    fn check_inputs(&self, name: &str, us: &[SVector<f64, NU>]) -> PyResult<()> {
        match us.iter().position(|u| !self.input_in_domain(u)) {
            Some(k) => self.check_input(&format!("{name}[{k}]"), &us[k]),
            None => Ok(()),
        }
    }
}

/// The [`Model`] of a built-in midpoint VI alias: `$nd` dynamic configurations, `$nc`
/// constraints, the string length at state index `r_state` and input index `r_input` (the
/// domain r > 0, named in the error messages).
macro_rules! midpoint_model {
    ($vi:ty, $variant:ident, nx = $nx:literal, nu = $nu:literal, nq = $nq:literal,
     nd = $nd:literal, nc = $nc:literal, states = $states:expr, inputs = $inputs:expr,
     r_state = $rs:literal, r_input = $ri:literal) => {
        impl Model<$nx, $nu> for $vi {
            fn nq(&self) -> usize {
                $nq
            }
            fn state_names(&self) -> Vec<String> {
                $states.iter().map(|s| s.to_string()).collect()
            }
            fn input_names(&self) -> Vec<String> {
                $inputs.iter().map(|s| s.to_string()).collect()
            }
            fn state_domain_message(&self, x: &SVector<f64, $nx>) -> String {
                format!("string length r = x[{}] must be > 0, got {}", $rs, x[$rs])
            }
            fn input_domain_message(&self, u: &SVector<f64, $nu>) -> String {
                format!("string length r = u[{}] must be > 0, got {}", $ri, u[$ri])
            }
            fn kinematics(&self) -> KinematicMap<$nu> {
                KinematicMap::of_midpoint(self)
            }
            fn multipliers(&self, data: &Self::StageData) -> Vec<f64> {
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
    states = PLANAR_STATES,
    inputs = PLANAR_INPUTS,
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
    states = SPATIAL_STATES,
    inputs = SPATIAL_INPUTS,
    r_state = 5,
    r_input = 2
);

const PLANAR_STATES: [&str; 8] = ["xm", "ym", "xr", "r", "pxm", "pym", "vxr", "vr"];
const PLANAR_INPUTS: [&str; 2] = ["xr", "r"];
const SPATIAL_STATES: [&str; 12] = [
    "xm", "ym", "zm", "xr", "yr", "r", "pxm", "pym", "pzm", "vxr", "vyr", "vr",
];
const SPATIAL_INPUTS: [&str; 3] = ["xr", "yr", "r"];

/// The names as a Python tuple of str.
pub fn names<S: AsRef<str>>(py: Python<'_>, names: &[S]) -> PyResult<Py<PyTuple>> {
    let names: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
    Ok(PyTuple::new(py, &names)?.unbind())
}

/// A crane's Python class: the four model parameters (validated by the core), pickling,
/// and the dimensions and names of its integrator.
macro_rules! crane_class {
    ($(#[$doc:meta])* $py:ident, $name:literal, $core:ty, nx = $nx:literal, nu = $nu:literal, nq = $nq:literal, states = $states:expr, inputs = $inputs:expr) => {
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
                $nq
            }
            /// Names of the state components, in order.
            #[classattr]
            fn state_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &$states)
            }
            /// Names of the input components, in order.
            #[classattr]
            fn input_names(py: Python<'_>) -> PyResult<Py<PyTuple>> {
                names(py, &$inputs)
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
    PyPlanarCrane, "PlanarCrane", PlanarCrane, nx = 8, nu = 2, nq = 4,
    states = PLANAR_STATES, inputs = PLANAR_INPUTS
);

crane_class!(
    /// A point mass on a string hung from a robot that moves in a horizontal plane (3-D).
    ///
    /// Configurations q = (xm, ym, zm, xr, yr, r): the mass position (m, dynamic, z up), the
    /// robot position in its plane at height `robot_height` (m) and the string length (m,
    /// kinematic: set directly by the inputs u = (xr, yr, r)). Gravity (m/s^2) pulls along
    /// -z; `damping` (N s/m) is a viscous force on the mass velocity. Restricted to the
    /// plane y = 0 it is PlanarCrane with (xm, zm) in the roles of (xm, ym).
    PySpatialCrane, "SpatialCrane", SpatialCrane, nx = 12, nu = 3, nq = 6,
    states = SPATIAL_STATES, inputs = SPATIAL_INPUTS
);

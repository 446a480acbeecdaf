//! `FramesSystem`: a user-defined mechanical system (a tree of frames, with trep's
//! conventions) compiled by `vi_core::mechanics::frames`, and its [`Model`] in each
//! compiled size class.
//!
//! The system is built from a plain spec dict (the layout is in the class docstring; it
//! mirrors the Rust `FramesSpec`), validated by the core, and run in the smallest size
//! class that holds it: the integrator enums have one variant per class
//! (`AnyVI::FramesSmall`, ...), so the dispatch over classes happens once, where a
//! `MidpointVI` is built. The user's arrays are embedded in the class's padded vectors by
//! [`crate::embed`] with the core's [`vi_core::mechanics::frames::Embedding`].

use std::sync::Arc;

use nalgebra::SVector;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use vi_core::KinematicMap;
use vi_core::mechanics::Mechanics;
use vi_core::mechanics::frames::{
    ConfigSpec, DistanceLength, DistanceSpec, Embedding as CoreEmbedding, ForceSpec, FrameKind,
    FrameSpec, FrameSystem, FrameValue, FramesMechanics, FramesSpec, FramesVILarge, FramesVIMedium,
    FramesVISmall, InvalidModel, SizeClass,
};
use vi_core::rhc::RecedingHorizonController;

use crate::controller::AnyRhc;
use crate::convert::with_array;
use crate::embed::{Embedding, Slots};
use crate::errors::{CraneoptError, guard, value_error};
use crate::integrators::AnyVI;
use crate::interrupt::Watched;
use crate::systems::{Model, names};

/// Reads `x` as `n` finite values (`ValueError` naming `name` otherwise).
fn values(name: &str, x: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    with_array(name, x, &[Some(n)], |v| Ok(v.iter().copied().collect()))
}

/// A rejected frames system as `ValueError` (the message names the frame/configuration).
pub fn invalid_model(e: InvalidModel) -> PyErr {
    value_error("spec", e.message)
}

// ------------------------------------------------------------------------ spec dict

/// The keys a dict at `path` may have (`ValueError` naming an unknown one: a typo would
/// otherwise be ignored).
fn check_keys(path: &str, d: &Bound<'_, PyDict>, allowed: &[&str]) -> PyResult<()> {
    for k in d.keys() {
        let key: String = k
            .extract()
            .map_err(|_| value_error(path, format!("keys must be str, got {}", type_name(&k))))?;
        if !allowed.contains(&key.as_str()) {
            return Err(value_error(
                path,
                format!("unknown key '{key}' (expected {})", allowed.join(", ")),
            ));
        }
    }
    Ok(())
}

fn as_dict<'py>(path: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    obj.cast::<PyDict>()
        .cloned()
        .map_err(|_| value_error(path, format!("must be a dict, got {}", type_name(obj))))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// `d[key]`, or `None` when absent (or `None`).
fn get<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(key)?.filter(|v| !v.is_none()))
}

fn required<'py>(path: &str, d: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    get(d, key)?.ok_or_else(|| value_error(path, format!("missing key '{key}'")))
}

/// A list or tuple at `path`, as its items.
fn items<'py>(path: &str, obj: &Bound<'py, PyAny>) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if let Ok(l) = obj.cast::<PyList>() {
        return Ok(l.iter().collect());
    }
    if let Ok(t) = obj.cast::<PyTuple>() {
        return Ok(t.iter().collect());
    }
    Err(value_error(
        path,
        format!("must be a list, got {}", type_name(obj)),
    ))
}

fn string(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    obj.cast::<PyString>()
        .map_err(|_| value_error(path, format!("must be a str, got {}", type_name(obj))))?
        .to_str()
        .map(str::to_string)
}

fn boolean(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    if obj.is_instance_of::<PyBool>() {
        obj.extract()
    } else {
        Err(value_error(
            path,
            format!("must be a bool, got {}", type_name(obj)),
        ))
    }
}

/// A real number (`int` or `float`, not `bool`) at `path`, finite.
fn real(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let v = if obj.is_instance_of::<PyBool>() {
        None
    } else if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        obj.extract::<f64>().ok()
    } else {
        None
    };
    match v {
        Some(v) if v.is_finite() => Ok(v),
        Some(v) => Err(value_error(path, format!("must be finite, got {v}"))),
        None => Err(value_error(
            path,
            format!("must be a real number, got {}", obj.repr()?),
        )),
    }
}

/// An index (a non-negative `int`, not `bool`) at `path`.
fn index(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    if obj.is_instance_of::<PyInt>()
        && !obj.is_instance_of::<PyBool>()
        && let Ok(i) = obj.extract::<usize>()
    {
        return Ok(i);
    }
    Err(value_error(
        path,
        format!("must be an index (an int >= 0), got {}", obj.repr()?),
    ))
}

/// A configuration index (`int`) or a fixed value (`float`) at `path`.
fn index_or_value(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<Result<usize, f64>> {
    if obj.is_instance_of::<PyInt>() && !obj.is_instance_of::<PyBool>() {
        index(path, obj).map(Ok)
    } else if obj.is_instance_of::<PyFloat>() {
        real(path, obj).map(Err)
    } else {
        Err(value_error(
            path,
            format!(
                "must be a configuration index (int) or a fixed value (float), got {}",
                obj.repr()?
            ),
        ))
    }
}

fn reals<const N: usize>(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let v = items(path, obj)?;
    if v.len() != N {
        return Err(value_error(
            path,
            format!("must have {N} entries, got {}", v.len()),
        ));
    }
    let mut out = [0.0; N];
    for (i, x) in v.iter().enumerate() {
        out[i] = real(&format!("{path}[{i}]"), x)?;
    }
    Ok(out)
}

fn kind(path: &str, obj: &Bound<'_, PyAny>) -> PyResult<FrameKind> {
    let s = string(path, obj)?;
    Ok(match s.as_str() {
        "tx" => FrameKind::Tx,
        "ty" => FrameKind::Ty,
        "tz" => FrameKind::Tz,
        "rx" => FrameKind::Rx,
        "ry" => FrameKind::Ry,
        "rz" => FrameKind::Rz,
        _ => {
            return Err(value_error(
                path,
                format!("must be one of 'tx', 'ty', 'tz', 'rx', 'ry', 'rz', got '{s}'"),
            ));
        }
    })
}

/// Reads a spec dict (the layout of the `FramesSystem` docstring).
fn read_spec(spec: &Bound<'_, PyAny>) -> PyResult<FramesSpec> {
    let d = spec.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!("spec: must be a dict, not {}", type_name(spec)))
    })?;
    check_keys(
        "spec",
        d,
        &[
            "configs",
            "frames",
            "gravity",
            "damping",
            "distances",
            "forces",
        ],
    )?;
    let mut configs = Vec::new();
    for (i, c) in items("spec['configs']", &required("spec", d, "configs")?)?
        .iter()
        .enumerate()
    {
        let path = format!("spec['configs'][{i}]");
        let c = as_dict(&path, c)?;
        check_keys(&path, &c, &["name", "kinematic"])?;
        configs.push(ConfigSpec {
            name: string(&format!("{path}['name']"), &required(&path, &c, "name")?)?,
            kinematic: match get(&c, "kinematic")? {
                Some(k) => boolean(&format!("{path}['kinematic']"), &k)?,
                None => false,
            },
        });
    }
    let mut frames = Vec::new();
    for (i, f) in items("spec['frames']", &required("spec", d, "frames")?)?
        .iter()
        .enumerate()
    {
        let path = format!("spec['frames'][{i}]");
        let f = as_dict(&path, f)?;
        check_keys(
            &path,
            &f,
            &["name", "parent", "kind", "value", "mass", "inertia"],
        )?;
        let name = match get(&f, "name")? {
            Some(n) => string(&format!("{path}['name']"), &n)?,
            None => String::new(),
        };
        // Name the frame in what follows once its name is known.
        let path = if name.is_empty() {
            path
        } else {
            format!("{path} (frame '{name}')")
        };
        frames.push(FrameSpec {
            parent: get(&f, "parent")?
                .map(|p| index(&format!("{path}['parent']"), &p))
                .transpose()?,
            kind: kind(&format!("{path}['kind']"), &required(&path, &f, "kind")?)?,
            value: match index_or_value(
                &format!("{path}['value']"),
                &required(&path, &f, "value")?,
            )? {
                Ok(c) => FrameValue::Config(c),
                Err(v) => FrameValue::Fixed(v),
            },
            mass: match get(&f, "mass")? {
                Some(m) => real(&format!("{path}['mass']"), &m)?,
                None => 0.0,
            },
            inertia: match get(&f, "inertia")? {
                Some(m) => reals::<3>(&format!("{path}['inertia']"), &m)?,
                None => [0.0; 3],
            },
            name,
        });
    }
    let gravity = match get(d, "gravity")? {
        Some(g) => reals::<3>("spec['gravity']", &g)?,
        None => [0.0; 3],
    };
    let damping = match get(d, "damping")? {
        Some(v) => items("spec['damping']", &v)?
            .iter()
            .enumerate()
            .map(|(i, x)| real(&format!("spec['damping'][{i}]"), x))
            .collect::<PyResult<_>>()?,
        None => vec![0.0; configs.len()],
    };
    let mut distances = Vec::new();
    if let Some(v) = get(d, "distances")? {
        for (i, c) in items("spec['distances']", &v)?.iter().enumerate() {
            let path = format!("spec['distances'][{i}]");
            let c = as_dict(&path, c)?;
            check_keys(&path, &c, &["frame_a", "frame_b", "length"])?;
            distances.push(DistanceSpec {
                frame_a: index(
                    &format!("{path}['frame_a']"),
                    &required(&path, &c, "frame_a")?,
                )?,
                frame_b: index(
                    &format!("{path}['frame_b']"),
                    &required(&path, &c, "frame_b")?,
                )?,
                length: match index_or_value(
                    &format!("{path}['length']"),
                    &required(&path, &c, "length")?,
                )? {
                    Ok(c) => DistanceLength::Config(c),
                    Err(v) => DistanceLength::Fixed(v),
                },
            });
        }
    }
    let mut forces = Vec::new();
    if let Some(v) = get(d, "forces")? {
        for (i, c) in items("spec['forces']", &v)?.iter().enumerate() {
            let path = format!("spec['forces'][{i}]");
            let c = as_dict(&path, c)?;
            check_keys(&path, &c, &["config", "name"])?;
            forces.push(ForceSpec {
                config: index(
                    &format!("{path}['config']"),
                    &required(&path, &c, "config")?,
                )?,
                name: string(&format!("{path}['name']"), &required(&path, &c, "name")?)?,
            });
        }
    }
    Ok(FramesSpec {
        configs,
        frames,
        gravity,
        damping,
        distances,
        forces,
    })
}

/// The spec dict of `s` (what [`read_spec`] reads back to an equal spec).
fn spec_dict<'py>(py: Python<'py>, s: &FramesSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let configs = PyList::empty(py);
    for c in &s.configs {
        let e = PyDict::new(py);
        e.set_item("name", &c.name)?;
        e.set_item("kinematic", c.kinematic)?;
        configs.append(e)?;
    }
    d.set_item("configs", configs)?;
    let frames = PyList::empty(py);
    for f in &s.frames {
        let e = PyDict::new(py);
        e.set_item("name", &f.name)?;
        e.set_item("parent", f.parent)?;
        e.set_item("kind", f.kind.name())?;
        match f.value {
            FrameValue::Config(c) => e.set_item("value", c)?,
            FrameValue::Fixed(v) => e.set_item("value", v)?,
        }
        e.set_item("mass", f.mass)?;
        e.set_item("inertia", f.inertia.to_vec())?;
        frames.append(e)?;
    }
    d.set_item("frames", frames)?;
    d.set_item("gravity", s.gravity.to_vec())?;
    d.set_item("damping", s.damping.clone())?;
    let distances = PyList::empty(py);
    for c in &s.distances {
        let e = PyDict::new(py);
        e.set_item("frame_a", c.frame_a)?;
        e.set_item("frame_b", c.frame_b)?;
        match c.length {
            DistanceLength::Config(i) => e.set_item("length", i)?,
            DistanceLength::Fixed(v) => e.set_item("length", v)?,
        }
        distances.append(e)?;
    }
    d.set_item("distances", distances)?;
    let forces = PyList::empty(py);
    for f in &s.forces {
        let e = PyDict::new(py);
        e.set_item("config", f.config)?;
        e.set_item("name", &f.name)?;
        forces.append(e)?;
    }
    d.set_item("forces", forces)?;
    Ok(d)
}

// ------------------------------------------------------------------------ the class

/// A user-defined mechanical system: a tree of frames with masses, gravity, damping,
/// distance constraints and force inputs, with trep's conventions (see `craneopt.frames`,
/// which builds it; `MidpointVI(system, dt)` integrates it like a built-in system).
///
/// Built from a spec dict (plain data; every key but ``configs`` and ``frames`` optional):
///
/// - ``configs``: ``[{"name": str, "kinematic": bool = False}]``, in creation order.
/// - ``frames``: ``[{"name": str = "", "parent": int | None, "kind": "tx" | "ty" | "tz" |
///   "rx" | "ry" | "rz", "value": int | float, "mass": float = 0.0, "inertia": [Ixx, Iyy,
///   Izz] = [0, 0, 0]}]``: ``parent`` the index of an earlier frame (None: the world);
///   ``value`` an int is the index of the configuration that drives the frame, a float a
///   fixed offset (m) or angle (rad); ``mass`` (kg) a point mass at the frame origin and
///   ``inertia`` (kg m^2) about the frame's own axes.
/// - ``gravity``: ``[gx, gy, gz]`` (m/s^2), default no gravity.
/// - ``damping``: one coefficient per configuration (creation order; N s/m or N m s/rad,
///   acting on the dynamic ones), default none.
/// - ``distances``: ``[{"frame_a": int, "frame_b": int, "length": float | int}]``:
///   the constraint ``|p_a - p_b|^2 = L^2`` with ``L`` fixed (float, m) or the kinematic
///   configuration of that index (int).
/// - ``forces``: ``[{"config": int, "name": str}]``: a force input (N or N m) on that
///   dynamic configuration, in creation order.
///
/// A bad spec raises ValueError naming the key, the frame or the configuration. Sizes and
/// names follow trep: configurations dynamic first then kinematic; state x = [q (nq),
/// p (nd), v (nk)] (nx), input u = [forces (nf), kinematic configurations at k+1 (nk)]
/// (nu). Immutable; pickles (by its spec) and copies.
#[pyclass(name = "FramesSystem", module = "craneopt._core", frozen)]
pub struct PyFramesSystem {
    pub inner: Arc<FrameSystem>,
    class: SizeClass,
}

impl PyFramesSystem {
    /// The integrator of the system in its size class.
    pub fn vi(&self, dt: f64) -> PyResult<AnyVI> {
        let sys = self.inner.clone();
        Ok(match self.class {
            SizeClass::Small => AnyVI::FramesSmall(
                FramesVISmall::new(FramesMechanics::new(sys).map_err(invalid_model)?, dt)
                    .map_err(crate::errors::invalid_parameter)?,
            ),
            SizeClass::Medium => AnyVI::FramesMedium(
                FramesVIMedium::new(FramesMechanics::new(sys).map_err(invalid_model)?, dt)
                    .map_err(crate::errors::invalid_parameter)?,
            ),
            SizeClass::Large => AnyVI::FramesLarge(
                FramesVILarge::new(FramesMechanics::new(sys).map_err(invalid_model)?, dt)
                    .map_err(crate::errors::invalid_parameter)?,
            ),
        })
    }

    /// One continuous-dynamics evaluation in the system's size class.
    fn continuous(&self, q: &[f64], call: ContinuousCall<'_>) -> PyResult<(Vec<f64>, f64)> {
        let sys = &self.inner;
        match self.class {
            SizeClass::Small => continuous_in::<6, 3, 3, 1, 1>(sys, q, call),
            SizeClass::Medium => continuous_in::<10, 6, 4, 2, 2>(sys, q, call),
            SizeClass::Large => continuous_in::<15, 11, 4, 3, 4>(sys, q, call),
        }
    }

    /// Reads `q` (nq,) for the accessors.
    fn configuration(&self, name: &str, q: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        values(name, q, self.inner.nq())
    }
}

#[pymethods]
impl PyFramesSystem {
    #[new]
    fn new(spec: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let spec = read_spec(spec)?;
            let inner = FrameSystem::new(spec).map_err(invalid_model)?;
            let class = inner.require_size_class().map_err(invalid_model)?;
            Ok(Self {
                inner: Arc::new(inner),
                class,
            })
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let d = spec_dict(slf.py(), slf.get().inner.spec())?;
            (slf.as_any().get_type(), (d,)).into_pyobject(slf.py())
        })
    }

    /// The system itself (the protocol `MidpointVI` accepts any system by).
    fn __craneopt_system__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// The spec dict the system was built from (a new dict, layout of the class docs).
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, self.inner.spec())
    }

    /// State dimension nq + nd + nk.
    #[getter]
    fn nx(&self) -> usize {
        self.inner.nx()
    }
    /// Input dimension nf + nk.
    #[getter]
    fn nu(&self) -> usize {
        self.inner.nu()
    }
    /// Configuration dimension nd + nk.
    #[getter]
    fn nq(&self) -> usize {
        self.inner.nq()
    }
    /// Dynamic configurations.
    #[getter]
    fn nd(&self) -> usize {
        self.inner.nd()
    }
    /// Kinematic configurations.
    #[getter]
    fn nk(&self) -> usize {
        self.inner.nk()
    }
    /// Distance constraints.
    #[getter]
    fn nc(&self) -> usize {
        self.inner.nc()
    }
    /// Force inputs.
    #[getter]
    fn nf(&self) -> usize {
        self.inner.nf()
    }
    /// Names of the state components, in order.
    #[getter]
    fn state_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        names(py, self.inner.state_names())
    }
    /// Names of the input components, in order.
    #[getter]
    fn input_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        names(py, self.inner.input_names())
    }
    /// Names of the configurations, in state order (dynamic first, then kinematic).
    #[getter]
    fn config_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        names(py, self.inner.config_names())
    }
    /// Names of the frames, in spec order ("" for an unnamed frame).
    #[getter]
    fn frame_names(&self, py: Python<'_>) -> PyResult<Py<PyTuple>> {
        names(py, self.inner.frame_names())
    }
    /// The compiled size class the system runs in: "small", "medium" or "large".
    #[getter]
    fn size_class(&self) -> &'static str {
        self.class.name()
    }

    /// World positions (m) of every frame's origin, shape (n_frames, 3), at the
    /// configuration q (nq,), in state order.
    fn frame_positions<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let q = self.configuration("q", q)?;
            let p = self.inner.frame_positions(&q).map_err(invalid_model)?;
            Ok(Array2::from_shape_fn((p.len(), 3), |(i, j)| p[i][j]).into_pyarray(py))
        })
    }

    /// Total energy T + V (J) at the configuration q (nq,) and the velocity v (nq,).
    fn energy(&self, q: &Bound<'_, PyAny>, v: &Bound<'_, PyAny>) -> PyResult<f64> {
        guard(|| {
            let q = self.configuration("q", q)?;
            let v = self.configuration("v", v)?;
            self.inner.energy(&q, &v).map_err(invalid_model)
        })
    }

    /// Constraint values h(q) = |p_a - p_b|^2 - L^2 (m^2), shape (nc,), at q (nq,).
    fn constraints<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        guard(|| {
            let q = self.configuration("q", q)?;
            Ok(self
                .inner
                .constraints(&q)
                .map_err(invalid_model)?
                .into_pyarray(py))
        })
    }

    /// The continuous dynamics' accelerations of the dynamic configurations, shape (nd,)
    /// (m/s^2 or rad/s^2), at the configuration q (nq,), the velocity v (nq,) and the force
    /// inputs u_force (nf,) held over the period; the kinematic configurations move at
    /// constant velocity (their accelerations are 0). `alpha` (1/s, >= 0) adds Baumgarte
    /// stabilization of the constraints' drift (0: the exact equations). Raises
    /// CraneoptError where the mass matrix or the constraints are singular.
    #[pyo3(signature = (q, v, u_force, alpha = 0.0))]
    fn continuous_accelerations<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        u_force: &Bound<'py, PyAny>,
        alpha: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            if !(alpha.is_finite() && alpha >= 0.0) {
                return Err(value_error(
                    "alpha",
                    format!("must be >= 0 and finite, got {alpha}"),
                ));
            }
            let q = self.configuration("q", q)?;
            let v = self.configuration("v", v)?;
            let uf = values("u_force", u_force, self.inner.nf())?;
            let call = ContinuousCall::Accelerations {
                v: &v,
                uf: &uf,
                alpha,
            };
            Ok(self.continuous(&q, call)?.0.into_pyarray(py))
        })
    }

    /// The dynamic velocities, shape (nd,), just after the kinematic velocities change to
    /// v_kinematic (nk,) at q (nq,), from the velocity v (nq,) before: the dynamic momenta
    /// change by a constraint impulse only and the result satisfies the velocity
    /// constraints (v_kinematic equal to v's kinematic part: the projection of v onto
    /// them). What a period end does to the continuous plant.
    fn velocity_jump<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        v_kinematic: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.configuration("q", q)?;
            let v = self.configuration("v", v)?;
            let vk = values("v_kinematic", v_kinematic, self.inner.nk())?;
            let call = ContinuousCall::VelocityJump { v: &v, vk: &vk };
            Ok(self.continuous(&q, call)?.0.into_pyarray(py))
        })
    }

    /// The dynamic velocities, shape (nd,), of the momenta p (nd,) = dL/d(qdot_d) at q (nq,)
    /// with kinematic velocities v_kinematic (nk,): the inverse of the state's momentum.
    fn velocity_of_momentum<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        p: &Bound<'py, PyAny>,
        v_kinematic: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.configuration("q", q)?;
            let p = values("p", p, self.inner.nd())?;
            let vk = values("v_kinematic", v_kinematic, self.inner.nk())?;
            let call = ContinuousCall::VelocityOfMomentum { p: &p, vk: &vk };
            Ok(self.continuous(&q, call)?.0.into_pyarray(py))
        })
    }

    /// The momenta dL/d(qdot_d), shape (nd,), at q (nq,) and v (nq,).
    fn momentum<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let q = self.configuration("q", q)?;
            let v = self.configuration("v", v)?;
            Ok(self
                .continuous(&q, ContinuousCall::Momentum { v: &v })?
                .0
                .into_pyarray(py))
        })
    }

    /// q (nq,) moved onto the constraints along the dynamic configurations (least-norm
    /// Gauss-Newton steps in the kinetic metric, at most 50) until max |h| <= tol (m^2):
    /// returns (q, max |h|).
    #[pyo3(signature = (q, tol = 1e-12))]
    fn project_configuration<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        tol: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
        let max_steps = 50;
        guard(|| {
            if !(tol.is_finite() && tol > 0.0) {
                return Err(value_error(
                    "tol",
                    format!("must be > 0 and finite, got {tol}"),
                ));
            }
            let q = self.configuration("q", q)?;
            let (out, res) = self.continuous(&q, ContinuousCall::Project { tol, max_steps })?;
            Ok((out.into_pyarray(py), res))
        })
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "FramesSystem(configs={:?}, inputs={:?}, nc={}, frames={})",
            s.config_names(),
            s.input_names(),
            s.nc(),
            s.frame_names().len()
        )
    }
}

// ------------------------------------------------------------- continuous dynamics

/// What [`PyFramesSystem::continuous`] evaluates (user-sized arrays; `q` apart).
enum ContinuousCall<'a> {
    Accelerations {
        v: &'a [f64],
        uf: &'a [f64],
        alpha: f64,
    },
    VelocityJump {
        v: &'a [f64],
        vk: &'a [f64],
    },
    VelocityOfMomentum {
        p: &'a [f64],
        vk: &'a [f64],
    },
    Momentum {
        v: &'a [f64],
    },
    Project {
        tol: f64,
        max_steps: usize,
    },
}

/// `call` at `q` in padded sizes: the user's dynamic and kinematic configurations lead
/// their padded blocks (as in the class's integrator), the padding rests at 0. Returns the
/// user-sized result and, for a projection, the final constraint residual.
fn continuous_in<
    const NQ: usize,
    const ND: usize,
    const NK: usize,
    const NC: usize,
    const NF: usize,
>(
    sys: &Arc<FrameSystem>,
    q: &[f64],
    call: ContinuousCall<'_>,
) -> PyResult<(Vec<f64>, f64)> {
    use vi_core::mechanics::continuous::{ContinuousDynamics, SingularDynamics};
    let m = FramesMechanics::<NQ, ND, NK, NC, NF>::new(sys.clone()).map_err(invalid_model)?;
    let nd = sys.nd();
    let slots = &m.embedding().configs;
    let configs = |user: &[f64]| {
        let mut p = SVector::<f64, NQ>::zeros();
        CoreEmbedding::scatter(slots, user, p.as_mut_slice());
        p
    };
    fn lead<const N: usize>(user: &[f64]) -> SVector<f64, N> {
        let mut p = SVector::<f64, N>::zeros();
        p.as_mut_slice()[..user.len()].copy_from_slice(user);
        p
    }
    let singular = |e: SingularDynamics| CraneoptError::new_err(e.to_string());
    let qp = configs(q);
    let dynamic = match call {
        ContinuousCall::Accelerations { v, uf, alpha } => m
            .accelerations(&qp, &configs(v), &lead::<NF>(uf), alpha)
            .map_err(singular)?,
        ContinuousCall::VelocityJump { v, vk } => m
            .velocity_jump(&qp, &configs(v), &lead::<NK>(vk))
            .map_err(singular)?,
        ContinuousCall::VelocityOfMomentum { p, vk } => m
            .velocity_of_momentum(&qp, &lead::<ND>(p), &lead::<NK>(vk))
            .map_err(singular)?,
        ContinuousCall::Momentum { v } => {
            let p = m.lagrangian_gradient(&qp, &configs(v)).v;
            SVector::<f64, ND>::from_fn(|i, _| p[i])
        }
        ContinuousCall::Project { tol, max_steps } => {
            let (p, res) = m
                .project_configuration(&qp, tol, max_steps)
                .map_err(singular)?;
            let mut user = vec![0.0; q.len()];
            CoreEmbedding::gather(slots, p.as_slice(), &mut user);
            return Ok((user, res));
        }
    };
    Ok((dynamic.as_slice()[..nd].to_vec(), 0.0))
}

// ------------------------------------------------------------------------ Model

/// The [`Model`] of a frames integrator alias in one size class: compiled `nx`, `nu`, `nd`
/// dynamic slots, `nc` constraints, `nf` force inputs.
macro_rules! frames_model {
    ($vi:ty, $variant:ident, nx = $nx:literal, nu = $nu:literal, nd = $nd:literal,
     nc = $nc:literal, nf = $nf:literal) => {
        impl Model<$nx, $nu> for $vi {
            fn nq(&self) -> usize {
                self.mechanics().system().nq()
            }
            fn state_names(&self) -> Vec<String> {
                self.mechanics().system().state_names().to_vec()
            }
            fn input_names(&self) -> Vec<String> {
                self.mechanics().system().input_names().to_vec()
            }
            fn force_inputs(&self) -> usize {
                self.mechanics().system().nf()
            }
            #[inline]
            fn embedding(&self) -> Embedding<'_> {
                let e = self.mechanics().embedding();
                Embedding {
                    x: Slots::padded(&e.states),
                    u: Slots::padded(&e.inputs),
                }
            }
            fn kinematics(&self) -> KinematicMap<$nu> {
                // Force inputs have no kinematic configuration: their rate limits are
                // refused (`force_inputs`), so their index is never read.
                KinematicMap {
                    dt: self.dt(),
                    index: std::array::from_fn(|i| if i < $nf { 0 } else { $nd + i - $nf }),
                }
            }
            fn multipliers(&self, data: &Self::StageData) -> Vec<f64> {
                let nc = self.mechanics().system().nc();
                data.lambda().as_slice()[..nc].to_vec()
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
                let sys = self.mechanics().system();
                let (nd, nc) = (sys.nd(), sys.nc());
                // The user's dynamic configurations and constraints lead their padded
                // blocks; the padding's root is q = 0, lambda = 0.
                let dynamic: Vec<usize> = (0..nd).collect();
                let constraints: Vec<usize> = (0..nc).collect();
                let qd2 = Slots::padded(&dynamic).read::<$nd>("q_next", q_next)?;
                let lambda = Slots::padded(&constraints).read::<$nc>("multipliers", multipliers)?;
                let r = <$vi>::del_residual(self, x, u, &qd2, &lambda);
                Ok((0..nd)
                    .chain((0..nc).map(|j| $nd + j))
                    .map(|i| r[i])
                    .collect())
            }
            $crate::state_tracking_cost!($nx, $nu);
            fn wrap_rhc(
                c: RecedingHorizonController<
                    Watched<Self>,
                    $nx,
                    $nu,
                    vi_core::pronto::StdClock,
                    Self::Cost,
                >,
            ) -> AnyRhc {
                AnyRhc::$variant(c)
            }
            fn wrap_vi(self) -> AnyVI {
                AnyVI::$variant(self)
            }
        }
    };
}

frames_model!(
    FramesVISmall,
    FramesSmall,
    nx = 12,
    nu = 4,
    nd = 3,
    nc = 1,
    nf = 1
);
frames_model!(
    FramesVIMedium,
    FramesMedium,
    nx = 20,
    nu = 6,
    nd = 6,
    nc = 2,
    nf = 2
);
frames_model!(
    FramesVILarge,
    FramesLarge,
    nx = 30,
    nu = 8,
    nd = 11,
    nc = 3,
    nf = 4
);

/// The frames system of `obj`: a `FramesSystem`, or an object whose `__craneopt_system__()`
/// returns one (`craneopt.frames.System`); `None` for anything else.
pub fn frames_system<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyFramesSystem>>> {
    if let Ok(s) = obj.cast::<PyFramesSystem>() {
        return Ok(Some(s.clone()));
    }
    let Ok(method) = obj.getattr("__craneopt_system__") else {
        return Ok(None);
    };
    let s = method.call0()?;
    match s.cast::<PyFramesSystem>() {
        Ok(f) => Ok(Some(f.clone())),
        Err(_) => Err(PyTypeError::new_err(format!(
            "system: __craneopt_system__() must return a craneopt._core.FramesSystem, not {}",
            type_name(&s)
        ))),
    }
}

//! `Limits`: actuator and state limits as Python sees them. The raw arrays are kept (their
//! sizes are checked against the system only when the limits are used), and turned into
//! the core's [`vi_core::Limits`] at the sizes of the system they are given with.

use nalgebra::SVector;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use vi_core::Limits;

use crate::convert::bounds_vector;
use crate::embed::Slots;
use crate::errors::{guard, input_error, value_error};
use crate::systems::Model;

/// Box limits on the inputs and states and a rate limit on the kinematic inputs.
///
/// Args:
///     u_lower, u_upper: (nu,) input bounds, or None; `-inf`/`inf` entries are unbounded.
///     rate_max: (nu,) bound on |u_k - q_kin(k)| / dt (units of the input per second),
///         > 0 in every entry (`inf` = unbounded), or None.
///     x_lower, x_upper: (nx,) state bounds, or None; `-inf`/`inf` entries are unbounded.
///
/// Sizes are checked against the system when the limits are used (`optimize`,
/// `RecedingHorizonController`). Immutable; pickles and copies.
#[pyclass(name = "Limits", module = "craneopt._core", frozen)]
pub struct PyLimits {
    u_lower: Option<Vec<f64>>,
    u_upper: Option<Vec<f64>>,
    rate_max: Option<Vec<f64>>,
    x_lower: Option<Vec<f64>>,
    x_upper: Option<Vec<f64>>,
}

/// Reads an optional bounds array named `name`.
fn read(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<f64>>> {
    obj.filter(|o| !o.is_none())
        .map(|o| bounds_vector(name, o))
        .transpose()
}

/// Checks that paired bounds have one size and `lower < upper` in every entry.
fn check_pair(names: (&str, &str), lo: Option<&Vec<f64>>, hi: Option<&Vec<f64>>) -> PyResult<()> {
    for (name, v, bad) in [
        (names.0, lo, f64::INFINITY),
        (names.1, hi, f64::NEG_INFINITY),
    ] {
        if let Some(i) = v.and_then(|v| v.iter().position(|&b| b == bad)) {
            return Err(value_error(
                name,
                format!("entry {i} is {bad}: no value satisfies it"),
            ));
        }
    }
    if let (Some(lo), Some(hi)) = (lo, hi) {
        if lo.len() != hi.len() {
            return Err(value_error(
                names.1,
                format!(
                    "expected shape ({},) like {}, got ({},)",
                    lo.len(),
                    names.0,
                    hi.len()
                ),
            ));
        }
        if let Some(i) = (0..lo.len()).find(|&i| lo[i] >= hi[i]) {
            return Err(value_error(
                names.0,
                format!(
                    "must be < {} in every entry, got {} >= {} at entry {i}",
                    names.1, lo[i], hi[i]
                ),
            ));
        }
    }
    Ok(())
}

/// `v` (the user's entries over the components `slots`) as a compiled vector of `N`
/// entries, `fill` (unbounded) in the padding, or a `ValueError` naming the argument and
/// the system's size `what`.
fn sized<const N: usize>(
    name: &str,
    v: Option<&Vec<f64>>,
    slots: Slots<'_>,
    fill: f64,
    what: &str,
) -> PyResult<Option<SVector<f64, N>>> {
    let n = slots.len(N);
    match v {
        None => Ok(None),
        Some(v) if v.len() == n => Ok(Some(slots.scatter::<N>(v, fill))),
        Some(v) => Err(value_error(
            name,
            format!(
                "Limits built for {} entries, the system has {what} = {n}: expected shape ({n},)",
                v.len()
            ),
        )),
    }
}

impl PyLimits {
    /// The core limits at the compiled sizes of the system `vi` (rate limits bound to its
    /// period; padding unbounded).
    pub fn to_core<S: Model<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        vi: &S,
    ) -> PyResult<Limits<NX, NU>> {
        let e = vi.embedding();
        if let Some(r) = &self.rate_max {
            let names = vi.input_names();
            if let Some(i) = (0..vi.force_inputs().min(r.len())).find(|&i| r[i].is_finite()) {
                return Err(value_error(
                    "rate_max",
                    format!(
                        "entry {i} is the force input '{}', which has no rate limit \
                         (only kinematic inputs do): use inf there, got {}",
                        names[i], r[i]
                    ),
                ));
            }
        }
        let (inf, ninf) = (f64::INFINITY, f64::NEG_INFINITY);
        let l = Limits::new(
            sized::<NU>("u_lower", self.u_lower.as_ref(), e.u, ninf, "nu")?,
            sized::<NU>("u_upper", self.u_upper.as_ref(), e.u, inf, "nu")?,
            sized::<NU>("rate_max", self.rate_max.as_ref(), e.u, inf, "nu")?,
            sized::<NX>("x_lower", self.x_lower.as_ref(), e.x, ninf, "nx")?,
            sized::<NX>("x_upper", self.x_upper.as_ref(), e.x, inf, "nx")?,
        )
        .map_err(input_error)?;
        l.with_kinematics(vi.kinematics()).map_err(input_error)
    }

    fn out<'py>(py: Python<'py>, v: &Option<Vec<f64>>) -> Option<Bound<'py, PyArray1<f64>>> {
        v.as_ref().map(|v| v.clone().into_pyarray(py))
    }
}

#[pymethods]
impl PyLimits {
    #[new]
    #[pyo3(signature = (u_lower = None, u_upper = None, rate_max = None, x_lower = None, x_upper = None))]
    fn new(
        u_lower: Option<&Bound<'_, PyAny>>,
        u_upper: Option<&Bound<'_, PyAny>>,
        rate_max: Option<&Bound<'_, PyAny>>,
        x_lower: Option<&Bound<'_, PyAny>>,
        x_upper: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let l = Self {
                u_lower: read("u_lower", u_lower)?,
                u_upper: read("u_upper", u_upper)?,
                rate_max: read("rate_max", rate_max)?,
                x_lower: read("x_lower", x_lower)?,
                x_upper: read("x_upper", x_upper)?,
            };
            check_pair(
                ("u_lower", "u_upper"),
                l.u_lower.as_ref(),
                l.u_upper.as_ref(),
            )?;
            check_pair(
                ("x_lower", "x_upper"),
                l.x_lower.as_ref(),
                l.x_upper.as_ref(),
            )?;
            if let Some(r) = &l.rate_max {
                if let Some(i) = r.iter().position(|&v| v <= 0.0) {
                    return Err(value_error(
                        "rate_max",
                        format!(
                            "must be > 0 (inf for unbounded) in every entry, got {} at entry {i}",
                            r[i]
                        ),
                    ));
                }
                let nu = l.u_lower.as_ref().or(l.u_upper.as_ref()).map(Vec::len);
                if let Some(nu) = nu.filter(|&n| n != r.len()) {
                    return Err(value_error(
                        "rate_max",
                        format!(
                            "expected shape ({nu},) like the input bounds, got ({},)",
                            r.len()
                        ),
                    ));
                }
            }
            Ok(l)
        })
    }

    /// Lower input bounds (nu,), or None.
    #[getter]
    fn u_lower<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        Self::out(py, &self.u_lower)
    }
    /// Upper input bounds (nu,), or None.
    #[getter]
    fn u_upper<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        Self::out(py, &self.u_upper)
    }
    /// Rate bounds of the kinematic inputs (nu,), per second, or None.
    #[getter]
    fn rate_max<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        Self::out(py, &self.rate_max)
    }
    /// Lower state bounds (nx,), or None.
    #[getter]
    fn x_lower<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        Self::out(py, &self.x_lower)
    }
    /// Upper state bounds (nx,), or None.
    #[getter]
    fn x_upper<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        Self::out(py, &self.x_upper)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let s = slf.get();
            let args = (
                s.u_lower.clone(),
                s.u_upper.clone(),
                s.rate_max.clone(),
                s.x_lower.clone(),
                s.x_upper.clone(),
            );
            (slf.as_any().get_type(), args).into_pyobject(slf.py())
        })
    }

    fn __repr__(&self) -> String {
        let f = |name: &str, v: &Option<Vec<f64>>| v.as_ref().map(|v| format!("{name}={v:?}"));
        let parts: Vec<String> = [
            f("u_lower", &self.u_lower),
            f("u_upper", &self.u_upper),
            f("rate_max", &self.rate_max),
            f("x_lower", &self.x_lower),
            f("x_upper", &self.x_upper),
        ]
        .into_iter()
        .flatten()
        .collect();
        format!("Limits({})", parts.join(", "))
    }
}

//! Optimizer and controller settings read from Python (one place for both), the
//! reference windows, and the settings' pickled form. Generic over the system's sizes.

use std::time::Duration;

use nalgebra::{SMatrix, SVector};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vi_core::cost::MAX_HORIZON;
use vi_core::parallel::MAX_THREADS;
use vi_core::pronto::{
    MAX_ARMIJO_STEPS, MAX_ITERATIONS, Method, Predictor, Settings, duration_from_secs,
};

use crate::convert::{Arg, count, real};
use crate::embed::{Embedding, Weight};
use crate::errors::{input_error, value_error};
use crate::solution::{method_from_name, unflat};

/// Reads `budget_s`: None, or seconds in [1e-9, 1e9] (at least one nanosecond of the
/// clock; at most 1e9 s so that deadline arithmetic cannot overflow).
pub fn parse_budget(budget_s: Option<Arg<f64>>) -> PyResult<Option<Duration>> {
    let Some(s) = budget_s else {
        return Ok(None);
    };
    let s = real("budget_s", s)?;
    match duration_from_secs(s) {
        Some(d) if !d.is_zero() => Ok(Some(d)),
        _ => Err(value_error(
            "budget_s",
            format!("must be None or a number of seconds >= 1e-9 and <= 1e9, got {s}"),
        )),
    }
}

fn parse_methods(methods: Arg<(String, String)>) -> PyResult<(Method, Method)> {
    let methods = methods.get("methods")?;
    let parse = |s: &str| {
        Method::parse(s).ok_or_else(|| {
            value_error(
                "methods",
                format!("each method must be 'steepest', 'quasi' or 'newton', got '{s}'"),
            )
        })
    };
    Ok((parse(&methods.0)?, parse(&methods.1)?))
}

/// The default `methods`.
pub fn default_methods() -> Arg<(String, String)> {
    Arg::of(("steepest".to_string(), "newton".to_string()))
}

/// The optimizer arguments shared by `optimize` and `RecedingHorizonController`, as
/// passed; [`SettingsArgs::read`] validates them at the system's sizes.
pub struct SettingsArgs<'a, 'py> {
    pub tolerance: Arg<f64>,
    pub max_iterations: Arg<i128>,
    pub methods: Arg<(String, String)>,
    pub projection_q: Option<&'a Bound<'py, PyAny>>,
    pub projection_r: Option<&'a Bound<'py, PyAny>>,
    pub armijo_alpha: Arg<f64>,
    pub armijo_beta: Arg<f64>,
    pub armijo_max_steps: Arg<i128>,
    pub threads: Arg<i128>,
    pub resolve_stages: Arg<bool>,
}

impl SettingsArgs<'_, '_> {
    /// The validated settings (`ValueError`/`TypeError` naming the argument).
    pub fn read<const NX: usize, const NU: usize>(
        self,
        e: Embedding<'_>,
    ) -> PyResult<Settings<NX, NU>> {
        let tolerance = real("tolerance", self.tolerance)?;
        let max_iterations = count("max_iterations", self.max_iterations, 1, MAX_ITERATIONS)?;
        let (first, later) = parse_methods(self.methods)?;
        let armijo_alpha = real("armijo_alpha", self.armijo_alpha)?;
        let armijo_beta = real("armijo_beta", self.armijo_beta)?;
        let armijo_max_steps = count(
            "armijo_max_steps",
            self.armijo_max_steps,
            1,
            MAX_ARMIJO_STEPS,
        )?;
        let threads = count("threads", self.threads, 1, MAX_THREADS)?;
        let resolve_stages = self.resolve_stages.get("resolve_stages")?;
        let s = Settings {
            tolerance,
            max_iterations,
            first_method: first,
            first_method_iterations: 1,
            method: later,
            projection_q: match self.projection_q {
                Some(m) => {
                    Embedding::weight::<NX>("projection_Q", m, e.x, Weight::SemidefiniteUnitPad)?
                }
                None => SMatrix::identity(),
            },
            projection_r: match self.projection_r {
                Some(m) => Embedding::weight::<NU>("projection_R", m, e.u, Weight::Definite)?,
                None => SMatrix::identity(),
            },
            armijo_alpha,
            armijo_beta,
            armijo_max_steps,
            threads,
            resolve_stages,
            ..Settings::default()
        };
        s.validate().map_err(input_error)?;
        Ok(s)
    }
}

/// Reads a reference window: X_ref (N+1, nx) and U_ref (N, nu), 1 <= N <= 1_000_000, the
/// user's arrays of the system embedded by `e`.
#[allow(clippy::type_complexity)]
pub fn reference_window<const NX: usize, const NU: usize>(
    e: Embedding<'_>,
    x_ref: &Bound<'_, PyAny>,
    u_ref: &Bound<'_, PyAny>,
    n: Option<usize>,
    names: (&str, &str),
) -> PyResult<(Vec<SVector<f64, NX>>, Vec<SVector<f64, NU>>)> {
    let us = e.u.read_rows::<NU>(names.1, u_ref, n)?;
    if us.is_empty() {
        return Err(value_error(
            names.1,
            "expected a horizon N >= 1, got 0 inputs",
        ));
    }
    if us.len() > MAX_HORIZON {
        return Err(value_error(
            names.1,
            format!("expected a horizon N <= {MAX_HORIZON}, got {}", us.len()),
        ));
    }
    let xs = e.x.read_rows::<NX>(names.0, x_ref, Some(us.len() + 1))?;
    Ok((xs, us))
}

fn predictor_code(p: Predictor) -> u8 {
    match p {
        Predictor::Zero => 0,
        Predictor::Last => 1,
        Predictor::Max => 2,
        Predictor::Average => 3,
    }
}

fn predictor_from_code(c: u8) -> PyResult<Predictor> {
    Ok(match c {
        0 => Predictor::Zero,
        1 => Predictor::Last,
        2 => Predictor::Max,
        3 => Predictor::Average,
        _ => return Err(value_error("state", format!("unknown predictor {c}"))),
    })
}

pub fn settings_state<'py, const NX: usize, const NU: usize>(
    py: Python<'py>,
    s: &Settings<NX, NU>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tolerance", s.tolerance)?;
    d.set_item("max_iterations", s.max_iterations)?;
    d.set_item("first_method", s.first_method.as_str())?;
    d.set_item("first_method_iterations", s.first_method_iterations)?;
    d.set_item("method", s.method.as_str())?;
    d.set_item("projection_q", s.projection_q.as_slice().to_vec())?;
    d.set_item("projection_r", s.projection_r.as_slice().to_vec())?;
    d.set_item("armijo_alpha", s.armijo_alpha)?;
    d.set_item("armijo_beta", s.armijo_beta)?;
    d.set_item("armijo_max_steps", s.armijo_max_steps)?;
    d.set_item("predictor", predictor_code(s.predictor))?;
    d.set_item("first_direction_factor", s.first_direction_factor)?;
    d.set_item("threads", s.threads)?;
    d.set_item("resolve_stages", s.resolve_stages)?;
    Ok(d)
}

/// `d[key]` extracted, or a `ValueError` naming the key.
pub fn item<T>(d: &Bound<'_, PyDict>, key: &str) -> PyResult<T>
where
    for<'a, 'py> T: FromPyObject<'a, 'py>,
{
    d.get_item(key)?
        .ok_or_else(|| value_error("state", format!("missing '{key}'")))?
        .extract::<T>()
        .map_err(|_| value_error("state", format!("bad '{key}'")))
}

/// `d[key]` extracted, `None` when absent, or a `ValueError` naming the key.
pub fn optional_item<T>(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<T>>
where
    for<'a, 'py> T: FromPyObject<'a, 'py>,
{
    d.get_item(key)?
        .map(|v| {
            v.extract::<T>()
                .map_err(|_| value_error("state", format!("bad '{key}'")))
        })
        .transpose()
}

pub fn matrix_item<const R: usize, const C: usize>(
    d: &Bound<'_, PyDict>,
    key: &str,
) -> PyResult<SMatrix<f64, R, C>> {
    let v: Vec<f64> = item(d, key)?;
    let mut m = unflat::<R, C>(key, &v)?;
    match (m.len(), m.pop()) {
        (1, Some(m)) => Ok(m),
        _ => Err(value_error("state", format!("bad '{key}'"))),
    }
}

pub fn settings_from_state<const NX: usize, const NU: usize>(
    d: &Bound<'_, PyDict>,
) -> PyResult<Settings<NX, NU>> {
    let s = Settings {
        tolerance: item(d, "tolerance")?,
        max_iterations: item(d, "max_iterations")?,
        first_method: method_from_name(&item::<String>(d, "first_method")?)?,
        first_method_iterations: item(d, "first_method_iterations")?,
        method: method_from_name(&item::<String>(d, "method")?)?,
        projection_q: matrix_item::<NX, NX>(d, "projection_q")?,
        projection_r: matrix_item::<NU, NU>(d, "projection_r")?,
        armijo_alpha: item(d, "armijo_alpha")?,
        armijo_beta: item(d, "armijo_beta")?,
        armijo_max_steps: item(d, "armijo_max_steps")?,
        predictor: predictor_from_code(item(d, "predictor")?)?,
        first_direction_factor: item(d, "first_direction_factor")?,
        // Absent from states pickled before these settings existed: their defaults.
        threads: optional_item(d, "threads")?.unwrap_or(1),
        resolve_stages: optional_item(d, "resolve_stages")?.unwrap_or(false),
    };
    s.validate().map_err(input_error)?;
    Ok(s)
}

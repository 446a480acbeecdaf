//! Python bindings of `vi_core`: the `craneopt._core` extension module.
// Methods return tuples of numpy arrays, which clippy counts as complex types.
#![allow(clippy::type_complexity)]
use pyo3::prelude::*;

mod convert;
mod errors;
mod interrupt;
mod lqr;
mod pronto;
mod vi;

/// State dimension of the crane.
pub(crate) const NX: usize = 8;
/// Input dimension of the crane.
pub(crate) const NU: usize = 2;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CraneoptError", py.get_type::<errors::CraneoptError>())?;
    m.add(
        "ConvergenceError",
        py.get_type::<errors::ConvergenceError>(),
    )?;
    m.add("LqrError", py.get_type::<errors::LqrError>())?;
    m.add_class::<vi::PyPlanarCrane>()?;
    m.add_class::<vi::PyMidpointVI>()?;
    m.add_class::<vi::PyStepInfo>()?;
    m.add_class::<pronto::PyStatus>()?;
    m.add_class::<pronto::PyIterationRecord>()?;
    m.add_class::<pronto::PySolution>()?;
    m.add_class::<pronto::PyRecedingHorizonController>()?;
    m.add_function(wrap_pyfunction!(pronto::optimize, m)?)?;
    m.add_function(wrap_pyfunction!(lqr::py_tv_lqr, m)?)?;
    m.add_function(wrap_pyfunction!(lqr::py_dare, m)?)?;
    Ok(())
}

//! Python bindings of `vi_core`: the `craneopt._core` extension module.
use pyo3::prelude::*;

mod convert;
mod errors;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CraneoptError", py.get_type::<errors::CraneoptError>())?;
    m.add("ConvergenceError", py.get_type::<errors::ConvergenceError>())?;
    m.add("LqrError", py.get_type::<errors::LqrError>())?;
    Ok(())
}

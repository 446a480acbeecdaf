//! Python bindings of `vi_core`: the `craneopt._core` extension module.
//!
//! Every class and function is written once, generic over the system, and dispatched over
//! the built-in systems and the size classes of frames systems (see [`systems`],
//! [`frames`]): `MidpointVI`, `optimize`, `Solution`, `Limits` and
//! `RecedingHorizonController` accept any of them, and their array sizes follow it (the
//! user's, through [`embed`]).
// Methods return tuples of numpy arrays, which clippy counts as complex types.
#![allow(clippy::type_complexity)]
use pyo3::prelude::*;

mod controller;
mod convert;
mod embed;
mod errors;
mod frames;
mod integrators;
mod interrupt;
mod limits;
mod lqr;
mod optimize;
mod settings;
mod solution;
mod systems;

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
    m.add_class::<systems::PyPlanarCrane>()?;
    m.add_class::<systems::PySpatialCrane>()?;
    m.add_class::<frames::PyFramesSystem>()?;
    m.add_class::<integrators::PyMidpointVI>()?;
    m.add_class::<integrators::PyStepInfo>()?;
    m.add_class::<solution::PyStatus>()?;
    m.add_class::<solution::PyIterationRecord>()?;
    m.add_class::<solution::PySolution>()?;
    m.add_class::<controller::PyRecedingHorizonController>()?;
    m.add_class::<limits::PyLimits>()?;
    m.add_function(wrap_pyfunction!(optimize::optimize, m)?)?;
    m.add_function(wrap_pyfunction!(lqr::py_tv_lqr, m)?)?;
    m.add_function(wrap_pyfunction!(lqr::py_dare, m)?)?;
    Ok(())
}

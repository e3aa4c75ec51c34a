//! Python bindings of `wsdensity`: the native module `wsdensity._wsdensity`.
//!
//! The Python package (`python/wsdensity/`) re-exports everything defined here; its type stubs
//! (`_wsdensity.pyi`) document the Python side. This crate holds no algorithms: every call
//! converts arguments, runs the library (`wsdensity`, which is free of pyo3) and converts the
//! result.
//!
//! * Long calls run on a worker thread while the calling thread waits with the GIL released
//!   and checks for signals ([`blocking::run`]): other Python threads keep running, and Ctrl-C
//!   cancels the work and raises `KeyboardInterrupt`.
//! * Library errors become `ValueError`, `MemoryError` or `OSError` ([`errors::to_py`]).
//! * Arrays of results are numpy views of the Rust arrays (no copy), read-only.
#![deny(missing_docs)]

mod array;
mod blocking;
mod density;
mod design;
mod errors;
mod ik;
mod manipulator;
mod series;
mod settings;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _wsdensity(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEFAULT_MAX_CONFIGURATIONS", wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS)?;
    m.add_class::<manipulator::Manipulator>()?;
    m.add_class::<density::Density>()?;
    m.add_class::<series::Series>()?;
    m.add_class::<ik::IkPlan>()?;
    m.add_class::<ik::Solution>()?;
    m.add_class::<ik::Solutions>()?;
    m.add_class::<design::Design>()?;
    m.add_function(wrap_pyfunction!(design::design, m)?)?;
    m.add_function(wrap_pyfunction!(density::workspace, m)?)?;
    m.add_function(wrap_pyfunction!(density::enumerate, m)?)?;
    m.add_function(wrap_pyfunction!(density::sample, m)?)?;
    m.add_function(wrap_pyfunction!(density::load, m)?)?;
    m.add_function(wrap_pyfunction!(density::convolve, m)?)?;
    m.add_function(wrap_pyfunction!(density::power, m)?)?;
    m.add_function(wrap_pyfunction!(series::fit, m)?)?;
    Ok(())
}

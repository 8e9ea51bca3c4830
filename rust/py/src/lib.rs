//! Python bindings for quadgain: `quadgain._core`. Translation only.
use pyo3::prelude::*;

/// The private extension module behind the `quadgain` package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

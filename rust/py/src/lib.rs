//! Python bindings for quadgain: `quadgain._core`. Translation only: every method converts
//! its arguments, calls the core crates and converts the result; errors map to the classes of
//! `quadgain.exceptions` in one place (`errors.rs`). Rust panics surface as Python exceptions
//! (`PyO3`'s `PanicException`), never as an abort.
mod env;
mod errors;
mod oracle;
mod regulator;
mod study;

use pyo3::prelude::*;

/// The private extension module behind the `quadgain` package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<env::PyEnv>()?;
    m.add_class::<env::PyBatchEnv>()?;
    m.add_class::<regulator::PyRegulator>()?;
    m.add_function(wrap_pyfunction!(oracle::oracle_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(oracle::default_distribution, m)?)?;
    m.add_function(wrap_pyfunction!(oracle::default_oracle_settings, m)?)?;
    m.add_function(wrap_pyfunction!(study::study_plan, m)?)?;
    m.add_function(wrap_pyfunction!(study::fly_study_jobs, m)?)?;
    m.add_function(wrap_pyfunction!(study::write_study_report, m)?)?;
    m.add("FEATURE_NAMES", quadgain_control::FEATURE_NAMES.to_vec())?;
    m.add("FEATURE_CLIP", f64::from(quadgain_control::features::FEATURE_CLIP))?;
    m.add("SCENARIOS", quadgain_sim::Scenario::builtin_names().to_vec())?;
    m.add("MAX_NUM_ENVS", quadgain_env::MAX_NUM_ENVS)?;
    m.add("MAX_NUM_THREADS", quadgain_env::MAX_NUM_THREADS)?;
    m.add("SNAPSHOT_VERSION", quadgain_env::EnvSnapshot::VERSION)?;
    Ok(())
}

//! The one place where core errors become Python exceptions.
//!
//! The exception classes live in `quadgain.exceptions` (Python), because configuration errors
//! must subclass both the package's base error and `ValueError`, which needs multiple
//! inheritance. Each core error variant maps to one class here.
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::PyType;
use quadgain_control::ControlError;
use quadgain_env::EnvError;
use quadgain_nn::NnError;

/// Python exception classes, by name, cached after the first lookup.
fn class<'py>(py: Python<'py>, name: &'static str) -> PyResult<Bound<'py, PyType>> {
    static MODULE: GILOnceCell<Py<PyModule>> = GILOnceCell::new();
    let module = MODULE.get_or_try_init(py, || py.import("quadgain.exceptions").map(Bound::unbind))?;
    Ok(module.bind(py).getattr(name)?.downcast_into::<PyType>()?)
}

/// Build an exception of class `name` with `message`.
pub fn raise(py: Python<'_>, name: &'static str, message: String) -> PyErr {
    match class(py, name) {
        Ok(cls) => PyErr::from_type(cls, message),
        Err(e) => PyRuntimeError::new_err(format!("{message} (and quadgain.exceptions could not be loaded: {e})")),
    }
}

/// Map a control-crate error to its Python exception.
pub fn control(py: Python<'_>, e: &ControlError) -> PyErr {
    let name = match e {
        ControlError::NonFiniteAction { .. } | ControlError::NonFiniteBatchAction { .. } => "InvalidActionError",
        ControlError::SnapshotMpcMismatch { .. } | ControlError::SnapshotWindow { .. } => "SnapshotError",
        ControlError::Finished => "EpisodeFinishedError",
        ControlError::Sim(_) | ControlError::Path(_) => "ScenarioError",
        ControlError::RegulatorFeatures { .. }
        | ControlError::RegulatorWindow { .. }
        | ControlError::MissingRegulator { .. }
        | ControlError::Network(_) => "RegulatorError",
        _ => "ConfigError",
    };
    raise(py, name, e.to_string())
}

/// Map a harness error to its Python exception (loop errors as [`control`]).
pub fn env(py: Python<'_>, e: &EnvError) -> PyErr {
    let name = match e {
        EnvError::Control(c) => return control(py, c),
        EnvError::EnvIndex { .. } => "EnvIndexError",
        EnvError::Scenario(_) | EnvError::Path(_) | EnvError::PlantDt { .. } => "ScenarioError",
        EnvError::Snapshot(_) => "SnapshotError",
        _ => "ConfigError",
    };
    raise(py, name, e.to_string())
}

/// Map a regulator-network error to its Python exception: every `NnError` (unreadable file,
/// manifest field, tensor name / shape / dtype, checksum, input length, non-finite input) is a
/// `RegulatorError`, with the core's message, which names the field, tensor or index.
pub fn nn(py: Python<'_>, e: &NnError) -> PyErr {
    raise(py, "RegulatorError", e.to_string())
}

/// Convert a core `Result` into a `PyResult<T>`.
pub trait IntoPy<T> {
    /// The conversion.
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, ControlError> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| control(py, &e))
    }
}

impl<T> IntoPy<T> for Result<T, EnvError> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| env(py, &e))
    }
}

impl<T> IntoPy<T> for Result<T, NnError> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| nn(py, &e))
    }
}

/// Map a study error to its Python exception: a scenario it names is a `ScenarioError`, every
/// other problem of the spec a `ConfigError` (the message names the field).
pub fn study(py: Python<'_>, e: &quadgain_env::StudyError) -> PyErr {
    let name = match e {
        quadgain_env::StudyError::Scenario { .. } | quadgain_env::StudyError::Override { .. } => "ScenarioError",
        _ => "ConfigError",
    };
    raise(py, name, e.to_string())
}

/// Map an output error to its Python exception, an `OutputError` (a subclass of `OSError`):
/// an output that is an input, not a regular file, in a missing or busy folder, or a failed
/// write (the message names the path).
pub fn output(py: Python<'_>, e: &quadgain_env::OutputError) -> PyErr {
    raise(py, "OutputError", e.to_string())
}

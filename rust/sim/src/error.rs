//! Error types of the simulator.
//!
//! Every fallible constructor returns [`SimError`]; scenario loading returns [`ScenarioError`],
//! which names the file (or source) and the offending field. Nothing in this crate panics on
//! bad input.

use thiserror::Error;

/// Errors raised while building or configuring a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A numeric parameter is out of its admissible range or not finite.
    #[error("invalid parameter `{field}` = {value}: must be {requirement}")]
    InvalidParameter {
        /// dotted path of the field, e.g. `mass` or `components[2].dryden.sigma_mps[0]`
        field: String,
        /// the rejected value
        value: f64,
        /// what the value must satisfy, in words
        requirement: &'static str,
    },
    /// An index (e.g. a motor number) is outside its range.
    #[error("invalid index `{field}` = {value}: must be in {min}..={max}")]
    InvalidIndex {
        /// dotted path of the field
        field: String,
        /// the rejected value
        value: usize,
        /// smallest admissible value
        min: usize,
        /// largest admissible value
        max: usize,
    },
    /// A disturbance preset name is not known.
    #[error("unknown disturbance preset `{name}`; valid presets: {valid}")]
    UnknownPreset {
        /// the requested name
        name: String,
        /// comma-separated list of the valid names
        valid: String,
    },
}

impl SimError {
    /// Shorthand for [`SimError::InvalidParameter`].
    #[must_use]
    pub fn invalid(field: impl Into<String>, value: f64, requirement: &'static str) -> Self {
        Self::InvalidParameter { field: field.into(), value, requirement }
    }

    /// The same error with `prefix.` prepended to the field path (used when a nested config
    /// is validated as part of a larger one).
    #[must_use]
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Self::InvalidParameter { field, value, requirement } => {
                Self::InvalidParameter { field: join(prefix, &field), value, requirement }
            }
            Self::InvalidIndex { field, value, min, max } => {
                Self::InvalidIndex { field: join(prefix, &field), value, min, max }
            }
            other @ Self::UnknownPreset { .. } => other,
        }
    }
}

fn join(prefix: &str, field: &str) -> String {
    if field.starts_with('[') {
        format!("{prefix}{field}")
    } else {
        format!("{prefix}.{field}")
    }
}

/// Checks `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, value, "finite and > 0"))
    }
}

/// Checks `value` is finite and non-negative.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, value, "finite and >= 0"))
    }
}

/// Checks `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), SimError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SimError::invalid(field, value, "finite"))
    }
}

/// Checks every element of `values` is finite.
pub(crate) fn finite_all(field: &str, values: &[f64]) -> Result<(), SimError> {
    for (i, v) in values.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *v)?;
    }
    Ok(())
}

/// Errors raised while loading a scenario.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The scenario file could not be read.
    #[error("{path}: cannot read scenario file: {message}")]
    Io {
        /// file path
        path: String,
        /// the operating system's message
        message: String,
    },
    /// The scenario file is larger than [`MAX_SCENARIO_FILE_BYTES`](crate::limits::MAX_SCENARIO_FILE_BYTES).
    #[error("{path}: larger than the {limit_bytes}-byte limit for scenario files (MAX_SCENARIO_FILE_BYTES)")]
    TooLarge {
        /// file path
        path: String,
        /// the limit, bytes
        limit_bytes: u64,
    },
    /// The JSON text is malformed, has an unknown field, a missing field or a wrong type.
    #[error("{source_name}:{line}:{column}: field `{field}`: {message}")]
    Parse {
        /// file name (or other label) of the text
        source_name: String,
        /// dotted path of the field at the error position (`<root>` at top level)
        field: String,
        /// 1-based line of the error
        line: usize,
        /// 1-based column of the error
        column: usize,
        /// `serde_json`'s message
        message: String,
    },
    /// The scenario parsed but a value in it is invalid.
    #[error("{source_name}: {source}")]
    Invalid {
        /// file name (or other label) of the text
        source_name: String,
        /// what is wrong
        #[source]
        source: SimError,
    },
    /// `Scenario::builtin` was asked for a name that is not built in.
    #[error("unknown built-in scenario `{name}`; valid names: {valid}")]
    UnknownBuiltin {
        /// the requested name
        name: String,
        /// comma-separated list of the valid names
        valid: String,
    },
}

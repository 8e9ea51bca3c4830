//! The error type every subcommand returns.
use quadgain_sim::path::PathError;

/// Why a subcommand failed; printed as `error: <message>`, exit status 2.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// Loading or building a reference path failed.
    #[error(transparent)]
    Path(#[from] PathError),
    /// Writing the output failed (e.g. a closed pipe).
    #[error("cannot write the output: {0}")]
    Output(#[from] std::io::Error),
    /// Serialising the JSON output failed.
    #[error("cannot serialise the output: {0}")]
    Json(#[from] serde_json::Error),
}

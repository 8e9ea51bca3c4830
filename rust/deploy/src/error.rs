//! The error type every subcommand returns.
use std::path::PathBuf;

use quadgain_control::ControlError;
use quadgain_env::EnvError;
use quadgain_nn::NnError;
use quadgain_sim::path::PathError;
use quadgain_sim::ScenarioError;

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
    /// A scenario could not be loaded (names the file, line and field).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A controller, flight or configuration problem.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// An env, evaluation or tuner problem.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// An exported regulator could not be loaded (names the tensor or field).
    #[error("regulator: {0}")]
    Regulator(#[from] NnError),
    /// Reading or writing a named file failed.
    #[error("{path}: {source}", path = .0.display(), source = .1)]
    File(PathBuf, std::io::Error),
    /// The arguments do not make sense together.
    #[error("{0}")]
    Usage(String),
}

//! The error type every subcommand returns, and the exit status it maps to.
use std::path::PathBuf;

use quadgain_control::ControlError;
use quadgain_env::EnvError;
use quadgain_nn::NnError;
use quadgain_sim::path::PathError;
use quadgain_sim::ScenarioError;

/// Why a subcommand failed; printed as `error: <message>`, exit status 2 (a closed stdout
/// pipe is not a failure: see [`CliError::is_broken_pipe`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CliError {
    /// Loading or building a reference path failed.
    #[error(transparent)]
    Path(#[from] PathError),
    /// Writing standard output failed.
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
    /// An exported regulator could not be loaded (names the file and the tensor or field).
    #[error("regulator: {0}")]
    Regulator(#[from] NnError),
    /// Reading or writing a named file failed.
    #[error("{path}: {source}", path = .0.display(), source = .1)]
    File(PathBuf, std::io::Error),
    /// An output file or folder cannot be written: it is an input, not a regular file, its
    /// folder is missing or busy, or the write failed (names the path).
    #[error(transparent)]
    Write(#[from] quadgain_env::OutputError),
    /// A study spec is invalid or names a scenario that cannot be loaded (names the field).
    #[error(transparent)]
    Study(#[from] quadgain_env::StudyError),
    /// The ramp to failure could not be planned or flown.
    #[error(transparent)]
    Ramp(#[from] quadgain_env::study::RampError),
    /// The study flies no flight: every part is empty (zero seeds, draws or intensities).
    #[error("the study has no flight: every part is empty (give some --seeds, --sweep-seeds, --monte-carlo, --urban-canyon, --aqb or --ramp-seeds, or a spec with seeds)")]
    EmptyStudy,
    /// Neither `--scenario` nor `--scenario-file` was given.
    #[error("name a scenario with --scenario NAME or --scenario-file FILE")]
    NoScenario,
    /// A partial tune into an existing gains file asked for another budget than the file's.
    #[error(
        "{}: its entries were tuned with the budget {file_budget}, this run asks for {budget}; every \
         controller is tuned with the same budget: use the file's budget, tune --controllers all, or write elsewhere with --out",
        path.display()
    )]
    TuneBudgetMismatch {
        /// the gains file
        path: PathBuf,
        /// its `report.budget`, as JSON
        file_budget: String,
        /// the budget asked for, as JSON
        budget: String,
    },
    /// The worker thread pool could not be built.
    #[error("--threads: cannot build the thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
}

impl CliError {
    /// Whether this is a write to a closed standard output (`quadgain fly --json | head`):
    /// `main` then exits 0 quietly, as `head`'s reader asked for no more.
    #[must_use]
    pub fn is_broken_pipe(&self) -> bool {
        match self {
            Self::Output(e) => e.kind() == std::io::ErrorKind::BrokenPipe,
            Self::Json(e) => e.io_error_kind() == Some(std::io::ErrorKind::BrokenPipe),
            _ => false,
        }
    }
}

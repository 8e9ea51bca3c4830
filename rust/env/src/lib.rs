//! # quadgain-env
//!
//! The harness that drives the closed loop of `quadgain-control`: the learning environment's
//! logic ([`env`]), the batch of envs stepped in parallel ([`batch`]), the process-wide caches
//! they share ([`cache`]), evaluation with the calm twin ([`eval`]) and the gain tuner
//! ([`tune`]). The controller itself (MPC, SMDOB, PID, features, the loop) stays in
//! `quadgain-control`; the Python bindings and the CLI call this crate.
#![deny(missing_docs)]

pub mod batch;
pub mod cache;
mod cem;
pub mod distribution;
pub mod env;
pub mod error;
pub mod eval;
pub mod oracle;
pub mod output;
pub mod pareto;
pub mod study;
pub mod tune;

pub use batch::{AutoReset, BatchEnv, BatchOutput, MAX_BATCH_OBS_FLOATS, MAX_NUM_ENVS, MAX_NUM_THREADS};
pub use env::{Env, EnvConfig, EnvDistribution, EnvSnapshot, ResetOptions, RewardConfig, Transition};
pub use distribution::{DistributionSpec, Episode, Length, Split};
pub use error::{EnvError, SnapshotError};
pub use eval::{EvalRow, RegulatorFactory};
pub use oracle::{Behaviour, OracleSettings};
pub use output::{AtomicFile, OutputError, OutputFolder};
pub use study::{FlightJob, Part, StudyError, StudyRow, StudySpec};

//! Errors of the harness: bad env configuration, reset options, thread pool, tuner budget.
//!
//! Errors of the loop itself pass through as [`EnvError::Control`]; every other variant names
//! the field or the setting at fault.
use quadgain_control::{ControlError, ControllerKind};
use quadgain_sim::path::PathError;
use quadgain_sim::{ScenarioError, SimError};
use thiserror::Error;

/// Bad configuration or input to the env, the batch, the evaluation or the tuner.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EnvError {
    /// The closed loop refused its input (names the parameter, dimension or index).
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A JSON document (env config, reset options) is malformed; serde's message names the key.
    #[error("{what}: {source}")]
    Json {
        /// which document (`env config`, `reset options`)
        what: &'static str,
        /// serde's error, with the key and position
        #[source]
        source: serde_json::Error,
    },
    /// A scenario name or document is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A scenario's path could not be built.
    #[error(transparent)]
    Path(#[from] PathError),
    /// A pinned perturbation is invalid.
    #[error("options.perturbation: {0}")]
    Perturbation(#[source] SimError),
    /// The env's controller has no adaptive PID, so the action would be ignored.
    #[error(
        "controller `{0}` does not adapt its gains, so the action would be ignored; use hybrid, hybrid-no-smdob or hybrid-no-hinf"
    )]
    NotAdaptive(ControllerKind),
    /// `scenarios` is empty and no `scenario_json` is given.
    #[error("scenarios: name at least one scenario")]
    NoScenario,
    /// Two settings that exclude each other are both given (the error names both).
    #[error("{first} and {second} are both given; {reason}")]
    Conflicting {
        /// the first setting
        first: &'static str,
        /// the setting it excludes
        second: &'static str,
        /// why they exclude each other
        reason: &'static str,
    },
    /// The batch's thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    /// A process-wide cache's lock was poisoned by a panic in another thread.
    #[error("the process-wide {0} cache is poisoned (a thread panicked while holding it)")]
    CachePoisoned(&'static str),
    /// The tuner's budget is inconsistent.
    #[error("tune: {0}")]
    TuneBudget(&'static str),
    /// The hybrid flies hybrid-fixed's base gains: tuning it separately is refused.
    #[error("hybrid flies hybrid-fixed's base gains (its regulator adapts them); tune hybrid-fixed")]
    TuneHybrid,
    /// A snapshot is malformed or does not belong to this env.
    #[error("snapshot: {0}")]
    Snapshot(#[from] SnapshotError),
    /// A size is beyond its documented limit (checked before anything is built).
    #[error("{name} = {value} is beyond the limit of {limit}")]
    Limit {
        /// the argument (`num_envs`, `num_threads`)
        name: &'static str,
        /// the value given
        value: usize,
        /// the largest value accepted
        limit: usize,
    },
    /// An env index outside the batch.
    #[error("env index {index} is out of range for a batch of {num_envs} envs")]
    EnvIndex {
        /// the index given
        index: usize,
        /// the batch's size
        num_envs: usize,
    },
    /// A scenario's physics step disagrees with the loop's physics rate.
    #[error("{field} = {value} s: must be 1 / physics_hz = {expected} s (the loop's physics runs at {physics_hz} Hz)")]
    PlantDt {
        /// where the value is (`plant.dt` of the scenario named)
        field: String,
        /// the scenario's physics step, s
        value: f64,
        /// the step the loop needs, s
        expected: f64,
        /// the loop's physics rate, Hz
        physics_hz: u32,
    },
    /// The training distribution spec is inconsistent (names the field).
    #[error("distribution spec: {0}")]
    Distribution(String),
    /// A split name other than `train`, `validation`, `test` (or `nominal` where allowed).
    #[error("unknown split `{0}`: use train, validation, test or nominal")]
    UnknownSplit(String),
    /// An episode index past its split's seed range.
    #[error("episode index {index} is past the split's {available} episodes")]
    EpisodeIndex {
        /// the index asked for
        index: u64,
        /// episodes in the split
        available: u64,
    },
    /// The oracle's settings are inconsistent (names the field).
    #[error("oracle settings: {0}")]
    OracleSettings(String),
}

/// Why a snapshot cannot be restored.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SnapshotError {
    /// Not a snapshot document: serde's message, with the top-level field at fault if known.
    #[error("malformed snapshot{at}: {source}")]
    Malformed {
        /// `` (field `steps`)`` where one field is at fault, else empty
        at: String,
        /// serde's error
        #[source]
        source: serde_json::Error,
    },
    /// A snapshot of another format version (or none).
    #[error("format version {found} is not supported (this build reads version {expected})")]
    Version {
        /// the version in the snapshot (`none` when absent)
        found: String,
        /// the version this build writes and reads
        expected: u32,
    },
    /// A snapshot taken from an env of another configuration.
    #[error(
        "it belongs to another env configuration (config fingerprint {found:016x}, this env's is {expected:016x}); \
         restore it only into an env built with the same scenarios, controller, window, outer_hz, \
         max_episode_steps, perturbation, wind_scale and reward"
    )]
    ConfigMismatch {
        /// the snapshot's fingerprint
        found: u64,
        /// this env's fingerprint
        expected: u64,
    },
    /// A step counter beyond the episode's limit, or disagreeing with the flight's.
    #[error("steps = {steps} {reason}")]
    Steps {
        /// the snapshot's step counter
        steps: u64,
        /// what is wrong with it
        reason: String,
    },
}

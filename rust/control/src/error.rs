//! Errors of the control crate: configuration and dimension problems.
//!
//! A solver outcome (infeasible, max iterations, ...) is never an error: it is a status
//! on the solution. These errors are for bad input at construction or call time.
use thiserror::Error;

/// Bad configuration or input to a controller, observer or the closed loop.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ControlError {
    /// A parameter is outside its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// parameter name as written in the config
        name: &'static str,
        /// the offending value
        value: f64,
        /// what the admissible range is
        reason: String,
    },
    /// A vector or matrix has the wrong size.
    #[error("dimension mismatch for {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// what was passed
        what: &'static str,
        /// expected length
        expected: usize,
        /// received length
        got: usize,
    },
    /// A per-step input (measurement, command, feature, alpha) is NaN or infinite.
    #[error("non-finite input `{name}`[{index}] = {value}")]
    NonFinite {
        /// which input (e.g. `y`, `alpha`, `features`)
        name: &'static str,
        /// element index inside that input (0 for a scalar)
        index: usize,
        /// the offending value
        value: f64,
    },
    /// A computation needs more samples than it was given (e.g. metrics of an empty log).
    #[error("insufficient data for {what}: need at least {needed}, got {got}")]
    InsufficientData {
        /// what was being computed
        what: &'static str,
        /// minimum number of samples
        needed: usize,
        /// number of samples received
        got: usize,
    },
    /// A name (controller, scenario, ...) that is not one of the valid ones.
    #[error("unknown {what} `{name}`; valid: {valid}")]
    UnknownName {
        /// what kind of name
        what: &'static str,
        /// the name given
        name: String,
        /// the valid names, comma separated
        valid: String,
    },
    /// A scenario or its path could not be built (the message names the file and field).
    #[error("scenario: {0}")]
    Scenario(String),
    /// A configuration document (JSON) is malformed; the message names the field.
    #[error("{0}")]
    Config(String),
    /// A snapshot does not fit the loop it is restored into.
    #[error("snapshot does not fit: {0}")]
    Snapshot(String),
    /// A step was asked of a run or episode that has ended.
    #[error("the run has ended (crashed or finished); reset it before stepping again")]
    Finished,
    /// An action entry is NaN or infinite.
    #[error("action[{index}] is not finite ({value})")]
    NonFiniteAction {
        /// index in the 12-vector
        index: usize,
        /// the value
        value: f64,
    },
    /// An action entry of a batch is NaN or infinite.
    #[error("actions[{env}, {index}] is not finite ({value})")]
    NonFiniteBatchAction {
        /// env row
        env: usize,
        /// index in the 12-vector
        index: usize,
        /// the value
        value: f64,
    },
    /// The learned regulator failed (bad window, network error).
    #[error("regulator: {0}")]
    Regulator(String),
    /// The H-infinity attenuation level is at or below the smallest admissible value.
    #[error(
        "H-infinity gamma = {gamma} is inadmissible: gamma^2 I - Gamma_s^T Qbar Gamma_s must be positive \
         definite, so gamma must exceed gamma_min = {gamma_min} (sqrt of the largest eigenvalue of \
         Gamma_s^T Qbar Gamma_s, disturbance measured in units of disturbance_unit_mps2 = {disturbance_unit_mps2} m/s^2)"
    )]
    InadmissibleGamma {
        /// the configured gamma
        gamma: f64,
        /// the smallest admissible gamma (exclusive bound), same scaled units
        gamma_min: f64,
        /// the disturbance unit that scales the channel, m/s^2
        disturbance_unit_mps2: f64,
    },
    /// A matrix that must be positive definite is not (e.g. a QP Hessian).
    #[error("{what} is not positive definite")]
    NotPositiveDefinite {
        /// which matrix
        what: &'static str,
    },
    /// The QP solver could not be set up.
    #[error("QP solver setup failed: {reason}")]
    SolverSetup {
        /// the solver's message
        reason: String,
    },
    /// An input holds a NaN or an infinity.
    #[error("non-finite value in {what}")]
    NonFiniteInput {
        /// which argument
        what: &'static str,
    },
}

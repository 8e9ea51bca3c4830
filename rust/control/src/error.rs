//! Errors of the control crate: configuration and dimension problems.
//!
//! A solver outcome (infeasible, max iterations, ...) is never an error: it is a status
//! on the solution. These errors are for bad input at construction or call time.
use quadgain_nn::NnError;
use quadgain_sim::path::PathError;
use quadgain_sim::SimError;
use thiserror::Error;

/// Why Clarabel could not be set up for the MPC's QP.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SolverSetupError {
    /// Building the solver failed.
    #[error(transparent)]
    Build(#[from] clarabel::solver::SolverError),
    /// Passing data through the update path failed.
    #[error(transparent)]
    Update(#[from] clarabel::solver::DataUpdateError),
    /// The settings builder refused the settings.
    #[error(transparent)]
    Settings(#[from] clarabel::solver::DefaultSettingsBuilderError),
    /// Clarabel refuses data updates for this problem (the MPC needs them every step).
    #[error("Clarabel refuses data updates for this problem")]
    UpdatesRefused,
}

/// Bad configuration or input to a controller, observer or the closed loop.
#[derive(Debug, Error)]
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
    /// A scenario's parameters or its world could not be built (names the field).
    #[error("scenario: {0}")]
    Sim(#[from] SimError),
    /// A scenario's path could not be built (names the file, line and field).
    #[error(transparent)]
    Path(#[from] PathError),
    /// A gains file is not valid JSON of the expected form (serde's message names the key).
    #[error("{file}: {source}")]
    GainsJson {
        /// the file (or `tuned/gains.json` for the embedded one)
        file: String,
        /// serde's error
        #[source]
        source: serde_json::Error,
    },
    /// A gains file's entry is invalid (unknown controller, gain out of range, unstable box).
    #[error("{file}: controllers.{controller}: {source}")]
    GainsEntry {
        /// the file
        file: String,
        /// the entry's controller name
        controller: String,
        /// what is wrong with it
        #[source]
        source: Box<ControlError>,
    },
    /// A shared MPC part handed to a loop was built for another MPC configuration or vehicle.
    #[error("the shared MPC part was built for another MPC configuration or vehicle")]
    SharedMpcMismatch,
    /// A snapshot and the loop it is restored into differ in whether an MPC is flown.
    #[error("snapshot does not fit: the snapshot {} an MPC, the loop {}", if *.snapshot_has_mpc { "has" } else { "has no" }, if *.snapshot_has_mpc { "has none" } else { "has one" })]
    SnapshotMpcMismatch {
        /// whether the snapshot holds an MPC state
        snapshot_has_mpc: bool,
    },
    /// A snapshot's feature window differs from the loop's.
    #[error("snapshot does not fit: snapshot window {snapshot} differs from the loop's {loop_window}")]
    SnapshotWindow {
        /// the snapshot's window, periods
        snapshot: usize,
        /// the loop's window, periods
        loop_window: usize,
    },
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
    /// The network takes another number of features per step than the loop provides.
    #[error("regulator: the network takes {network} features per step, the loop provides {features}")]
    RegulatorFeatures {
        /// the network's features per step
        network: usize,
        /// the loop's features per step
        features: usize,
    },
    /// The network was exported for another observation window than the loop's.
    #[error("regulator: the loop's feature window is {loop_window} steps, the network was exported for {network}")]
    RegulatorWindow {
        /// the loop's window
        loop_window: usize,
        /// the network's window
        network: usize,
    },
    /// A controller that adapts its gains with a learned regulator was given none.
    #[error(
        "controller `{controller}` adapts its PID gains with a learned regulator: pass --regulator FILE \
         (an export of training/export.py); without one it would be hybrid-fixed"
    )]
    MissingRegulator {
        /// the controller's name
        controller: &'static str,
    },
    /// The network's forward pass refused its input (names the index or tensor).
    #[error("regulator: {0}")]
    Network(#[from] NnError),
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
    /// PID base gains (`alpha = 0`) that miss the certificate's margin over the effectiveness
    /// family (`certificate.rs`).
    #[error(
        "PID gains of the {channel} channel miss the certified margin: at effectiveness c = {effectiveness:.3} \
         the loop is {} with phase margin {phase_margin_deg:.1} deg and gain margin {gain_margin_db:.1} dB \
         (required: {required_phase_deg} deg, {required_gain_db} dB over the whole family; see docs/CONTROL.md)",
        if *stable { "stable" } else { "UNSTABLE" }
    )]
    GainMargin {
        /// `roll`, `pitch`, `yaw` or `thrust`
        channel: &'static str,
        /// whether the worst point of the family is stable at all
        stable: bool,
        /// phase margin at the worst point, deg
        phase_margin_deg: f64,
        /// smaller gain margin at the worst point, dB
        gain_margin_db: f64,
        /// the effectiveness ratio of the worst point
        effectiveness: f64,
        /// required phase margin, deg
        required_phase_deg: f64,
        /// required gain margin, dB
        required_gain_db: f64,
    },
    /// The process-wide certificate cache was poisoned by a panic in another thread.
    #[error("the gain-certificate cache is poisoned (a thread panicked while certifying)")]
    CertificateCache,
    /// A matrix that must be positive definite is not (e.g. a QP Hessian).
    #[error("{what} is not positive definite")]
    NotPositiveDefinite {
        /// which matrix
        what: &'static str,
    },
    /// The QP solver could not be set up (Clarabel's own error is the source).
    #[error("QP solver setup failed: {0}")]
    SolverSetup(#[source] SolverSetupError),
    /// An input holds a NaN or an infinity.
    #[error("non-finite value in {what}")]
    NonFiniteInput {
        /// which argument
        what: &'static str,
    },
}

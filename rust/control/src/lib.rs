//! # quadgain-control
//!
//! The hybrid controller: robust (H-infinity) MPC, sliding-mode disturbance observer,
//! adaptive PID, the regulator interface, and the multi-rate closed loop; and the baselines it
//! is compared with (cascade PID, the geometric SE(3) controller of `geometric`, INDI of `indi`,
//! the L1-augmented SE(3) law of `l1`). The harness that
//! drives the loop (learning env, batch, evaluation, tuner) is the `quadgain-env` crate.
#![deny(missing_docs)]

pub mod certificate;
pub mod error;
pub mod features;
pub mod geometric;
pub mod hover;
pub mod indi;
pub mod l1;
pub mod learned;
pub mod flight;
pub mod log;
pub mod metrics;
pub mod mpc;
pub mod pid;
pub mod regulator;
pub mod regulators;
pub mod smdob;
pub mod tuned;

pub use error::{ControlError, SolverSetupError};
pub use flight::{ControllerKind, FlightConfig, FlightLoop, FlightStatus, MpcInput};
pub use features::{FeatureWindow, FEATURES_PER_STEP, FEATURE_NAMES};
pub use log::{FlightLog, FlightRecord, MpcStepStatus};
pub use mpc::{Mpc, MpcConfig, MpcCounters, MpcMemory, MpcSolution, MpcStatus, VehicleModel};
pub use metrics::{Metrics, MetricsConfig, RunOutcome, StepSpec};
pub use geometric::{Se3Controller, Se3Gains, Se3Output};
pub use indi::{IndiController, IndiGains, IndiOutput};
pub use l1::{L1Augmentation, L1Config, L1Output};
pub use pid::{AdaptivePid, PidConfig, PidGains, PidInput, PidOutput};
pub use regulator::{ConstantRegulator, ExternalRegulator, Regulator, ZeroRegulator};
pub use tuned::{config_for, config_with};
pub use smdob::{
    AttitudeObserver, AttitudeObserverConfig, SmdobChannel, SmdobChannelConfig,
    TranslationalObserver, TranslationalObserverConfig,
};

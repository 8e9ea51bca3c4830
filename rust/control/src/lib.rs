//! # quadgain-control
//!
//! The hybrid controller: robust (H-infinity) MPC, sliding-mode disturbance observer,
//! adaptive PID, the regulator interface, and the multi-rate closed loop.
#![deny(missing_docs)]

pub mod error;
pub mod mpc;

pub use error::ControlError;
pub use mpc::{Mpc, MpcConfig, MpcSolution, MpcStatus, VehicleModel};

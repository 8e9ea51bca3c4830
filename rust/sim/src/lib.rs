//! # quadgain-sim
//!
//! The quadrotor plant, its disturbances and the reference paths it flies.
//! See `docs/MODEL.md` for the equations of motion, frames and parameters.
//!
//! Plant (world z up, body FLU, Z-Y-X Euler angles):
//!
//! ```text
//! p' = v,   m v' = -m g e3 + R(Theta) [0, 0, F]^T + k_d (v_wind - v)
//! Theta' = W(Theta) omega,   J omega' = tau + tau_d - omega x J omega + omega x [0, 0, J_r Omega_r]
//! ```
//!
//! Modules: [`params`] (Table 4), [`state`], [`mixer`] (Eq. 20), [`plant`] (RK4),
//! [`wind`] (disturbances), [`sensors`], [`faults`], [`rng`] (seeding policy), [`world`]
//! (everything stepped together), [`scenario`] (JSON scenarios and built-in presets), [`path`],
//! [`limits`] (the documented bounds on durations, files and coordinates).
#![deny(missing_docs)]

pub use nalgebra;

pub mod error;
pub mod faults;
pub mod limits;
pub mod mixer;
pub mod params;
pub mod path;
pub mod plant;
pub mod rng;
pub mod scenario;
pub mod sensors;
pub mod state;
pub mod wind;
pub mod world;

pub use error::{ScenarioError, SimError};
pub use faults::{FaultConfig, Faults, MotorFault};
pub use mixer::Mixer;
pub use params::{Perturbation, QuadParams};
pub use plant::{derivative, Plant, PlantConfig};
pub use scenario::{DisturbanceSpec, Geofence, Scenario};
pub use sensors::{SensorConfig, Sensors};
pub use state::State;
pub use wind::{DisturbanceComponent, DisturbanceConfig, Disturbances, WindSample};
pub use world::{World, WorldConfig};

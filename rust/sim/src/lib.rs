//! # quadgain-sim
//!
//! The quadrotor plant, its disturbances and the reference paths it flies.
//! See `docs/MODEL.md` for the equations of motion, frames and parameters.
#![deny(missing_docs)]

pub use nalgebra;

pub mod path;

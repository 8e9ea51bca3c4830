//! Actuator faults: per-motor loss of efficiency and speed bias from a start time on.
//!
//! For motor `i` with a fault active at time `t >= start_s`:
//! the applied speed command is `Omega_cmd,i + b_i` (bias, rad/s, then saturated to
//! `[0, omega_max]` by the plant) and the rotor produces `e_i k_f Omega_i^2` of thrust and
//! `e_i k_m Omega_i^2` of reaction torque (efficiency `e_i` in `[0, 1]`). Several faults on
//! one motor combine (efficiencies multiply, biases add). Optionally a fault's onset is
//! drawn uniformly in `[start_s, start_s + onset_jitter_s]` from the fault stream
//! ([`crate::rng::STREAM_FAULTS`]) at reset.

use nalgebra::Vector4;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, SimError};
use crate::rng;

/// One motor fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorFault {
    /// motor number, 1..=4 (layout in [`crate::mixer`])
    pub motor: usize,
    /// remaining efficiency of thrust and torque, dimensionless in `[0, 1]` (1 = healthy)
    #[serde(default = "one")]
    pub efficiency: f64,
    /// additive speed-command bias, rad/s
    #[serde(default)]
    pub bias_radps: f64,
    /// time the fault starts, s
    #[serde(default)]
    pub start_s: f64,
    /// width of the random window added to `start_s`, s (0 = deterministic onset)
    #[serde(default)]
    pub onset_jitter_s: f64,
}

fn one() -> f64 {
    1.0
}

/// The set of actuator faults of a run (empty = healthy).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// faults, in any order
    pub motors: Vec<MotorFault>,
}

impl FaultConfig {
    /// Checks each fault; the error names `motors[k].<field>`.
    ///
    /// # Errors
    /// [`SimError::InvalidIndex`] for a motor number outside 1..=4,
    /// [`SimError::InvalidParameter`] for a bad efficiency, bias or time.
    pub fn validate(&self) -> Result<(), SimError> {
        for (k, f) in self.motors.iter().enumerate() {
            let at = |name: &str| format!("motors[{k}].{name}");
            if !(1..=4).contains(&f.motor) {
                return Err(SimError::InvalidIndex { field: at("motor"), value: f.motor, min: 1, max: 4 });
            }
            if !(f.efficiency.is_finite() && (0.0..=1.0).contains(&f.efficiency)) {
                return Err(SimError::invalid(at("efficiency"), f.efficiency, "in [0, 1]"));
            }
            finite(&at("bias_radps"), f.bias_radps)?;
            non_negative(&at("start_s"), f.start_s)?;
            non_negative(&at("onset_jitter_s"), f.onset_jitter_s)?;
        }
        Ok(())
    }
}

/// Runtime faults: the config plus the realised onset times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Faults {
    config: FaultConfig,
    onsets: Vec<f64>,
}

impl Faults {
    /// Faults for `config`, onsets drawn from master `seed`.
    ///
    /// # Errors
    /// As [`FaultConfig::validate`].
    pub fn new(config: FaultConfig, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        let mut faults = Self { onsets: vec![0.0; config.motors.len()], config };
        faults.reset(seed);
        Ok(faults)
    }

    /// Redraw the onset times from master `seed`.
    pub fn reset(&mut self, seed: u64) {
        let mut rng = rng::stream(seed, rng::STREAM_FAULTS);
        for (onset, f) in self.onsets.iter_mut().zip(&self.config.motors) {
            let u: f64 = rng.random();
            *onset = f.start_s + u * f.onset_jitter_s;
        }
    }

    /// Forget every fault that has not begun before time `t` (s): a fault whose realised onset
    /// is at or after `t` is removed (with its onset); a fault already in effect stays. What
    /// remains at `t` is what has acted on the plant, so a run continued from here meets no
    /// fault a deployed controller could not yet have seen (the oracle's futures,
    /// `World::forget_scheduled_events`).
    pub fn forget_after(&mut self, t: f64) {
        let mut k = 0;
        self.config.motors.retain(|_| {
            let keep = self.onsets[k] < t;
            k += 1;
            keep
        });
        self.onsets.retain(|&onset| onset < t);
    }

    /// The realised onset times, s (in the order of the configuration's faults).
    #[must_use]
    pub fn onsets(&self) -> &[f64] {
        &self.onsets
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    /// Per-motor efficiency (dimensionless) and speed bias (rad/s) active at time `t` (s).
    #[must_use]
    pub fn at(&self, t: f64) -> (Vector4<f64>, Vector4<f64>) {
        let mut eff = Vector4::repeat(1.0);
        let mut bias = Vector4::zeros();
        for (f, &onset) in self.config.motors.iter().zip(&self.onsets) {
            if t >= onset {
                eff[f.motor - 1] *= f.efficiency;
                bias[f.motor - 1] += f.bias_radps;
            }
        }
        (eff, bias)
    }
}

//! Sensor noise: independent zero-mean Gaussian noise on the measured state.
//!
//! `y = x + n`, `n ~ N(0, sigma^2)` per scalar, drawn afresh at every measurement
//! (white), with one standard deviation per quantity. Rotor speeds are reported exactly.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, SimError};
use crate::rng;
use crate::state::State;

/// Standard deviations of the measurement noise (0 = exact).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// position noise per axis, m
    pub position_std_m: f64,
    /// velocity noise per axis, m/s
    pub velocity_std_mps: f64,
    /// Euler-angle noise per angle, rad
    pub attitude_std_rad: f64,
    /// body-rate noise per axis, rad/s
    pub rate_std_radps: f64,
}

impl SensorConfig {
    /// Checks every standard deviation is finite and non-negative.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        non_negative("position_std_m", self.position_std_m)?;
        non_negative("velocity_std_mps", self.velocity_std_mps)?;
        non_negative("attitude_std_rad", self.attitude_std_rad)?;
        non_negative("rate_std_radps", self.rate_std_radps)
    }
}

/// Runtime sensor model with its own random stream ([`rng::STREAM_SENSORS`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    config: SensorConfig,
    rng: ChaCha8Rng,
}

impl Sensors {
    /// Sensors for `config`, seeded from the master `seed`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] if `config` is invalid.
    pub fn new(config: SensorConfig, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        Ok(Self { config, rng: rng::stream(seed, rng::STREAM_SENSORS) })
    }

    /// Restart the noise stream from master `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.rng = rng::stream(seed, rng::STREAM_SENSORS);
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// A noisy copy of `truth`. Quantities with zero noise draw nothing.
    pub fn measure(&mut self, truth: &State) -> State {
        let c = self.config;
        let mut y = *truth;
        add_noise(&mut self.rng, &mut y.p, c.position_std_m);
        add_noise(&mut self.rng, &mut y.v, c.velocity_std_mps);
        add_noise(&mut self.rng, &mut y.euler, c.attitude_std_rad);
        add_noise(&mut self.rng, &mut y.omega, c.rate_std_radps);
        y
    }
}

fn add_noise(rng: &mut ChaCha8Rng, x: &mut Vector3<f64>, std: f64) {
    if std > 0.0 {
        for i in 0..3 {
            let n: f64 = rng.sample(StandardNormal);
            x[i] += std * n;
        }
    }
}

//! Online hover-thrust estimate: an offset-free thrust channel under mass and `k_f` mismatch.
//!
//! The reference design is PX4's hover thrust estimator (`mc_hover_thrust_estimator`): a
//! one-state Kalman filter on the normalised hover thrust, fed the measured vertical
//! acceleration and the thrust that acted. Here the state is the **hover-thrust ratio**
//! `eta = T_hover / T_hover,nominal`: the factor by which the nominal vehicle's thrust must be
//! scaled to produce the acceleration the nominal model predicts. With the true mass `m` and
//! thrust coefficient `k_f`, `eta = (m / m0) / (k_f / k_f0)`, within `[0.6, 1.667]` over the
//! +-25 % family.
//!
//! # Filter (once per outer period, from the period's mean thrust and velocity change)
//!
//! ```text
//! measurement  a = (v_z(t1) - v_z(t0)) / (t1 - t0) + g + (k_d / m0) v_z,mean      (m/s^2)
//! model        a = A / eta,   A = mean over the period of cos(phi) cos(theta) T / m0
//! predict      P += q^2 dt
//! update       H = -A / eta^2,  S = H^2 P + r^2,  K = P H / S
//!              eta += K (a - A / eta),  P = (1 - K H) P           (skipped if |a - A/eta| > gate sqrt(S))
//!              eta clamped to [eta_min, eta_max]
//! ```
//!
//! `T` is the thrust that acted (the nominal mixer on the measured rotor speeds), so the motor
//! lag does not enter. A sustained vertical wind force is indistinguishable from a mass
//! offset and is absorbed the same way, which is what an offset-free channel needs. Updates
//! pause while the vehicle is tilted beyond `max_tilt_rad` (the thrust's vertical share is
//! then poorly known).
//!
//! # How the estimate is used (exactly once per effect)
//!
//! * the upper layer's thrust `T_ref` (MPC or cascade, planned with the nominal mass) is flown
//!   as `eta T_ref`, so the MPC's thrust model holds for the true vehicle and its altitude plan
//!   is offset-free;
//! * the observers are fed the acting thrust divided by `eta`, so their vertical (and
//!   translational) estimates hold only what the corrected model does not: the PID's vertical
//!   feedforward no longer reads the mass offset as a disturbance;
//! * the PID's thrust correction `dT` is **not** scaled: its loop gain stays the plant's `c`,
//!   which is what the gain certificate covers.
//!
//! Known limits: the tilt gate reads the attitude at the end of the period, not its largest
//! value over it; `initial_std = 0.1` is narrow for a family spanning +-0.67, so on the heaviest,
//! weakest vehicle the first updates are gated out for about 1.5 s (the variance grows by `q^2`
//! per second) before the estimate moves.
//!
//! Defaults: `q = 0.05 /sqrt(s)` (a 5 % change of `eta` is tracked within about a second),
//! `r = 1 m/s^2` (velocity noise differenced over 50 ms, plus turbulence), gate 3 sigma,
//! `P0 = 0.1^2`.
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Settings of the [`HoverThrustEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HoverThrustConfig {
    /// whether PID-based controllers use the estimate (`false`: `eta = 1` throughout)
    pub enabled: bool,
    /// process noise `q` of `eta`, 1/sqrt(s)
    pub process_noise: f64,
    /// measurement noise `r` of the vertical acceleration, m/s^2
    pub accel_noise_mps2: f64,
    /// initial standard deviation of `eta`
    pub initial_std: f64,
    /// innovation gate, in standard deviations
    pub gate_sigma: f64,
    /// smallest `eta`
    pub eta_min: f64,
    /// largest `eta`
    pub eta_max: f64,
    /// updates pause beyond this roll or pitch, rad
    pub max_tilt_rad: f64,
}

impl Default for HoverThrustConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            process_noise: 0.05,
            accel_noise_mps2: 1.0,
            initial_std: 0.1,
            gate_sigma: 3.0,
            eta_min: 0.6,
            eta_max: 1.0 / 0.6,
            max_tilt_rad: 0.6,
        }
    }
}

impl HoverThrustConfig {
    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let positive = [
            ("hover_thrust.process_noise", self.process_noise),
            ("hover_thrust.accel_noise_mps2", self.accel_noise_mps2),
            ("hover_thrust.initial_std", self.initial_std),
            ("hover_thrust.gate_sigma", self.gate_sigma),
            ("hover_thrust.eta_min", self.eta_min),
            ("hover_thrust.max_tilt_rad", self.max_tilt_rad),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be finite and > 0".into() });
            }
        }
        if !(self.eta_max.is_finite() && self.eta_max >= 1.0 && self.eta_min <= 1.0 && self.eta_max <= 10.0) {
            return Err(ControlError::InvalidParameter {
                name: "hover_thrust.eta_max",
                value: self.eta_max,
                reason: "need eta_min <= 1 <= eta_max <= 10".into(),
            });
        }
        Ok(())
    }
}

/// The one-state Kalman filter of the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoverThrustEstimator {
    config: HoverThrustConfig,
    eta: f64,
    variance: f64,
    /// accumulated `cos(phi) cos(theta) T / m0` over the current period, and its sample count
    sum_specific_thrust: f64,
    samples: u32,
    /// updates rejected by the gate (diagnostics)
    rejected: u64,
    /// vertical velocity measured at the start of the current period
    period_start_vz: Option<f64>,
}

impl Default for HoverThrustEstimator {
    fn default() -> Self {
        Self::new(HoverThrustConfig::default())
    }
}

impl HoverThrustEstimator {
    /// A filter at `eta = 1` with the configured initial uncertainty.
    #[must_use]
    pub fn new(config: HoverThrustConfig) -> Self {
        Self {
            config,
            eta: 1.0,
            variance: config.initial_std * config.initial_std,
            sum_specific_thrust: 0.0,
            samples: 0,
            rejected: 0,
            period_start_vz: None,
        }
    }

    /// The estimate `eta` (1 when disabled).
    #[must_use]
    pub fn eta(&self) -> f64 {
        if self.config.enabled {
            self.eta
        } else {
            1.0
        }
    }

    /// Updates rejected by the innovation gate so far.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Fly with `config` from now on, keeping the state (`eta` clamped into its range): a
    /// restored snapshot keeps its estimate but never brings its own settings.
    pub fn set_config(&mut self, config: HoverThrustConfig) {
        self.config = config;
        self.eta = self.eta.clamp(config.eta_min, config.eta_max);
        if !self.variance.is_finite() || self.variance <= 0.0 {
            self.variance = config.initial_std * config.initial_std;
        }
    }

    /// Back to `eta = 1`.
    pub fn reset(&mut self) {
        *self = Self::new(self.config);
    }

    /// Add one inner step's acting thrust `thrust` (N, nominal mixer on measured rotor
    /// speeds) and its tilt factor `cos(phi) cos(theta)`; `mass` is the nominal mass.
    pub fn accumulate(&mut self, thrust: f64, tilt_cos: f64, mass: f64) {
        if thrust.is_finite() && tilt_cos.is_finite() {
            self.sum_specific_thrust += tilt_cos * thrust / mass;
            self.samples += 1;
        }
    }

    /// At the start of an outer period: close the previous one (if any) with the vertical
    /// velocity `v_z` measured now, then remember it as the new period's start.
    pub fn start_period(&mut self, v_z: f64, dt: f64, tilt: f64, gravity: f64, drag_per_mass: f64) {
        if let Some(v0) = self.period_start_vz {
            self.update(v0, v_z, dt, tilt, gravity, drag_per_mass);
        } else {
            self.samples = 0;
            self.sum_specific_thrust = 0.0;
        }
        self.period_start_vz = v_z.is_finite().then_some(v_z);
    }

    /// Close a period of length `dt` over which the vertical velocity went from `v0` to `v1`
    /// with the vehicle tilted at most `tilt` (rad); `gravity` and `drag_per_mass` (`k_d / m0`)
    /// are the nominal model's. Non-finite inputs skip the update.
    pub fn update(&mut self, v0: f64, v1: f64, dt: f64, tilt: f64, gravity: f64, drag_per_mass: f64) {
        let samples = std::mem::take(&mut self.samples);
        let sum = std::mem::take(&mut self.sum_specific_thrust);
        if !self.config.enabled || samples == 0 || dt.is_nan() || dt <= 0.0 {
            return;
        }
        let c = &self.config;
        self.variance += c.process_noise * c.process_noise * dt;
        let a_thrust = sum / f64::from(samples);
        let measured = (v1 - v0) / dt + gravity + drag_per_mass * 0.5 * (v0 + v1);
        if !(measured.is_finite() && a_thrust.is_finite() && a_thrust > 0.0) || tilt.abs() > c.max_tilt_rad {
            return;
        }
        let predicted = a_thrust / self.eta;
        let h = -a_thrust / (self.eta * self.eta);
        let s = h * h * self.variance + c.accel_noise_mps2 * c.accel_noise_mps2;
        let innovation = measured - predicted;
        if innovation * innovation > c.gate_sigma * c.gate_sigma * s {
            self.rejected += 1;
            return;
        }
        let k = self.variance * h / s;
        self.eta = (self.eta + k * innovation).clamp(c.eta_min, c.eta_max);
        self.variance = ((1.0 - k * h) * self.variance).max(1e-8);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A heavy vehicle (eta = 1.3) hovering with the thrust that holds it: the estimate
    /// converges to 1.3 from 1; a gated outlier does not move it.
    #[test]
    fn converges_to_the_true_ratio() {
        let (m0, g, dt) = (1.2, 9.81, 0.05);
        let eta_true = 1.3;
        let mut e = HoverThrustEstimator::new(HoverThrustConfig::default());
        // the thrust the controller commands in steady hover of the true vehicle: eta m0 g
        // (nominal mixer units), which produces exactly g of acceleration on the true vehicle
        for _ in 0..400 {
            for _ in 0..25 {
                e.accumulate(eta_true * m0 * g, 1.0, m0);
            }
            e.update(0.0, 0.0, dt, 0.0, g, 0.0);
        }
        assert!((e.eta() - eta_true).abs() < 0.01, "eta = {}", e.eta());
        let before = e.eta();
        e.accumulate(eta_true * m0 * g, 1.0, m0);
        e.update(0.0, 50.0, dt, 0.0, g, 0.0);
        assert_eq!(e.eta(), before);
        assert_eq!(e.rejected(), 1);
    }

    #[test]
    fn disabled_is_one_and_bad_config_is_named() {
        let mut e = HoverThrustEstimator::new(HoverThrustConfig { enabled: false, ..HoverThrustConfig::default() });
        e.accumulate(20.0, 1.0, 1.2);
        e.update(0.0, 0.0, 0.05, 0.0, 9.81, 0.0);
        assert_eq!(e.eta(), 1.0);
        let err = HoverThrustConfig { eta_max: 0.5, ..HoverThrustConfig::default() }.validate().unwrap_err();
        assert!(err.to_string().contains("hover_thrust.eta_max"), "{err}");
    }
}

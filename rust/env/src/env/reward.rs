//! The env's reward: one period's tracking, increment and chattering terms, or the crash
//! penalty (the formula is in the [module documentation](super)).
use quadgain_control::flight::{FlightStatus, StepInfo};
use quadgain_control::ControlError;
use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// Reward weights and scales (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// position-error scale `e0`, m
    pub error_scale_m: f64,
    /// weight `w_i` of the control-increment term
    pub increment_weight: f64,
    /// increment scale `du0` (normalised PID output units)
    pub increment_scale: f64,
    /// weight `w_c` of the chattering term
    pub chattering_weight: f64,
    /// chattering scale `c0` (normalised PID output units per inner step)
    pub chattering_scale: f64,
    /// reward of the period in which the vehicle crashes (negated)
    pub crash_penalty: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            error_scale_m: 0.3,
            increment_weight: 0.1,
            increment_scale: 0.5,
            chattering_weight: 0.1,
            chattering_scale: 0.05,
            crash_penalty: 10.0,
        }
    }
}

impl RewardConfig {
    pub(super) fn validate(&self) -> Result<(), EnvError> {
        for (name, v) in [
            ("reward.error_scale_m", self.error_scale_m),
            ("reward.increment_scale", self.increment_scale),
            ("reward.chattering_scale", self.chattering_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be positive and finite".into() }.into());
            }
        }
        for (name, v) in [
            ("reward.increment_weight", self.increment_weight),
            ("reward.chattering_weight", self.chattering_weight),
            ("reward.crash_penalty", self.crash_penalty),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be non-negative and finite".into() }.into());
            }
        }
        Ok(())
    }

    /// The reward of one period.
    #[must_use]
    pub fn reward(&self, info: &StepInfo) -> f64 {
        if matches!(info.status, FlightStatus::Crashed(_)) {
            return -self.crash_penalty;
        }
        1.0 - (info.position_error_m / self.error_scale_m).tanh()
            - self.increment_weight * (info.control_increment / self.increment_scale).tanh()
            - self.chattering_weight * (info.chattering / self.chattering_scale).tanh()
    }
}

//! The regulator: whatever supplies the gain-adjustment factor `alpha` each control period.
//!
//! A regulator reads the [`FeatureWindow`] of the last `W` steps (Eq. 9) and writes
//! `alpha in [-1, 1]^12` (Eq. 12's output; `alpha[0..4]` adjust `Kp`, `alpha[4..8]` `Ki`,
//! `alpha[8..12]` `Kd`, see [`crate::pid`]). The trait is object-safe (the closed loop holds a
//! `Box<dyn Regulator>`) and its call writes into a caller array, so a step allocates nothing.
//!
//! Implementations here: [`ZeroRegulator`] (the fixed-gain baseline, `alpha = 0`),
//! [`ConstantRegulator`] (a validated constant `alpha`, e.g. an optimiser's candidate) and
//! [`ExternalRegulator`] (`alpha` set from outside, e.g. the Gymnasium env's action).
//! The learned Transformer regulator (`rust/nn`) implements the same trait.
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::features::FeatureWindow;
use crate::pid::{clip_alpha, ALPHA_NAMES};

/// Source of the 12 gain-adjustment factors.
pub trait Regulator: Send {
    /// Short name for logs and reports.
    fn name(&self) -> &str;
    /// Forget any internal state (start of an episode).
    fn reset(&mut self);
    /// Write `alpha` for the current control period into `out` (each entry in `[-1, 1]`).
    ///
    /// # Errors
    /// Implementation-specific; e.g. a window of the wrong length for a network.
    fn alpha(&mut self, window: &FeatureWindow, out: &mut [f64; 12]) -> Result<(), ControlError>;
}

/// `alpha = 0`: the base gains, i.e. the fixed-gain PID baseline.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ZeroRegulator;

impl Regulator for ZeroRegulator {
    fn name(&self) -> &'static str {
        "zero"
    }
    fn reset(&mut self) {}
    fn alpha(&mut self, _window: &FeatureWindow, out: &mut [f64; 12]) -> Result<(), ControlError> {
        *out = [0.0; 12];
        Ok(())
    }
}

fn check_in_box(alpha: &[f64; 12]) -> Result<(), ControlError> {
    for (i, &a) in alpha.iter().enumerate() {
        if !a.is_finite() || !(-1.0..=1.0).contains(&a) {
            return Err(ControlError::InvalidParameter {
                name: ALPHA_NAMES[i],
                value: a,
                reason: "gain adjustment factor must be finite and in [-1, 1]".into(),
            });
        }
    }
    Ok(())
}

/// A constant `alpha`, checked once at construction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConstantRegulator {
    alpha: [f64; 12],
}

impl ConstantRegulator {
    /// A regulator that always returns `alpha`.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the index of an entry that is non-finite or
    /// outside `[-1, 1]` (a configuration is refused rather than silently clipped).
    pub fn new(alpha: [f64; 12]) -> Result<Self, ControlError> {
        check_in_box(&alpha)?;
        Ok(Self { alpha })
    }

    /// The constant factor.
    #[must_use]
    pub fn value(&self) -> &[f64; 12] {
        &self.alpha
    }
}

impl Regulator for ConstantRegulator {
    fn name(&self) -> &'static str {
        "constant"
    }
    fn reset(&mut self) {}
    fn alpha(&mut self, _window: &FeatureWindow, out: &mut [f64; 12]) -> Result<(), ControlError> {
        *out = self.alpha;
        Ok(())
    }
}

/// `alpha` supplied by an outside caller (the Gymnasium env's action) through [`set`](Self::set).
///
/// `reset` returns it to 0, so an episode that starts before the first action flies the base gains.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ExternalRegulator {
    alpha: [f64; 12],
}

impl ExternalRegulator {
    /// Starts at `alpha = 0`.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Set the factor for the next control periods. Entries outside `[-1, 1]` are clipped
    /// (an RL policy's Gaussian action may leave the box, as Gymnasium's `Box` allows).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the index of a NaN/infinite entry; nothing changes.
    pub fn set(&mut self, alpha: &[f64; 12]) -> Result<(), ControlError> {
        self.alpha = clip_alpha(alpha)?;
        Ok(())
    }

    /// The factor currently held (clipped).
    #[must_use]
    pub fn value(&self) -> &[f64; 12] {
        &self.alpha
    }
}

impl Regulator for ExternalRegulator {
    fn name(&self) -> &'static str {
        "external"
    }
    fn reset(&mut self) {
        self.alpha = [0.0; 12];
    }
    fn alpha(&mut self, _window: &FeatureWindow, out: &mut [f64; 12]) -> Result<(), ControlError> {
        *out = self.alpha;
        Ok(())
    }
}

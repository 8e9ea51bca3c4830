//! Regulator features (paper Eq. 9) and the window of the last `W` steps.
//!
//! # One step: 20 features
//!
//! For the four PID channels (roll, pitch, yaw, thrust) the regulator sees the error `e`, its
//! integral, its filtered rate, the SMDOB estimate `d_hat` and the last applied PID output.
//! They are laid out **quantity-major**, index `4 q + c` for quantity `q` and channel `c`
//! (so features `0..4` line up with `alpha[0..4]`, the `Kp` factors, and so on):
//!
//! | index | quantity | raw unit (roll, pitch, yaw / thrust) | scale (divisor) |
//! |---|---|---|---|
//! | 0-3 | error `e` | rad / m | 0.2, 0.2, 0.5 rad; 0.5 m |
//! | 4-7 | integral of `e` | rad s / m s | 0.05, 0.05, 0.1 rad s; 0.2 m s (default `I_max`) |
//! | 8-11 | error rate `D` | rad/s / m/s | 2, 2, 2 rad/s; 1 m/s |
//! | 12-15 | `d_hat` | rad/s^2 / m/s^2 | 3, 3, 4 rad/s^2; 2.5 m/s^2 (Table 3 `d_max`) |
//! | 16-19 | last output | N m / N | 1, 1, 0.12 N m; 6 N (default output limits) |
//!
//! Each feature is `raw / scale`, clipped to `+-FEATURE_CLIP`, and stored as `f32`. The scales
//! are **fixed constants**, not read from the configuration, so a trained network sees the same
//! normalisation whatever gains or limits a run uses. In normal flight every feature is O(1);
//! the integral, `d_hat` and output features lie in `[-1, 1]` with the default limits.
//!
//! # Window
//!
//! [`FeatureWindow`] keeps the last `W` steps (default 16) in a ring buffer and writes them
//! oldest-to-newest, token-major (`out[t * 20 + j]` is feature `j` of token `t`), into a
//! caller buffer of `W * 20` values. Before `W` steps have been pushed, the missing (oldest)
//! tokens are **zero-padded**: zero is the normalised value of "no error, no disturbance, no
//! output", i.e. a vehicle at rest on its reference, which is how every episode starts.
//! [`FeatureWindow::len`] tells how many tokens are real, for a consumer that masks.
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::pid::AdaptivePid;

/// Features per control step.
pub const FEATURES_PER_STEP: usize = 20;

/// Default window length `W`, steps.
pub const DEFAULT_WINDOW: usize = 16;

/// Largest admissible window length, steps.
pub const MAX_WINDOW: usize = 4096;

/// Normalised features are clipped to `+-FEATURE_CLIP`.
pub const FEATURE_CLIP: f32 = 5.0;

/// Feature names with their raw units, in feature order.
pub const FEATURE_NAMES: [&str; FEATURES_PER_STEP] = [
    "e_roll [rad]",
    "e_pitch [rad]",
    "e_yaw [rad]",
    "e_alt [m]",
    "int_e_roll [rad s]",
    "int_e_pitch [rad s]",
    "int_e_yaw [rad s]",
    "int_e_alt [m s]",
    "de_roll [rad/s]",
    "de_pitch [rad/s]",
    "de_yaw [rad/s]",
    "de_alt [m/s]",
    "d_hat_roll [rad/s^2]",
    "d_hat_pitch [rad/s^2]",
    "d_hat_yaw [rad/s^2]",
    "d_hat_vz [m/s^2]",
    "u_roll [N m]",
    "u_pitch [N m]",
    "u_yaw [N m]",
    "u_thrust [N]",
];

/// Normalisation divisors, in feature order, in the raw units of [`FEATURE_NAMES`].
pub const FEATURE_SCALES: [f64; FEATURES_PER_STEP] = [
    0.2, 0.2, 0.5, 0.5, // e
    0.05, 0.05, 0.1, 0.2, // integral
    2.0, 2.0, 2.0, 1.0, // rate
    3.0, 3.0, 4.0, 2.5, // d_hat
    1.0, 1.0, 0.12, 6.0, // output
];

/// Normalise raw per-channel signals into one feature vector.
///
/// `raw[q][c]`: quantity `q` (error, integral, rate, `d_hat`, output) of channel `c`, in the units
/// of [`FEATURE_NAMES`]. Non-finite raw values cannot come from a validated PID; they map to 0.
#[must_use]
pub fn normalise(raw: &[[f64; 4]; 5]) -> [f32; FEATURES_PER_STEP] {
    let mut out = [0.0f32; FEATURES_PER_STEP];
    for (q, row) in raw.iter().enumerate() {
        for (c, &x) in row.iter().enumerate() {
            let j = 4 * q + c;
            let v = (x / FEATURE_SCALES[j]) as f32;
            out[j] = if v.is_nan() {
                0.0
            } else {
                v.clamp(-FEATURE_CLIP, FEATURE_CLIP)
            };
        }
    }
    out
}

/// The 20 features of the PID's last update (its stored error, integral, rate, `d_hat`, output).
#[must_use]
pub fn step_features(pid: &AdaptivePid) -> [f32; FEATURES_PER_STEP] {
    let s = pid.signals();
    let mut raw = [[0.0; 4]; 5];
    for c in 0..4 {
        raw[0][c] = s[c].error;
        raw[1][c] = s[c].integral;
        raw[2][c] = s[c].derivative;
        raw[3][c] = s[c].d_hat;
        raw[4][c] = s[c].output;
    }
    normalise(&raw)
}

/// Ring buffer of the last `W` feature vectors (see the module docs for order and padding).
///
/// Storage is allocated once in [`FeatureWindow::new`]; `push` and `as_slice_ordered` allocate
/// nothing. Deserialisation checks the invariants (buffer size, indices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FeatureWindowData")]
pub struct FeatureWindow {
    window: usize,
    data: Vec<f32>,
    /// slot of the next push
    head: usize,
    /// number of real tokens, `<= window`
    len: usize,
}

/// Serialized form of [`FeatureWindow`], validated on the way in.
#[derive(Deserialize)]
struct FeatureWindowData {
    window: usize,
    data: Vec<f32>,
    head: usize,
    len: usize,
}

impl TryFrom<FeatureWindowData> for FeatureWindow {
    type Error = ControlError;
    fn try_from(d: FeatureWindowData) -> Result<Self, ControlError> {
        let mut w = FeatureWindow::new(d.window)?;
        if d.data.len() != w.data.len() {
            return Err(ControlError::DimensionMismatch {
                what: "FeatureWindow.data",
                expected: w.data.len(),
                got: d.data.len(),
            });
        }
        if d.head >= d.window || d.len > d.window {
            return Err(ControlError::InvalidParameter {
                name: "FeatureWindow.head/len",
                value: d.head.max(d.len) as f64,
                reason: format!("must be below the window length {}", d.window),
            });
        }
        if let Some((i, &v)) = d.data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControlError::NonFinite {
                name: "FeatureWindow.data",
                index: i,
                value: f64::from(v),
            });
        }
        w.data = d.data;
        w.head = d.head;
        w.len = d.len;
        Ok(w)
    }
}

impl Default for FeatureWindow {
    fn default() -> Self {
        Self {
            window: DEFAULT_WINDOW,
            data: vec![0.0; DEFAULT_WINDOW * FEATURES_PER_STEP],
            head: 0,
            len: 0,
        }
    }
}

impl FeatureWindow {
    /// An empty window of `window` steps.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] (`window`) unless `1 <= window <= MAX_WINDOW`.
    pub fn new(window: usize) -> Result<Self, ControlError> {
        if window == 0 || window > MAX_WINDOW {
            return Err(ControlError::InvalidParameter {
                name: "window",
                value: window as f64,
                reason: format!("must be in 1..={MAX_WINDOW} steps"),
            });
        }
        Ok(Self {
            window,
            data: vec![0.0; window * FEATURES_PER_STEP],
            head: 0,
            len: 0,
        })
    }

    /// Window length `W`, steps.
    #[must_use]
    pub fn window(&self) -> usize {
        self.window
    }

    /// Number of real (pushed) tokens, at most `W`.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing was pushed since creation or the last `clear`.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `W` tokens are available (no padding).
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.len == self.window
    }

    /// Length of the buffer `as_slice_ordered` fills, `W * 20`.
    #[must_use]
    pub fn flat_len(&self) -> usize {
        self.window * FEATURES_PER_STEP
    }

    /// Forget every token.
    pub fn clear(&mut self) {
        self.data.fill(0.0);
        self.head = 0;
        self.len = 0;
    }

    /// Append one step's features, dropping the oldest when full.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] (`features`, index) for a NaN/infinite entry; nothing changes.
    pub fn push(&mut self, features: &[f32; FEATURES_PER_STEP]) -> Result<(), ControlError> {
        if let Some((i, &v)) = features.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControlError::NonFinite {
                name: "features",
                index: i,
                value: f64::from(v),
            });
        }
        let start = self.head * FEATURES_PER_STEP;
        self.data[start..start + FEATURES_PER_STEP].copy_from_slice(features);
        self.head = (self.head + 1) % self.window;
        self.len = (self.len + 1).min(self.window);
        Ok(())
    }

    /// The newest token, if any.
    #[must_use]
    pub fn latest(&self) -> Option<&[f32]> {
        if self.len == 0 {
            return None;
        }
        let slot = (self.head + self.window - 1) % self.window;
        Some(&self.data[slot * FEATURES_PER_STEP..(slot + 1) * FEATURES_PER_STEP])
    }

    /// Write the window oldest-to-newest, token-major, into `out` (`W * 20` values), zero-padding
    /// the oldest `W - len` tokens.
    ///
    /// # Errors
    /// [`ControlError::DimensionMismatch`] if `out.len() != W * 20`.
    pub fn as_slice_ordered(&self, out: &mut [f32]) -> Result<(), ControlError> {
        let n = self.flat_len();
        if out.len() != n {
            return Err(ControlError::DimensionMismatch {
                what: "feature window buffer",
                expected: n,
                got: out.len(),
            });
        }
        let pad = self.window - self.len;
        out[..pad * FEATURES_PER_STEP].fill(0.0);
        let oldest = (self.head + self.window - self.len) % self.window;
        for k in 0..self.len {
            let slot = (oldest + k) % self.window;
            let dst = (pad + k) * FEATURES_PER_STEP;
            out[dst..dst + FEATURES_PER_STEP].copy_from_slice(
                &self.data[slot * FEATURES_PER_STEP..(slot + 1) * FEATURES_PER_STEP],
            );
        }
        Ok(())
    }
}

//! One SMDOB channel: its gains, the exact discrete step and the convergence time its gains
//! predict (the derivations are in the [module documentation](super)).
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Gains of one SMDOB channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmdobChannelConfig {
    /// sliding-surface gain `Lambda`, 1/s (> 0)
    pub lambda: f64,
    /// reaching-law gain `K`, unit of `y'` (>= 0)
    pub k: f64,
    /// boundary-layer thickness `Phi`, unit of `y` (> 0)
    pub phi: f64,
    /// low-pass cut-off `wc` of the estimate, rad/s (> 0)
    pub wc: f64,
    /// saturation of the estimate `d_max`, unit of `y'` (> 0)
    pub d_max: f64,
}

impl Default for SmdobChannelConfig {
    /// Table 3, roll channel.
    fn default() -> Self {
        Self {
            lambda: 4.2,
            k: 1.5,
            phi: 0.05,
            wc: 15.0,
            d_max: 3.0,
        }
    }
}

pub(super) fn check_positive(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0".into(),
        })
    }
}

pub(super) fn check_non_negative(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter { name, value, reason: "must be finite and >= 0".into() })
    }
}

pub(super) fn check_finite(name: &'static str, index: usize, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ControlError::NonFinite { name, index, value })
    }
}

pub(crate) fn check_dt(dt: f64) -> Result<(), ControlError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter {
            name: "dt",
            value: dt,
            reason: "step must be finite and > 0 s".into(),
        })
    }
}

impl SmdobChannelConfig {
    /// Check every gain; the error names the offending field.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a non-positive or non-finite gain
    /// (`k` may be 0, which gives a linear observer).
    pub fn validate(&self) -> Result<(), ControlError> {
        check_positive("lambda", self.lambda)?;
        if !(self.k.is_finite() && self.k >= 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "k",
                value: self.k,
                reason: "must be finite and >= 0".into(),
            });
        }
        check_positive("phi", self.phi)?;
        check_positive("wc", self.wc)?;
        check_positive("d_max", self.d_max)
    }

    /// Slope of the injection inside the boundary layer, `Lambda + K / Phi`, 1/s.
    #[must_use]
    pub fn inner_rate(&self) -> f64 {
        self.lambda + self.k / self.phi
    }

    /// Injection at the edge of the boundary layer, `Lambda Phi + K` (unit of `y'`): the largest
    /// constant disturbance whose sliding equilibrium lies inside the layer.
    #[must_use]
    pub fn layer_edge(&self) -> f64 {
        self.lambda * self.phi + self.k
    }
}

/// One observer channel for `y' = drift + d` (see the module docs for the maths).
///
/// The state is the sliding variable `s`, the filtered estimate and the last measurement;
/// `update` allocates nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmdobChannel {
    config: SmdobChannelConfig,
    /// sliding variable `s = y - z`, unit of `y`
    s: f64,
    /// step-average injection `v` of the last update, unit of `y'`
    v: f64,
    /// filtered, saturated estimate, unit of `y'`
    d_hat: f64,
    /// last measurement, `None` before the first update
    y_prev: Option<f64>,
}

/// `(e^{-a t} - e^{-w t}) / (w - a)`, evaluated stably (limit `t e^{-a t}` when `w = a`).
fn lag_kernel(a: f64, w: f64, t: f64) -> f64 {
    let diff = w - a;
    if diff == 0.0 {
        t * (-a * t).exp()
    } else {
        (-a * t).exp() * (-(-diff * t).exp_m1()) / diff
    }
}

impl SmdobChannel {
    /// Build a channel at rest (`s = 0`, `d_hat = 0`).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] if the config is invalid.
    pub fn new(config: SmdobChannelConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            s: 0.0,
            v: 0.0,
            d_hat: 0.0,
            y_prev: None,
        })
    }

    /// The channel's gains.
    #[must_use]
    pub fn config(&self) -> &SmdobChannelConfig {
        &self.config
    }

    /// Current estimate `d_hat`, unit of `y'`.
    #[must_use]
    pub fn estimate(&self) -> f64 {
        self.d_hat
    }

    /// Current sliding variable `s`, unit of `y`.
    #[must_use]
    pub fn sliding_variable(&self) -> f64 {
        self.s
    }

    /// Step-average injection `v` of the last update (unfiltered estimate), unit of `y'`.
    #[must_use]
    pub fn injection(&self) -> f64 {
        self.v
    }

    /// Back to rest; the next update re-initialises on its measurement.
    pub fn reset(&mut self) {
        self.s = 0.0;
        self.v = 0.0;
        self.d_hat = 0.0;
        self.y_prev = None;
    }

    /// Equilibrium of `s' = delta - v(s)`.
    fn equilibrium(&self, delta: f64) -> f64 {
        let c = &self.config;
        if delta.abs() <= c.layer_edge() {
            delta / c.inner_rate()
        } else {
            (delta - c.k * delta.signum()) / c.lambda
        }
    }

    /// Exact solution of `s' = delta - v(s)` after `dt` from `s0`.
    fn propagate(&self, s0: f64, delta: f64, dt: f64) -> f64 {
        let c = &self.config;
        let phi = c.phi;
        let s_star = self.equilibrium(delta);
        let mut s = s0;
        let mut remaining = dt;
        // monotone motion: at most two boundary crossings, so three affine pieces
        for _ in 0..3 {
            if s == s_star || remaining <= 0.0 {
                return s;
            }
            let up = s_star > s;
            let inside = if up {
                (-phi..phi).contains(&s)
            } else {
                s > -phi && s <= phi
            };
            let (a, offset) = if inside {
                (c.inner_rate(), 0.0)
            } else {
                (c.lambda, c.k * s.signum())
            };
            let s_eq = (delta - offset) / a;
            let boundary = if up {
                if s < -phi {
                    Some(-phi)
                } else if s < phi {
                    Some(phi)
                } else {
                    None
                }
            } else if s > phi {
                Some(phi)
            } else if s > -phi {
                Some(-phi)
            } else {
                None
            };
            let crossing = boundary.filter(|&b| if up { s_star > b } else { s_star < b });
            match crossing {
                None => return s_eq + (s - s_eq) * (-a * remaining).exp(),
                Some(b) => {
                    let tau = (((s - s_eq) / (b - s_eq)).ln() / a).max(0.0);
                    if tau >= remaining {
                        return s_eq + (s - s_eq) * (-a * remaining).exp();
                    }
                    s = b;
                    remaining -= tau;
                }
            }
        }
        s
    }

    /// Advance one observer step and return the new estimate `d_hat` (unit of `y'`).
    ///
    /// * `y`: measurement at the end of the step, unit of `y`;
    /// * `drift`: known part `f + b u` over the step just ended, unit of `y'`
    ///   (e.g. the mean of `f` at both ends plus `b u` of the held input);
    /// * `dt`: step length, s.
    ///
    /// The first call only stores `y` (the observer starts on the measurement, `s = 0`) and
    /// returns the current estimate. On error the state is unchanged.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] for a NaN/infinite `y` or `drift`,
    /// [`ControlError::InvalidParameter`] (`dt`) for a non-positive or non-finite step.
    pub fn update(&mut self, y: f64, drift: f64, dt: f64) -> Result<f64, ControlError> {
        check_finite("y", 0, y)?;
        check_finite("drift", 0, drift)?;
        check_dt(dt)?;
        let Some(y_prev) = self.y_prev else {
            self.y_prev = Some(y);
            return Ok(self.d_hat);
        };
        let delta = (y - y_prev) / dt - drift;
        if !delta.is_finite() {
            return Err(ControlError::NonFinite {
                name: "apparent disturbance (dy/dt - drift)",
                index: 0,
                value: delta,
            });
        }
        let s_new = self.propagate(self.s, delta, dt);
        let v_bar = delta - (s_new - self.s) / dt;
        let gain = -(-self.config.wc * dt).exp_m1();
        let d_max = self.config.d_max;
        self.d_hat = (self.d_hat + gain * (v_bar - self.d_hat)).clamp(-d_max, d_max);
        self.s = s_new;
        self.v = v_bar;
        self.y_prev = Some(y);
        Ok(self.d_hat)
    }

    /// Continuous-time time (s) after which the estimate stays within `tol |d|` of a constant
    /// disturbance `d`, starting at rest (module docs give the derivation).
    ///
    /// Returns 0 for `d = 0`, and `f64::INFINITY` when `d_max < (1 - tol) |d|` (the saturated
    /// estimate can never get within the tolerance).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a non-finite `d` or `tol` outside `(0, 1)`.
    pub fn predicted_convergence_time(&self, d: f64, tol: f64) -> Result<f64, ControlError> {
        if !d.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "d",
                value: d,
                reason: "must be finite".into(),
            });
        }
        if !(tol > 0.0 && tol < 1.0) {
            return Err(ControlError::InvalidParameter {
                name: "tol",
                value: tol,
                reason: "must be in (0, 1)".into(),
            });
        }
        let c = &self.config;
        let dm = d.abs();
        if dm == 0.0 {
            return Ok(0.0);
        }
        if (1.0 - tol) * dm > c.d_max {
            return Ok(f64::INFINITY);
        }
        let a1 = c.inner_rate();
        let edge = c.layer_edge();
        let wc = c.wc;
        let t1 = if dm <= edge {
            f64::INFINITY
        } else {
            -(1.0 - c.phi * a1 / dm).ln() / a1
        };
        let phase1 = |t: f64| dm * (-wc * t).exp() + wc * dm * lag_kernel(a1, wc, t);
        let h1 = if t1.is_finite() { phase1(t1) } else { 0.0 };
        let e_h = |t: f64| {
            if t <= t1 {
                phase1(t)
            } else {
                let tau = t - t1;
                h1 * (-wc * tau).exp() + wc * (dm - edge) * lag_kernel(c.lambda, wc, tau)
            }
        };
        let target = tol * dm;
        let mut hi = 1e-3;
        while e_h(hi) > target && hi < 1e6 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if e_h(mid) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(hi)
    }
}

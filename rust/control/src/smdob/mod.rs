//! Sliding-mode disturbance observer (SMDOB, paper Table 3, DESIGN section 7).
//!
//! # Model
//!
//! Each channel is a first-order output equation `y' = f(x) + b u + d`, where `f + b u`
//! (the *drift*, same unit as `y'`) is known from the model and the applied input, and `d` is
//! the lumped disturbance (external force/torque plus model error) to be estimated.
//!
//! The observer integrates an auxiliary state and a sliding variable
//!
//! ```text
//! z' = f + b u + v,        s = y - z,
//! v  = Lambda s + K sat(s / Phi),          sat(x) = clamp(x, -1, 1),
//! d_hat' = wc (v - d_hat),                 d_hat saturated to [-d_max, d_max].
//! ```
//!
//! Subtracting, the sliding variable obeys the scalar, autonomous, piecewise-affine ODE
//! `s' = d - v(s)`. Because `v(s)` is strictly increasing, `s` moves monotonically to the
//! unique equilibrium `v(s*) = d`, where the injection `v` equals the disturbance: `v` is the
//! *equivalent control*, and the low-pass filter removes what remains of its chattering.
//!
//! # Convergence time predicted by the gains (constant `d`, `s(0) = 0`, `d_hat(0) = 0`)
//!
//! Write `a1 = Lambda + K / Phi` (the slope of `v` inside the boundary layer) and
//! `edge = Lambda Phi + K` (the value of `v` at the layer's edge). The injection error
//! `e_v = d - v = s'` then evolves as:
//!
//! * **inside the layer** (`|d| <= edge`): `s' = d - a1 s`, so `e_v(t) = d e^{-a1 t}`;
//! * **reaching outside** (`|d| > edge`): first `e_v = d e^{-a1 t}` until `s` leaves the layer at
//!   `t1 = -ln(1 - Phi a1 / |d|) / a1`, then `s' = (d - K sign d) - Lambda s`, so
//!   `e_v(t) = (|d| - edge) e^{-Lambda (t - t1)}` (sign of `d`).
//!
//! The estimate error `e_h = d - d_hat` obeys `e_h' = -wc e_h + wc e_v`, `e_h(0) = d`, a cascade
//! of two first-order lags whose closed form is, for `e_v = E e^{-a tau}` from `e_h(t0) = H`:
//! `e_h = H e^{-wc tau} + wc E (e^{-a tau} - e^{-wc tau}) / (wc - a)`. `e_h` keeps the sign of `d`
//! and decreases monotonically in magnitude, so the first time `|e_h| <= tol |d|` is the
//! convergence time ([`SmdobChannel::predicted_convergence_time`] evaluates it exactly).
//!
//! With Table 3 (roll channel: `Lambda = 4.2`, `K = 1.5`, `Phi = 0.05`, `wc = 15 rad/s`):
//! `a1 = 34.2 rad/s`, `edge = 1.71 rad/s^2`. A disturbance under 1.71 rad/s^2 is tracked
//! with the fast pole 34.2 rad/s and the filter pole 15 rad/s (5 % in about 0.24 s); a larger one
//! spends most of its transient outside the layer at the slow rate `Lambda = 4.2 rad/s`
//! (`d = 2.5 rad/s^2`: 5 % in 0.55 s, `d = 3`: 0.62 s). The table's small `Lambda` and `K` therefore
//! make the observer slow for large disturbances; that is the paper's choice and is kept.
//!
//! # Discretisation (exact for the piecewise-affine sliding dynamics)
//!
//! Over one observer step `[t_k, t_k + dt]` the drift is held at the value the caller supplies
//! (the bank uses the trapezoidal mean of `f` at both ends plus `b u` of the input applied over
//! the step). The measured increment then gives the *apparent disturbance*
//! `delta = (y_{k+1} - y_k) / dt - drift`, constant over the step, and `s' = delta - v(s)` is
//! integrated **exactly**: inside one affine piece `s(t) = s_eq + (s0 - s_eq) e^{-a t}`, and the
//! time of a crossing of `+-Phi` is solved in closed form (at most two crossings, since the
//! motion is monotone). This is stable for any `dt` (forward Euler would need `a1 dt < 2`,
//! i.e. `dt < 58 ms` with Table 3, and would chatter near that bound). The filter is fed the
//! exact step-average of `v`, `v_bar = delta - (s_{k+1} - s_k) / dt`, and discretised
//! exactly for a held input: `d_hat += (1 - e^{-wc dt}) (v_bar - d_hat)`. The filter state
//! itself is clamped to `+-d_max` (no wind-up of the estimate beyond its range). When the plant
//! is exactly `y' = drift + d` with `d` constant over the step, `delta = d` and the discrete
//! observer samples the continuous one without error.
//!
//! # Banks
//!
//! [`AttitudeObserver`] estimates the four disturbances of the PID channels: roll, pitch and yaw
//! rate (`y = omega_i`, rad/s^2) and vertical velocity (`y = v_z`, m/s^2).
//! [`TranslationalObserver`] estimates the world-frame acceleration disturbance fed to the MPC.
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

fn check_positive(name: &'static str, value: f64) -> Result<(), ControlError> {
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

fn check_non_negative(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidParameter { name, value, reason: "must be finite and >= 0".into() })
    }
}

fn check_finite(name: &'static str, index: usize, value: f64) -> Result<(), ControlError> {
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

/// Configuration of the 4-channel [`AttitudeObserver`]: Table 3 gains and the Table 4 vehicle.
///
/// Channel order: roll rate, pitch rate, yaw rate (rad/s^2), vertical velocity (m/s^2).
/// Table 3's `Kff` is applied where the estimate is used, in `PidConfig::kff`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttitudeObserverConfig {
    /// sliding-surface gains `Lambda`, 1/s
    pub lambda: [f64; 4],
    /// reaching-law gains `K`: rad/s^2 (attitude), m/s^2 (vertical)
    pub k: [f64; 4],
    /// boundary-layer thickness `Phi`: rad/s (rates), m/s (vertical velocity)
    pub phi: f64,
    /// estimate low-pass cut-off `wc`, rad/s
    pub wc: f64,
    /// estimate saturation `d_max`: rad/s^2 (attitude), m/s^2 (vertical)
    pub d_max: [f64; 4],
    /// principal inertia `[Ixx, Iyy, Izz]`, kg m^2
    pub inertia: [f64; 3],
    /// vehicle mass, kg
    pub mass: f64,
    /// gravitational acceleration, m/s^2
    pub gravity: f64,
    /// the vehicle's own linear drag `k_d`, N s/m: modelled (`-k_d v_z / m`), so the vertical
    /// estimate holds only what the MPC's prediction model does not (wind force, mismatch)
    pub drag: f64,
}

impl Default for AttitudeObserverConfig {
    fn default() -> Self {
        Self {
            lambda: [4.2, 4.2, 5.0, 3.8],
            k: [1.5, 1.5, 2.0, 1.2],
            phi: 0.05,
            wc: 15.0,
            d_max: [3.0, 3.0, 4.0, 2.5],
            inertia: [0.015, 0.015, 0.028],
            mass: 1.2,
            gravity: 9.81,
            drag: 0.25,
        }
    }
}

impl AttitudeObserverConfig {
    fn channel(&self, i: usize) -> SmdobChannelConfig {
        SmdobChannelConfig {
            lambda: self.lambda[i],
            k: self.k[i],
            phi: self.phi,
            wc: self.wc,
            d_max: self.d_max[i],
        }
    }

    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad gain, inertia, mass or gravity.
    pub fn validate(&self) -> Result<(), ControlError> {
        for i in 0..4 {
            self.channel(i).validate()?;
        }
        for &j in &self.inertia {
            check_positive("inertia", j)?;
        }
        check_positive("mass", self.mass)?;
        check_non_negative("drag", self.drag)?;
        check_positive("gravity", self.gravity)
    }
}

/// Measurements and applied inputs for one [`AttitudeObserver`] step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AttitudeObserverInput {
    /// body rates `[p, q, r]` at the end of the step, rad/s
    pub omega: [f64; 3],
    /// Z-Y-X Euler angles `[phi, theta, psi]` at the end of the step, rad
    pub euler: [f64; 3],
    /// world-frame vertical velocity at the end of the step, m/s (up positive)
    pub v_z: f64,
    /// body torque that acted over the step just ended, N m (from the rotor speeds, not the
    /// commands: the motors lag their commands)
    pub torque: [f64; 3],
    /// collective thrust that acted over the step just ended, N (from the rotor speeds)
    pub thrust: f64,
    /// rotor angular momentum `J_r Omega_r` about body z (gyroscopic term), N m s
    pub rotor_momentum: f64,
}

/// SMDOB bank for the four PID channels.
///
/// Models (DESIGN section 2): `J omega' = -omega x (J omega) - omega x [0, 0, h_r] + tau + tau_d`
/// gives `f_p = ((Iyy - Izz) q r - q h_r) / Ixx`, `f_q = ((Izz - Ixx) p r + p h_r) / Iyy`,
/// `f_r = (Ixx - Iyy) p q / Izz`, `b = 1 / J_ii`;
/// `m v_z' = -m g + cos(phi) cos(theta) T - k_d v_z + F_dz` gives `f = -g - (k_d / m) v_z`,
/// `b u = cos(phi) cos(theta) T / m`: the vehicle's own drag is modelled (the MPC models it
/// too), so `d_z` is what neither model holds. The drift over a step is the trapezoidal
/// mean of the state-dependent parts at both ends with the input held. `update` allocates nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttitudeObserver {
    config: AttitudeObserverConfig,
    channels: [SmdobChannel; 4],
    /// state-dependent drift parts at the previous step: `[f_p, f_q, f_r, cos(phi)cos(theta)]`
    prev_state_terms: Option<[f64; 4]>,
    /// vertical velocity at the previous step (drag's trapezoid), m/s
    prev_v_z: Option<f64>,
}

impl AttitudeObserver {
    /// Build the bank at rest.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the bad field.
    pub fn new(config: AttitudeObserverConfig) -> Result<Self, ControlError> {
        config.validate()?;
        let channels = [
            SmdobChannel::new(config.channel(0))?,
            SmdobChannel::new(config.channel(1))?,
            SmdobChannel::new(config.channel(2))?,
            SmdobChannel::new(config.channel(3))?,
        ];
        Ok(Self {
            config,
            channels,
            prev_state_terms: None,
            prev_v_z: None,
        })
    }

    /// The bank's configuration.
    #[must_use]
    pub fn config(&self) -> &AttitudeObserverConfig {
        &self.config
    }

    /// The four channels (roll rate, pitch rate, yaw rate, vertical velocity).
    #[must_use]
    pub fn channels(&self) -> &[SmdobChannel; 4] {
        &self.channels
    }

    /// Current estimates `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`.
    #[must_use]
    pub fn estimate(&self) -> [f64; 4] {
        [0, 1, 2, 3].map(|i| self.channels[i].estimate())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        for c in &mut self.channels {
            c.reset();
        }
        self.prev_state_terms = None;
        self.prev_v_z = None;
    }

    fn state_terms(&self, input: &AttitudeObserverInput) -> [f64; 4] {
        let [ixx, iyy, izz] = self.config.inertia;
        let [p, q, r] = input.omega;
        let h = input.rotor_momentum;
        [
            ((iyy - izz) * q * r - q * h) / ixx,
            ((izz - ixx) * p * r + p * h) / iyy,
            (ixx - iyy) * p * q / izz,
            input.euler[0].cos() * input.euler[1].cos(),
        ]
    }

    /// Advance all four channels by `dt` (s) and return the estimates
    /// `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`. On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] naming the non-finite input field,
    /// [`ControlError::InvalidParameter`] for a bad `dt`.
    pub fn update(
        &mut self,
        input: &AttitudeObserverInput,
        dt: f64,
    ) -> Result<[f64; 4], ControlError> {
        check_dt(dt)?;
        for (i, &x) in input.omega.iter().enumerate() {
            check_finite("omega", i, x)?;
        }
        for (i, &x) in input.euler.iter().enumerate() {
            check_finite("euler", i, x)?;
        }
        check_finite("v_z", 0, input.v_z)?;
        for (i, &x) in input.torque.iter().enumerate() {
            check_finite("torque", i, x)?;
        }
        check_finite("thrust", 0, input.thrust)?;
        check_finite("rotor_momentum", 0, input.rotor_momentum)?;
        let now = self.state_terms(input);
        let prev = self.prev_state_terms.unwrap_or(now);
        let j = self.config.inertia;
        let ys = [input.omega[0], input.omega[1], input.omega[2], input.v_z];
        let mut drift = [0.0; 4];
        for i in 0..3 {
            drift[i] = 0.5 * (prev[i] + now[i]) + input.torque[i] / j[i];
        }
        let v_z_mean = 0.5 * (self.prev_v_z.unwrap_or(input.v_z) + input.v_z);
        drift[3] = -self.config.gravity - self.config.drag / self.config.mass * v_z_mean
            + 0.5 * (prev[3] + now[3]) * input.thrust / self.config.mass;
        // inputs are validated, so channel updates cannot fail; keep a copy to stay atomic anyway
        let saved = self.channels.clone();
        for i in 0..4 {
            if let Err(e) = self.channels[i].update(ys[i], drift[i], dt) {
                self.channels = saved;
                return Err(e);
            }
        }
        self.prev_state_terms = Some(now);
        self.prev_v_z = Some(input.v_z);
        Ok(self.estimate())
    }
}

/// Configuration of the [`TranslationalObserver`] (world-frame x, y, z accelerations).
///
/// Not in the paper's tables (the paper only says the estimate is fed to the MPC): chosen here.
/// `Lambda = 6 /s`, `K = 1.5 m/s^2`, `Phi = 0.05 m/s` put the layer edge at 1.8 m/s^2
/// (inner pole 36 rad/s, outer pole 6 rad/s); `wc = 8 rad/s` is slower than the attitude bank
/// because the MPC (about 50 Hz) holds the estimate over its horizon and wants it smooth;
/// `d_max = [5, 5, 4] m/s^2` covers strong gusts (about 0.4 g horizontally). Predicted 5 %
/// convergence: 0.41 s for 1 m/s^2 and 0.58 s for 3 m/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TranslationalObserverConfig {
    /// sliding-surface gains `Lambda`, 1/s
    pub lambda: [f64; 3],
    /// reaching-law gains `K`, m/s^2
    pub k: [f64; 3],
    /// boundary-layer thickness `Phi`, m/s
    pub phi: f64,
    /// estimate low-pass cut-off `wc`, rad/s
    pub wc: f64,
    /// estimate saturation `d_max`, m/s^2
    pub d_max: [f64; 3],
    /// vehicle mass, kg
    pub mass: f64,
    /// gravitational acceleration, m/s^2
    pub gravity: f64,
    /// the vehicle's own linear drag `k_d`, N s/m: modelled (`-k_d v / m`), as in the MPC's
    /// prediction model, so `a_d_hat` holds only what the MPC does not model
    pub drag: f64,
}

impl Default for TranslationalObserverConfig {
    fn default() -> Self {
        Self {
            lambda: [6.0; 3],
            k: [1.5; 3],
            phi: 0.05,
            wc: 8.0,
            d_max: [5.0, 5.0, 4.0],
            mass: 1.2,
            gravity: 9.81,
            drag: 0.25,
        }
    }
}

impl TranslationalObserverConfig {
    fn channel(&self, i: usize) -> SmdobChannelConfig {
        SmdobChannelConfig {
            lambda: self.lambda[i],
            k: self.k[i],
            phi: self.phi,
            wc: self.wc,
            d_max: self.d_max[i],
        }
    }

    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad gain, mass, drag or gravity.
    pub fn validate(&self) -> Result<(), ControlError> {
        for i in 0..3 {
            self.channel(i).validate()?;
        }
        check_positive("mass", self.mass)?;
        check_non_negative("drag", self.drag)?;
        check_positive("gravity", self.gravity)
    }
}

/// Thrust direction `R(Theta) e3` for Z-Y-X Euler angles `[phi, theta, psi]` (rad).
#[must_use]
pub fn thrust_direction(euler: &[f64; 3]) -> [f64; 3] {
    let (sf, cf) = euler[0].sin_cos();
    let (st, ct) = euler[1].sin_cos();
    let (sp, cp) = euler[2].sin_cos();
    [cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf]
}

/// SMDOB bank for the translational acceleration disturbance `a_d` (m/s^2, world frame).
///
/// Model: `v' = -g e3 + R(Theta) e3 T / m - (k_d / m) v + a_d`, so `y = v_i`,
/// `f = -g e3 - (k_d / m) v`, `b u = R e3 T / m` (trapezoidal means of `R e3` and `v` over the
/// step, the acting thrust held). The drag term is the MPC's own (`mpc::model`), so `a_d` is
/// exactly the part of the acceleration the MPC's prediction lacks. `update` allocates nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TranslationalObserver {
    config: TranslationalObserverConfig,
    channels: [SmdobChannel; 3],
    prev_direction: Option<[f64; 3]>,
    prev_velocity: Option<[f64; 3]>,
}

impl TranslationalObserver {
    /// Build the bank at rest.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the bad field.
    pub fn new(config: TranslationalObserverConfig) -> Result<Self, ControlError> {
        config.validate()?;
        let channels = [
            SmdobChannel::new(config.channel(0))?,
            SmdobChannel::new(config.channel(1))?,
            SmdobChannel::new(config.channel(2))?,
        ];
        Ok(Self {
            config,
            channels,
            prev_direction: None,
            prev_velocity: None,
        })
    }

    /// The bank's configuration.
    #[must_use]
    pub fn config(&self) -> &TranslationalObserverConfig {
        &self.config
    }

    /// The three channels (x, y, z).
    #[must_use]
    pub fn channels(&self) -> &[SmdobChannel; 3] {
        &self.channels
    }

    /// Current estimate `a_d_hat`, m/s^2 (world frame).
    #[must_use]
    pub fn estimate(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.channels[i].estimate())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        for c in &mut self.channels {
            c.reset();
        }
        self.prev_direction = None;
        self.prev_velocity = None;
    }

    /// Advance by `dt` (s) with the world velocity `v` (m/s) and Euler angles `euler` (rad) at
    /// the end of the step and the collective `thrust` (N) that acted over it (from the rotor
    /// speeds); returns `a_d_hat`.
    /// On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] naming the input, [`ControlError::InvalidParameter`] for `dt`.
    pub fn update(
        &mut self,
        v: &[f64; 3],
        euler: &[f64; 3],
        thrust: f64,
        dt: f64,
    ) -> Result<[f64; 3], ControlError> {
        check_dt(dt)?;
        for (i, &x) in v.iter().enumerate() {
            check_finite("v", i, x)?;
        }
        for (i, &x) in euler.iter().enumerate() {
            check_finite("euler", i, x)?;
        }
        check_finite("thrust", 0, thrust)?;
        let now = thrust_direction(euler);
        let prev = self.prev_direction.unwrap_or(now);
        let v_prev = self.prev_velocity.unwrap_or(*v);
        let saved = self.channels.clone();
        for i in 0..3 {
            let gravity = if i == 2 { self.config.gravity } else { 0.0 };
            let drag = self.config.drag / self.config.mass * 0.5 * (v_prev[i] + v[i]);
            let drift = -gravity - drag + 0.5 * (prev[i] + now[i]) * thrust / self.config.mass;
            if let Err(e) = self.channels[i].update(v[i], drift, dt) {
                self.channels = saved;
                return Err(e);
            }
        }
        self.prev_direction = Some(now);
        self.prev_velocity = Some(*v);
        Ok(self.estimate())
    }
}
